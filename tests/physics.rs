//! The model against closed forms: stored energy, constant-flow and
//! constant-power phases, event times, the energy balance, and independence
//! of the communication step.

use std::f64::consts::TAU;

use phhs::model::cycles::SpeedTrace;
use phhs::model::vehicle::RoadLoad;
use phhs::model::{Cycle, Energies, Inputs, Mode, Model, Params};

fn model_with(params: Params) -> Model {
    let model = Model::new(params);
    model.check().unwrap();
    model
}

fn braking(speed_mps: f64, torque_nm: f64) -> Inputs {
    Inputs {
        speed_mps,
        torque_demand_nm: -torque_nm,
        ..Inputs::default()
    }
}

fn traction(speed_mps: f64, torque_nm: f64) -> Inputs {
    Inputs {
        speed_mps,
        torque_demand_nm: torque_nm,
        ..Inputs::default()
    }
}

/// Steps `model` from `t0` by `duration_s` in `steps` equal steps.
fn run(model: &mut Model, t0: f64, duration_s: f64, steps: usize) {
    let h = duration_s / steps as f64;
    for k in 0..steps {
        model.step(t0 + k as f64 * h, h);
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

/// Closed-form pieces for the default vehicle parameters in fixed mode.
struct Closed {
    p: Params,
    v_empty: f64,
    v_full: f64,
}

impl Closed {
    fn new(p: Params) -> Self {
        let v = |pressure: f64| {
            p.precharge_volume_m3
                * (p.precharge_pressure_pa / pressure).powf(1.0 / p.polytropic_exponent)
        };
        Closed {
            v_empty: v(p.min_pressure_pa),
            v_full: v(p.max_pressure_pa),
            p,
        }
    }
    fn volume_at(&self, pressure: f64) -> f64 {
        self.p.precharge_volume_m3
            * (self.p.precharge_pressure_pa / pressure).powf(1.0 / self.p.polytropic_exponent)
    }
    fn pressure(&self, v: f64) -> f64 {
        self.p.precharge_pressure_pa
            * (self.p.precharge_volume_m3 / v).powf(self.p.polytropic_exponent)
    }
    /// Eq. 4 in the form of docs/model.md, "Accumulator":
    /// `(p V - p_min V_empty) / (n - 1)`.
    fn energy(&self, v: f64) -> f64 {
        (self.pressure(v) * v - self.p.min_pressure_pa * self.v_empty)
            / (self.p.polytropic_exponent - 1.0)
    }
    fn gear(&self) -> f64 {
        self.p.fixed_ratio * self.p.transmission_ratio * self.p.final_drive_ratio
    }
    fn flow(&self, speed: f64) -> f64 {
        self.p.fixed_displacement_m3_per_rev * speed / self.p.tire_radius_m * self.gear() / TAU
    }
}

#[test]
fn displacement_limited_braking_has_constant_flow() {
    let p = Params::default();
    let c = Closed::new(p);
    let mut m = model_with(p);
    m.inputs = braking(10.0, 2000.0);
    // p_switch = 2 pi eta |T| / (q i i0 ig) = 45 MPa > p_max: displacement-limited throughout.
    run(&mut m, 0.0, 5.0, 1);
    let v = c.v_empty - c.flow(10.0) * 5.0;
    assert!(rel(m.state.gas_volume_m3, v) < 1e-12);
    let e = &m.state.energy;
    assert!(
        rel(e.recovered_j, c.energy(v)) < 1e-9,
        "{} vs {}",
        e.recovered_j,
        c.energy(v)
    );
    assert!(rel(e.braking_j, 2000.0 * 10.0 / 0.36 * 5.0) < 1e-12);
    // shaft energy = stored / eta; the rest went to the friction brakes
    assert!(rel(e.losses_j, c.energy(v) * (1.0 / 0.95 - 1.0)) < 1e-9);
    assert!(rel(e.friction_j, e.braking_j - c.energy(v) / 0.95) < 1e-9);
    let op = m.operating_point(5.0);
    assert_eq!(op.mode, Mode::Regenerating);
    let expected_torque = c.pressure(v) * p.fixed_displacement_m3_per_rev * c.gear() / (TAU * 0.95);
    assert!(rel(-op.wheel_torque_nm, expected_torque) < 1e-12);
    assert!(rel(op.friction_torque_nm, 2000.0 - expected_torque) < 1e-12);
    assert!(rel(op.flow_m3_per_s, c.flow(10.0)) < 1e-12);
}

#[test]
fn torque_limited_braking_has_constant_power() {
    let p = Params::default();
    let c = Closed::new(p);
    let mut m = model_with(p);
    // 200 N.m: p_switch = 4.5 MPa < p_min, torque-limited from the start.
    m.inputs = braking(10.0, 200.0);
    run(&mut m, 0.0, 10.0, 1);
    let power = 0.95 * 200.0 * 10.0 / 0.36;
    let e = &m.state.energy;
    assert!(rel(e.recovered_j, power * 10.0) < 1e-12);
    assert!(rel(c.energy(m.state.gas_volume_m3), power * 10.0) < 1e-9);
    assert!(e.friction_j.abs() < 1e-9 * e.braking_j);
    let op = m.operating_point(10.0);
    assert!(rel(op.wheel_torque_nm, -200.0) < 1e-12);
    assert_eq!(op.friction_torque_nm, 0.0);
}

#[test]
fn switch_from_displacement_to_torque_limit_is_located() {
    let p = Params::default();
    let c = Closed::new(p);
    let mut m = model_with(p);
    let (speed, torque) = (10.0, 1000.0);
    m.inputs = braking(speed, torque);
    let p_switch = TAU * 0.95 * torque / (p.fixed_displacement_m3_per_rev * c.gear());
    let v_switch = c.volume_at(p_switch);
    let t_switch = (c.v_empty - v_switch) / c.flow(speed);
    assert!(t_switch > 1.0 && t_switch < 14.0, "{t_switch}");
    let t_end = t_switch + 1.0;
    run(&mut m, 0.0, t_end, 1);
    let expected = c.energy(v_switch) + 0.95 * torque * speed / 0.36 * 1.0;
    assert!(
        rel(m.state.energy.recovered_j, expected) < 1e-9,
        "{} vs {expected}, cap {}",
        m.state.energy.recovered_j,
        c.energy(c.v_full)
    );
}

#[test]
fn accumulator_fills_and_clutch_opens_at_max_pressure() {
    let p = Params::default();
    let c = Closed::new(p);
    let mut m = model_with(p);
    m.inputs = braking(10.0, 2000.0);
    let t_full = (c.v_empty - c.v_full) / c.flow(10.0);
    run(&mut m, 0.0, t_full + 3.0, 1);
    assert!(rel(m.state.gas_volume_m3, c.v_full) < 1e-14);
    let capacity = c.energy(c.v_full);
    let e = m.state.energy;
    assert!(rel(e.recovered_j, capacity) < 1e-9);
    // after t_full all braking goes to friction
    let braking_power = 2000.0 * 10.0 / 0.36;
    assert!(
        rel(
            e.friction_j,
            braking_power * (t_full + 3.0) - capacity / 0.95
        ) < 1e-9
    );
    let op = m.operating_point(t_full + 3.0);
    assert_eq!(op.mode, Mode::Full);
    assert!(!op.clutch_engaged);
    assert!(rel(op.pressure_pa, p.max_pressure_pa) < 1e-12);
    assert_eq!(op.friction_torque_nm, 2000.0);
    // the event time is located: stopping just before it leaves the clutch engaged
    let mut early = model_with(p);
    early.inputs = braking(10.0, 2000.0);
    run(&mut early, 0.0, t_full * (1.0 - 1e-9), 1);
    assert_eq!(early.operating_point(0.0).mode, Mode::Regenerating);
}

#[test]
fn motoring_runs_torque_limited_then_displacement_limited_to_depletion() {
    let p = Params {
        initial_pressure_pa: 20e6,
        ..Params::default()
    };
    let c = Closed::new(p);
    let mut m = model_with(p);
    let (speed, torque) = (10.0, 500.0);
    m.inputs = traction(speed, torque);
    let eta = 0.95;
    let p_switch = TAU * torque / (eta * p.fixed_displacement_m3_per_rev * c.gear());
    let v0 = c.volume_at(20e6);
    let v_switch = c.volume_at(p_switch);
    let power = torque * speed / 0.36 / eta;
    let t_switch = (c.energy(v0) - c.energy(v_switch)) / power;
    let t_depleted = t_switch + (c.v_empty - v_switch) / c.flow(speed);
    // torque-limited phase: exactly the demanded torque, constant power
    run(&mut m, 0.0, 0.5 * t_switch, 1);
    let op = m.operating_point(0.5 * t_switch);
    assert_eq!(op.mode, Mode::Motoring);
    assert!(rel(op.wheel_torque_nm, torque) < 1e-12);
    assert!(rel(m.state.energy.reused_j, eta * power * 0.5 * t_switch) < 1e-9);
    // through the switch to depletion
    run(&mut m, 0.5 * t_switch, t_depleted - 0.5 * t_switch + 1.0, 1);
    assert!(rel(m.state.gas_volume_m3, c.v_empty) < 1e-14);
    let e = m.state.energy;
    assert!(rel(e.discharged_j, c.energy(v0)) < 1e-9);
    assert!(rel(e.reused_j, eta * c.energy(v0)) < 1e-9);
    assert!(rel(e.motor_j, e.traction_j - e.reused_j) < 1e-9);
    assert_eq!(m.operating_point(0.0).mode, Mode::Depleted);
}

#[test]
fn over_speed_and_low_speed_keep_the_clutch_open() {
    let mut m = model_with(Params::default());
    // 4000 rpm at ratio 2.5 is reached at 20.1 m/s
    m.inputs = braking(21.0, 1000.0);
    assert_eq!(m.operating_point(0.0).mode, Mode::OverSpeed);
    m.step(0.0, 1.0);
    assert_eq!(m.state.energy.recovered_j, 0.0);
    assert!(rel(m.state.energy.friction_j, m.state.energy.braking_j) < 1e-15);
    m.inputs = braking(0.4, 1000.0);
    assert_eq!(m.operating_point(1.0).mode, Mode::Idle);
    m.inputs = braking(19.0, 1000.0);
    assert_eq!(m.operating_point(1.0).mode, Mode::Regenerating);
}

/// A demanding schedule: braking, motoring, filling, depleting, idling.
fn schedule() -> Vec<Inputs> {
    let mut out = Vec::new();
    for k in 0..40 {
        let phase = k % 8;
        let inputs = match phase {
            0..=2 => braking(8.0 + k as f64 * 0.2, 900.0 + 60.0 * k as f64),
            3 => Inputs::default(),
            4..=6 => traction(5.0 + k as f64 * 0.1, 300.0 + 20.0 * k as f64),
            _ => braking(22.0, 500.0),
        };
        out.push(inputs);
    }
    out
}

fn energies_as_array(e: &Energies) -> [f64; 8] {
    [
        e.braking_j,
        e.recovered_j,
        e.reused_j,
        e.friction_j,
        e.traction_j,
        e.motor_j,
        e.losses_j,
        e.discharged_j,
    ]
}

#[test]
fn energies_do_not_depend_on_the_communication_step() {
    for leakage_free_params in [
        Params::default(),
        Params {
            polytropic_exponent: 1.0,
            ..Params::default()
        },
    ] {
        let mut coarse = model_with(leakage_free_params);
        let mut fine = model_with(leakage_free_params);
        for (k, inputs) in schedule().into_iter().enumerate() {
            let t0 = k as f64;
            coarse.inputs = inputs;
            fine.inputs = inputs;
            coarse.step(t0, 1.0);
            for j in 0..1000 {
                fine.step(t0 + j as f64 * 1e-3, 1e-3);
            }
        }
        let (a, b) = (
            energies_as_array(&coarse.state.energy),
            energies_as_array(&fine.state.energy),
        );
        for (x, y) in a.iter().zip(b.iter()) {
            assert!(rel(*x, *y) < 1e-9, "{x} vs {y}");
        }
        assert!(rel(coarse.state.gas_volume_m3, fine.state.gas_volume_m3) < 1e-12);
    }
}

fn assert_balance_closes(m: &Model) {
    // the carried stored energy is the eq. 4 energy of the carried volume
    let from_volume = m.accumulator().energy_at(m.state.gas_volume_m3);
    assert!((m.state.stored_energy_j - from_volume).abs() < 1e-9 * m.accumulator().capacity_j);
    let stored = m.accumulator().energy_at(m.state.gas_volume_m3)
        - m.accumulator()
            .energy_at(Model::new(*m.params()).state.gas_volume_m3);
    let e = &m.state.energy;
    let scale = e.braking_j.max(1.0);
    assert!(
        (stored - e.implied_storage_change_j()).abs() < 1e-9 * scale,
        "{stored} vs {}",
        e.implied_storage_change_j()
    );
    assert!((stored - (e.recovered_j - e.discharged_j)).abs() < 1e-9 * scale);
    assert!((e.traction_j - e.reused_j - e.motor_j).abs() < 1e-9 * e.traction_j.max(1.0));
    for x in energies_as_array(e) {
        assert!(x >= -1e-9 * scale, "negative cumulative energy {x}");
    }
}

#[test]
fn energy_balance_closes_over_drive_cycles() {
    for cycle in Cycle::ALL {
        let trace = SpeedTrace::builtin(cycle);
        let mut m = model_with(Params::default());
        for (k, stage) in RoadLoad::default().stages(&trace).iter().enumerate() {
            m.inputs = stage.inputs();
            m.step(k as f64, stage.duration_s);
        }
        let e = m.state.energy;
        assert!(e.recovered_j > 0.0 && e.reused_j > 0.0, "{cycle:?}: {e:?}");
        assert!(e.recovered_j < e.braking_j);
        assert_balance_closes(&m);
    }
}

#[test]
fn leaky_pump_matches_quadrature_and_balances() {
    let leakage = 2e-11;
    let p = Params {
        leakage_m3_per_s_per_pa: leakage,
        ..Params::default()
    };
    let c = Closed::new(p);
    let mut m = model_with(p);
    m.inputs = braking(10.0, 2000.0);
    let duration = 6.0;
    run(&mut m, 0.0, duration, 3);
    // Reference: t(V) = int_V^V_empty dV' / (Q - k p(V')), by composite Simpson.
    let q = c.flow(10.0);
    let time_to = |v_end: f64| {
        let n = 20_000;
        let h = (c.v_empty - v_end) / n as f64;
        let f = |v: f64| 1.0 / (q - leakage * c.pressure(v));
        let mut s = f(c.v_empty) + f(v_end);
        for i in 1..n {
            s += f(c.v_empty - i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    };
    let t = time_to(m.state.gas_volume_m3);
    assert!((t - duration).abs() < 1e-9 * duration, "{t}");
    // leakage makes the pump deliver less than without it
    let mut exact = model_with(Params::default());
    exact.inputs = m.inputs;
    exact.step(0.0, duration);
    assert!(m.state.energy.recovered_j < exact.state.energy.recovered_j);
    assert!(m.state.energy.losses_j > exact.state.energy.losses_j);
    assert_balance_closes(&m);
}
