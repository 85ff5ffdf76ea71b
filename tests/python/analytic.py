"""Closed-form reference model of the PHHS (docs/model.md, "Accumulator",
"Pump/motor", "Coupler and driveline" and "Operating logic").

Written from the physics, not from the Rust code, so that the FMU can be
checked against an independent implementation:

* gas: ``p V^n = p0 V0^n``; stored energy above the empty state
  ``E(V) = (p(V) V - p_min V_empty) / (n - 1)``;
* pumping (braking) absorbs ``p q / (2 pi eta)`` at the shaft, motoring
  delivers ``p q eta / (2 pi)``; a shaft torque appears at the wheels
  multiplied by ``i i0 ig``; pump speed ``w_p = u / r * i0 * ig * i``;
* the PHHS never exceeds the demand: displacement-limited (constant flow
  ``q w_p / 2 pi``) until the torque limit, then torque-limited (constant gas
  power ``eta |T| u / r`` while pumping, ``T u / (r eta)`` while motoring);
* the clutch opens at ``p_max`` while pumping (mode 3), at ``p_min`` while
  motoring (mode 4), above the rated pump speed (mode 5) and at or below the
  minimum vehicle speed (mode 0).

Only the fixed controller and leakage 0 are modelled. Two forms are given:
explicit functions of time for one constant-input event
(:func:`braking_event`, :func:`motoring_event`) and a general exact step
(:func:`advance`) for piecewise-constant inputs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

TAU = 2.0 * math.pi

MODE_IDLE = 0
MODE_REGENERATING = 1
MODE_MOTORING = 2
MODE_FULL = 3
MODE_DEPLETED = 4
MODE_OVER_SPEED = 5

# Dataclass field -> FMI parameter name.
PARAMETER_NAMES = {
    "fixed_displacement_m3_per_rev": "control.fixedDisplacement",
    "fixed_ratio": "control.fixedRatio",
    "min_speed_mps": "control.minSpeed",
    "tire_radius_m": "vehicle.tireRadius",
    "transmission_ratio": "vehicle.transmissionRatio",
    "final_drive_ratio": "vehicle.finalDriveRatio",
    "max_displacement_m3_per_rev": "pump.maxDisplacement",
    "rated_speed_rad_per_s": "pump.ratedSpeed",
    "pump_efficiency": "pump.efficiency",
    "precharge_pressure_pa": "accumulator.prechargePressure",
    "precharge_volume_m3": "accumulator.prechargeVolume",
    "min_pressure_pa": "accumulator.minPressure",
    "max_pressure_pa": "accumulator.maxPressure",
    "polytropic_exponent": "accumulator.polytropicExponent",
    "initial_pressure_pa": "accumulator.initialPressure",
}

ENERGY_NAMES = {
    "braking_j": "energy.braking",
    "recovered_j": "energy.recovered",
    "reused_j": "energy.reused",
    "friction_j": "energy.friction",
    "traction_j": "energy.traction",
    "motor_j": "energy.motor",
    "losses_j": "energy.losses",
    "discharged_j": "energy.discharged",
}


@dataclass(frozen=True)
class Params:
    """The vehicle case (docs/model.md, "Parameters"), fixed controller."""

    fixed_displacement_m3_per_rev: float = 0.035e-3
    fixed_ratio: float = 2.5
    min_speed_mps: float = 0.5
    tire_radius_m: float = 0.36
    transmission_ratio: float = 1.0
    final_drive_ratio: float = 3.0
    max_displacement_m3_per_rev: float = 0.05e-3
    rated_speed_rad_per_s: float = 4000.0 * TAU / 60.0
    pump_efficiency: float = 0.95
    precharge_pressure_pa: float = 5e6
    precharge_volume_m3: float = 0.025
    min_pressure_pa: float = 5.6e6
    max_pressure_pa: float = 31.5e6
    polytropic_exponent: float = 1.4
    initial_pressure_pa: float = 5.6e6

    def replace(self, **changes) -> "Params":
        return dataclasses.replace(self, **changes)

    def start_values(self) -> dict[str, float]:
        """FMI start values for every parameter that differs from the default."""
        default = Params()
        return {
            PARAMETER_NAMES[f.name]: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if getattr(self, f.name) != getattr(default, f.name)
        }

    @property
    def gear(self) -> float:
        """Pump shaft turns per wheel turn, ``i i0 ig``."""
        return self.fixed_ratio * self.transmission_ratio * self.final_drive_ratio

    @property
    def displacement_m3_per_rev(self) -> float:
        return min(self.fixed_displacement_m3_per_rev, self.max_displacement_m3_per_rev)


class Gas:
    """Polytropic gas of the accumulator and its working window."""

    def __init__(self, params: Params):
        self.n = params.polytropic_exponent
        if not self.n > 1.0:
            raise ValueError("the reference model needs n > 1")
        self.constant = params.precharge_pressure_pa * params.precharge_volume_m3**self.n
        self.min_pressure_pa = params.min_pressure_pa
        self.max_pressure_pa = params.max_pressure_pa
        self.empty_volume_m3 = self.volume(params.min_pressure_pa)
        self.full_volume_m3 = self.volume(params.max_pressure_pa)
        self.capacity_j = self.energy(self.full_volume_m3)

    def pressure(self, volume_m3: float) -> float:
        return self.constant / volume_m3**self.n

    def volume(self, pressure_pa: float) -> float:
        return (self.constant / pressure_pa) ** (1.0 / self.n)

    def energy(self, volume_m3: float) -> float:
        """``E(V) = (p V - p_min V_empty) / (n - 1)``, 0 at the empty state."""
        pv = self.pressure(volume_m3) * volume_m3
        return (pv - self.min_pressure_pa * self.empty_volume_m3) / (self.n - 1.0)

    def volume_for_energy(self, energy_j: float) -> float:
        """Inverse of :meth:`energy`: ``p V = c V^(1-n)`` solved for V."""
        pv = energy_j * (self.n - 1.0) + self.min_pressure_pa * self.empty_volume_m3
        return (self.constant / pv) ** (1.0 / (self.n - 1.0))

    def initial_volume(self, initial_pressure_pa: float) -> float:
        if initial_pressure_pa <= self.min_pressure_pa:
            return self.empty_volume_m3
        if initial_pressure_pa >= self.max_pressure_pa:
            return self.full_volume_m3
        return self.volume(initial_pressure_pa)


@dataclass(frozen=True)
class Engaged:
    """An engaged pump/motor for constant inputs."""

    pumping: bool
    displacement_m3_per_rev: float
    pump_speed_rad_per_s: float
    demand_nm: float
    # Wheel torque per unit p*q (pumping: absorbed, motoring: delivered).
    torque_per_pq: float
    flow_m3_per_s: float
    gas_power_w: float
    switch_pressure_pa: float


def engagement(params: Params, speed_mps: float, torque_nm: float) -> Engaged | int:
    """The engagement for these inputs, or the mode of an open clutch."""
    q = params.displacement_m3_per_rev
    if torque_nm == 0.0 or q <= 0.0 or speed_mps <= params.min_speed_mps:
        return MODE_IDLE
    pump_speed = speed_mps / params.tire_radius_m * params.gear
    if pump_speed > params.rated_speed_rad_per_s:
        return MODE_OVER_SPEED
    eta = params.pump_efficiency
    demand = abs(torque_nm)
    wheel_power = demand * speed_mps / params.tire_radius_m
    pumping = torque_nm < 0.0
    if pumping:
        per_pq = params.gear / (TAU * eta)
        gas_power = eta * wheel_power
    else:
        per_pq = params.gear * eta / TAU
        gas_power = wheel_power / eta
    return Engaged(
        pumping=pumping,
        displacement_m3_per_rev=q,
        pump_speed_rad_per_s=pump_speed,
        demand_nm=demand,
        torque_per_pq=per_pq,
        flow_m3_per_s=q * pump_speed / TAU,
        gas_power_w=gas_power,
        switch_pressure_pa=demand / (per_pq * q),
    )


def operating_point(params: Params, volume_m3: float, speed_mps: float, torque_nm: float) -> dict:
    """Instantaneous outputs (FMI names) at gas volume ``volume_m3``."""
    gas = Gas(params)
    p = gas.pressure(volume_m3)
    out = {
        "accumulator.pressure": p,
        "accumulator.gasVolume": volume_m3,
        "accumulator.energy": gas.energy(volume_m3),
        "accumulator.stateOfCharge": gas.energy(volume_m3) / gas.capacity_j,
        "phhs.wheelTorque": 0.0,
        "brake.frictionTorque": max(-torque_nm, 0.0),
        "motor.torqueDemand": max(torque_nm, 0.0),
        "pump.displacement": 0.0,
        "pump.speed": 0.0,
        "pump.flow": 0.0,
        "coupler.ratio": params.fixed_ratio,
        "clutch.engaged": False,
    }
    e = engagement(params, speed_mps, torque_nm)
    if isinstance(e, int):
        out["phhs.mode"] = e
        return out
    if e.pumping and volume_m3 <= gas.full_volume_m3:
        out["phhs.mode"] = MODE_FULL
        return out
    if not e.pumping and volume_m3 >= gas.empty_volume_m3:
        out["phhs.mode"] = MODE_DEPLETED
        return out
    # The same boundary convention as the step: torque-limited from the
    # switch volume on while pumping, up to it while motoring.
    switch_volume = gas.volume(e.switch_pressure_pa)
    displacement_limited = volume_m3 > switch_volume if e.pumping else volume_m3 >= switch_volume
    q = e.displacement_m3_per_rev if displacement_limited else e.demand_nm / (e.torque_per_pq * p)
    wheel = min(e.torque_per_pq * p * q, e.demand_nm)
    flow = q * e.pump_speed_rad_per_s / TAU
    out.update(
        {
            "pump.displacement": q,
            "pump.speed": e.pump_speed_rad_per_s,
            "clutch.engaged": True,
        }
    )
    if e.pumping:
        out.update(
            {
                "phhs.mode": MODE_REGENERATING,
                "pump.flow": flow,
                "phhs.wheelTorque": -wheel,
                "brake.frictionTorque": e.demand_nm - wheel,
            }
        )
    else:
        out.update(
            {
                "phhs.mode": MODE_MOTORING,
                "pump.flow": -flow,
                "phhs.wheelTorque": wheel,
                "motor.torqueDemand": e.demand_nm - wheel,
            }
        )
    return out


@dataclass
class State:
    volume_m3: float
    energy: dict = field(default_factory=lambda: {k: 0.0 for k in ENERGY_NAMES})

    @classmethod
    def initial(cls, params: Params) -> "State":
        return cls(Gas(params).initial_volume(params.initial_pressure_pa))

    def copy(self) -> "State":
        return State(self.volume_m3, dict(self.energy))

    def outputs(self, params: Params, speed_mps: float, torque_nm: float) -> dict:
        """All outputs (FMI names) at this state with these inputs."""
        out = operating_point(params, self.volume_m3, speed_mps, torque_nm)
        out.update({ENERGY_NAMES[k]: v for k, v in self.energy.items()})
        braking = self.energy["braking_j"]
        out["energy.recoveryEfficiency"] = self.energy["recovered_j"] / braking if braking > 0 else 0.0
        return out


def _pumping_volume(gas: Gas, e: Engaged, volume: float, duration_s: float) -> float:
    """Gas volume after pumping for ``duration_s`` from ``volume``."""
    switch_volume = gas.volume(e.switch_pressure_pa)
    remaining = duration_s
    torque_limited = volume <= switch_volume
    while remaining > 0.0 and volume > gas.full_volume_m3:
        if not torque_limited:
            target = max(switch_volume, gas.full_volume_m3)
            time_to_target = (volume - target) / e.flow_m3_per_s
            if time_to_target > remaining:
                return volume - e.flow_m3_per_s * remaining
            volume, remaining, torque_limited = target, remaining - time_to_target, True
        else:
            energy = gas.energy(volume)
            time_to_full = (gas.capacity_j - energy) / e.gas_power_w
            if time_to_full > remaining:
                return gas.volume_for_energy(energy + e.gas_power_w * remaining)
            return gas.full_volume_m3
    return volume


def _motoring_volume(gas: Gas, e: Engaged, volume: float, duration_s: float) -> float:
    """Gas volume after motoring for ``duration_s`` from ``volume``."""
    switch_volume = gas.volume(e.switch_pressure_pa)
    remaining = duration_s
    torque_limited = volume < switch_volume
    while remaining > 0.0 and volume < gas.empty_volume_m3:
        if torque_limited:
            target = min(switch_volume, gas.empty_volume_m3)
            energy = gas.energy(volume)
            time_to_target = (energy - gas.energy(target)) / e.gas_power_w
            if time_to_target > remaining:
                return gas.volume_for_energy(energy - e.gas_power_w * remaining)
            volume, remaining, torque_limited = target, remaining - time_to_target, False
        else:
            time_to_empty = (gas.empty_volume_m3 - volume) / e.flow_m3_per_s
            if time_to_empty > remaining:
                return volume + e.flow_m3_per_s * remaining
            return gas.empty_volume_m3
    return volume


def advance(params: Params, state: State, speed_mps: float, torque_nm: float, duration_s: float) -> State:
    """The exact state after ``duration_s`` with constant inputs."""
    gas = Gas(params)
    new = state.copy()
    en = new.energy
    wheel_power = torque_nm * speed_mps / params.tire_radius_m
    demanded = abs(wheel_power) * duration_s
    e = engagement(params, speed_mps, torque_nm)
    exchanged = 0.0
    if not isinstance(e, int):
        eta = params.pump_efficiency
        before = gas.energy(state.volume_m3)
        if e.pumping:
            new.volume_m3 = _pumping_volume(gas, e, state.volume_m3, duration_s)
            stored = gas.energy(new.volume_m3) - before
            exchanged = stored / eta
            en["recovered_j"] += stored
            en["losses_j"] += exchanged - stored
        else:
            new.volume_m3 = _motoring_volume(gas, e, state.volume_m3, duration_s)
            drawn = before - gas.energy(new.volume_m3)
            exchanged = drawn * eta
            en["discharged_j"] += drawn
            en["reused_j"] += exchanged
            en["losses_j"] += drawn - exchanged
    if wheel_power < 0.0:
        en["braking_j"] += demanded
        en["friction_j"] += demanded - exchanged
    else:
        en["traction_j"] += demanded
        en["motor_j"] += demanded - exchanged
    return new


# ---- explicit closed forms in time for one constant-input event ----


@dataclass(frozen=True)
class EventTimes:
    """Phase boundaries of a constant-input event starting at t = 0."""

    switch_s: float  # regime switch (inf when it never happens)
    end_s: float  # full (pumping) or depleted (motoring)


def braking_event_times(params: Params, speed_mps: float, torque_nm: float, start_pressure_pa: float) -> EventTimes:
    gas = Gas(params)
    e = engagement(params, speed_mps, torque_nm)
    assert isinstance(e, Engaged) and e.pumping
    v0 = gas.initial_volume(start_pressure_pa)
    if e.switch_pressure_pa >= params.max_pressure_pa:
        return EventTimes(math.inf, (v0 - gas.full_volume_m3) / e.flow_m3_per_s)
    v_switch = gas.volume(e.switch_pressure_pa)
    t_switch = max(v0 - v_switch, 0.0) / e.flow_m3_per_s
    e_start = gas.energy(min(v0, v_switch))
    return EventTimes(t_switch, t_switch + (gas.capacity_j - e_start) / e.gas_power_w)


def braking_event(params: Params, speed_mps: float, torque_nm: float, t: float) -> dict:
    """Outputs at time ``t`` of constant braking from ``initial_pressure``.

    Displacement-limited: ``V(t) = V_start - Q t``; torque-limited: the gas
    energy grows at ``eta |T| u / r``; full at ``p_max``.
    """
    gas = Gas(params)
    e = engagement(params, speed_mps, torque_nm)
    times = braking_event_times(params, speed_mps, torque_nm, params.initial_pressure_pa)
    v0 = gas.initial_volume(params.initial_pressure_pa)
    if t <= times.switch_s and t <= times.end_s:
        volume = v0 - e.flow_m3_per_s * t
    elif t <= times.end_s:
        v_switch = min(v0, gas.volume(e.switch_pressure_pa))
        volume = gas.volume_for_energy(gas.energy(v_switch) + e.gas_power_w * (t - times.switch_s))
    else:
        volume = gas.full_volume_m3
    stored = gas.energy(volume) - gas.energy(v0)
    braking = e.demand_nm * speed_mps / params.tire_radius_m * t
    energy = {k: 0.0 for k in ENERGY_NAMES}
    energy.update(
        braking_j=braking,
        recovered_j=stored,
        losses_j=stored / params.pump_efficiency - stored,
        friction_j=braking - stored / params.pump_efficiency,
    )
    return State(volume, energy).outputs(params, speed_mps, torque_nm)


def motoring_event_times(params: Params, speed_mps: float, torque_nm: float, start_pressure_pa: float) -> EventTimes:
    gas = Gas(params)
    e = engagement(params, speed_mps, torque_nm)
    assert isinstance(e, Engaged) and not e.pumping
    v0 = gas.initial_volume(start_pressure_pa)
    v_switch = gas.volume(max(e.switch_pressure_pa, params.min_pressure_pa))
    t_switch = max(gas.energy(v0) - gas.energy(v_switch), 0.0) / e.gas_power_w
    v_dl_start = max(v0, v_switch)
    return EventTimes(t_switch, t_switch + (gas.empty_volume_m3 - v_dl_start) / e.flow_m3_per_s)


def motoring_event(params: Params, speed_mps: float, torque_nm: float, t: float) -> dict:
    """Outputs at time ``t`` of constant motoring from ``initial_pressure``.

    Torque-limited while ``p > p_switch``: the gas energy falls at
    ``T u / (r eta)``; then displacement-limited: ``V(t)`` grows at
    ``Q = q w_p / 2 pi``; depleted at ``p_min``.
    """
    gas = Gas(params)
    e = engagement(params, speed_mps, torque_nm)
    times = motoring_event_times(params, speed_mps, torque_nm, params.initial_pressure_pa)
    v0 = gas.initial_volume(params.initial_pressure_pa)
    if t <= times.switch_s:
        volume = gas.volume_for_energy(gas.energy(v0) - e.gas_power_w * t)
    elif t <= times.end_s:
        v_switch = max(v0, gas.volume(max(e.switch_pressure_pa, params.min_pressure_pa)))
        volume = v_switch + e.flow_m3_per_s * (t - times.switch_s)
    else:
        volume = gas.empty_volume_m3
    drawn = gas.energy(v0) - gas.energy(volume)
    traction = e.demand_nm * speed_mps / params.tire_radius_m * t
    eta = params.pump_efficiency
    energy = {k: 0.0 for k in ENERGY_NAMES}
    energy.update(
        traction_j=traction,
        discharged_j=drawn,
        reused_j=drawn * eta,
        losses_j=drawn * (1.0 - eta),
        motor_j=traction - drawn * eta,
    )
    return State(volume, energy).outputs(params, speed_mps, torque_nm)


# ---- backward road-load model (eq. 8) ----

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class RoadLoad:
    mass_kg: float = 3600.0
    rolling_resistance: float = 0.010
    drag_coefficient: float = 0.40
    frontal_area_m2: float = 3.5
    rotating_mass_factor: float = 1.05
    tire_radius_m: float = 0.36

    def force_n(self, speed_mps: float, accel_mps2: float) -> float:
        rolling = self.mass_kg * GRAVITY_MPS2 * self.rolling_resistance if speed_mps > 0.0 else 0.0
        speed_kmh = 3.6 * speed_mps
        drag = self.drag_coefficient * self.frontal_area_m2 * speed_kmh**2 / 21.15
        return rolling + drag + self.rotating_mass_factor * self.mass_kg * accel_mps2

    def stages(self, speeds_mps, interval_s: float = 1.0) -> list[tuple[float, float]]:
        """``(mean speed, torque demand)`` of each stage between samples."""
        stages = []
        for v0, v1 in zip(speeds_mps[:-1], speeds_mps[1:]):
            mean = 0.5 * (v0 + v1)
            torque = self.force_n(mean, (v1 - v0) / interval_s) * self.tire_radius_m if mean > 0.0 else 0.0
            stages.append((mean, torque))
        return stages
