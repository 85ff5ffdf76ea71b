"""The FMU as the sweep sees it: its file, its sha256 and what its modelDescription.xml says.

Parameter names, types, units, ranges and enumeration items all come from the FMU's own
modelDescription.xml (read with fmpy), never from a list kept here: a parameter the FMU
gains is sweepable the day it is built.
"""

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import read_model_description

# Variables the sweep itself sets or reads (the FMU's interface contract, docs/model.md,
# "Interface"). A design may not set the first three: the modes and the routes do.
MODE = "control.mode"
CYCLE = "control.cycle"
CYCLE_FILE = "control.cycleFile"
SPEED = "vehicle.speed"
TORQUE_DEMAND = "vehicle.torqueDemand"

# Outputs recorded at the end of every run: the accumulator's state and every energy.
RECORDED_OUTPUT_PREFIXES = ("energy.", "accumulator.")

SUPPORTED_TYPES = ("Real", "Integer", "Enumeration", "String", "Boolean")


def file_sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class Parameter:
    """One parameter of the FMU, as its modelDescription.xml declares it."""

    name: str
    type: str
    value_reference: int
    unit: str | None
    start: object
    min: float | int | None
    max: float | int | None
    # Enumeration item name -> integer value.
    items: dict = field(default_factory=dict)
    # The display unit of the XML (name, factor, offset): display = factor * value + offset.
    display: tuple | None = None

    def check(self, value):
        """The value in its canonical Python type (float, int, item name, str, bool), or
        ValueError with the rule it breaks."""
        if self.type == "Real":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"must be a number ({self.unit_text()}), got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"must be finite, got {value}")
        elif self.type == "Integer":
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"must be an integer, got {value!r}")
        elif self.type == "Enumeration":
            if not isinstance(value, str) or value not in self.items:
                raise ValueError(f"must be one of {', '.join(self.items)} (by item name), got {value!r}")
        elif self.type == "String":
            if not isinstance(value, str):
                raise ValueError(f"must be a string, got {value!r}")
        elif self.type == "Boolean":
            if not isinstance(value, bool):
                raise ValueError(f"must be true or false, got {value!r}")
        if self.min is not None and value < self.min:
            raise ValueError(f"below its minimum {self.min}{self.unit_suffix()} (modelDescription.xml)")
        if self.max is not None and value > self.max:
            raise ValueError(f"above its maximum {self.max}{self.unit_suffix()} (modelDescription.xml)")
        return value

    def fmi_value(self, value):
        """What fmi2Set<Type> takes for a canonical value."""
        if self.type == "Enumeration":
            return self.items[value]
        return value

    def displayed(self, value):
        """(value in the display unit, its name): L/rev for m3/rev, MPa for Pa."""
        if self.display is None:
            return value, self.unit if self.unit != "1" else ""
        name, factor, offset = self.display
        return factor * value + offset, name

    def unit_text(self):
        return f"in {self.unit}" if self.unit and self.unit != "1" else "dimensionless"

    def unit_suffix(self):
        return f" {self.unit}" if self.unit and self.unit != "1" else ""


def _typed(kind, text):
    if text is None:
        return None
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text in ("true", "1", True)
    return text


class Description:
    """The FMU file and its model description."""

    def __init__(self, fmu_path):
        self.path = Path(fmu_path).resolve()
        if not self.path.is_file():
            raise FileNotFoundError(f"no FMU at {self.path} (build it with `cargo xtask fmu`)")
        self.sha256 = file_sha256(self.path)
        model = read_model_description(str(self.path))
        self.guid = model.guid
        self.model_identifier = model.coSimulation.modelIdentifier
        self.variables = {v.name: v for v in model.modelVariables}
        self._display_units = {
            (unit.name, d.name): (d.name, d.factor, d.offset) for unit in model.unitDefinitions for d in unit.displayUnits
        }
        self.parameters = {
            v.name: self._parameter(v)
            for v in model.modelVariables
            if v.causality == "parameter" and v.type in SUPPORTED_TYPES
        }
        self.recorded_outputs = [
            v.name
            for v in model.modelVariables
            if v.causality == "output" and v.type == "Real" and v.name.startswith(RECORDED_OUTPUT_PREFIXES)
        ]

    def _parameter(self, variable):
        declared = variable.declaredType
        items = {}
        if variable.type == "Enumeration" and declared is not None:
            items = {item.name: int(item.value) for item in declared.items}

        def bound(name):
            text = getattr(variable, name) or (getattr(declared, name, None) if declared else None)
            return None if variable.type == "Enumeration" else _typed(variable.type, text)

        start = _typed(variable.type, variable.start)
        if variable.type == "Enumeration" and start is not None:
            start = next((name for name, number in items.items() if number == start), start)
        unit = variable.unit or (declared.unit if declared else None)
        return Parameter(
            name=variable.name,
            type=variable.type,
            value_reference=variable.valueReference,
            unit=unit,
            start=start,
            min=bound("min"),
            max=bound("max"),
            items=items,
            display=self._display_units.get((unit, variable.displayUnit)),
        )

    def value_reference(self, name):
        return self.variables[name].valueReference

    def has(self, name):
        return name in self.variables

    def enumeration_items(self, name):
        """Item names of an enumeration parameter, [] when the FMU has no such parameter."""
        parameter = self.parameters.get(name)
        return list(parameter.items) if parameter and parameter.type == "Enumeration" else []

    def modes(self):
        return self.enumeration_items(MODE)

    def baked_cycles(self):
        return self.enumeration_items(CYCLE)

    def value(self, name, parameters):
        """The value of a parameter in a run: the design's, else the FMU's default."""
        if name in parameters:
            return parameters[name]
        return self.parameters[name].start if name in self.parameters else None
