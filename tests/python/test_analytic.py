"""Sanity checks of the reference model in analytic.py (no FMU needed).

The closed forms are checked against brute-force numerics of the same
physics: quadrature of p dV, and RK4 integration of the gas volume with the
torque limit written as ``q_eff = min(q, |T| / (k p))``.
"""

import math

import numpy as np
import pytest

import analytic as a

P = a.Params()
CHARGED = P.replace(initial_pressure_pa=20e6)


def simpson(f, lo, hi, n=20000):
    x = np.linspace(lo, hi, n + 1)
    y = f(x)
    h = (hi - lo) / n
    return h / 3 * (y[0] + y[-1] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum())


def test_gas_energy_is_the_integral_of_p_dv_and_the_paper_eq4():
    gas = a.Gas(P)
    assert gas.volume(P.precharge_pressure_pa) == pytest.approx(P.precharge_volume_m3, rel=1e-15)
    p1, v1, n = P.min_pressure_pa, gas.empty_volume_m3, P.polytropic_exponent
    for p in (6e6, 12e6, 20e6, 31.5e6):
        v = gas.volume(p)
        integral = simpson(lambda x: gas.constant / x**n, v, gas.empty_volume_m3)
        assert gas.energy(v) == pytest.approx(integral, rel=1e-10)
        eq4 = p1 * v1 / (n - 1) * ((p1 / p) ** ((1 - n) / n) - 1)
        assert gas.energy(v) == pytest.approx(eq4, rel=1e-12)
        assert gas.volume_for_energy(gas.energy(v)) == pytest.approx(v, rel=1e-13)
    # The (p V - p_min V_empty) / (n - 1) form of docs/model.md, "Accumulator", cancels
    # at the empty state, to well below a microjoule.
    assert abs(gas.energy(gas.empty_volume_m3)) < 1e-9
    # 25 L at 5 MPa, window 5.6..31.5 MPa: about 206 kJ.
    assert 200e3 < gas.capacity_j < 210e3


def rk4_volume(params, speed, torque, t_end, h=2e-4):
    """Brute-force V(t) and the gas work for constant inputs."""
    gas = a.Gas(params)
    e = a.engagement(params, speed, torque)
    sign = -1.0 if e.pumping else 1.0

    def rate(v):
        if (e.pumping and v <= gas.full_volume_m3) or (not e.pumping and v >= gas.empty_volume_m3):
            return 0.0, 0.0
        p = gas.pressure(v)
        q = min(e.displacement_m3_per_rev, e.demand_nm / (e.torque_per_pq * p))
        flow = q * e.pump_speed_rad_per_s / a.TAU
        return sign * flow, p * flow

    v = gas.initial_volume(params.initial_pressure_pa)
    work = 0.0
    for _ in range(int(round(t_end / h))):
        k1, w1 = rate(v)
        k2, w2 = rate(v + 0.5 * h * k1)
        k3, w3 = rate(v + 0.5 * h * k2)
        k4, w4 = rate(v + h * k3)
        v += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        work += h / 6 * (w1 + 2 * w2 + 2 * w3 + w4)
        v = min(max(v, gas.full_volume_m3), gas.empty_volume_m3)
    return v, work


@pytest.mark.parametrize(
    "speed,torque,t",
    [
        (10.0, -1500.0, 6.0),  # displacement-limited only
        (10.0, -600.0, 12.0),  # past the switch into the torque limit
        (20.0, -400.0, 8.0),
    ],
)
def test_braking_closed_form_matches_numerical_integration(speed, torque, t):
    ref = a.braking_event(P, speed, torque, t)
    v, work = rk4_volume(P, speed, torque, t)
    assert ref["accumulator.gasVolume"] == pytest.approx(v, rel=1e-7)
    assert ref["energy.recovered"] == pytest.approx(work, rel=1e-6)
    assert ref["phhs.mode"] == a.MODE_REGENERATING


@pytest.mark.parametrize("speed,torque,t", [(10.0, 300.0, 6.0), (10.0, 300.0, 14.0), (10.0, 1500.0, 5.0)])
def test_motoring_closed_form_matches_numerical_integration(speed, torque, t):
    ref = a.motoring_event(CHARGED, speed, torque, t)
    v, work = rk4_volume(CHARGED, speed, torque, t)
    assert ref["accumulator.gasVolume"] == pytest.approx(v, rel=1e-7)
    assert ref["energy.discharged"] == pytest.approx(work, rel=1e-6)
    assert ref["energy.reused"] == pytest.approx(work * CHARGED.pump_efficiency, rel=1e-6)
    assert ref["phhs.mode"] == a.MODE_MOTORING


def test_event_times_split_the_regimes():
    times = a.braking_event_times(P, 10.0, -600.0, P.initial_pressure_pa)
    assert 0 < times.switch_s < times.end_s
    before = a.braking_event(P, 10.0, -600.0, times.switch_s * (1 - 1e-6))
    after = a.braking_event(P, 10.0, -600.0, times.switch_s * (1 + 1e-6))
    # Displacement-limited torque reaches the demand at the switch: continuous.
    assert before["phhs.wheelTorque"] == pytest.approx(-600.0, rel=1e-5)
    assert after["phhs.wheelTorque"] == -600.0
    assert after["brake.frictionTorque"] == 0.0
    full = a.braking_event(P, 10.0, -600.0, times.end_s + 1.0)
    assert full["phhs.mode"] == a.MODE_FULL
    assert full["accumulator.pressure"] == pytest.approx(P.max_pressure_pa, rel=1e-12)
    assert full["brake.frictionTorque"] == 600.0
    assert full["accumulator.stateOfCharge"] == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize(
    "params,speed,torque,duration",
    [
        (P, 10.0, -600.0, 20.0),
        (P, 15.0, -2500.0, 12.0),
        (CHARGED, 10.0, 300.0, 20.0),
        (CHARGED, 10.0, 1500.0, 15.0),
    ],
)
def test_step_function_is_independent_of_splitting_and_matches_the_event_form(params, speed, torque, duration):
    event = a.braking_event if torque < 0 else a.motoring_event
    one = a.advance(params, a.State.initial(params), speed, torque, duration)
    many = a.State.initial(params)
    for _ in range(400):
        many = a.advance(params, many, speed, torque, duration / 400)
    ref = event(params, speed, torque, duration)
    for state in (one, many):
        out = state.outputs(params, speed, torque)
        for name in ("accumulator.gasVolume", "energy.recovered", "energy.friction", "energy.reused", "energy.losses"):
            assert out[name] == pytest.approx(ref[name], rel=1e-11, abs=1e-6), name
        assert out["phhs.mode"] == ref["phhs.mode"]


def test_energy_balance_closes_over_a_mixed_schedule():
    rng = np.random.default_rng(7)
    state = a.State.initial(P)
    gas = a.Gas(P)
    for _ in range(300):
        speed = float(rng.uniform(0, 22))
        torque = float(rng.choice([-1, 1]) * rng.uniform(0, 2500))
        state = a.advance(P, state, speed, torque, float(rng.uniform(0.1, 3)))
        en = state.energy
        stored = en["braking_j"] - en["friction_j"] - en["losses_j"] - en["reused_j"]
        assert gas.energy(state.volume_m3) == pytest.approx(stored, rel=1e-9, abs=1e-6)
        assert gas.full_volume_m3 <= state.volume_m3 <= gas.empty_volume_m3
    assert state.energy["recovered_j"] > 0 and state.energy["reused_j"] > 0


def test_clutch_rules():
    assert a.engagement(P, 0.5, -800.0) == a.MODE_IDLE  # at the minimum speed
    assert a.engagement(P, 10.0, 0.0) == a.MODE_IDLE
    rated_speed_mps = P.rated_speed_rad_per_s * P.tire_radius_m / P.gear
    assert 20.1 < rated_speed_mps < 20.11
    assert a.engagement(P, rated_speed_mps * 1.001, -800.0) == a.MODE_OVER_SPEED
    assert isinstance(a.engagement(P, rated_speed_mps * 0.999, -800.0), a.Engaged)
    depleted = a.operating_point(P, a.Gas(P).empty_volume_m3, 10.0, 300.0)
    assert depleted["phhs.mode"] == a.MODE_DEPLETED and depleted["motor.torqueDemand"] == 300.0


def test_road_load():
    road = a.RoadLoad()
    expected = 3600 * 9.81 * 0.01 + 0.4 * 3.5 * 36.0**2 / 21.15 + 1.05 * 3600 * (-1.0)
    assert road.force_n(10.0, -1.0) == pytest.approx(expected, rel=1e-14)
    assert road.force_n(0.0, 0.0) == 0.0
    stages = road.stages([0.0, 0.0, 2.0, 4.0, 2.0, 0.0])
    assert len(stages) == 5
    assert stages[0] == (0.0, 0.0)
    assert stages[1][0] == 1.0 and stages[1][1] > 0
    assert stages[3][1] < 0 and math.isclose(stages[3][0], 3.0)
