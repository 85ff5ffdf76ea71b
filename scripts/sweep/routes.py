"""Routes and the stage inputs the FMU is driven with.

A route is a baked drive cycle, named by an item of the FMU's ``control.cycle``
enumeration (``udds``, ``jp1015``), or a CSV file with a header ``time_s,speed_mps`` and
optionally ``torque_Nm`` (the wheel-torque demand of the user's own vehicle model).

The FMU takes the vehicle speed and the wheel-torque demand as inputs. The sweep drives it
with exactly the stage inputs the DP solves for (docs/model.md, "Road load"): the route in
1 s stages (resampled linearly when its samples are not 1 s apart), each stage at the mean
of its boundary speeds, with the torque demand of the road-load model (eq. 8) at that speed
and the stage's mean acceleration, as `RoadLoad::stages` in src/model/vehicle.rs computes
it; or, when the route has a ``torque_Nm`` column, the mean of its boundary torques. The
inputs are held over each stage, one communication step of 1 s per stage.
"""

import csv
import hashlib
import io
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np

from .description import CYCLE

STAGE_S = 1.0
GRAVITY_MPS2 = 9.81
# The drag term of eq. 8 takes the speed in km/h: Cd A u^2 / 21.15.
DRAG_DIVISOR = 21.15
KMH_PER_MPS = 3.6

COLUMNS = ("time_s", "speed_mps")
TORQUE_COLUMN = "torque_Nm"

# The road load of the vehicle: the FMU parameter of each term of eq. 8, with the value
# the FMU's own backward model uses while the FMU has no such parameter
# (`RoadLoad::default` in src/model/vehicle.rs); once it has, its value is the design's
# or the FMU's default.
ROAD_LOAD_DEFAULTS = {
    "vehicle.mass": 3600.0,
    "vehicle.tireRadius": 0.36,
    "vehicle.rollingResistance": 0.010,
    "vehicle.dragCoefficient": 0.40,
    "vehicle.frontalArea": 3.5,
    "vehicle.rotatingMassFactor": 1.05,
}

REPO_ROOT = Path(__file__).resolve().parents[2]


class RouteError(ValueError):
    pass


@dataclass(frozen=True)
class Route:
    """A route's content, as shipped to the workers."""

    label: str  # as the spec names it
    baked: str | None  # the control.cycle item, for a baked cycle
    source: str  # where its CSV text came from
    text: str
    sha256: str  # of the CSV text
    id: str  # what a point's key names: the content, and the baked cycle it stands for
    boundary_speed_mps: np.ndarray  # at the 1 s stage boundaries
    boundary_torque_nm: np.ndarray | None  # the same for the torque column, if any

    @property
    def stages(self):
        return len(self.boundary_speed_mps) - 1

    @property
    def is_file(self):
        return self.baked is None


def parse_csv(text, source):
    """(time_s, speed_mps, torque_nm or None) of a route's CSV text; RouteError names the
    file and the line of the first fault."""
    rows = [(number, row) for number, row in enumerate(csv.reader(io.StringIO(text)), start=1) if row]
    if not rows:
        raise RouteError(f"{source}: the file is empty (expected a header time_s,speed_mps[,torque_Nm])")
    header_line, header = rows[0]
    header = [name.strip() for name in header]
    if tuple(header[:2]) != COLUMNS or header[2:] not in ([], [TORQUE_COLUMN]):
        raise RouteError(
            f"{source}: line {header_line}: the header must be time_s,speed_mps or "
            f"time_s,speed_mps,{TORQUE_COLUMN}, got {','.join(header)!r}"
        )
    values = []
    for number, row in rows[1:]:
        if len(row) != len(header):
            raise RouteError(f"{source}: line {number}: {len(row)} fields, the header has {len(header)}")
        parsed = []
        for name, field in zip(header, row):
            try:
                value = float(field)
            except ValueError:
                raise RouteError(f"{source}: line {number}: {name} is not a number: {field.strip()!r}") from None
            if not math.isfinite(value):
                raise RouteError(f"{source}: line {number}: {name} is not finite: {field.strip()!r}")
            parsed.append(value)
        if parsed[1] < 0.0:
            raise RouteError(f"{source}: line {number}: speed_mps must be >= 0, got {parsed[1]}")
        if values and parsed[0] <= values[-1][1][0]:
            raise RouteError(
                f"{source}: line {number}: time_s must increase strictly, got {parsed[0]} after {values[-1][1][0]}"
            )
        values.append((number, parsed))
    if len(values) < 2:
        raise RouteError(f"{source}: a route needs at least 2 rows, got {len(values)}")
    table = np.array([v for _, v in values])
    torque = table[:, 2] if len(header) == 3 else None
    return table[:, 0], table[:, 1], torque


def resample(time_s, values):
    """`values` at the 1 s stage boundaries from the route's first time, linearly (held at
    the end), as `SpeedTrace::resampled` does; unchanged when already 1 s apart."""
    offsets = time_s - time_s[0]
    count = int(round(offsets[-1] / STAGE_S))
    grid = np.arange(count + 1) * STAGE_S
    if len(offsets) == len(grid) and np.all(np.abs(offsets - grid) <= 1e-9):
        return values
    return np.interp(grid, offsets, values)


def from_text(label, text, source, baked=None):
    time_s, speed, torque = parse_csv(text, source)
    boundary_speed = resample(time_s, speed)
    if len(boundary_speed) < 2:
        raise RouteError(f"{source}: the route lasts {time_s[-1] - time_s[0]} s, less than one {STAGE_S:g} s stage")
    return Route(
        label=label,
        baked=baked,
        source=source,
        text=text,
        sha256=hashlib.sha256(text.encode()).hexdigest(),
        id=hashlib.sha256(f"{baked or ''}\n{text}".encode()).hexdigest(),
        boundary_speed_mps=boundary_speed,
        boundary_torque_nm=None if torque is None else resample(time_s, torque),
    )


def baked_text(name, fmu_path):
    """The CSV of a baked cycle: from the FMU's resources/ when it ships one, else the
    project's data/cycles/."""
    with zipfile.ZipFile(fmu_path) as archive:
        for entry in archive.namelist():
            if entry.startswith("resources/") and entry.endswith(f"/{name}.csv"):
                return archive.read(entry).decode(), f"{Path(fmu_path).name}:{entry}"
    path = REPO_ROOT / "data" / "cycles" / f"{name}.csv"
    try:
        return path.read_text(), str(path)
    except OSError as err:
        raise RouteError(f"route {name}: the FMU ships no resources/{name}.csv and {path} is unreadable: {err}") from None


def file_path(entry, base_dir):
    """The path of a route named by a path (absolute, or relative to the spec's folder) or
    a file: URI."""
    if entry.startswith("file:"):
        return Path(unquote(urlparse(entry).path))
    path = Path(entry)
    return path if path.is_absolute() else Path(base_dir) / path


def load(entry, description, base_dir):
    """The route a spec entry names: a baked cycle of the FMU or a CSV file."""
    if entry in description.baked_cycles():
        text, source = baked_text(entry, description.path)
        return from_text(entry, text, source, baked=entry)
    path = file_path(entry, base_dir)
    if path.suffix.lower() != ".csv" and not path.exists():
        baked = ", ".join(description.baked_cycles()) or "none"
        raise RouteError(f"route {entry!r}: neither a baked cycle of the FMU ({CYCLE}: {baked}) nor a CSV file")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise RouteError(f"route {entry!r}: cannot read {path}: {err}") from None
    return from_text(entry, text, str(path.resolve()))


def road_load_value(name, description, parameters):
    if description.has(name):
        return float(description.value(name, parameters))
    return ROAD_LOAD_DEFAULTS[name]


def stage_inputs(route, description, parameters):
    """(speed_mps, torque_demand_nm) of every 1 s stage for a design's parameters."""
    boundary = route.boundary_speed_mps
    speed = 0.5 * (boundary[:-1] + boundary[1:])
    if route.boundary_torque_nm is not None:
        torque = 0.5 * (route.boundary_torque_nm[:-1] + route.boundary_torque_nm[1:])
        return speed, torque
    road = {name: road_load_value(name, description, parameters) for name in ROAD_LOAD_DEFAULTS}
    mass = road["vehicle.mass"]
    accel = (boundary[1:] - boundary[:-1]) / STAGE_S
    # Eq. 8 term by term in the order of `RoadLoad::force_n`, so that the sums round alike.
    weight = mass * GRAVITY_MPS2
    rolling = np.where(speed > 0.0, weight * road["vehicle.rollingResistance"], 0.0)
    speed_kmh = speed * KMH_PER_MPS
    drag = road["vehicle.dragCoefficient"] * road["vehicle.frontalArea"] * speed_kmh * speed_kmh / DRAG_DIVISOR
    force = rolling + drag + road["vehicle.rotatingMassFactor"] * mass * accel
    torque = np.where(speed > 0.0, force * road["vehicle.tireRadius"], 0.0)
    return speed, torque
