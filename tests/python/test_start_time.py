"""Start times other than 0, through fmpy: the time axis of every
time-dependent feature is the time since the start of the run (startTime of
fmi2SetupExperiment), so a run from startTime 100, 0.25 or 3600.5 s with its
inputs shifted by the start time is the run from 0: dpSchedule takes stage
floor((t - startTime) / 1 s) of its cycle, and gives the same energies; the
other modes do not depend on time. Notices give their time on the master's
axis and since the start of the run.
"""

import json

import numpy as np
import pytest
import fmpy
from fmpy.fmi2 import fmi2LastSuccessfulTime

from conftest import ENERGY_OUTPUTS, INPUT_DEFAULTS, INPUT_NAMES
from importer_master import FMI2_OK, FMI2_WARNING, MODES, PREDICTIONS, Master, stage_inputs, start

START_TIMES = [100.0, 0.25, 3600.5]


def energies(slave) -> dict:
    return {name: slave.get(name) for name in ENERGY_OUTPUTS}


def drive(open_slave, mode, cycle, start_s, seconds, step_s=0.1):
    stages = stage_inputs(cycle, mode)
    slave = open_slave(f"{mode} from {start_s}", logging_on=False)
    start(slave, mode, cycle, start_s, start_s + seconds)
    master = Master(slave, stages, start_s, step_s)
    statuses = master.run(round(seconds / step_s), start_s + seconds)
    assert set(statuses) == {FMI2_OK}, (mode, start_s, slave.messages)
    assert slave.fmu.getRealStatus(fmi2LastSuccessfulTime) == start_s + seconds
    return slave


@pytest.mark.parametrize("cycle", ["udds", "jp1015"])
@pytest.mark.parametrize("start_s", START_TIMES)
def test_dp_schedule_from_another_start_time_gives_the_same_energies(open_slave, cycle, start_s):
    seconds = len(stage_inputs(cycle, "dpSchedule"))  # the whole cycle
    expected = energies(drive(open_slave, "dpSchedule", cycle, 0.0, seconds))
    shifted = energies(drive(open_slave, "dpSchedule", cycle, start_s, seconds))
    for name, value in expected.items():
        assert abs(shifted[name] - value) <= 1e-9 * abs(value), (name, shifted[name], value)
    # And they are the optimum of the baked cycle, not of a cycle 100 stages off.
    with open(PREDICTIONS) as f:
        optimum = json.load(f)[cycle]["schedule"]
    assert shifted["energy.reused"] == pytest.approx(optimum["reused_j"], rel=5e-3)


@pytest.mark.parametrize("mode, cycle", MODES)
def test_every_mode_runs_alike_from_every_start_time(open_slave, mode, cycle):
    expected = drive(open_slave, mode, cycle, 0.0, 300.0).snapshot_bytes()
    for start_s in START_TIMES:
        assert drive(open_slave, mode, cycle, start_s, 300.0).snapshot_bytes() == expected, start_s


def shifted_signal(cycle: str, start_s: float) -> np.ndarray:
    """fmpy's input table of the cycle's stage inputs from ``start_s``: two
    rows per stage, held over it."""
    stages = stage_inputs(cycle, "dpSchedule")
    dtype = [("time", np.float64)] + [(name, np.float64) for name in INPUT_NAMES]
    rows = []
    for k, inputs in enumerate(stages):
        values = tuple({**INPUT_DEFAULTS, **inputs}[name] for name in INPUT_NAMES)
        rows.append((start_s + k,) + values)
        rows.append((start_s + k + 1,) + values)
    return np.array(rows, dtype=dtype)


def test_fmpy_simulate_fmu_from_start_time_100(fmu_path):
    """fmpy's own loop (communication points start + n h) with the cycle's
    inputs shifted by 100 s: the schedule of the run from 0."""
    runs = {}
    for start_s in (0.0, 100.0):
        result = fmpy.simulate_fmu(
            fmu_path,
            start_time=start_s,
            stop_time=start_s + 300.0,
            output_interval=0.1,
            input=shifted_signal("udds", start_s),
            start_values={"control.mode": 2, "control.cycle": 1},
            output=list(ENERGY_OUTPUTS),
        )
        runs[start_s] = result[-1]
    for name in ENERGY_OUTPUTS:
        value = runs[0.0][name]
        assert abs(runs[100.0][name] - value) <= 1e-9 * abs(value), name
    # The issue this guards against: following stage floor(t) of the absolute
    # time, 100 stages off, reused 185 kJ instead of 516 kJ over these 300 s.
    assert runs[100.0]["energy.reused"] > 400e3


def test_a_departure_is_reported_on_the_masters_time_axis(open_slave):
    stages = stage_inputs("jp1015", "dpSchedule")
    for inputs in stages[30:]:
        inputs["vehicle.speed"] += 3.0
    slave = open_slave("departing")
    start(slave, "dpSchedule", "jp1015", 100.0, 200.0)
    master = Master(slave, stages, 100.0, 0.1)
    statuses = master.run(1000, 200.0)
    assert statuses.count(FMI2_WARNING) == 1
    assert statuses.index(FMI2_WARNING) == 300
    (warning,) = [m for m in slave.messages if m[1] == "logWarning"]
    assert "at t = 130.000 s (30.000 s into the run) the vehicle speed" in warning[2], warning
