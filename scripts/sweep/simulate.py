"""One FMU per process, its instances reused, one point run or one design checked.

A point is one design (parameter values) on one route in one control mode. Its run: reset
an idle instance (fmi2Reset) or instantiate one, set the parameters, initialise (the wall
time of fmi2ExitInitializationMode is the DP solve time: the FMU solves the DP there when
its tables do not fit the design), then one 1 s communication step per stage with the
stage's inputs held, reading the cumulative outputs after every step for the battery.
"""

import ctypes
import shutil
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import calloc, extract, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from . import routes
from .description import CYCLE, CYCLE_FILE, MODE, SPEED, TORQUE_DEMAND, Description

FMI_ERROR = 3
WARNING_CATEGORY = "logWarning"

# The electric vehicle of the `battery` objective (docs/optimiser.md, src/model/
# objective.rs `ElectricVehicle`): the motor supplies the traction the PHHS leaves at this
# efficiency and regenerates the braking it leaves, at the same efficiency, up to the
# torque of braking at strength z = 0.1 at the wheels, m g z r. Per stage:
# battery = motor / eta - eta * min(friction, m g z r * u / r * dt).
MOTOR_EFFICIENCY = 0.92
REGEN_BRAKING_STRENGTH = 0.1


class FmuError(RuntimeError):
    """An FMI call failed; the message is the FMU's own log of the failure."""


@dataclass(frozen=True)
class Point:
    """One row of a sweep: a design on a route in a mode (what the key hashes)."""

    key: str
    route_id: str
    mode: str
    # name -> canonical value (float, int, enumeration item name, str, bool)
    parameters: dict = field(default_factory=dict)


class Instance:
    """One FMU2Slave with a capturing logger, reused across runs through fmi2Reset."""

    def __init__(self, fmu):
        self.fmu = fmu
        description = fmu.description
        self.messages = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(self._callbacks))
        self.slave = FMU2Slave(
            guid=description.guid,
            unzipDirectory=fmu.directory,
            modelIdentifier=description.model_identifier,
            instanceName="sweep",
        )
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=False)
        # Errors always reach the logger; of the rest only the warnings (a run that
        # departs from what the FMU's tables assume says so).
        self.slave.setDebugLogging(True, [WARNING_CATEGORY])
        self.used = False

    def _log(self, _env, _instance, status, category, message):
        self.messages.append((status, (category or b"").decode(errors="replace"), (message or b"").decode(errors="replace")))

    def failure(self, err):
        errors = [text for status, _, text in self.messages if status >= FMI_ERROR]
        return FmuError("; ".join(errors) if errors else str(err))

    def warnings(self):
        return [text for status, category, text in self.messages if category == WARNING_CATEGORY and status < FMI_ERROR]

    def set(self, settings):
        """Sets (Parameter, canonical value) pairs, one fmi2Set call per type."""
        by_type = {}
        for parameter, value in settings:
            refs, values = by_type.setdefault(parameter.type, ([], []))
            refs.append(parameter.value_reference)
            values.append(parameter.fmi_value(value))
        for kind, (refs, values) in by_type.items():
            if kind == "Real":
                self.slave.setReal(refs, [float(v) for v in values])
            elif kind in ("Integer", "Enumeration"):
                self.slave.setInteger(refs, [int(v) for v in values])
            elif kind == "Boolean":
                self.slave.setBoolean(refs, [bool(v) for v in values])
            else:
                self.slave.setString(refs, [str(v) for v in values])

    def initialize(self, settings):
        """Resets (after the first run), sets the parameters, initialises; returns the wall
        time of fmi2ExitInitializationMode in seconds. FmuError on failure."""
        self.messages.clear()
        try:
            if self.used:
                self.slave.reset()
            self.used = True
            self.slave.setupExperiment(startTime=0.0)
            self.set(settings)
            self.slave.enterInitializationMode()
            start = time.perf_counter()
            self.slave.exitInitializationMode()
            return time.perf_counter() - start
        except Exception as err:
            raise self.failure(err) from None

    def free(self):
        try:
            self.slave.freeInstance()
        except Exception:
            pass


class LoadedFmu:
    """An FMU unpacked once in this process, with a pool of idle instances (one per thread
    that runs points at a time)."""

    def __init__(self, fmu_path, work_dir=None):
        self.description = Description(fmu_path)
        self._work_dir = Path(work_dir or tempfile.mkdtemp(prefix="phhs-sweep-"))
        self._work_dir.mkdir(parents=True, exist_ok=True)
        self.directory = extract(str(self.description.path), unzipdir=tempfile.mkdtemp(dir=self._work_dir, prefix="fmu-"))
        self._idle = []
        self._lock = threading.Lock()
        self._parameters = self.description.parameters
        self._input_refs = [self.description.value_reference(name) for name in (SPEED, TORQUE_DEMAND)]
        self._output_refs = [self.description.value_reference(name) for name in self.description.recorded_outputs]

    @contextmanager
    def instance(self):
        """An initialisable instance; it goes back to the pool unless a call failed."""
        with self._lock:
            instance = self._idle.pop() if self._idle else None
        if instance is None:
            instance = Instance(self)
        healthy = False
        try:
            yield instance
            healthy = True
        finally:
            if healthy:
                with self._lock:
                    self._idle.append(instance)
            else:
                instance.free()

    def close(self):
        with self._lock:
            idle, self._idle = self._idle, []
        for instance in idle:
            instance.free()
        shutil.rmtree(self._work_dir, ignore_errors=True)

    def route_file(self, route):
        """A file of the route's CSV text on this machine, for control.cycleFile."""
        path = self._work_dir / "routes" / f"{route.sha256}.csv"
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            temporary = path.with_suffix(f".{threading.get_ident()}.tmp")
            temporary.write_text(route.text)
            temporary.replace(path)
        return path

    def settings(self, mode, parameters, route=None):
        """The (Parameter, value) pairs of a run: the mode, the route where the mode reads
        it (dpSchedule: a baked cycle by control.cycle, a file by control.cycleFile), then
        the design."""
        settings = [(self._parameters[MODE], mode)]
        if route is not None and mode == "dpSchedule":
            if route.baked is not None:
                settings.append((self._parameters[CYCLE], route.baked))
            else:
                settings.append((self._parameters[CYCLE_FILE], str(self.route_file(route))))
        settings.extend((self._parameters[name], value) for name, value in parameters.items())
        return settings

    def check(self, parameters, mode="fixed", route=None):
        """None when the FMU initialises with these parameters, else its message (the rule
        the design breaks, as the FMU words it)."""
        try:
            with self.instance() as instance:
                instance.initialize(self.settings(mode, parameters, route))
                instance.slave.terminate()
        except FmuError as err:
            return str(err)
        return None

    def run(self, point, route):
        """The result row of one point."""
        start = time.perf_counter()
        cpu_start = time.thread_time()
        speed, torque = routes.stage_inputs(route, self.description, point.parameters)
        outputs = self.description.recorded_outputs
        cumulative = np.empty((len(speed), len(outputs)))
        with self.instance() as instance:
            dp_solve_s = instance.initialize(self.settings(point.mode, point.parameters, route))
            slave = instance.slave
            simulation_start = time.perf_counter()
            try:
                for k in range(len(speed)):
                    slave.setReal(self._input_refs, [speed[k], torque[k]])
                    slave.doStep(
                        currentCommunicationPoint=k * routes.STAGE_S,
                        communicationStepSize=routes.STAGE_S,
                        noSetFMUStatePriorToCurrentPoint=True,
                    )
                    cumulative[k] = slave.getReal(self._output_refs)
                slave.terminate()
            except Exception as err:
                raise instance.failure(err) from None
            simulation_s = time.perf_counter() - simulation_start
            warnings = instance.warnings()
        series = dict(zip(outputs, cumulative.T))
        mass = float(self.description.value("vehicle.mass", point.parameters))
        radius = float(self.description.value("vehicle.tireRadius", point.parameters))
        battery = battery_energies(series, speed, mass, radius)
        row = {
            "key": point.key,
            "fmu_sha256": self.description.sha256,
            "route": route.label,
            "route_sha256": route.sha256,
            "mode": point.mode,
            **point.parameters,
            **{name: float(values[-1]) for name, values in series.items()},
            **battery,
            "stages": len(speed),
            "dp_solve_s": dp_solve_s,
            "simulation_s": simulation_s,
            "wall_s": time.perf_counter() - start,
            "cpu_s": time.thread_time() - cpu_start,
            "warning": warnings[0] if warnings else None,
        }
        return row


def stage_deltas(cumulative):
    """Per-stage increments of a cumulative output sampled at every stage end."""
    return np.diff(cumulative, prepend=0.0)


def battery_energies(series, speed_mps, mass_kg, tire_radius_m):
    """The EV battery energy with the PHHS and of the EV alone (no PHHS: the motor takes
    all traction and the braking goes to regeneration and friction), and the saving."""
    regen_torque_limit_nm = mass_kg * routes.GRAVITY_MPS2 * REGEN_BRAKING_STRENGTH * tire_radius_m
    limit_j = regen_torque_limit_nm * speed_mps / tire_radius_m * routes.STAGE_S

    def battery_j(motor_j, friction_j):
        return float(np.sum(motor_j / MOTOR_EFFICIENCY - MOTOR_EFFICIENCY * np.minimum(friction_j, limit_j)))

    with_phhs = battery_j(stage_deltas(series["energy.motor"]), stage_deltas(series["energy.friction"]))
    alone = battery_j(stage_deltas(series["energy.traction"]), stage_deltas(series["energy.braking"]))
    return {
        "battery_J": with_phhs,
        "ev_alone_battery_J": alone,
        "battery_saving": (alone - with_phhs) / alone if alone > 0.0 else 0.0,
    }
