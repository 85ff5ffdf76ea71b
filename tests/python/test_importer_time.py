"""Time as importers keep it, through fmpy: a master that adds its step sizes
runs to its stop time with fmi2OK in every control mode, the residual step
below the FMU's resolution included; the off-time tolerance of
currentCommunicationPoint, 1e-9 max(|t|, 1 s), holds on both sides; a step a
hair past the stop time ends on it; fmi2Reset after fmi2Error starts over.
"""

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime

from importer_master import FMI2_OK, MODES, Master, stage_inputs, start


def tolerance(t: float) -> float:
    return 1e-9 * max(abs(t), 1.0)


@pytest.mark.parametrize("mode, cycle", MODES)
@pytest.mark.parametrize("step_s, steps", [(0.1, 3000), (0.01, 100_000)])
def test_an_accumulating_master_runs_to_the_stop_time(open_slave, mode, cycle, step_s, steps):
    if steps * step_s > 660:
        cycle = "udds"  # 1000 s is past the end of JP 10-15 (660 s)
    stop_s = steps * step_s
    slave = open_slave(logging_on=False)
    start(slave, mode, cycle, 0.0, stop_s)
    master = Master(slave, stage_inputs(cycle, mode), 0.0, step_s)
    statuses = master.run(steps, stop_s)
    assert len(statuses) == steps + 1, "the sum falls short of the stop time: a residual step"
    assert set(statuses) == {FMI2_OK}, slave.messages
    assert slave.errors() == []
    assert slave.fmu.getRealStatus(fmi2LastSuccessfulTime) == stop_s
    assert master.time == stop_s


def test_the_residual_of_3000_steps_of_a_tenth_is_below_a_nanosecond(open_slave):
    t = 0.0
    for _ in range(3000):
        t += 0.1
    assert t == 299.99999999999972
    slave = open_slave()
    start(slave, "fixed", "udds", 0.0, 300.0)
    slave.fmu.doStep(0.0, 299.99999999999972)
    before = slave.snapshot_bytes()
    status = slave.fmu.fmi2DoStep(slave.fmu.component, t, 300.0 - t, 1)
    assert status == FMI2_OK
    # Zero ticks: the model is as it was, the FMU's time on the stop time.
    assert slave.snapshot_bytes() == before
    assert slave.fmu.getRealStatus(fmi2LastSuccessfulTime) == 300.0
    # Any finite step > 0 is a step, however short.
    slave = open_slave()
    start(slave, "fixed", "udds")
    for h in (1e-12, 5e-324, 4e-10):
        assert slave.fmu.fmi2DoStep(slave.fmu.component, 0.0, h, 1) == FMI2_OK
    assert slave.errors() == []


@pytest.mark.parametrize("now_s", [0.0, 0.5, 1000.0, 3600.5])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_the_off_time_tolerance_on_both_sides(open_slave, now_s, side):
    # The FMU's time is now_s: the start time of the run.
    inside = now_s + side * 0.9 * tolerance(now_s)
    slave = open_slave()
    start(slave, "fixed", "udds", now_s)
    slave.fmu.doStep(inside, 0.1)
    assert slave.fmu.getRealStatus(fmi2LastSuccessfulTime) == round((inside + 0.1) * 1e9) / 1e9

    outside = now_s + side * 1.1 * tolerance(now_s)
    slave = open_slave()
    start(slave, "fixed", "udds", now_s)
    with pytest.raises(FMICallException) as refused:
        slave.fmu.doStep(outside, 0.1)
    assert refused.value.status == 3
    ((_, category, message),) = slave.errors()
    assert category == "logError"
    assert message.startswith(f"fmi2DoStep: currentCommunicationPoint {outside!r} s does not match the FMU time")
    assert "tolerance" in message


@pytest.mark.parametrize("stop_s", [1.0, 300.0, 3600.5])
def test_a_step_a_hair_past_the_stop_time_ends_on_it(open_slave, stop_s):
    slave = open_slave()
    start(slave, "fixed", "udds", 0.0, stop_s)
    slave.fmu.doStep(0.0, stop_s + 0.9 * tolerance(stop_s))
    assert slave.fmu.getRealStatus(fmi2LastSuccessfulTime) == stop_s
    slave = open_slave()
    start(slave, "fixed", "udds", 0.0, stop_s)
    with pytest.raises(FMICallException):
        slave.fmu.doStep(0.0, stop_s + 1.1 * tolerance(stop_s))
    assert "passes the stop time" in slave.errors()[0][2]


@pytest.mark.parametrize("mode, cycle", MODES)
def test_reset_after_an_error_starts_over(open_slave, mode, cycle):
    stages = stage_inputs(cycle, mode)
    fresh = open_slave("fresh", logging_on=False)
    start(fresh, mode, cycle, 0.0, 60.0)
    Master(fresh, stages, 0.0, 0.1).run(600, 60.0)
    expected = fresh.snapshot_bytes()

    slave = open_slave("reset", logging_on=False)
    start(slave, mode, cycle, 0.0, 60.0)
    Master(slave, stages, 0.0, 0.1).run(100)
    with pytest.raises(FMICallException):
        slave.fmu.doStep(3.0, 0.1)  # off-time: fmi2Error, the error state
    with pytest.raises(FMICallException):
        slave.fmu.doStep(10.0, 0.1)  # nothing but what the error state allows
    assert slave.fmu.fmi2Reset(slave.fmu.component) == FMI2_OK
    start(slave, mode, cycle, 0.0, 60.0)
    statuses = Master(slave, stages, 0.0, 0.1).run(600, 60.0)
    assert set(statuses) == {FMI2_OK}
    assert slave.snapshot_bytes() == expected
