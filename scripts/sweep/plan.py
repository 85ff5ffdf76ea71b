"""From a spec to its points, every check done before anything runs.

1. The spec against the model description (`spec.designs`): names, types, ranges.
2. Every route, once: a readable CSV of the expected form (`routes.load`); in dpSchedule the
   FMU must be able to read the route (a baked cycle, or a file once it has
   control.cycleFile), and it checks the file itself at initialization.
3. Every distinct design, once, by the FMU itself: instantiated in `fixed` mode (no DP)
   with the design's parameters and initialised; the FMU names the rule a design breaks
   ("parameter X: ...") and returns fmi2Error at fmi2ExitInitializationMode. The rules
   live in the FMU only.

A point's key hashes what determines its row: the FMU's sha256, the parameters, the
route's content and the mode.
"""

import hashlib
import json
from dataclasses import dataclass

from tqdm import tqdm

from . import routes as routes_module
from . import spec as spec_module
from .description import CYCLE_FILE, Description
from .simulate import LoadedFmu, Point

# Enters every key: a change of how rows are computed makes earlier rows stale.
ROW_FORMAT = 1
# Invalid designs named in full before the rest are counted.
SHOWN_FAULTS = 20


@dataclass
class Plan:
    spec: object
    description: Description
    routes: dict  # route id -> Route, in the spec's order
    designs: list
    points: list

    def route(self, point):
        return self.routes[point.route_id]


def point_key(fmu_sha256, parameters, route, mode):
    payload = {
        "format": ROW_FORMAT,
        "fmu": fmu_sha256,
        "parameters": parameters,
        "route": route.id,
        "mode": mode,
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def describe(design, names):
    return ", ".join(f"{name}={design[name]!r}" for name in names) or "the FMU's defaults"


def make(spec, fmu=None, progress=True):
    """The plan of a spec, checked; SpecError lists every fault. `fmu`, a LoadedFmu of the
    spec's FMU, is used for the checks (one is loaded when not given)."""
    try:
        description = fmu.description if fmu is not None else Description(spec.fmu)
    except (OSError, ValueError) as err:
        raise spec_module.SpecError(spec.path, [f"fmu: {err}"]) from None
    designs = spec_module.designs(spec, description)
    owned = fmu is None
    fmu = fmu or LoadedFmu(description.path)
    try:
        loaded = check_routes(spec, description, fmu)
        check_designs(spec, designs, fmu, progress)
    finally:
        if owned:
            fmu.close()
    points = {}
    for design in designs:
        for route in loaded.values():
            for mode in spec.modes:
                key = point_key(description.sha256, design, route, mode)
                points.setdefault(key, Point(key=key, route_id=route.id, mode=mode, parameters=design))
    return Plan(spec=spec, description=description, routes=loaded, designs=designs, points=list(points.values()))


def check_routes(spec, description, fmu):
    faults = []
    loaded = {}
    for entry in spec.routes:
        try:
            route = routes_module.load(entry, description, spec.base_dir)
        except routes_module.RouteError as err:
            faults.append(str(err))
            continue
        if "dpSchedule" in spec.modes and route.is_file:
            if not description.has(CYCLE_FILE):
                baked = ", ".join(description.baked_cycles())
                faults.append(
                    f"route {entry!r}: dpSchedule needs the FMU parameter {CYCLE_FILE} to drive a route "
                    f"from a file, and this FMU has none: use a baked cycle ({baked}) or other modes"
                )
                continue
            message = fmu.check({}, mode="dpSchedule", route=route)
            if message is not None:
                faults.append(f"route {entry!r}: the FMU rejects it: {message}")
                continue
        if route.id in loaded:
            faults.append(f"route {entry!r} is the same route as {loaded[route.id].label!r}")
            continue
        loaded[route.id] = route
    if faults:
        raise spec_module.SpecError(spec.path, faults)
    return loaded


def check_designs(spec, designs, fmu, progress):
    names = spec.swept()
    faults = []
    invalid = 0
    seen = set()
    for index, design in enumerate(tqdm(designs, desc="checking designs", unit="design", disable=not progress, leave=False)):
        identity = json.dumps(design, sort_keys=True)
        if identity in seen:
            continue
        seen.add(identity)
        message = fmu.check(design)
        if message is None:
            continue
        invalid += 1
        if len(faults) < SHOWN_FAULTS:
            faults.append(f"design {index + 1} ({describe(design, names)}): {message}")
    if invalid > len(faults):
        faults.append(f"... and {invalid - len(faults)} more invalid designs")
    if faults:
        raise spec_module.SpecError(spec.path, faults)
