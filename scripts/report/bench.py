"""Section 4.1: the flywheel bench, co-simulated with the FMU in `external` mode.

The master loop here plays the flywheel: J dw/dt = T_phhs - T_friction, with the
PHHS torque read from the FMU's `phhs.wheelTorque` (the bench has r = 1 and all
ratios 1, so `vehicle.speed` carries the flywheel speed in rad/s and the wheel
torque is the pump torque on the flywheel).

Each communication step is a predictor-corrector: the FMU is fed the predicted
mid-step speed (so the energy it absorbs, T * w_mid * h, matches what the flywheel
gives up to second order), and the flywheel speed is advanced with the mean of the
torques at the start and end of the step. The step that reaches standstill is
shortened to end at the predicted stop, which locates the stop by linear
interpolation of the speed.
"""

from dataclasses import dataclass, field
import numpy as np

import paper

# The demand is far beyond what the pump can give, so it is displacement-limited
# and brakes with whatever torque the pressure gives.
BRAKING_DEMAND_NM = -1e5

CONVENTIONS = {
    # key: (precharge pressure, gas volume at precharge, description)
    "precharge": (
        paper.BENCH_PRECHARGE_PRESSURE_PA,
        paper.BENCH_GAS_VOLUME_M3,
        "25 L at the 5 MPa precharge",
    ),
    "start": (
        paper.BENCH_MIN_PRESSURE_PA,
        paper.BENCH_GAS_VOLUME_M3,
        "25 L at the 5.6 MPa start",
    ),
}


def gas_volume_at(pressure_pa, convention, n=paper.POLYTROPIC_EXPONENT):
    """Gas volume at `pressure_pa` under an accumulator convention (eq. 3)."""
    p0, v0, _ = CONVENTIONS[convention]
    return v0 * (p0 / pressure_pa) ** (1.0 / n)


def eq4_energy_j(pressure_pa, p1_pa, v1_m3, n=paper.POLYTROPIC_EXPONENT):
    """The paper's eq. 4: energy stored from (p1, V1) up to `pressure_pa`."""
    return p1_pa * v1_m3 / (n - 1.0) * ((p1_pa / pressure_pa) ** ((1.0 - n) / n) - 1.0)


def eq4_efficiency(pressure_pa, convention, rpm):
    """Eq. 5: eq. 4's energy at `pressure_pa` over the flywheel's kinetic energy."""
    p1 = paper.BENCH_MIN_PRESSURE_PA
    return eq4_energy_j(pressure_pa, p1, gas_volume_at(p1, convention)) / kinetic_energy_j(rpm)


def kinetic_energy_j(rpm):
    """Eq. 1 for the flywheel: E_acc = J w0^2 / 2."""
    w0 = rpm * paper.RPM_TO_RAD_PER_S
    return 0.5 * paper.FLYWHEEL_INERTIA_KG_M2 * w0 * w0


def bench_parameters(convention, leakage_m3_per_s_per_pa, pump_efficiency=paper.PUMP_EFFICIENCY):
    """FMU parameters of the bench set-up (docs/model.md, "Bench set-up")."""
    p0, v0, _ = CONVENTIONS[convention]
    return {
        "control.mode": "external",
        "vehicle.tireRadius": 1.0,
        "vehicle.transmissionRatio": 1.0,
        "vehicle.finalDriveRatio": 1.0,
        "control.minSpeed": 0.0,
        "pump.maxDisplacement": paper.BENCH_PUMP_MAX_DISPLACEMENT_M3_PER_REV,
        "pump.ratedSpeed": paper.BENCH_PUMP_MAX_SPEED_RPM * paper.RPM_TO_RAD_PER_S,
        "pump.efficiency": pump_efficiency,
        "pump.leakage": leakage_m3_per_s_per_pa,
        "accumulator.prechargePressure": p0,
        "accumulator.prechargeVolume": v0,
        "accumulator.minPressure": paper.BENCH_MIN_PRESSURE_PA,
        "accumulator.maxPressure": paper.BENCH_MAX_PRESSURE_PA,
        "accumulator.polytropicExponent": paper.POLYTROPIC_EXPONENT,
        "accumulator.initialPressure": paper.BENCH_MIN_PRESSURE_PA,
    }


@dataclass
class BenchRun:
    convention: str
    leakage_m3_per_s_per_pa: float
    rpm: float
    friction_nm: float
    step_s: float
    stop_time_s: float = 0.0
    final_pressure_pa: float = 0.0
    peak_pressure_pa: float = 0.0
    stored_energy_j: float = 0.0
    recovered_energy_j: float = 0.0
    losses_j: float = 0.0
    steps: int = 0
    time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    speed_rpm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pressure_pa: np.ndarray = field(default_factory=lambda: np.zeros(0))
    torque_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def kinetic_energy_j(self):
        return kinetic_energy_j(self.rpm)

    @property
    def eq4_efficiency(self):
        return eq4_efficiency(self.final_pressure_pa, self.convention, self.rpm)

    @property
    def stored_efficiency(self):
        return self.stored_energy_j / self.kinetic_energy_j

    @property
    def friction_energy_j(self):
        """Energy the friction brake took: what the flywheel lost minus what the pump took."""
        return self.kinetic_energy_j - self.recovered_energy_j - self.losses_j


def run_flywheel(
    fmu,
    convention,
    leakage_m3_per_s_per_pa,
    rpm,
    friction_nm,
    step_s,
    record_every_s=0.05,
    pump_efficiency=paper.PUMP_EFFICIENCY,
    max_time_s=600.0,
):
    """Brakes the flywheel from `rpm` to standstill with the FMU's pump."""
    inertia = paper.FLYWHEEL_INERTIA_KG_M2
    run = BenchRun(convention, leakage_m3_per_s_per_pa, rpm, friction_nm, step_s)
    params = bench_parameters(convention, leakage_m3_per_s_per_pa, pump_efficiency)
    with fmu.instance(params, instance_name="flywheel") as session:
        session.set(
            {
                "vehicle.torqueDemand": BRAKING_DEMAND_NM,
                "control.displacementCommand": paper.BENCH_DISPLACEMENT_M3_PER_REV,
                "control.ratioCommand": 1.0,
            }
        )
        (speed_ref,) = session.real_refs(["vehicle.speed"])
        torque_ref, pressure_ref = session.real_refs(["phhs.wheelTorque", "accumulator.pressure"])

        def braking_torque_nm(speed):
            session.set_reals([speed_ref], [speed])
            return -session.get_reals([torque_ref])[0]

        speed = rpm * paper.RPM_TO_RAD_PER_S
        time = 0.0
        samples = []
        next_sample = 0.0
        torque_start = braking_torque_nm(speed)
        peak_pressure = session.get_reals([pressure_ref])[0]
        while speed > 0.0:
            if time >= next_sample:
                pressure = session.get_reals([pressure_ref])[0]
                samples.append((time, speed, pressure, torque_start))
                next_sample += record_every_s
            if time > max_time_s:
                raise RuntimeError(f"flywheel from {rpm} rpm did not stop within {max_time_s} s")
            decel = (torque_start + friction_nm) / inertia
            step = step_s
            reaches_stop = speed - decel * step <= 0.0
            if reaches_stop:
                step = speed / decel
            mid_speed = speed - 0.5 * decel * step
            torque_mid_start = braking_torque_nm(mid_speed)
            session.step(step)
            torque_end, pressure_end = session.get_reals([torque_ref, pressure_ref])
            torque_end = -torque_end
            peak_pressure = max(peak_pressure, pressure_end)
            time += step
            run.steps += 1
            if reaches_stop:
                speed = 0.0
            else:
                speed -= step * (0.5 * (torque_mid_start + torque_end) + friction_nm) / inertia
                speed = max(speed, 0.0)
            torque_start = braking_torque_nm(speed) if speed > 0.0 else torque_end
        pressure = session.get_reals([pressure_ref])[0]
        samples.append((time, 0.0, pressure, 0.0))
        run.stop_time_s = time
        run.final_pressure_pa = pressure
        run.peak_pressure_pa = peak_pressure
        run.stored_energy_j = session.get("accumulator.energy")
        run.recovered_energy_j = session.get("energy.recovered")
        run.losses_j = session.get("energy.losses")
    data = np.array(samples)
    run.time_s = data[:, 0]
    run.speed_rpm = data[:, 1] / paper.RPM_TO_RAD_PER_S
    run.pressure_pa = data[:, 2]
    run.torque_nm = data[:, 3]
    return run


@dataclass
class LeakageFit:
    convention: str
    leakage_m3_per_s_per_pa: float
    runs: list  # BenchRun per fitted speed, at the fitted value
    evaluations: int
    history: list  # (leakage, {rpm: final pressure}) per evaluation

    def run(self, rpm):
        return next(r for r in self.runs if r.rpm == rpm)

    def residual_pa(self, rpm):
        return self.run(rpm).final_pressure_pa - paper.TABLE2_SIMULATED_PRESSURE_PA[rpm]

    @property
    def max_abs_residual_pa(self):
        return max(abs(self.residual_pa(r.rpm)) for r in self.runs)


def fit_leakage(fmu, convention, step_s, iterations=4):
    """Least-squares leakage coefficient against Table 2's simulated final pressures.

    The final pressures are smooth and nearly linear in the coefficient, so the
    fit linearises each pressure around the current estimate (a secant through the
    last two evaluations) and solves the two-point least-squares problem in
    closed form; a few iterations converge to well below a pascal.
    """
    speeds = sorted(paper.TABLE2_SIMULATED_PRESSURE_PA)
    targets = np.array([paper.TABLE2_SIMULATED_PRESSURE_PA[rpm] for rpm in speeds])
    history = []

    def evaluate(leakage):
        runs = [run_flywheel(fmu, convention, leakage, rpm, 0.0, step_s) for rpm in speeds]
        history.append((leakage, {r.rpm: r.final_pressure_pa for r in runs}))
        return runs, np.array([r.final_pressure_pa for r in runs])

    previous_k, (previous_runs, previous_p) = 0.0, evaluate(0.0)
    k = initial_leakage_guess(previous_runs, targets)
    runs, p = evaluate(k)
    for _ in range(iterations):
        slope = (p - previous_p) / (k - previous_k)
        k_next = k - float(np.dot(slope, p - targets) / np.dot(slope, slope))
        if k_next < 0.0:
            k_next = 0.0
        if abs(k_next - k) <= 1e-6 * max(abs(k), 1e-18):
            break
        previous_k, previous_p = k, p
        k = k_next
        runs, p = evaluate(k)
    return LeakageFit(convention, k, runs, len(history), history)


def initial_leakage_guess(loss_free_runs, targets_pa):
    """A first estimate from the energy the leak must take: (E_loss-free - E_target) / (p^2 t)."""
    guesses = []
    for run, target in zip(loss_free_runs, targets_pa):
        p1 = paper.BENCH_MIN_PRESSURE_PA
        v1 = gas_volume_at(p1, run.convention)
        missing_j = eq4_energy_j(run.final_pressure_pa, p1, v1) - eq4_energy_j(target, p1, v1)
        mean_pressure = 0.5 * (p1 + target)
        guesses.append(max(missing_j, 0.0) / (mean_pressure**2 * run.stop_time_s))
    return float(np.mean(guesses)) or 1e-12


@dataclass
class BenchStudy:
    step_s: float
    fits: dict  # convention -> LeakageFit
    # (convention, model) -> list of BenchRun in paper.BENCH_CONDITIONS order,
    # model is "loss-free" or "fitted"
    runs: dict
    step_check: dict = field(default_factory=dict)

    def run(self, convention, model, rpm, friction_nm):
        return next(
            r for r in self.runs[(convention, model)] if r.rpm == rpm and r.friction_nm == friction_nm
        )


def bench_study(fmu, step_s, coarse_step_s=None):
    """Every bench result of the report: both conventions, loss-free and fitted pumps."""
    fits = {c: fit_leakage(fmu, c, step_s) for c in CONVENTIONS}
    runs = {}
    for convention in CONVENTIONS:
        for model, leakage in (("loss-free", 0.0), ("fitted", fits[convention].leakage_m3_per_s_per_pa)):
            runs[(convention, model)] = [
                run_flywheel(fmu, convention, leakage, rpm, friction, step_s)
                for rpm, friction in paper.BENCH_CONDITIONS
            ]
    study = BenchStudy(step_s, fits, runs)
    if coarse_step_s:
        study.step_check = step_size_check(fmu, study, coarse_step_s)
    return study


def step_size_check(fmu, study, coarse_step_s):
    """How much the fitted 360 rpm result moves when the master's step is coarser."""
    fine = study.run("start", "fitted", 360.0, 0.0)
    coarse = run_flywheel(fmu, "start", fine.leakage_m3_per_s_per_pa, 360.0, 0.0, coarse_step_s)
    return {
        "coarse_step_s": coarse_step_s,
        "pressure_difference_pa": coarse.final_pressure_pa - fine.final_pressure_pa,
        "stop_time_difference_s": coarse.stop_time_s - fine.stop_time_s,
    }

