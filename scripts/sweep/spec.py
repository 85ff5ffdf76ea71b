"""The sweep spec (TOML) and its design space.

    fmu = "../../target/fmu/phhs.fmu"      # optional; relative paths are from the spec's folder
    routes = ["udds", "jp1015", "delivery.csv"]
    modes = ["fixed", "dpSchedule", "dpPolicy"]

    [parameters]                           # the same in every design
    "control.fixedRatio" = 2.5

    [grid]                                 # a full grid: one list per parameter
    "pump.maxDisplacement" = [3.0e-5, 4.0e-5, 5.0e-5]
    "accumulator.prechargeVolume" = [0.015, 0.025]

    # or, instead of [grid], a Latin hypercube of `samples` designs:
    [latin_hypercube]
    samples = 200
    seed = 1
    [latin_hypercube.ranges]               # [low, high] of a number, or the choices
    "pump.maxDisplacement" = [3.0e-5, 6.0e-5]
    "control.dpObjective" = ["reused", "battery"]

    [report]                               # the heat maps' axes (these are the defaults)
    x = "pump.maxDisplacement"
    y = "accumulator.prechargeVolume"

Parameters are named by their FMI names, in the FMU's units, and checked against the FMU's
modelDescription.xml: the name, the type, the range. Everything wrong is reported at once.
"""

import difflib
import itertools
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .description import CYCLE, CYCLE_FILE, MODE

TOP_LEVEL_KEYS = ("fmu", "routes", "modes", "parameters", "grid", "latin_hypercube", "report")
SET_BY_THE_SWEEP = {
    MODE: "the spec's `modes`",
    CYCLE: "the spec's `routes`",
    CYCLE_FILE: "the spec's `routes`",
}
DEFAULT_AXES = ("pump.maxDisplacement", "accumulator.prechargeVolume")


class SpecError(ValueError):
    """A spec that cannot run; the message lists every fault found."""

    def __init__(self, source, faults):
        self.faults = list(faults)
        lines = "\n".join(f"  - {fault}" for fault in self.faults)
        super().__init__(f"{source}: the sweep cannot run:\n{lines}")


@dataclass
class Spec:
    path: Path
    fmu: Path
    routes: list
    modes: list
    constants: dict = field(default_factory=dict)
    grid: dict | None = None
    # (samples, seed, {name: [low, high] or choices})
    latin_hypercube: tuple | None = None
    axes: tuple = DEFAULT_AXES

    @property
    def base_dir(self):
        return self.path.parent

    def swept(self):
        """Names of the parameters that vary across designs."""
        if self.grid is not None:
            return list(self.grid)
        if self.latin_hypercube is not None:
            return list(self.latin_hypercube[2])
        return []


def _string_list(value, what, faults):
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        faults.append(f"`{what}` must be a non-empty list of strings, got {value!r}")
        return []
    return value


def load(path, default_fmu):
    """Reads a spec; SpecError on what can be told without the FMU."""
    path = Path(path).resolve()
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except OSError as err:
        raise SpecError(path, [f"cannot read the spec: {err}"]) from None
    except tomllib.TOMLDecodeError as err:
        raise SpecError(path, [f"not valid TOML: {err}"]) from None
    faults = [f"unknown key `{key}` (the spec has {', '.join(TOP_LEVEL_KEYS)})" for key in data if key not in TOP_LEVEL_KEYS]
    fmu = data.get("fmu")
    fmu = path.parent / fmu if isinstance(fmu, str) else Path(default_fmu)
    routes = _string_list(data.get("routes"), "routes", faults)
    modes = _string_list(data.get("modes"), "modes", faults)
    tables = {}
    for key in ("parameters", "grid", "latin_hypercube", "report"):
        value = data.get(key, {} if key == "parameters" else None)
        if value is not None and not isinstance(value, dict):
            faults.append(f"`[{key}]` must be a table, got {value!r}")
            value = None
        tables[key] = value
    grid, lhs = tables["grid"], tables["latin_hypercube"]
    if grid is not None and lhs is not None:
        faults.append("give either [grid] or [latin_hypercube], not both")
    if grid is not None:
        if not grid:
            faults.append("the grid is empty: [grid] names no parameter")
        for name, values in grid.items():
            if not isinstance(values, list):
                faults.append(f"grid: {name} must be a list of values, got {values!r}")
            elif not values:
                faults.append(f"grid: the list of {name} is empty")
    if lhs is not None:
        lhs = _latin_hypercube(lhs, faults)
    report = tables["report"] or {}
    axes = (report.get("x", DEFAULT_AXES[0]), report.get("y", DEFAULT_AXES[1]))
    faults += [f"report: unknown key `{key}` (it has x, y)" for key in report if key not in ("x", "y")]
    faults += [f"report: an axis must be a parameter's name, got {axis!r}" for axis in axes if not isinstance(axis, str)]
    if faults:
        raise SpecError(path, faults)
    return Spec(
        path=path,
        fmu=fmu.resolve(),
        routes=routes,
        modes=modes,
        constants=tables["parameters"] or {},
        grid=grid,
        latin_hypercube=lhs,
        axes=axes,
    )


def _latin_hypercube(table, faults):
    samples, seed, ranges = table.get("samples"), table.get("seed", 0), table.get("ranges")
    unknown = [key for key in table if key not in ("samples", "seed", "ranges")]
    if unknown:
        faults.append(f"latin_hypercube: unknown keys {unknown} (it has samples, seed, ranges)")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        faults.append(f"latin_hypercube: samples must be an integer >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        faults.append(f"latin_hypercube: seed must be an integer >= 0, got {seed!r}")
    if not isinstance(ranges, dict) or not ranges:
        faults.append("latin_hypercube: [latin_hypercube.ranges] must name at least one parameter")
        ranges = {}
    for name, value in ranges.items():
        if not isinstance(value, list) or not value:
            faults.append(f"latin_hypercube: the range of {name} must be [low, high] or a list of choices, got {value!r}")
    return samples, seed, ranges


def _parameter(description, name, where, faults):
    """The FMU's parameter `name`, or None with the fault recorded."""
    if name in SET_BY_THE_SWEEP:
        faults.append(f"{where}: {name} is set by {SET_BY_THE_SWEEP[name]}, not by a design")
        return None
    parameter = description.parameters.get(name)
    if parameter is None:
        if description.has(name):
            kind = description.variables[name].causality
            faults.append(f"{where}: {name} is not a parameter of the FMU (its causality is {kind})")
        else:
            close = difflib.get_close_matches(name, list(description.parameters), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            faults.append(f"{where}: unknown parameter {name!r}: the FMU has no such parameter{hint}")
    return parameter


def _checked(parameter, value, where, faults):
    try:
        return parameter.check(value)
    except ValueError as err:
        faults.append(f"{where}: {parameter.name} = {value!r}: {err}")
        return None


def designs(spec, description):
    """The designs (name -> canonical value, constants included) of a spec, after every
    check the model description allows; SpecError lists all faults."""
    faults = []
    modes = description.modes()
    for mode in spec.modes:
        if mode not in modes:
            faults.append(f"modes: unknown mode {mode!r}: {MODE} has {', '.join(modes)}")
    constants = {}
    for name, value in spec.constants.items():
        parameter = _parameter(description, name, "parameters", faults)
        if parameter is not None:
            constants[name] = _checked(parameter, value, "parameters", faults)
    for name in spec.swept():
        if name in spec.constants:
            faults.append(f"{name} is both in [parameters] and in the design space")
    for axis, name in zip("xy", spec.axes):
        if name not in description.parameters:
            faults.append(f"report: {axis} = {name!r} is not a parameter of the FMU")
    if spec.grid is not None:
        axes = _grid_axes(spec.grid, description, faults)
        if faults:
            raise SpecError(spec.path, faults)
        names = list(axes)
        points = [dict(zip(names, values)) for values in itertools.product(*axes.values())]
    elif spec.latin_hypercube is not None:
        points = _latin_hypercube_points(spec.latin_hypercube, description, faults)
    else:
        points = [{}]
    if faults:
        raise SpecError(spec.path, faults)
    return [{**constants, **point} for point in points]


def _grid_axes(grid, description, faults):
    axes = {}
    for name, values in grid.items():
        parameter = _parameter(description, name, "grid", faults)
        if parameter is None:
            continue
        checked = [_checked(parameter, value, "grid", faults) for value in values]
        if len(set(checked)) != len(checked):
            faults.append(f"grid: {name} lists a value twice: {values}")
        axes[name] = checked
    return axes


def _latin_hypercube_points(table, description, faults):
    """`samples` designs, each parameter's range cut into `samples` strata, one sample in
    each, the strata of the parameters paired at random (seeded: the same spec gives the
    same designs)."""
    samples, seed, ranges = table
    rng = np.random.default_rng(seed)
    columns = {}
    for name, value in ranges.items():
        parameter = _parameter(description, name, "latin_hypercube", faults)
        if parameter is None:
            continue
        strata = (rng.permutation(samples) + rng.random(samples)) / samples
        if parameter.type in ("Real", "Integer"):
            if len(value) != 2:
                faults.append(f"latin_hypercube: the range of {name} must be [low, high], got {value!r}")
                continue
            low, high = (_checked(parameter, bound, "latin_hypercube", faults) for bound in value)
            if low is None or high is None:
                continue
            if not low <= high:
                faults.append(f"latin_hypercube: the range of {name} is empty: [{low}, {high}]")
                continue
            if parameter.type == "Real":
                columns[name] = [float(low + u * (high - low)) for u in strata]
            else:
                columns[name] = [int(min(high, low + np.floor(u * (high - low + 1)))) for u in strata]
        else:
            choices = [_checked(parameter, choice, "latin_hypercube", faults) for choice in value]
            columns[name] = [choices[min(len(choices) - 1, int(u * len(choices)))] for u in strata]
    return [{name: column[i] for name, column in columns.items()} for i in range(samples)]
