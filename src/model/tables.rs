//! The DP results baked into the FMU: the closed-loop schedule of each baked
//! cycle (`dpSchedule`) and the cycle-independent policy (`dpPolicy`).
//!
//! The tables are committed under `data/tables/` and embedded here; the
//! optimiser (`crate::dp`, `cargo xtask dp --bake`) writes them, and a test
//! fails when they are not exactly what it produces.

pub mod format;
pub mod grid;
pub mod lookahead;
pub mod objective;
pub mod policy;
pub mod schedule;

use std::sync::OnceLock;

use self::format::{PolicyTable, ScheduleTable};
use self::policy::Policy;
use self::schedule::Schedule;
use super::controller::{ControlMemory, Notices};
use super::drivetrain::{Decision, Drivetrain, State};
use super::params::{ControlMode, Cycle, Inputs, Params};

const UDDS_TABLE: &[u8] = include_bytes!("../../data/tables/udds.dptab");
const JP1015_TABLE: &[u8] = include_bytes!("../../data/tables/jp1015.dptab");
const POLICY_TABLE: &[u8] = include_bytes!("../../data/tables/policy.dptab");

/// The file name of a cycle's baked schedule under `data/tables/`.
pub fn schedule_file_name(cycle: Cycle) -> String {
    format!("{}.dptab", cycle.name())
}

/// The file name of the baked policy under `data/tables/`.
pub const POLICY_FILE_NAME: &str = "policy.dptab";

/// The embedded bytes of a cycle's schedule.
pub fn baked_schedule_bytes(cycle: Cycle) -> &'static [u8] {
    match cycle {
        Cycle::Udds => UDDS_TABLE,
        Cycle::Jp1015 => JP1015_TABLE,
    }
}

pub fn baked_policy_bytes() -> &'static [u8] {
    POLICY_TABLE
}

/// Every baked table, in a fixed order, folded into the GUID. Borrowed
/// from the library image: nothing is copied, so nothing outlives an unload.
pub fn baked_tables() -> [&'static [u8]; 3] {
    [
        baked_schedule_bytes(Cycle::Udds),
        baked_schedule_bytes(Cycle::Jp1015),
        POLICY_TABLE,
    ]
}

/// The baked schedule of `cycle`, parsed once.
pub fn baked_schedule(cycle: Cycle) -> Result<&'static Schedule, String> {
    static UDDS: OnceLock<Result<Schedule, String>> = OnceLock::new();
    static JP1015: OnceLock<Result<Schedule, String>> = OnceLock::new();
    let cell = match cycle {
        Cycle::Udds => &UDDS,
        Cycle::Jp1015 => &JP1015,
    };
    cell.get_or_init(|| ScheduleTable::decode(baked_schedule_bytes(cycle)).and_then(Schedule::new))
        .as_ref()
        .map_err(|e| format!("the baked {} schedule is unusable: {e}", cycle.name()))
}

/// The baked policy, parsed once.
pub fn baked_policy() -> Result<&'static Policy, String> {
    static POLICY: OnceLock<Result<Policy, String>> = OnceLock::new();
    POLICY
        .get_or_init(|| PolicyTable::decode(POLICY_TABLE).and_then(Policy::new))
        .as_ref()
        .map_err(|e| format!("the baked policy is unusable: {e}"))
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

/// Whether the tables `mode` needs are baked into this build (for
/// `dpSchedule`, those of every cycle).
pub fn check_available(mode: ControlMode) -> Result<(), String> {
    let found = match mode {
        ControlMode::DpSchedule => Cycle::ALL
            .iter()
            .try_for_each(|&c| baked_schedule(c).map(|_| ())),
        ControlMode::DpPolicy => baked_policy().map(|_| ()),
        ControlMode::Fixed | ControlMode::External => Ok(()),
    };
    found.map_err(|e| format!("control.mode = {}: {e}", mode.name()))
}

/// Whether the tables `params` select (`control.mode`, `control.cycle`)
/// are baked into this build.
pub fn check_for(params: &Params) -> Result<(), String> {
    let found = match params.control_mode {
        ControlMode::DpSchedule => baked_schedule(params.control_cycle).map(|_| ()),
        ControlMode::DpPolicy => baked_policy().map(|_| ()),
        ControlMode::Fixed | ControlMode::External => Ok(()),
    };
    found.map_err(|e| format!("control.mode = {}: {e}", params.control_mode.name()))
}

pub fn schedule_decision(
    drivetrain: &Drivetrain,
    time_s: f64,
    state: &State,
    inputs: &Inputs,
) -> Decision {
    match baked_schedule(drivetrain.params.control_cycle) {
        Ok(s) => schedule::decision_at(s, drivetrain, state, inputs, time_s),
        Err(_) => Decision::CLUTCH_OPEN,
    }
}

pub fn schedule_step(
    drivetrain: &Drivetrain,
    state: &mut State,
    inputs: &Inputs,
    time_s: f64,
    duration_s: f64,
) -> Notices {
    match baked_schedule(drivetrain.params.control_cycle) {
        Ok(s) => schedule::step(s, drivetrain, state, inputs, time_s, duration_s),
        Err(_) => {
            drivetrain.advance(state, inputs, &Decision::CLUTCH_OPEN, duration_s);
            Notices::NONE
        }
    }
}

pub fn policy_decision(drivetrain: &Drivetrain, state: &State, inputs: &Inputs) -> Decision {
    match baked_policy() {
        Ok(p) => p.decision(drivetrain, state, inputs),
        Err(_) => Decision::CLUTCH_OPEN,
    }
}

pub fn policy_step(
    drivetrain: &Drivetrain,
    state: &mut State,
    inputs: &Inputs,
    duration_s: f64,
) -> Notices {
    match baked_policy() {
        Ok(p) => policy::step(p, drivetrain, state, inputs, duration_s),
        Err(_) => {
            drivetrain.advance(state, inputs, &Decision::CLUTCH_OPEN, duration_s);
            Notices::NONE
        }
    }
}

/// The log message of one raised notice.
pub fn notice_message(notice: Notices, params: &Params, memory: &ControlMemory) -> String {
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
            ControlMode::DpSchedule => baked_schedule(params.control_cycle)
                .ok()
                .and_then(|s| s.parameter_mismatch(params)),
            ControlMode::DpPolicy => baked_policy()
                .ok()
                .and_then(|p| p.parameter_mismatch(params)),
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
        let end = baked_schedule(params.control_cycle)
            .map(|s| s.stage_count() as f64 * s.stage_s())
            .unwrap_or(0.0);
        format!(
            "control.mode = {mode}: the run goes on past the end of the baked {cycle} cycle \
             ({end} s); the clutch stays open from there"
        )
    } else {
        format!("control.mode = {mode}: notice {:#04x}", notice.bits())
    }
}
