//! `dpSchedule` at run time: the DP optimum of a baked cycle as a closed-loop
//! schedule in time and gas volume.
//!
//! The decision for stage `k` is taken when the run enters the stage, from
//! the state it is actually in: the option that maximises the reward of the
//! stage (from the model's own step function, with the actual inputs) plus
//! the baked cost-to-go where it ends. It is then latched for the rest of the
//! stage, and a step that spans a stage boundary is split there, so the run
//! does not depend on how the master splits time. This is the optimiser's
//! forward pass; driven by the cycle's inputs, the FMU reproduces it.

use super::grid::VolumeGrid;
use super::lookahead::Judge;
use super::Mismatch;
use crate::model::drivetrain::{Decision, Drivetrain, State};
use crate::model::memory::Notices;
use crate::model::params::{Inputs, Params};
use crate::model::tables::format::{CostBlock, ScheduleTable};

/// How far the vehicle speed may leave the cycle's speed range over a stage
/// before the run counts as departed from the cycle.
pub const DEPARTURE_TOLERANCE_MPS: f64 = 0.5;

/// The least tolerance of a stage boundary, as a fraction of the stage: the
/// rounding of times computed as multiples of a step.
const BOUNDARY_ROUNDING: f64 = 1e-9;

/// A baked schedule, ready to decide.
#[derive(Clone, Debug)]
pub struct Schedule {
    table: ScheduleTable,
    grid: VolumeGrid,
    /// Per stage `k`, the index of the block holding the cost-to-go after it.
    next_block: Vec<Option<usize>>,
}

impl Schedule {
    pub fn new(table: ScheduleTable) -> Result<Schedule, String> {
        let stages = table.stage_torque_nm.len();
        if table.boundary_speed_mps.len() != stages + 1 {
            return Err("schedule speeds and stages disagree".to_string());
        }
        check_recorded_parameters(&table.header.parameters)?;
        let h = &table.header;
        let grid = VolumeGrid::over(h.full_volume_m3, h.empty_volume_m3, h.grid_points as usize);
        let mut next_block = vec![None; stages];
        let mut upcoming = None;
        for k in (0..stages).rev() {
            next_block[k] = upcoming;
            if let Some(b) = table.blocks.iter().position(|b| b.stage as usize == k) {
                upcoming = Some(b);
            }
        }
        Ok(Schedule {
            table,
            grid,
            next_block,
        })
    }

    pub fn table(&self) -> &ScheduleTable {
        &self.table
    }

    pub fn stage_count(&self) -> usize {
        self.table.stage_torque_nm.len()
    }

    pub fn stage_s(&self) -> f64 {
        self.table.header.stage_s
    }

    pub fn options(&self) -> &[Decision] {
        &self.table.header.options
    }

    /// How far a time may be from a stage boundary and still be on it: the
    /// caller's `tolerance_s` (its clock's, 0 for exact times), at least the
    /// rounding of times computed as multiples of a step.
    pub fn boundary_tolerance_s(&self, tolerance_s: f64) -> f64 {
        tolerance_s.max(BOUNDARY_ROUNDING * self.stage_s())
    }

    /// The stage that `time_s` falls in; a time within the boundary
    /// tolerance (see [`Schedule::boundary_tolerance_s`]) before a stage
    /// boundary belongs to the stage that starts there.
    pub fn stage_at(&self, time_s: f64, tolerance_s: f64) -> usize {
        let position =
            time_s / self.stage_s() + self.boundary_tolerance_s(tolerance_s) / self.stage_s();
        if position <= 0.0 {
            0
        } else {
            position.floor() as usize
        }
    }

    /// The baked cost-to-go after stage `k` at `volume_m3` (up to a
    /// constant that does not change any comparison).
    pub fn cost_after(&self, k: usize, volume_m3: f64) -> f64 {
        match self.next_block.get(k).copied().flatten() {
            Some(b) => interpolate_block(&self.grid, &self.table.blocks[b], volume_m3),
            None => 0.0,
        }
    }

    /// The option to take at stage `k` from `state` with `inputs` for the
    /// `remaining_s` left of the stage.
    pub fn decide(
        &self,
        drivetrain: &Drivetrain,
        k: usize,
        state: &State,
        inputs: &Inputs,
        remaining_s: f64,
    ) -> usize {
        let judge = Judge {
            drivetrain,
            objective: self.table.header.objective,
            ev: &self.table.header.ev,
        };
        judge.best_option(self.options(), state, inputs, remaining_s, |v| {
            self.cost_after(k, v)
        })
    }

    /// The speed range of the cycle over stage `k`.
    fn speed_range(&self, k: usize) -> (f64, f64) {
        let a = f64::from(self.table.boundary_speed_mps[k]);
        let b = f64::from(self.table.boundary_speed_mps[k + 1]);
        (a.min(b), a.max(b))
    }

    /// The speed the cycle is at, at `time_s` (linear between boundaries).
    pub fn cycle_speed_at(&self, time_s: f64, tolerance_s: f64) -> f64 {
        let k = self
            .stage_at(time_s, tolerance_s)
            .min(self.stage_count() - 1);
        let along = (time_s / self.stage_s() - k as f64).clamp(0.0, 1.0);
        let a = f64::from(self.table.boundary_speed_mps[k]);
        let b = f64::from(self.table.boundary_speed_mps[k + 1]);
        a + along * (b - a)
    }

    /// The first parameter that differs from the value the table was
    /// computed with: `(name, value, table value)`.
    pub fn parameter_mismatch(&self, params: &Params) -> Option<Mismatch> {
        first_mismatch(&self.table.header.parameters, params)
    }
}

/// Linear interpolation of a quantised cost-to-go block.
pub fn interpolate_block(grid: &VolumeGrid, block: &CostBlock, volume_m3: f64) -> f64 {
    let (cell, weight) = grid.locate(volume_m3);
    VolumeGrid::blend(block.value(cell), block.value(cell + 1), weight)
}

/// The first parameter the tables depend on whose value is not the one
/// `recorded` with the table. A table records them in the order of
/// [`Params::dp_table_values`], which [`check_recorded_parameters`]
/// confirms when it is decoded.
pub fn first_mismatch(recorded: &[(String, f64)], params: &Params) -> Option<Mismatch> {
    recorded
        .iter()
        .zip(params.dp_table_values())
        .find_map(|((_, baked), (field, value))| {
            (value != *baked).then_some(Mismatch {
                field,
                value,
                baked: *baked,
            })
        })
}

/// Whether a table records as many parameters as the tables of this build
/// depend on.
pub fn check_recorded_parameters(recorded: &[(String, f64)]) -> Result<(), String> {
    let expected = Params::default().dp_table_values().count();
    if recorded.len() == expected {
        Ok(())
    } else {
        Err(format!(
            "the table records {} parameters, the model's tables depend on {expected}",
            recorded.len()
        ))
    }
}

/// Runs `duration_s` from `time_s` under `schedule`; returns the notices
/// raised for the first time. `tolerance_s` is that of the caller's clock
/// (0 for exact times): a step that ends within it past a stage boundary
/// ends in the stage it started in, and one that starts within it before a
/// boundary starts in the next, so that a master's rounding neither takes a
/// stage's decision from the inputs of the stage before nor raises notices
/// for a sliver of time.
pub fn step(
    schedule: &Schedule,
    drivetrain: &Drivetrain,
    state: &mut State,
    inputs: &Inputs,
    time_s: f64,
    duration_s: f64,
    tolerance_s: f64,
) -> Notices {
    let mut raised = Notices::NONE;
    let mut raise = |state: &mut State, notice: Notices| {
        if !state.control.raised.contains(notice) {
            state.control.raised.insert(notice);
            raised.insert(notice);
        }
    };
    if schedule.parameter_mismatch(&drivetrain.params).is_some() {
        raise(state, Notices::PARAMETERS_DIFFER);
    }
    let dt = schedule.stage_s();
    let tolerance = schedule.boundary_tolerance_s(tolerance_s);
    let end = time_s + duration_s;
    let mut t = time_s;
    while end - t > tolerance || (t == time_s && duration_s > 0.0) {
        let k = schedule.stage_at(t, tolerance_s);
        if k >= schedule.stage_count() {
            raise(state, Notices::PAST_END_OF_CYCLE);
            drivetrain.advance(state, inputs, &Decision::CLUTCH_OPEN, end - t);
            break;
        }
        let (low, high) = schedule.speed_range(k);
        let speed = inputs.speed_mps;
        if speed < low - DEPARTURE_TOLERANCE_MPS || speed > high + DEPARTURE_TOLERANCE_MPS {
            if !state.control.raised.contains(Notices::DEPARTED_FROM_CYCLE) {
                state.control.departure_time_s = t;
                state.control.departure_speed_mps = speed;
                state.control.departure_cycle_speed_mps = schedule.cycle_speed_at(t, tolerance_s);
            }
            raise(state, Notices::DEPARTED_FROM_CYCLE);
        }
        let boundary = (k + 1) as f64 * dt;
        let segment_end = if end <= boundary + tolerance || boundary <= t {
            end
        } else {
            boundary
        };
        let option = match state.control.latched_stage {
            Some(s) if s as usize == k => usize::from(state.control.latched_option),
            _ => {
                let o = schedule.decide(drivetrain, k, state, inputs, boundary - t);
                state.control.latched_stage = Some(k as u32);
                state.control.latched_option = o as u8;
                o
            }
        };
        drivetrain.advance(state, inputs, &schedule.options()[option], segment_end - t);
        t = segment_end;
    }
    raised
}

/// The decision in force at `time_s` (the latched one within its stage,
/// else the one the next step will take), without changing anything;
/// `tolerance_s` as for [`step`].
pub fn decision_at(
    schedule: &Schedule,
    drivetrain: &Drivetrain,
    state: &State,
    inputs: &Inputs,
    time_s: f64,
    tolerance_s: f64,
) -> Decision {
    let k = schedule.stage_at(time_s, tolerance_s);
    if k >= schedule.stage_count() {
        return Decision::CLUTCH_OPEN;
    }
    let option = match state.control.latched_stage {
        Some(s) if s as usize == k => usize::from(state.control.latched_option),
        _ => {
            let boundary = (k + 1) as f64 * schedule.stage_s();
            schedule.decide(drivetrain, k, state, inputs, boundary - time_s)
        }
    };
    schedule.options()[option]
}
