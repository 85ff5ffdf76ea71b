"""control.mode = dpSchedule through fmpy: the FMU driven by a baked cycle's
inputs reproduces the optimiser's predicted energies, at communication steps
of 1 s and 0.1 s, and warns once when the run departs from the cycle.

The predictions and the cycle inputs (per stage: mean speed, wheel torque
demand) come from data/tables/predictions.json, which `cargo xtask dp --bake`
writes next to the tables and a Rust test keeps fresh. The FMU is the one in
env PHHS_FMU.
"""

import json
import os
import pathlib
from ctypes import byref

import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

ROOT = pathlib.Path(__file__).resolve().parents[2]
PREDICTIONS = ROOT / "data" / "tables" / "predictions.json"
MODE_DP_SCHEDULE = 2
CYCLE_INDEX = {"udds": 1, "jp1015": 2}
TOLERANCE = 5e-3


@pytest.fixture(scope="module")
def fmu_path():
    path = os.environ.get("PHHS_FMU")
    if not path:
        pytest.skip("PHHS_FMU is not set")
    return path


@pytest.fixture(scope="module")
def unpacked(fmu_path):
    return read_model_description(fmu_path), extract(fmu_path)


@pytest.fixture(scope="module")
def predictions():
    with open(PREDICTIONS) as f:
        return json.load(f)


class Run:
    """One FMU instance in dpSchedule mode, with its log captured."""

    def __init__(self, unpacked, cycle):
        description, directory = unpacked
        self.vr = {v.name: v.valueReference for v in description.modelVariables}
        self.messages = []

        def logger(component, instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(self.callbacks))
        except ImportError:
            pass
        self.fmu = FMU2Slave(
            guid=description.guid,
            unzipDirectory=directory,
            modelIdentifier=description.coSimulation.modelIdentifier,
            instanceName="dpSchedule",
        )
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.setInteger(
            [self.vr["control.mode"], self.vr["control.cycle"]],
            [MODE_DP_SCHEDULE, CYCLE_INDEX[cycle]],
        )
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def drive(self, speeds, torques, step_s, speed_offset=0.0):
        per_stage = round(1.0 / step_s)
        tick = 0
        for speed, torque in zip(speeds, torques):
            self.fmu.setReal(
                [self.vr["vehicle.speed"], self.vr["vehicle.torqueDemand"]],
                [speed + speed_offset, torque],
            )
            for _ in range(per_stage):
                self.fmu.doStep(tick * step_s, step_s)
                tick += 1

    def real(self, name):
        return self.fmu.getReal([self.vr[name]])[0]

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("cycle", ["udds", "jp1015"])
@pytest.mark.parametrize("step_s", [1.0, 0.1])
def test_dp_schedule_reproduces_the_optimisers_energies(unpacked, predictions, cycle, step_s):
    expected = predictions[cycle]
    assert expected["stage_s"] == 1.0
    run = Run(unpacked, cycle)
    try:
        run.drive(expected["speed_mps"], expected["torque_demand_nm"], step_s)
        reused = run.real("energy.reused")
        recovered = run.real("energy.recovered")
    finally:
        run.close()
    schedule = expected["schedule"]
    assert reused == pytest.approx(schedule["reused_j"], rel=TOLERANCE)
    assert recovered == pytest.approx(schedule["recovered_j"], rel=TOLERANCE)
    warnings = [m for m in run.messages if "departs" in m[2] or "differs" in m[2]]
    assert warnings == [], warnings


def test_dp_schedule_warns_once_when_the_run_departs_from_the_cycle(unpacked, predictions):
    expected = predictions["jp1015"]
    run = Run(unpacked, "jp1015")
    try:
        run.drive(expected["speed_mps"][:120], expected["torque_demand_nm"][:120], 1.0, 2.0)
    finally:
        run.close()
    departures = [m for m in run.messages if "departs from the baked" in m[2]]
    assert len(departures) == 1, run.messages
