//! The supervisory controller: which displacement and coupler ratio to use
//! for the current step (docs/model.md, "Controller modes"), and the notices
//! it raises.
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
pub use decoded::{
    baked_policy, baked_schedule, baked_schedule_shape, check_available, ModelTables, TablesError,
};

use super::drivetrain::{Decision, Drivetrain, State};
use super::params::{ControlMode, Cycle, Inputs, ParamField, Params};

/// How far apart two times may be and still be one time, for the clock the
/// model's times come from: `relative * max(|origin_s + t|, floor_s)` at the
/// time `t` since the start of the run, where the run started at `origin_s`
/// on the clock's own axis. Set once with the clock (see
/// [`super::Model::set_time_tolerance`]) and evaluated only where a time is
/// compared with a stage boundary, so that a step of the other modes does
/// no work for it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TimeTolerance {
    /// Where the run started on the clock's axis, s.
    pub origin_s: f64,
    /// The tolerance as a fraction of the clock's time...
    pub relative: f64,
    /// ...of at least this much time, s.
    pub floor_s: f64,
}

impl TimeTolerance {
    /// Exact times: no tolerance (the schedule still allows for the rounding
    /// of multiples of a step, [`schedule::Schedule::boundary_tolerance_s`]).
    pub const EXACT: TimeTolerance = TimeTolerance {
        origin_s: 0.0,
        relative: 0.0,
        floor_s: 0.0,
    };

    /// The tolerance at `run_s` after the start of the run.
    #[inline]
    pub fn at(&self, run_s: f64) -> f64 {
        self.relative * (self.origin_s + run_s).abs().max(self.floor_s)
    }
}

/// The decision for a step starting at `time_s` from `state` (without
/// latching anything: see [`advance`]). `tables` are the model's, for the
/// DP modes; `tolerance` is that of the clock `time_s` comes from. Inline:
/// the fixed and external rules are a few moves, cheaper than a call.
#[inline]
pub fn decide(
    drivetrain: &Drivetrain,
    tables: &ModelTables,
    time_s: f64,
    tolerance: &TimeTolerance,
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
        ControlMode::DpSchedule => {
            let tolerance_s = tolerance.at(time_s);
            schedule_decision(tables, drivetrain, time_s, tolerance_s, state, inputs)
        }
        ControlMode::DpPolicy => policy_decision(tables, drivetrain, state, inputs),
    }
}

/// Advances `state` from `time_s` by `duration_s` under the controller;
/// returns the notices raised for the first time in this step.
/// `tolerance` as for [`decide`]; a `dpSchedule` step judges its stage
/// boundaries with the tolerance at its end.
pub fn advance(
    drivetrain: &Drivetrain,
    tables: &ModelTables,
    state: &mut State,
    inputs: &Inputs,
    time_s: f64,
    duration_s: f64,
    tolerance: &TimeTolerance,
) -> Notices {
    let params = &drivetrain.params;
    match params.control_mode {
        ControlMode::DpSchedule => schedule_step(
            tables,
            drivetrain,
            state,
            inputs,
            time_s,
            duration_s,
            tolerance.at(time_s + duration_s),
        ),
        ControlMode::DpPolicy => policy_step(tables, drivetrain, state, inputs, duration_s),
        ControlMode::Fixed | ControlMode::External => {
            let decision = decide(drivetrain, tables, time_s, tolerance, state, inputs);
            drivetrain.advance(state, inputs, &decision, duration_s);
            Notices::NONE
        }
    }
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

/// A raised notice with what its message needs, in the model's terms (the
/// FMU words it with its variable names).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Notice {
    /// The mode that raised it.
    pub mode: ControlMode,
    pub detail: NoticeDetail,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NoticeDetail {
    /// `dpSchedule`: the vehicle speed departed from the baked cycle.
    DepartedFromCycle {
        cycle: Cycle,
        time_s: f64,
        speed_mps: f64,
        cycle_speed_mps: f64,
    },
    /// A parameter the tables depend on differs from the value they were
    /// computed with: the first such one, when the tables are at hand.
    ParametersDiffer(Option<Mismatch>),
    /// `dpSchedule`: the run went on past the end of the baked cycle, which
    /// ends at `end_s`.
    PastEndOfCycle { cycle: Cycle, end_s: f64 },
    /// Notice bits this build does not know.
    Unknown(u8),
}

/// A parameter whose value differs from the one the DP tables were
/// computed with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mismatch {
    pub field: ParamField,
    pub value: f64,
    pub baked: f64,
}

/// What the message of the raised notice `notice` says.
pub fn notice(
    notice: Notices,
    params: &Params,
    memory: &ControlMemory,
    tables: &ModelTables,
) -> Notice {
    let cycle = params.control_cycle;
    let detail = if notice == Notices::DEPARTED_FROM_CYCLE {
        NoticeDetail::DepartedFromCycle {
            cycle,
            time_s: memory.departure_time_s,
            speed_mps: memory.departure_speed_mps,
            cycle_speed_mps: memory.departure_cycle_speed_mps,
        }
    } else if notice == Notices::PARAMETERS_DIFFER {
        NoticeDetail::ParametersDiffer(match params.control_mode {
            ControlMode::DpSchedule => tables.schedule().and_then(|s| s.parameter_mismatch(params)),
            ControlMode::DpPolicy => tables.policy().and_then(|p| p.parameter_mismatch(params)),
            ControlMode::Fixed | ControlMode::External => None,
        })
    } else if notice == Notices::PAST_END_OF_CYCLE {
        let end_s = tables
            .schedule()
            .map_or(0.0, |s| s.stage_count() as f64 * s.stage_s());
        NoticeDetail::PastEndOfCycle { cycle, end_s }
    } else {
        NoticeDetail::Unknown(notice.bits())
    };
    Notice {
        mode: params.control_mode,
        detail,
    }
}
