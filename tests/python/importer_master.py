"""A co-simulation master written the way common importers are written, for
the importer-conformance tests (test_importer_time.py, test_start_time.py,
test_state_continuation.py).

The master keeps its time as a double and adds its step to it (``t += h``),
so its communication points drift off the multiples of ``h`` by rounding,
and it closes on the stop time with whatever residual is left (2.8e-13 s
after 3000 steps of 0.1 s). Its inputs are a baked cycle's stage inputs from
the road-load model (data/tables/predictions.json: per 1 s stage the mean
speed and the wheel torque demand, what the DP tables were baked from), each
held over the stage its step lies in.
"""

from __future__ import annotations

import json
import pathlib

from fmpy.fmi2 import fmi2False, fmi2True

from conftest import Slave

ROOT = pathlib.Path(__file__).resolve().parents[2]
PREDICTIONS = ROOT / "data" / "tables" / "predictions.json"

CONTROL_MODE = {"fixed": 1, "dpSchedule": 2, "dpPolicy": 3, "external": 4}
DRIVE_CYCLE = {"udds": 1, "jp1015": 2}

# Every control mode with the cycle it runs on.
MODES = [
    ("fixed", "udds"),
    ("dpSchedule", "udds"),
    ("dpSchedule", "jp1015"),
    ("dpPolicy", "jp1015"),
    ("external", "udds"),
]

FMI2_OK = 0
FMI2_WARNING = 1


def stage_inputs(cycle: str, mode: str) -> list[dict]:
    """The inputs of every 1 s stage of ``cycle``; in ``external`` mode with
    the commands of a vehicle controller of its own (changing displacements,
    the clutch open one stage in five, both ratios)."""
    with open(PREDICTIONS) as f:
        baked = json.load(f)[cycle]
    stages = []
    for k, (speed, torque) in enumerate(zip(baked["speed_mps"], baked["torque_demand_nm"])):
        inputs = {"vehicle.speed": speed, "vehicle.torqueDemand": torque}
        if mode == "external":
            inputs["control.displacementCommand"] = 0.01e-3 * (k % 5)
            inputs["control.ratioCommand"] = 2.5 if k % 7 < 4 else 5.0
        stages.append(inputs)
    return stages


def start(slave: Slave, mode: str, cycle: str, start_s: float = 0.0, stop_s: float | None = None) -> None:
    """Sets up ``slave`` in ``mode`` on ``cycle`` from ``start_s`` (with the
    stop time ``stop_s``, if given) and initializes it."""
    slave.fmu.setupExperiment(startTime=start_s, stopTime=stop_s)
    slave.set({"control.mode": CONTROL_MODE[mode], "control.cycle": DRIVE_CYCLE[cycle]})
    slave.fmu.enterInitializationMode()
    slave.fmu.exitInitializationMode()


class Master:
    """Drives one slave with accumulated time; ``time`` is the master's own."""

    def __init__(self, slave: Slave, stages: list[dict], start_s: float, step_s: float):
        self.slave = slave
        self.stages = stages
        self.start_s = start_s
        self.step_s = step_s
        self.time = start_s
        self.statuses: list[int] = []
        self._refs = {name: slave.variables[name].valueReference for name in stages[0]}

    def stage(self, h: float) -> int:
        """The stage a step of ``h`` from the master's time lies in, by its
        midpoint (a point a rounding short of a boundary belongs to the
        stage that starts there)."""
        return min(int((self.time - self.start_s + 0.5 * h) // 1.0), len(self.stages) - 1)

    def step(self, stop_s: float = float("inf"), no_set_prior: bool = True) -> int:
        """One step of at most ``step_s`` ending no later than ``stop_s``; its
        status (an error raises fmpy's FMICallException)."""
        h = min(self.step_s, stop_s - self.time)
        inputs = self.stages[self.stage(h)]
        self.slave.fmu.setReal([self._refs[n] for n in inputs], [float(v) for v in inputs.values()])
        fmu = self.slave.fmu
        status = fmu.fmi2DoStep(fmu.component, self.time, h, fmi2True if no_set_prior else fmi2False)
        self.time += h
        self.statuses.append(status)
        return status

    def run(self, steps: int, stop_s: float | None = None) -> list[int]:
        """``steps`` accumulated steps, then the residual to ``stop_s`` if the
        sum falls short of it; the statuses."""
        for _ in range(steps):
            self.step()
        if stop_s is not None and self.time < stop_s:
            self.step(stop_s)
        return self.statuses
