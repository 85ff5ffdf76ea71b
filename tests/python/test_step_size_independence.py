"""With constant inputs the result must not depend on how the master splits
time (docs/model.md, "Operating logic"): the same piecewise-constant
schedule, changing only at multiples of 2 s, run with communication steps
from 1 ms to 2 s."""

import numpy as np
import pytest

import analytic as a
from conftest import ENERGY_OUTPUTS, assert_close, simulate

STEPS_S = [0.001, 0.01, 0.1, 0.5, 1.0, 2.0]

# (duration s, speed m/s, torque N.m): events (regime switch, full, depleted)
# fall inside the segments, never on a 2 s boundary.
SCHEDULE = [
    (2.0, 0.0, 0.0),  # standstill
    (4.0, 10.0, -600.0),  # displacement-limited braking
    (2.0, 12.0, -1500.0),
    (2.0, 8.0, 0.0),  # coasting
    (4.0, 9.0, 300.0),  # motoring, torque-limited
    (2.0, 20.5, -800.0),  # over-speed: clutch open
    (4.0, 16.0, -500.0),  # braking into the torque limit
    (6.0, 14.0, -2500.0),  # up to full
    (2.0, 12.0, 800.0),  # motoring, torque-limited
    (10.0, 18.0, 2500.0),  # motoring, displacement-limited, to depleted
]
SEGMENTS = [(d, {"vehicle.speed": u, "vehicle.torqueDemand": T}) for d, u, T in SCHEDULE]
RECORDED = list(ENERGY_OUTPUTS) + ["accumulator.gasVolume", "phhs.mode"]


@pytest.fixture(scope="module")
def runs(fmu_path):
    return {step: simulate(fmu_path, SEGMENTS, step, output=RECORDED) for step in STEPS_S}


def segment_ends():
    return np.cumsum([0.0] + [d for d, _, _ in SCHEDULE])


def at_boundaries(result, boundaries=None):
    """The rows at the multiples of 2 s (or at ``boundaries``)."""
    t = result["time"]
    if boundaries is None:
        boundaries = np.arange(0.0, sum(d for d, _, _ in SCHEDULE) + 1e-9, 2.0)
    rows = [int(np.argmin(np.abs(t - b))) for b in boundaries]
    assert np.allclose(t[rows], boundaries, rtol=0, atol=1e-9)
    return result[rows]


def reference_at_boundaries():
    params = a.Params()
    state = a.State.initial(params)
    out = [state.outputs(params, 0.0, 0.0)]
    for duration, speed, torque in SCHEDULE:
        for _ in range(int(duration / 2.0)):
            state = a.advance(params, state, speed, torque, 2.0)
            out.append(state.outputs(params, speed, torque))
    return out


@pytest.mark.parametrize("step", STEPS_S[:-1])
def test_energies_agree_with_the_two_second_run(runs, step):
    coarse = at_boundaries(runs[2.0])
    fine = at_boundaries(runs[step])
    for name in RECORDED[:-1]:
        assert_close(fine[name], coarse[name], rtol=1e-9, atol=1e-6, what=f"{name} at step {step}")


def test_the_schedule_exercises_every_regime(runs):
    modes = set(runs[0.1]["phhs.mode"])
    assert {a.MODE_IDLE, a.MODE_REGENERATING, a.MODE_MOTORING, a.MODE_FULL, a.MODE_DEPLETED, a.MODE_OVER_SPEED} <= modes
    end = runs[2.0][-1]
    assert end["energy.recovered"] > 100e3 and end["energy.reused"] > 50e3


def test_energies_match_the_reference_step(runs):
    ref = reference_at_boundaries()
    got = at_boundaries(runs[0.01])
    for name in RECORDED[:-1]:
        assert_close(got[name], [r[name] for r in ref], rtol=1e-9, atol=1e-6, what=name)


@pytest.mark.parametrize("step", [0.3, 0.7])
def test_irregular_steps_agree_at_the_input_changes(runs, fmu_path, step):
    """Steps that do not divide the segments: fmpy shortens the step before
    each input change, so the FMU sees steps of varying length."""
    result = simulate(fmu_path, SEGMENTS, step, output=RECORDED)
    lengths = np.diff(result["time"])
    assert lengths.min() < 0.9 * step  # some steps were cut at an input change
    ends = segment_ends()
    got = at_boundaries(result, ends)
    coarse = at_boundaries(runs[2.0], ends)
    for name in RECORDED[:-1]:
        assert_close(got[name], coarse[name], rtol=1e-9, atol=1e-6, what=f"{name} at step {step}")
