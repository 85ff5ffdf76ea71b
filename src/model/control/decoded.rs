//! The DP tables of one model's controller, decoded from the embedded
//! bytes of [`crate::model::tables`] on first use and owned by the model.

use std::fmt;
use std::sync::OnceLock;

use super::policy::Policy;
use super::schedule::Schedule;
use crate::model::params::{ControlMode, Cycle, Params};
use crate::model::tables::format::{PolicyTable, ScheduleTable};
use crate::model::tables::{baked_policy_bytes, baked_schedule_bytes};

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
    decode_policy(baked_policy_bytes())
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
    pub fn check(&self) -> Result<(), TablesError> {
        match self.decoded() {
            Ok(_) => Ok(()),
            Err(reason) => Err(TablesError {
                mode: self.need.mode(),
                reason: reason.clone(),
            }),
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

/// The tables a control mode needs are unusable.
#[derive(Clone, Debug, PartialEq)]
pub struct TablesError {
    pub mode: ControlMode,
    /// What is wrong with them, e.g. `the baked udds schedule is unusable:
    /// table truncated at byte 1000`.
    pub reason: String,
}

impl fmt::Display for TablesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "control mode {}: {}", self.mode.name(), self.reason)
    }
}

impl std::error::Error for TablesError {}

/// Whether the tables `mode` needs are baked into this build and usable (for
/// `dpSchedule`, those of every cycle). Decodes them and drops them again.
pub fn check_available(mode: ControlMode) -> Result<(), TablesError> {
    let found = match mode {
        ControlMode::DpSchedule => Cycle::ALL
            .iter()
            .try_for_each(|&c| baked_schedule(c).map(|_| ())),
        ControlMode::DpPolicy => baked_policy().map(|_| ()),
        ControlMode::Fixed | ControlMode::External => Ok(()),
    };
    found.map_err(|reason| TablesError { mode, reason })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Decision, Inputs, Model, ModelError};
    use crate::variables::names;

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
            let error = tables.check().unwrap_err();
            assert_eq!(error.mode, ControlMode::DpSchedule);
            let message = names::tables_error(&error);
            assert!(
                message.starts_with(
                    "control.mode = dpSchedule: the baked udds schedule is unusable: "
                ),
                "{message}"
            );
            let mut model = Model::new(udds);
            model.replace_tables(tables);
            assert_eq!(model.check(), Err(ModelError::Tables(error)));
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
        let error = ModelTables::decoded_from(&policy, &bytes[..bytes.len() - 1])
            .check()
            .unwrap_err();
        let message = names::tables_error(&error);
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
