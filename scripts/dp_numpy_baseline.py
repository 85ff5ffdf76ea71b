#!/usr/bin/env python3
"""A straightforward vectorised numpy version of the PHHS DP, as a speed reference.

Same physics as the Rust optimiser (src/dp, with the stage transition of
src/model/drivetrain/exact.rs): backward Bellman recursion over the stages of a
1 Hz drive cycle, state = gas volume on a uniform grid with linear
interpolation of the cost-to-go, 41 options (clutch open, 20 displacements
0.02..0.05 L/rev times ratios 2.5 and 5), default parameters (docs/model.md,
"Parameters"). Per stage, every option and grid point is computed at once as a
(40, N) array, every regime of the closed-form step is evaluated and selected
with np.where. Nothing is skipped: this is the plain vectorised recursion.

Usage:  dp_numpy_baseline.py CYCLE.csv [--grid N] [--objective reused|recovered|battery]
        [--repeat R] [--json OUT]
Prints the best of R solve times and the optimal value from the initial state.
"""

import argparse
import json
import math
import time

import numpy as np

# Default parameters (docs/model.md, "Parameters").
TIRE_RADIUS_M = 0.36
GEAR_I0_IG = 1.0 * 3.0
MAX_DISPLACEMENT = 0.05e-3
RATED_SPEED = 4000.0 * 2.0 * math.pi / 60.0
ETA = 0.95
PRECHARGE_PA, PRECHARGE_M3 = 5e6, 0.025
MIN_PA, MAX_PA = 5.6e6, 31.5e6
N_EXP = 1.4
MIN_SPEED = 0.5
RATIOS = (2.5, 5.0)
# Road load (eq. 8) and the EV of the battery objective.
MASS, G, ROLLING, CD, AREA, DELTA = 3600.0, 9.81, 0.010, 0.40, 3.5, 1.05
MOTOR_EFFICIENCY = 0.92
REGEN_TORQUE_LIMIT_NM = MASS * G * 0.1 * TIRE_RADIUS_M

C_POLY = PRECHARGE_PA * PRECHARGE_M3**N_EXP
V_EMPTY = (C_POLY / MIN_PA) ** (1.0 / N_EXP)
V_FULL = (C_POLY / MAX_PA) ** (1.0 / N_EXP)


def energy_at(v):
    x = np.log(V_EMPTY / v)
    return MIN_PA * V_EMPTY * np.expm1((N_EXP - 1.0) * x) / (N_EXP - 1.0)


def volume_for_energy(e):
    y = e / (MIN_PA * V_EMPTY)
    k = N_EXP - 1.0
    return V_EMPTY * np.exp(-np.log1p(k * y) / k)


CAPACITY = float(energy_at(V_FULL))


def stages_from_csv(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    v = data[:, 1]
    dt = data[1, 0] - data[0, 0]
    speed = 0.5 * (v[1:] + v[:-1])
    accel = (v[1:] - v[:-1]) / dt
    kmh = speed * 3.6
    force = (np.where(speed > 0, MASS * G * ROLLING, 0.0) + CD * AREA * kmh * kmh / 21.15
             + DELTA * MASS * accel)
    torque = np.where(speed > 0, force * TIRE_RADIUS_M, 0.0)
    return speed, torque, dt


def options():
    q = (0.02 + np.arange(20) * 0.03 / 19.0) * 1e-3
    qs = np.concatenate([q, q])
    rs = np.concatenate([np.full(20, RATIOS[0]), np.full(20, RATIOS[1])])
    return qs, rs


def stage_ends(speed, torque, dt, qs, rs, v, e):
    """End volume and energy of every option (rows) from every grid point (columns).

    Each regime of the closed-form step ends either at a known gas volume
    (displacement-limited) or at a known stored energy (torque-limited); the
    other coordinate is then computed once per element, on the masked subset.
    """
    demand = abs(torque)
    wheel_speed = speed / TIRE_RADIUS_M
    pump_speed = speed * GEAR_I0_IG * rs / TIRE_RADIUS_M
    q = np.minimum(qs, MAX_DISPLACEMENT)
    engaged = ((torque != 0.0) & (speed > MIN_SPEED) & (pump_speed <= RATED_SPEED))[:, None]
    gear = rs * GEAR_I0_IG
    pumping = torque < 0.0
    per_pq = gear / (2 * math.pi * ETA) if pumping else gear * ETA / (2 * math.pi)
    power = ETA * demand * wheel_speed if pumping else demand * wheel_speed / ETA
    with np.errstate(divide="ignore", invalid="ignore"):
        v_sw = ((C_POLY * per_pq * q / demand) ** (1.0 / N_EXP))[:, None]
        e_sw = energy_at(v_sw)
    flow = (q * pump_speed / (2 * math.pi))[:, None]
    shape = (len(qs), v.shape[1])
    if pumping:
        torque_start = v <= v_sw
        target = np.maximum(v_sw, V_FULL)
        t1 = (v - target) / flow
        ends_at_volume = ~torque_start & (t1 > dt)
        volume_coord = v - flow * dt
        rem = np.maximum(dt - t1, 0.0)
        energy_coord = np.where(torque_start, e + power * dt,
                                np.where(target == V_FULL, CAPACITY, e_sw + power * rem))
        energy_coord = np.minimum(energy_coord, CAPACITY)
        moving = engaged & (v > V_FULL)
    else:
        torque_start = v < v_sw
        ahead = v_sw < V_EMPTY
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (e - np.where(ahead, e_sw, 0.0)) / power
        ends_at_energy = torque_start & (t1 > dt)
        ends_at_volume = ~ends_at_energy
        energy_coord = e - power * dt
        rem = np.maximum(dt - t1, 0.0)
        volume_coord = np.where(torque_start, np.where(ahead, v_sw + flow * rem, V_EMPTY),
                                v + flow * dt)
        volume_coord = np.minimum(volume_coord, V_EMPTY)
        moving = engaged & (v < V_EMPTY)
    by_volume = ends_at_volume & moving
    by_energy = ~ends_at_volume & moving
    end_v = np.broadcast_to(v, shape).copy()
    end_e = np.broadcast_to(e, shape).copy()
    end_v[by_volume] = np.broadcast_to(volume_coord, shape)[by_volume]
    end_e[by_volume] = energy_at(end_v[by_volume])
    end_e[by_energy] = np.broadcast_to(energy_coord, shape)[by_energy]
    end_v[by_energy] = volume_for_energy(end_e[by_energy])
    return end_v, end_e


def rewards(objective, speed, torque, dt, e, end_e):
    demanded = abs(torque * speed / TIRE_RADIUS_M) * dt
    stored = end_e - e
    if torque < 0:
        shaft = stored / ETA
        friction = np.maximum(demanded - shaft, 0.0)
        if objective == "recovered":
            return stored
        if objective == "reused":
            return np.zeros_like(stored)
        regen_limit = REGEN_TORQUE_LIMIT_NM * speed / TIRE_RADIUS_M * dt
        return MOTOR_EFFICIENCY * np.minimum(friction, regen_limit)
    delivered = -stored * ETA
    motor = np.maximum(demanded - delivered, 0.0)
    if objective == "recovered":
        return np.zeros_like(stored)
    if objective == "reused":
        return delivered
    return -motor / MOTOR_EFFICIENCY


def interpolate(j_next, v, h):
    n = j_next.shape[0]
    t = np.maximum((v - V_FULL) / h, 0.0)
    a = np.minimum(t.astype(np.intp), n - 2)
    w = t - a
    lower = j_next[a]
    return lower + w * (j_next[a + 1] - lower)


def solve(speed, torque, dt, n, objective):
    h = (V_EMPTY - V_FULL) / (n - 1)
    v = V_FULL + np.arange(n) * h
    v[-1] = V_EMPTY
    e = energy_at(v)
    qs, rs = options()
    j_next = np.zeros(n)
    policy = np.zeros((len(speed), n), dtype=np.int8)
    for k in range(len(speed) - 1, -1, -1):
        u, t = speed[k], torque[k]
        open_reward = rewards(objective, u, t, dt, e[None, :], e[None, :])[0]
        value_open = open_reward + interpolate(j_next, v, h)
        end_v, end_e = stage_ends(u, t, dt, qs, rs, v[None, :], e[None, :])
        values = rewards(objective, u, t, dt, e[None, :], end_e) + interpolate(j_next, end_v, h)
        best = np.argmax(values, axis=0)
        best_value = values[best, np.arange(n)]
        take = best_value > value_open
        policy[k] = np.where(take, best + 1, 0)
        j_next = np.where(take, best_value, value_open)
    return j_next, policy


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cycle")
    parser.add_argument("--grid", type=int, default=1000)
    parser.add_argument("--objective", default="reused", choices=["reused", "recovered", "battery"])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json")
    args = parser.parse_args()
    speed, torque, dt = stages_from_csv(args.cycle)
    times = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        j0, _ = solve(speed, torque, dt, args.grid, args.objective)
        times.append(time.perf_counter() - start)
    value = float(j0[-1])
    result = {"cycle": args.cycle, "grid": args.grid, "objective": args.objective,
              "stages": int(len(speed)), "best_s": min(times), "times_s": times,
              "value_from_empty_j": value}
    print(json.dumps(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
