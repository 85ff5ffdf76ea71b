//! The supervisory controller: which displacement and coupler ratio to use
//! for the current step (design card, section 3), and the notices it raises.
//!
//! The fixed and external rules are here; the DP modes decide on the baked
//! tables ([`crate::model::tables`]) decoded into a [`Schedule`](schedule::Schedule)
//! or a [`Policy`](policy::Policy), with the DP's own decision rule
//! ([`lookahead`]) over its gas-volume [`grid`].

pub mod grid;
pub mod lookahead;
pub mod policy;
pub mod schedule;

mod decoded;

pub use super::memory::{ControlMemory, Notices};
pub use decoded::{baked_policy, baked_schedule, check_available, ModelTables};

use super::drivetrain::{Decision, Drivetrain, State};
use super::params::{ControlMode, Inputs, Params};

/// The decision for a step starting at `time_s` from `state` (without
/// latching anything: see [`advance`]). `tables` are the model's, for the
/// DP modes.
pub fn decide(
    drivetrain: &Drivetrain,
    tables: &ModelTables,
    time_s: f64,
    state: &State,
    inputs: &Inputs,
) -> Decision {
    let params = &drivetrain.params;
    match params.control_mode {
        ControlMode::Fixed => Decision {
            engage: true,
            displacement_m3_per_rev: params.fixed_displacement_m3_per_rev,
            ratio: params.fixed_ratio,
        },
        ControlMode::External => Decision {
            engage: inputs.displacement_command_m3_per_rev > 0.0,
            displacement_m3_per_rev: inputs.displacement_command_m3_per_rev,
            ratio: inputs.ratio_command,
        },
        ControlMode::DpSchedule => schedule_decision(tables, drivetrain, time_s, state, inputs),
        ControlMode::DpPolicy => policy_decision(tables, drivetrain, state, inputs),
    }
}

/// Advances `state` from `time_s` by `duration_s` under the controller;
/// returns the notices raised for the first time in this step.
pub fn advance(
    drivetrain: &Drivetrain,
    tables: &ModelTables,
    state: &mut State,
    inputs: &Inputs,
    time_s: f64,
    duration_s: f64,
) -> Notices {
    let params = &drivetrain.params;
    match params.control_mode {
        ControlMode::DpSchedule => {
            schedule_step(tables, drivetrain, state, inputs, time_s, duration_s)
        }
        ControlMode::DpPolicy => policy_step(tables, drivetrain, state, inputs, duration_s),
        ControlMode::Fixed | ControlMode::External => {
            let decision = decide(drivetrain, tables, time_s, state, inputs);
            drivetrain.advance(state, inputs, &decision, duration_s);
            Notices::NONE
        }
    }
}

/// The FMU parameters the tables depend on, by FMI name. The initial
/// pressure is not among them: the tables cover every state.
pub fn table_parameters(p: &Params) -> Vec<(&'static str, f64)> {
    vec![
        ("control.ratioLow", p.ratio_low),
        ("control.ratioHigh", p.ratio_high),
        ("control.minSpeed", p.min_speed_mps),
        ("vehicle.mass", p.vehicle_mass_kg),
        ("vehicle.tireRadius", p.tire_radius_m),
        ("vehicle.transmissionRatio", p.transmission_ratio),
        ("vehicle.finalDriveRatio", p.final_drive_ratio),
        ("pump.maxDisplacement", p.max_displacement_m3_per_rev),
        ("pump.ratedSpeed", p.rated_speed_rad_per_s),
        ("pump.efficiency", p.pump_efficiency),
        ("pump.leakage", p.leakage_m3_per_s_per_pa),
        ("accumulator.prechargePressure", p.precharge_pressure_pa),
        ("accumulator.prechargeVolume", p.precharge_volume_m3),
        ("accumulator.minPressure", p.min_pressure_pa),
        ("accumulator.maxPressure", p.max_pressure_pa),
        ("accumulator.polytropicExponent", p.polytropic_exponent),
    ]
}

pub fn schedule_decision(
    tables: &ModelTables,
    drivetrain: &Drivetrain,
    time_s: f64,
    state: &State,
    inputs: &Inputs,
) -> Decision {
    match tables.schedule() {
        Some(s) => schedule::decision_at(s, drivetrain, state, inputs, time_s),
        None => Decision::CLUTCH_OPEN,
    }
}

pub fn schedule_step(
    tables: &ModelTables,
    drivetrain: &Drivetrain,
    state: &mut State,
    inputs: &Inputs,
    time_s: f64,
    duration_s: f64,
) -> Notices {
    match tables.schedule() {
        Some(s) => schedule::step(s, drivetrain, state, inputs, time_s, duration_s),
        None => {
            drivetrain.advance(state, inputs, &Decision::CLUTCH_OPEN, duration_s);
            Notices::NONE
        }
    }
}

pub fn policy_decision(
    tables: &ModelTables,
    drivetrain: &Drivetrain,
    state: &State,
    inputs: &Inputs,
) -> Decision {
    match tables.policy() {
        Some(p) => p.decision(drivetrain, state, inputs),
        None => Decision::CLUTCH_OPEN,
    }
}

pub fn policy_step(
    tables: &ModelTables,
    drivetrain: &Drivetrain,
    state: &mut State,
    inputs: &Inputs,
    duration_s: f64,
) -> Notices {
    match tables.policy() {
        Some(p) => policy::step(p, drivetrain, state, inputs, duration_s),
        None => {
            drivetrain.advance(state, inputs, &Decision::CLUTCH_OPEN, duration_s);
            Notices::NONE
        }
    }
}

/// The log message of one raised notice.
pub fn notice_message(
    notice: Notices,
    params: &Params,
    memory: &ControlMemory,
    tables: &ModelTables,
) -> String {
    let mode = params.control_mode.name();
    let cycle = params.control_cycle.name();
    if notice == Notices::DEPARTED_FROM_CYCLE {
        format!(
            "control.mode = {mode}: at t = {:.3} s the vehicle speed {:.3} m/s departs from the baked \
             {cycle} cycle ({:.3} m/s); the schedule stays closed-loop in the accumulator state but \
             is no longer the optimum for this run",
            memory.departure_time_s, memory.departure_speed_mps, memory.departure_cycle_speed_mps
        )
    } else if notice == Notices::PARAMETERS_DIFFER {
        let mismatch = match params.control_mode {
            ControlMode::DpSchedule => tables.schedule().and_then(|s| s.parameter_mismatch(params)),
            ControlMode::DpPolicy => tables.policy().and_then(|p| p.parameter_mismatch(params)),
            _ => None,
        };
        match mismatch {
            Some((name, value, baked)) => format!(
                "control.mode = {mode}: parameter {name} = {value} differs from {baked}, the value \
                 the DP tables were computed with; their decisions are no longer optimal"
            ),
            None => format!("control.mode = {mode}: parameters differ from the DP tables'"),
        }
    } else if notice == Notices::PAST_END_OF_CYCLE {
        let end = tables
            .schedule()
            .map_or(0.0, |s| s.stage_count() as f64 * s.stage_s());
        format!(
            "control.mode = {mode}: the run goes on past the end of the baked {cycle} cycle \
             ({end} s); the clutch stays open from there"
        )
    } else {
        format!("control.mode = {mode}: notice {:#04x}", notice.bits())
    }
}
