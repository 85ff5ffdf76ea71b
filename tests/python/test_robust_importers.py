"""Robustness through real importers: fmpy and libcosim (libcosimpy) drive
the same whole UDDS cycle and agree at every second; the FMU unpacked into a
path with spaces, ``%``, braces and non-ASCII characters loads, takes its
resource location without complaint and gives the same results as from a
plain path."""

from __future__ import annotations

import csv
import ctypes
import pathlib
import shutil

import numpy as np
import pytest

import fmpy
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]
STEP_S = 0.1
STEPS_PER_STAGE = 10
NANOSECONDS = 1_000_000_000
COMPARED = (
    "accumulator.pressure",
    "accumulator.energy",
    "energy.braking",
    "energy.recovered",
    "energy.reused",
    "energy.friction",
    "energy.traction",
    "energy.motor",
    "energy.losses",
    "phhs.wheelTorque",
    "brake.frictionTorque",
    "motor.torqueDemand",
)
HOSTILE_DIR = "dir with spaces %41 %% {braces} ünïcødé ☃"


def udds_stages():
    """(speed m/s, torque N.m) per 1 s stage: the backward road-load model of
    docs/model.md, "Road load" (mean speed and acceleration of each second)."""
    mass, g, rolling, cd, area, delta, radius = 3600.0, 9.81, 0.010, 0.40, 3.5, 1.05, 0.36
    with open(REPO_ROOT / "data" / "cycles" / "udds.csv", newline="") as f:
        speeds = [float(row["speed_mps"]) for row in csv.DictReader(f)]
    stages = []
    for v0, v1 in zip(speeds, speeds[1:]):
        u, a = 0.5 * (v0 + v1), v1 - v0
        force = (mass * g * rolling if u > 0 else 0.0) + cd * area * (3.6 * u) ** 2 / 21.15 + delta * mass * a
        stages.append((u, force * radius if u > 0 else 0.0))
    return stages


class Messages:
    """fmpy callbacks whose logger records (status, category, message)."""

    def __init__(self):
        self.lines: list[tuple[int, str, str]] = []

        def log(_env, _instance, status, category, message):
            self.lines.append(
                (status, (category or b"").decode("utf-8", "replace"), (message or b"").decode("utf-8", "replace"))
            )

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        addLoggerProxy(ctypes.byref(self.callbacks))


def run_fmpy(unzipdir, model_description, stages, logging_on=False):
    """Outputs after every stage, stepping with communication points k * h."""
    vr = {v.name: v.valueReference for v in model_description.modelVariables}
    messages = Messages()
    slave = FMU2Slave(
        guid=model_description.guid,
        unzipDirectory=str(unzipdir),
        modelIdentifier=model_description.coSimulation.modelIdentifier,
        instanceName="phhs",
    )
    slave.instantiate(callbacks=messages.callbacks, loggingOn=logging_on)
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        inputs = [vr["vehicle.speed"], vr["vehicle.torqueDemand"]]
        outputs = [vr[n] for n in COMPARED]
        rows, k = [], 0
        for speed, torque in stages:
            slave.setReal(inputs, [speed, torque])
            for _ in range(STEPS_PER_STAGE):
                slave.doStep(currentCommunicationPoint=k * STEP_S, communicationStepSize=STEP_S)
                k += 1
            rows.append(slave.getReal(outputs))
        slave.terminate()
    finally:
        # Frees the instance and unloads the library, as fmpy always does.
        slave.freeInstance()
    return np.array(rows), messages.lines


def run_libcosim(fmu_file, vr, stages):
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=round(STEP_S * NANOSECONDS))
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmu_file), instance_name="phhs"))
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    assert execution.add_manipulator(manipulator=manipulator)
    assert execution.add_observer(observer=observer)
    inputs = [vr["vehicle.speed"], vr["vehicle.torqueDemand"]]
    speed0, torque0 = stages[0]
    assert execution.real_initial_value(index, inputs[0], speed0)
    assert execution.real_initial_value(index, inputs[1], torque0)
    rows = []
    for k, (speed, torque) in enumerate(stages):
        assert manipulator.slave_real_values(index, inputs, [speed, torque])
        assert execution.simulate_until(target_time=(k + 1) * NANOSECONDS), f"libcosim stopped at stage {k}"
        rows.append(observer.last_real_values(index, [vr[n] for n in COMPARED]))
    return np.array(rows)


@pytest.fixture(scope="module")
def description(fmu_path):
    return fmpy.read_model_description(fmu_path)


@pytest.fixture(scope="module")
def plain_unzipdir(fmu_path, tmp_path_factory):
    return fmpy.extract(fmu_path, unzipdir=str(tmp_path_factory.mktemp("plain")))


@pytest.fixture(scope="module")
def udds_fmpy(plain_unzipdir, description):
    rows, _ = run_fmpy(plain_unzipdir, description, udds_stages())
    return rows


def assert_rows_equal(got, expected, what):
    assert got.shape == expected.shape, what
    for j, name in enumerate(COMPARED):
        a, e = got[:, j], expected[:, j]
        bad = ~(np.abs(a - e) <= 1e-12 * np.abs(e) + 1e-9)
        assert not bad.any(), (
            f"{what}: {name} differs at second {int(np.flatnonzero(bad)[0]) + 1}: "
            f"{a[bad][0]!r} vs {e[bad][0]!r}"
        )


def test_udds_through_fmpy_and_libcosim_agree(fmu_path, description, udds_fmpy):
    vr = {v.name: v.valueReference for v in description.modelVariables}
    stages = udds_stages()
    assert len(stages) == 1369
    cosim = run_libcosim(fmu_path, vr, stages)
    assert_rows_equal(cosim, udds_fmpy, "libcosim vs fmpy over UDDS")
    braking, recovered = udds_fmpy[-1][COMPARED.index("energy.braking")], udds_fmpy[-1][COMPARED.index("energy.recovered")]
    assert 0 < recovered < braking


def test_the_fmu_works_from_a_hostile_path(fmu_path, description, udds_fmpy, tmp_path):
    hostile = tmp_path / HOSTILE_DIR
    hostile.mkdir()
    fmu_copy = hostile / "phhs copy %20 {1}.fmu"
    shutil.copy(fmu_path, fmu_copy)
    unzipdir = fmpy.extract(str(fmu_copy), unzipdir=str(hostile / "unpacked ü %25 {x}"))
    assert (pathlib.Path(unzipdir) / "modelDescription.xml").is_file()
    stages = udds_stages()[:300]
    rows, lines = run_fmpy(unzipdir, description, stages, logging_on=True)
    complaints = [m for s, _, m in lines if s >= 1]
    assert not complaints, f"warnings or errors from the hostile path: {complaints}"
    assert any("fmi2Instantiate(" in m for _, _, m in lines), "logging was on: the call log is missing"
    assert_rows_equal(rows, udds_fmpy[: len(stages)], "fmpy from the hostile path")

    # fmpy's own simulate_fmu and libcosim take the FMU file from there too.
    result = fmpy.simulate_fmu(str(fmu_copy), stop_time=5.0, output_interval=0.5, fmi_type="CoSimulation")
    assert len(result) > 0 and result["time"][-1] == pytest.approx(5.0)
    vr = {v.name: v.valueReference for v in description.modelVariables}
    cosim = run_libcosim(fmu_copy, vr, stages[:60])
    assert_rows_equal(cosim, udds_fmpy[:60], "libcosim from the hostile path")
