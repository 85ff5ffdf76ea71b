//! `dpPolicy` at run time: a state-feedback policy that needs no cycle.
//!
//! The policy keeps a cost-to-go over the gas-volume grid that does not
//! depend on time, one per vehicle-speed bin: the DP cost-to-go of the
//! training cycles, averaged over the decision stages driven in that speed
//! range (see `docs/optimiser.md`). Each step it takes the option that
//! maximises the reward over one DP stage with the actual inputs (speed and
//! torque demand) plus that cost-to-go where it ends: the schedule's decision
//! rule, with the model's own step function.

use super::grid::VolumeGrid;
use super::lookahead::Judge;
use super::schedule::{check_recorded_parameters, first_mismatch};
use super::Mismatch;
use crate::model::drivetrain::{Decision, Drivetrain, State};
use crate::model::memory::Notices;
use crate::model::params::{Inputs, Params};
use crate::model::tables::format::PolicyTable;

#[derive(Clone, Debug)]
pub struct Policy {
    table: PolicyTable,
    grid: VolumeGrid,
}

impl Policy {
    pub fn new(table: PolicyTable) -> Result<Policy, String> {
        let h = &table.header;
        if table.value_j.len() != table.speed_edges_mps.len() + 1
            || table
                .value_j
                .iter()
                .any(|b| b.len() != h.grid_points as usize)
        {
            return Err("policy bins and grid disagree".to_string());
        }
        check_recorded_parameters(&h.parameters)?;
        let grid = VolumeGrid::over(h.full_volume_m3, h.empty_volume_m3, h.grid_points as usize);
        Ok(Policy { table, grid })
    }

    pub fn table(&self) -> &PolicyTable {
        &self.table
    }

    /// The speed bin of `speed_mps`.
    pub fn bin(&self, speed_mps: f64) -> usize {
        let edges = &self.table.speed_edges_mps;
        edges
            .iter()
            .position(|&e| speed_mps < e)
            .unwrap_or(edges.len())
    }

    /// The learned cost-to-go at `speed_mps` and `volume_m3`.
    pub fn value_at(&self, speed_mps: f64, volume_m3: f64) -> f64 {
        self.grid
            .interpolate(&self.table.value_j[self.bin(speed_mps)], volume_m3)
    }

    /// The option index for `state` and `inputs`.
    pub fn decide(&self, drivetrain: &Drivetrain, state: &State, inputs: &Inputs) -> usize {
        let header = &self.table.header;
        let judge = Judge {
            drivetrain,
            objective: header.objective,
            ev: &header.ev,
        };
        let values = &self.table.value_j[self.bin(inputs.speed_mps)];
        judge.best_option(&header.options, state, inputs, header.stage_s, |v| {
            self.grid.interpolate(values, v)
        })
    }

    pub fn decision(&self, drivetrain: &Drivetrain, state: &State, inputs: &Inputs) -> Decision {
        self.table.header.options[self.decide(drivetrain, state, inputs)]
    }

    pub fn parameter_mismatch(&self, params: &Params) -> Option<Mismatch> {
        first_mismatch(&self.table.header.parameters, params)
    }
}

/// Runs `duration_s` under `policy`; returns the notices raised for the
/// first time.
pub fn step(
    policy: &Policy,
    drivetrain: &Drivetrain,
    state: &mut State,
    inputs: &Inputs,
    duration_s: f64,
) -> Notices {
    let mut raised = Notices::NONE;
    let mismatch = policy.parameter_mismatch(&drivetrain.params).is_some();
    if mismatch && !state.control.raised.contains(Notices::PARAMETERS_DIFFER) {
        state.control.raised.insert(Notices::PARAMETERS_DIFFER);
        raised.insert(Notices::PARAMETERS_DIFFER);
    }
    let decision = policy.decision(drivetrain, state, inputs);
    drivetrain.advance(state, inputs, &decision, duration_s);
    raised
}
