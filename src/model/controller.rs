//! The supervisory controller: which displacement and coupler ratio to use
//! for the current step (design card, section 3), and the notices it raises.

use super::drivetrain::{Decision, Drivetrain, State};
use super::params::{ControlMode, Inputs};
use super::tables::{self, ModelTables};

/// Notices the controller raises once per run, as bit flags.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Notices(u8);

impl Notices {
    pub const NONE: Notices = Notices(0);
    /// `dpSchedule`: the vehicle speed departed from the baked cycle.
    pub const DEPARTED_FROM_CYCLE: Notices = Notices(1);
    /// `dpSchedule`/`dpPolicy`: a parameter the tables depend on differs
    /// from the value they were computed with.
    pub const PARAMETERS_DIFFER: Notices = Notices(2);
    /// `dpSchedule`: the run went on past the end of the baked cycle, where
    /// the clutch stays open.
    pub const PAST_END_OF_CYCLE: Notices = Notices(4);

    const ALL: [Notices; 3] = [
        Notices::DEPARTED_FROM_CYCLE,
        Notices::PARAMETERS_DIFFER,
        Notices::PAST_END_OF_CYCLE,
    ];

    pub fn bits(self) -> u8 {
        self.0
    }

    /// The notices of `bits`, ignoring unknown bits.
    pub fn from_bits(bits: u8) -> Notices {
        Notices(bits & Self::ALL.iter().fold(0, |m, n| m | n.0))
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    pub fn contains(self, other: Notices) -> bool {
        self.0 & other.0 == other.0
    }

    pub fn insert(&mut self, other: Notices) {
        self.0 |= other.0;
    }

    /// The single notices set in `self`.
    pub fn iter(self) -> impl Iterator<Item = Notices> {
        Self::ALL.into_iter().filter(move |n| self.contains(*n))
    }
}

/// What the controller remembers between steps: plain data, saved and
/// restored with the rest of the state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlMemory {
    /// `dpSchedule`: the stage whose decision is latched, and the option.
    pub latched_stage: Option<u32>,
    pub latched_option: u8,
    /// Notices raised so far in this run.
    pub raised: Notices,
    /// Where the vehicle speed first departed from the baked cycle.
    pub departure_time_s: f64,
    pub departure_speed_mps: f64,
    pub departure_cycle_speed_mps: f64,
}

/// The decision for a step starting at `time_s` from `state` (without
/// latching anything: see [`advance`]). `tables` are the model's, for the
/// DP modes; `tolerance_s` is that of the clock `time_s` comes from (see
/// [`super::Model::set_time_tolerance`]).
pub fn decide(
    drivetrain: &Drivetrain,
    tables: &ModelTables,
    time_s: f64,
    tolerance_s: f64,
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
            tables::schedule_decision(tables, drivetrain, time_s, tolerance_s, state, inputs)
        }
        ControlMode::DpPolicy => tables::policy_decision(tables, drivetrain, state, inputs),
    }
}

/// Advances `state` from `time_s` by `duration_s` under the controller;
/// returns the notices raised for the first time in this step.
/// `tolerance_s` as for [`decide`].
pub fn advance(
    drivetrain: &Drivetrain,
    tables: &ModelTables,
    state: &mut State,
    inputs: &Inputs,
    time_s: f64,
    duration_s: f64,
    tolerance_s: f64,
) -> Notices {
    let params = &drivetrain.params;
    match params.control_mode {
        ControlMode::DpSchedule => tables::schedule_step(
            tables,
            drivetrain,
            state,
            inputs,
            time_s,
            duration_s,
            tolerance_s,
        ),
        ControlMode::DpPolicy => tables::policy_step(tables, drivetrain, state, inputs, duration_s),
        ControlMode::Fixed | ControlMode::External => {
            let decision = decide(drivetrain, tables, time_s, tolerance_s, state, inputs);
            drivetrain.advance(state, inputs, &decision, duration_s);
            Notices::NONE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn notices_are_flags() {
        let mut n = Notices::NONE;
        assert!(n.is_empty());
        n.insert(Notices::PARAMETERS_DIFFER);
        n.insert(Notices::PAST_END_OF_CYCLE);
        assert!(n.contains(Notices::PARAMETERS_DIFFER));
        assert!(!n.contains(Notices::DEPARTED_FROM_CYCLE));
        assert_eq!(
            n.iter().collect::<Vec<_>>(),
            vec![Notices::PARAMETERS_DIFFER, Notices::PAST_END_OF_CYCLE]
        );
        assert_eq!(Notices::from_bits(0xff).bits(), 7);
    }
}
