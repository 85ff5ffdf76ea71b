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

use std::fmt;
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

/// The baked schedule of `cycle`, decoded from the embedded bytes (a fresh
/// copy on every call, owned by the caller).
pub fn baked_schedule(cycle: Cycle) -> Result<Schedule, String> {
    decode_schedule(cycle, baked_schedule_bytes(cycle))
}

/// The number of stages and of options of the baked schedule of `cycle`,
/// from its header alone (microseconds, where decoding it takes
/// milliseconds).
pub fn baked_schedule_shape(cycle: Cycle) -> Result<(usize, usize), String> {
    ScheduleTable::decode_outline(baked_schedule_bytes(cycle))
        .map(|(header, stages)| (stages, header.options.len()))
        .map_err(|e| format!("the baked {} schedule is unusable: {e}", cycle.name()))
}

/// The baked policy, decoded from the embedded bytes (a fresh copy on every
/// call, owned by the caller).
pub fn baked_policy() -> Result<Policy, String> {
    decode_policy(POLICY_TABLE)
}

/// `bytes` as the schedule of `cycle`, with the message a model gives when
/// they are unusable.
fn decode_schedule(cycle: Cycle, bytes: &[u8]) -> Result<Schedule, String> {
    ScheduleTable::decode(bytes)
        .and_then(Schedule::new)
        .map_err(|e| format!("the baked {} schedule is unusable: {e}", cycle.name()))
}

fn decode_policy(bytes: &[u8]) -> Result<Policy, String> {
    PolicyTable::decode(bytes)
        .and_then(Policy::new)
        .map_err(|e| format!("the baked policy is unusable: {e}"))
}

/// Which decoded tables a controller needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Need {
    Nothing,
    Schedule(Cycle),
    Policy,
}

impl Need {
    fn of(params: &Params) -> Need {
        match params.control_mode {
            ControlMode::DpSchedule => Need::Schedule(params.control_cycle),
            ControlMode::DpPolicy => Need::Policy,
            ControlMode::Fixed | ControlMode::External => Need::Nothing,
        }
    }

    fn mode(self) -> ControlMode {
        match self {
            Need::Schedule(_) => ControlMode::DpSchedule,
            Need::Policy => ControlMode::DpPolicy,
            Need::Nothing => ControlMode::Fixed,
        }
    }
}

#[derive(Clone)]
enum Decoded {
    Nothing,
    Schedule(Schedule),
    Policy(Policy),
}

fn decode(need: Need) -> Result<Decoded, String> {
    match need {
        Need::Nothing => Ok(Decoded::Nothing),
        Need::Schedule(cycle) => baked_schedule(cycle).map(Decoded::Schedule),
        Need::Policy => baked_policy().map(Decoded::Policy),
    }
}

/// The decoded DP tables of one model's controller, owned by the model.
///
/// Decoded from the embedded bytes on first use (the model check at
/// `fmi2ExitInitializationMode`, or an earlier step or output read) and
/// dropped with the model. Nothing is cached in the process, so an importer
/// that unloads the library loses nothing. Which tables are needed follows
/// `control.mode` and `control.cycle`; [`ModelTables::fit`] empties the
/// cell when they change, and the next use decodes the new ones.
///
/// A clone copies the decoded tables; equality compares which tables are
/// needed (the decoded contents are a function of that and the build).
#[derive(Clone)]
pub struct ModelTables {
    need: Need,
    decoded: OnceLock<Result<Decoded, String>>,
}

impl ModelTables {
    /// Nothing decoded yet: the tables `params` need are decoded on first use.
    pub fn for_params(params: &Params) -> ModelTables {
        ModelTables {
            need: Need::of(params),
            decoded: OnceLock::new(),
        }
    }

    /// Keeps what is decoded when `params` need the same tables, else
    /// drops it.
    pub fn fit(&mut self, params: &Params) {
        if Need::of(params) != self.need {
            *self = ModelTables::for_params(params);
        }
    }

    /// Whether the tables are decoded and held (nothing is held for the
    /// modes that need none).
    pub fn is_decoded(&self) -> bool {
        matches!(
            self.decoded.get(),
            Some(Ok(Decoded::Schedule(_) | Decoded::Policy(_)))
        )
    }

    fn decoded(&self) -> &Result<Decoded, String> {
        self.decoded.get_or_init(|| decode(self.need))
    }

    /// Decodes the tables if not yet done; the reason when they are unusable.
    pub fn check(&self) -> Result<(), String> {
        match self.decoded() {
            Ok(_) => Ok(()),
            Err(e) => Err(format!("control.mode = {}: {e}", self.need.mode().name())),
        }
    }

    /// The schedule, when `dpSchedule` is selected and its table usable.
    pub fn schedule(&self) -> Option<&Schedule> {
        match self.decoded() {
            Ok(Decoded::Schedule(s)) => Some(s),
            _ => None,
        }
    }

    /// The policy, when `dpPolicy` is selected and its table usable.
    pub fn policy(&self) -> Option<&Policy> {
        match self.decoded() {
            Ok(Decoded::Policy(p)) => Some(p),
            _ => None,
        }
    }

    /// Tables decoded from `bytes` instead of the embedded ones, for
    /// testing what a model does with an unusable table.
    #[cfg(test)]
    pub(crate) fn decoded_from(params: &Params, bytes: &[u8]) -> ModelTables {
        let need = Need::of(params);
        let decoded = match need {
            Need::Nothing => Ok(Decoded::Nothing),
            Need::Schedule(cycle) => decode_schedule(cycle, bytes).map(Decoded::Schedule),
            Need::Policy => decode_policy(bytes).map(Decoded::Policy),
        };
        ModelTables {
            need,
            decoded: OnceLock::from(decoded),
        }
    }
}

impl PartialEq for ModelTables {
    fn eq(&self, other: &ModelTables) -> bool {
        self.need == other.need
    }
}

impl fmt::Debug for ModelTables {
    /// The tables themselves are megabytes of numbers: say only which.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let state = match self.decoded.get() {
            None => "not decoded",
            Some(Ok(_)) => "decoded",
            Some(Err(_)) => "unusable",
        };
        f.debug_struct("ModelTables")
            .field("need", &self.need)
            .field("state", &state)
            .finish()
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

/// Whether the tables `mode` needs are baked into this build and usable (for
/// `dpSchedule`, those of every cycle). Decodes them and drops them again.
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

pub fn schedule_decision(
    tables: &ModelTables,
    drivetrain: &Drivetrain,
    time_s: f64,
    tolerance_s: f64,
    state: &State,
    inputs: &Inputs,
) -> Decision {
    match tables.schedule() {
        Some(s) => schedule::decision_at(s, drivetrain, state, inputs, time_s, tolerance_s),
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
    tolerance_s: f64,
) -> Notices {
    match tables.schedule() {
        Some(s) => schedule::step(
            s,
            drivetrain,
            state,
            inputs,
            time_s,
            duration_s,
            tolerance_s,
        ),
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

/// A time `run_s` after the start of the run, on the importer's time axis
/// where the run started at `run_start_s`: `t = 123.000 s (23.000 s into the
/// run)`, or `t = 23.000 s` for a run that started at 0.
fn time_in_run(run_s: f64, run_start_s: f64) -> String {
    if run_start_s == 0.0 {
        format!("t = {run_s:.3} s")
    } else {
        format!(
            "t = {:.3} s ({run_s:.3} s into the run)",
            run_start_s + run_s
        )
    }
}

/// The log message of one raised notice; `run_start_s` as for
/// [`super::Model::notice_message`].
pub fn notice_message(
    notice: Notices,
    params: &Params,
    memory: &ControlMemory,
    tables: &ModelTables,
    run_start_s: f64,
) -> String {
    let mode = params.control_mode.name();
    let cycle = params.control_cycle.name();
    if notice == Notices::DEPARTED_FROM_CYCLE {
        format!(
            "control.mode = {mode}: at {} the vehicle speed {:.3} m/s departs from the baked \
             {cycle} cycle ({:.3} m/s); the schedule stays closed-loop in the accumulator state but \
             is no longer the optimum for this run",
            time_in_run(memory.departure_time_s, run_start_s),
            memory.departure_speed_mps,
            memory.departure_cycle_speed_mps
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
             (at {}); the clutch stays open from there",
            time_in_run(end, run_start_s)
        )
    } else {
        format!("control.mode = {mode}: notice {:#04x}", notice.bits())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    fn params(mode: ControlMode, cycle: Cycle) -> Params {
        Params {
            control_mode: mode,
            control_cycle: cycle,
            ..Params::default()
        }
    }

    #[test]
    fn tables_are_decoded_on_first_use_and_follow_mode_and_cycle() {
        let udds = params(ControlMode::DpSchedule, Cycle::Udds);
        let mut tables = ModelTables::for_params(&udds);
        assert!(!tables.is_decoded());
        assert!(tables.policy().is_none());
        assert!(tables.is_decoded());
        let stages = tables.schedule().unwrap().stage_count();

        // Another parameter: the decoded schedule stays.
        tables.fit(&Params {
            pump_efficiency: 0.9,
            ..udds
        });
        assert!(tables.is_decoded());

        // Another cycle: dropped, and the next use decodes the new one.
        tables.fit(&params(ControlMode::DpSchedule, Cycle::Jp1015));
        assert!(!tables.is_decoded());
        assert_ne!(tables.schedule().unwrap().stage_count(), stages);

        tables.fit(&params(ControlMode::DpPolicy, Cycle::Jp1015));
        assert!(!tables.is_decoded());
        assert!(tables.schedule().is_none() && tables.policy().is_some());

        // The policy does not depend on the cycle.
        tables.fit(&params(ControlMode::DpPolicy, Cycle::Udds));
        assert!(tables.is_decoded());

        for mode in [ControlMode::Fixed, ControlMode::External] {
            tables.fit(&params(mode, Cycle::Udds));
            assert_eq!(tables.check(), Ok(()));
            assert!(!tables.is_decoded(), "{mode:?} holds no table");
        }
    }

    #[test]
    fn model_check_decodes_and_new_parameters_keep_or_drop_the_tables() {
        let mut model = Model::new(params(ControlMode::DpPolicy, Cycle::Udds));
        assert!(!model.tables().is_decoded());
        model.check().unwrap();
        assert!(model.tables().is_decoded());
        model.set_params(params(ControlMode::DpPolicy, Cycle::Jp1015));
        assert!(model.tables().is_decoded());
        model.set_params(params(ControlMode::Fixed, Cycle::Jp1015));
        assert!(!model.tables().is_decoded());
    }

    #[test]
    fn a_model_decides_the_same_with_a_clone_of_its_tables() {
        let mut model = Model::new(params(ControlMode::DpSchedule, Cycle::Jp1015));
        model.inputs = Inputs {
            speed_mps: 5.0,
            torque_demand_nm: -900.0,
            ..Inputs::default()
        };
        model.step(0.0, 1.0);
        let copy = model.clone();
        assert!(copy.tables().is_decoded());
        assert_eq!(copy, model);
        assert_eq!(copy.decision(1.0), model.decision(1.0));
    }

    #[test]
    fn an_unusable_table_is_reported_and_the_clutch_stays_open() {
        let udds = params(ControlMode::DpSchedule, Cycle::Udds);
        let bytes = baked_schedule_bytes(Cycle::Udds);
        let damaged = [&bytes[..bytes.len() / 2], &bytes[1..], &[0u8; 64][..]];
        for bad in damaged {
            let tables = ModelTables::decoded_from(&udds, bad);
            let message = tables.check().unwrap_err();
            assert!(
                message.starts_with(
                    "control.mode = dpSchedule: the baked udds schedule is unusable: "
                ),
                "{message}"
            );
            let mut model = Model::new(udds);
            model.replace_tables(tables);
            assert_eq!(model.check(), Err(message));
            model.inputs = Inputs {
                speed_mps: 10.0,
                torque_demand_nm: -1500.0,
                ..Inputs::default()
            };
            assert_eq!(model.decision(0.0), Decision::CLUTCH_OPEN);
            let before = model.state.energy;
            model.step(0.0, 1.0);
            assert_eq!(model.state.energy.recovered_j, before.recovered_j);
        }

        let policy = params(ControlMode::DpPolicy, Cycle::Udds);
        let bytes = baked_policy_bytes();
        let message = ModelTables::decoded_from(&policy, &bytes[..bytes.len() - 1])
            .check()
            .unwrap_err();
        assert!(
            message.starts_with("control.mode = dpPolicy: the baked policy is unusable: "),
            "{message}"
        );
    }

    #[test]
    fn the_shape_of_a_schedule_is_that_of_the_decoded_one() {
        for cycle in Cycle::ALL {
            let schedule = baked_schedule(cycle).unwrap();
            assert_eq!(
                baked_schedule_shape(cycle),
                Ok((schedule.stage_count(), schedule.options().len()))
            );
        }
    }

    #[test]
    fn every_baked_table_is_available() {
        for mode in ControlMode::ALL {
            assert_eq!(check_available(mode), Ok(()), "{mode:?}");
        }
    }
}
