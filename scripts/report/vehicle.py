"""Section 4.2: the vehicle on the two drive cycles, co-simulated with the FMU.

A backward master: the cycle fixes the speed, the road load (eq. 8, docs/model.md,
"Road load") fixes the wheel torque demand of every 1 s stage, and the FMU answers
with the PHHS torque and the torque left to the friction brakes and the electric
motor. Three strategies per cycle:

* `none`: the electric vehicle alone (FMU in `external` mode with zero
  displacement, so the clutch never engages and the motor and brakes take all);
* `fixed`: the paper's rule without DP (`control.mode = fixed` with the paper's
  displacement and ratio for the cycle);
* `dp`: the baked DP optimum (`control.mode = dpSchedule`, `control.cycle`);
* `policy`: the cycle-independent policy derived from DP (`control.mode = dpPolicy`),
  the "implementable strategy" the paper leaves to future work.
"""

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import paper

GRAVITY_MPS2 = 9.81

# Road load of docs/model.md, "Road load" (the FMU takes the demand as an input,
# so these live in the master, as they do in the project's Rust backward model).
ROAD_LOAD = {
    "mass_kg": paper.VEHICLE_MASS_KG,
    "rolling_resistance": 0.010,
    "drag_coefficient": 0.40,
    "frontal_area_m2": 3.5,
    "rotating_mass_factor": 1.05,
    "tire_radius_m": 0.36,
}

CYCLES = ("jp1015", "udds")
STRATEGIES = ("none", "fixed", "dp", "policy")
STRATEGY_TITLES = {
    "none": "EV without PHHS",
    "fixed": "EV + PHHS, fixed rule",
    "dp": "EV + PHHS, DP",
    "policy": "EV + PHHS, DP policy",
}

# Outputs recorded at the end of every stage.
CUMULATIVE_OUTPUTS = (
    "accumulator.pressure",
    "accumulator.energy",
    "energy.braking",
    "energy.recovered",
    "energy.reused",
    "energy.friction",
    "energy.traction",
    "energy.motor",
    "energy.losses",
)
# Instantaneous outputs recorded at the start of every stage, after its inputs are set.
STAGE_OUTPUTS = (
    "phhs.wheelTorque",
    "brake.frictionTorque",
    "motor.torqueDemand",
    "pump.displacement",
    "coupler.ratio",
)


def read_cycle(root, name):
    """(time_s, speed_mps) of data/cycles/<name>.csv."""
    path = Path(root) / "data" / "cycles" / f"{name}.csv"
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    time = np.array([float(r["time_s"]) for r in rows])
    speed = np.array([float(r["speed_mps"]) for r in rows])
    return time, speed


def road_force_n(speed_mps, accel_mps2, road=ROAD_LOAD):
    """Eq. 8 with the weight m g for the paper's "G", the drag speed in km/h."""
    weight = road["mass_kg"] * GRAVITY_MPS2
    rolling = np.where(speed_mps > 0.0, weight * road["rolling_resistance"], 0.0)
    speed_kmh = speed_mps * 3.6
    drag = road["drag_coefficient"] * road["frontal_area_m2"] * speed_kmh**2 / 21.15
    return rolling + drag + road["rotating_mass_factor"] * road["mass_kg"] * accel_mps2


@dataclass
class Stages:
    """Constant inputs per stage: stage k runs from sample k to k+1."""

    cycle: str
    start_s: np.ndarray
    duration_s: np.ndarray
    speed_mps: np.ndarray
    torque_demand_nm: np.ndarray

    def __len__(self):
        return len(self.start_s)

    def head(self, count):
        return Stages(
            self.cycle,
            self.start_s[:count],
            self.duration_s[:count],
            self.speed_mps[:count],
            self.torque_demand_nm[:count],
        )


def backward_stages(time_s, speed_mps, cycle, road=ROAD_LOAD):
    """Mean speed and wheel torque demand of every stage (docs/model.md, "Road load")."""
    dt = np.diff(time_s)
    mean_speed = 0.5 * (speed_mps[:-1] + speed_mps[1:])
    accel = np.diff(speed_mps) / dt
    torque = np.where(mean_speed > 0.0, road_force_n(mean_speed, accel, road) * road["tire_radius_m"], 0.0)
    return Stages(cycle, time_s[:-1], dt, mean_speed, torque)


def strategy_parameters(cycle, strategy):
    if strategy == "none":
        return {"control.mode": "external"}
    if strategy == "fixed":
        displacement, ratio = paper.FIXED_RULE[cycle]
        return {
            "control.mode": "fixed",
            "control.fixedDisplacement": displacement,
            "control.fixedRatio": ratio,
        }
    if strategy == "dp":
        return {"control.mode": "dpSchedule", "control.cycle": cycle}
    if strategy == "policy":
        return {"control.mode": "dpPolicy"}
    raise ValueError(f"unknown strategy {strategy!r}")


@dataclass
class CycleRun:
    cycle: str
    strategy: str
    stages: Stages
    # name -> array over stages (CUMULATIVE_OUTPUTS at stage end, STAGE_OUTPUTS at stage start)
    series: dict = field(default_factory=dict)
    clutch_engaged: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    mode: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def end_time_s(self):
        return self.stages.start_s + self.stages.duration_s

    def stage_delta(self, name):
        """Per-stage increment of a cumulative output."""
        values = self.series[name]
        return np.diff(np.concatenate(([0.0], values)))

    def total(self, name):
        return float(self.series[name][-1]) if len(self.series[name]) else 0.0


def run_cycle(fmu, stages, strategy):
    """Co-simulates one strategy over `stages`, one communication step per stage."""
    run = CycleRun(stages.cycle, strategy, stages)
    cumulative = {name: np.zeros(len(stages)) for name in CUMULATIVE_OUTPUTS}
    instantaneous = {name: np.zeros(len(stages)) for name in STAGE_OUTPUTS}
    engaged = np.zeros(len(stages), dtype=bool)
    mode = np.zeros(len(stages), dtype=int)
    with fmu.instance(strategy_parameters(stages.cycle, strategy), f"{stages.cycle}-{strategy}") as session:
        input_refs = session.real_refs(["vehicle.speed", "vehicle.torqueDemand"])
        if strategy == "none":
            session.set({"control.displacementCommand": 0.0})
        cumulative_refs = session.real_refs(CUMULATIVE_OUTPUTS)
        stage_refs = session.real_refs(STAGE_OUTPUTS)
        for k in range(len(stages)):
            session.set_reals(input_refs, [stages.speed_mps[k], stages.torque_demand_nm[k]])
            for name, value in zip(STAGE_OUTPUTS, session.get_reals(stage_refs)):
                instantaneous[name][k] = value
            engaged[k] = session.get("clutch.engaged")
            mode[k] = session.get("phhs.mode")
            session.step(stages.duration_s[k])
            for name, value in zip(CUMULATIVE_OUTPUTS, session.get_reals(cumulative_refs)):
                cumulative[name][k] = value
    run.series = {**cumulative, **instantaneous}
    run.clutch_engaged = engaged
    run.mode = mode
    return run
