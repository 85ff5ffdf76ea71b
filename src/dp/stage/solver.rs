//! `J_k` of one stage from `J_{k+1}`, block by block: every option that may
//! beat the open clutch is bounded, and only the options whose upper bound
//! reaches the best lower bound at a point are finished exactly.

use std::ops::Range;

use super::grid_data::GridData;
use super::layout::Shift;
use super::layout::StageLayout;
use super::plan::RewardCurve;
use super::plan::StagePlan;
use crate::dp::problem::Problem;
use crate::model::control::grid::VolumeGrid;
use crate::model::drivetrain::{Course, ExactStep, StepEnd};

/// Grid points per block of the range-based evaluation.
pub(in crate::dp) const BLOCK: usize = 128;

/// Scratch for one block of grid points. Bounds come in pairs
/// `(lower, upper)`, equal when the value is known exactly.
pub(in crate::dp) struct Scratch {
    /// Per point, the greatest lower bound of any option's value.
    best_lower: [f64; BLOCK],
    /// Per point, the bounds of the shared torque-limited end, and its
    /// slot; `-inf` where there is none.
    torque: [(f64, f64); BLOCK],
    torque_slot: [usize; BLOCK],
    /// Per slot, the bounds of its crossing and displacement-limited ends
    /// at the points of `spans[slot]` (block-relative), from `slot * BLOCK`
    /// on.
    lower: Vec<f64>,
    upper: Vec<f64>,
    spans: Vec<Range<usize>>,
    /// Per point, the last end at a known state (a window end, or the
    /// switch point) that a slot reached.
    known_end: [(f64, f64); BLOCK],
}

impl Scratch {
    /// Scratch for stages of up to `slots` engaged options.
    pub(in crate::dp) fn new(slots: usize) -> Self {
        Scratch {
            best_lower: [f64::NEG_INFINITY; BLOCK],
            torque: [(f64::NEG_INFINITY, f64::NEG_INFINITY); BLOCK],
            torque_slot: [0; BLOCK],
            lower: vec![f64::NEG_INFINITY; slots * BLOCK],
            upper: vec![f64::NEG_INFINITY; slots * BLOCK],
            spans: vec![0..0; slots],
            known_end: [(f64::NAN, f64::NAN); BLOCK],
        }
    }
}

/// One decision stage with `J_{k+1}` known.
pub(in crate::dp) struct StageSolver<'a> {
    problem: &'a Problem,
    data: &'a GridData,
    plan: &'a StagePlan,
    layout: &'a StageLayout,
    next: &'a [f64],
    /// Rounding allowance of a value computed from the bounds.
    value_margin: f64,
}

impl<'a> StageSolver<'a> {
    pub(in crate::dp) fn new(
        problem: &'a Problem,
        data: &'a GridData,
        plan: &'a StagePlan,
        layout: &'a StageLayout,
        next: &'a [f64],
    ) -> Self {
        let demanded_j = (plan.inputs.torque_demand_nm * plan.inputs.speed_mps
            / problem.params().tire_radius_m)
            .abs()
            * plan.duration_s;
        let scale = next.iter().fold(0.0f64, |m, v| m.max(v.abs())) + data.capacity_j + demanded_j;
        StageSolver {
            problem,
            data,
            plan,
            layout,
            next,
            value_margin: 1e-12 * scale,
        }
    }

    /// `J_k` and the first maximising option over grid points `range`.
    pub(in crate::dp) fn solve_range(
        &self,
        range: Range<usize>,
        current: &mut [f64],
        choice: &mut [u8],
        scratch: &mut Scratch,
    ) {
        let offset = range.start;
        let mut start = range.start;
        while start < range.end {
            let block = start..(start + BLOCK).min(range.end);
            let out = block.start - offset..block.end - offset;
            self.bound_block(block.clone(), scratch);
            self.reduce_block(
                block.clone(),
                scratch,
                &mut current[out.clone()],
                &mut choice[out],
            );
            start = block.end;
        }
    }

    /// Bounds every option that may beat the open clutch at the points of
    /// `block`, and the best lower bound per point.
    fn bound_block(&self, block: Range<usize>, scratch: &mut Scratch) {
        let dt = &self.problem.drivetrain;
        let data = self.data;
        let n = block.len();
        let clip = |r: &Range<usize>| within(r, &block);
        for (jj, j) in block.clone().enumerate() {
            scratch.best_lower[jj] = self.plan.open_reward + self.next[j];
        }
        scratch.torque[..n].fill((f64::NEG_INFINITY, f64::NEG_INFINITY));
        scratch.known_end[..n].fill((f64::NAN, f64::NAN));
        for (run, slot) in &self.layout.torque_runs {
            let step = &self.plan.steps[*slot].1;
            for j in clip(run) {
                let start_j = data.energies[j];
                let end = dt.torque_limited_end(step, start_j);
                let (lower, upper) = self.bounds(step, start_j, end);
                let jj = j - block.start;
                scratch.torque[jj] = (lower, upper);
                scratch.torque_slot[jj] = *slot;
                scratch.best_lower[jj] = scratch.best_lower[jj].max(lower);
            }
        }
        for (slot, (_, step)) in self.plan.steps.iter().enumerate() {
            let pumping = step.is_pumping();
            let ranges = &self.layout.ranges[slot];
            let crossing = ranges.of(Course::Crossing, pumping);
            let displacement = ranges.of(Course::DisplacementLimited, pumping);
            // The two courses are next to each other along the grid.
            let span = clip(&(crossing.start..displacement.end));
            let (crossing, displacement) = (clip(&crossing), clip(&displacement));
            for j in crossing {
                let end = dt.crossing_end(step, data.volumes[j], data.energies[j]);
                self.bound_end(scratch, slot, (j, j - block.start), end);
            }
            let shifted = match &self.layout.shifts[slot] {
                Some(shift) => within(&shift.starts, &displacement),
                None => displacement.end..displacement.end,
            };
            for j in (displacement.start..shifted.start).chain(shifted.end..displacement.end) {
                let end = dt.displacement_limited_end(step, data.volumes[j]);
                self.bound_end(scratch, slot, (j, j - block.start), end);
            }
            if let (Some(shift), false) = (&self.layout.shifts[slot], shifted.is_empty()) {
                let at = shifted.start - block.start..shifted.end - block.start;
                let in_slot = slot * BLOCK + at.start..slot * BLOCK + at.end;
                self.shifted_bounds(
                    shift,
                    shifted.start,
                    (
                        &mut scratch.lower[in_slot.clone()],
                        &mut scratch.upper[in_slot],
                    ),
                    &mut scratch.best_lower[at],
                );
            }
            scratch.spans[slot] = span.start - block.start..span.end - block.start;
        }
    }

    /// Stores the bounds of `slot` ending at `end` from grid point `j`,
    /// block point `jj`. The value of a step depends on the option only
    /// through its end: a known end (a window end, or the switch point) that
    /// an earlier slot reached from this start has the same value, and the
    /// earlier option wins the tie, so the later one is left out.
    #[inline(always)]
    fn bound_end(&self, scratch: &mut Scratch, slot: usize, (j, jj): (usize, usize), end: StepEnd) {
        let at = slot * BLOCK + jj;
        if let StepEnd::Known {
            volume_m3,
            energy_j,
        } = end
        {
            if scratch.known_end[jj] == (volume_m3, energy_j) {
                (scratch.lower[at], scratch.upper[at]) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
                return;
            }
            scratch.known_end[jj] = (volume_m3, energy_j);
        }
        let step = &self.plan.steps[slot].1;
        let (lower, upper) = self.bounds(step, self.data.energies[j], end);
        (scratch.lower[at], scratch.upper[at]) = (lower, upper);
        scratch.best_lower[jj] = scratch.best_lower[jj].max(lower);
    }

    /// Bounds of a displacement-limited option from the starts
    /// `first..first + n`, all among its shift's starts, into `bounds`
    /// (`n` lower and upper bounds); the lower ones also raise
    /// `best_lower`. The end of start `first + i` is in cell
    /// `first + offset + i`, so every array is read in order.
    fn shifted_bounds(
        &self,
        shift: &Shift,
        first: usize,
        bounds: (&mut [f64], &mut [f64]),
        best_lower: &mut [f64],
    ) {
        if let Some(reward) = self.plan.constant_reward {
            return self.shifted_bounds_constant(shift, first, bounds, best_lower, reward);
        }
        match self.plan.curve {
            RewardCurve::Linear(slope) => {
                self.shifted_bounds_with(shift, first, bounds, best_lower, |start, end| {
                    slope * (end - start)
                })
            }
            curve => self.shifted_bounds_with(shift, first, bounds, best_lower, |start, end| {
                curve.at(start, end)
            }),
        }
    }

    /// [`StageSolver::shifted_bounds`] for a reward that depends on the
    /// start and end energy through `reward`.
    #[inline(always)]
    fn shifted_bounds_with(
        &self,
        shift: &Shift,
        first: usize,
        (lower, upper): (&mut [f64], &mut [f64]),
        best_lower: &mut [f64],
        reward: impl Fn(f64, f64) -> f64,
    ) {
        let n = upper.len();
        let (lower, best_lower) = (&mut lower[..n], &mut best_lower[..n]);
        let data = self.data;
        let cell = (first as i64 + shift.offset) as usize;
        let cells = cell..cell + n;
        let starts = &data.energies[first..first + n];
        let (e0, rise) = (&data.energies[cells.clone()], &data.rise[cells.clone()]);
        let (c1, c2) = (&data.c1[cells.clone()], &data.c2[cells.clone()]);
        let error = &data.shifted_error_j[cells.clone()];
        let (low, high) = (&self.next[cells], &self.next[cell + 1..cell + 1 + n]);
        let w = shift.weight;
        let (a, b) = (shift.first_term, shift.second_term);
        let sensitivity = self.plan.sensitivity;
        let tolerance = data.weight_tolerance;
        let margin = self.value_margin;
        for i in 0..n {
            let energy = e0[i] + w * rise[i] + a * c1[i] - b * c2[i];
            let cost_rise = high[i] - low[i];
            let value = reward(starts[i], energy) + (low[i] + w * cost_rise);
            let slack = sensitivity * error[i] + tolerance * cost_rise.abs() + margin;
            record(
                value,
                slack,
                (&mut lower[i], &mut upper[i]),
                &mut best_lower[i],
            );
        }
    }

    /// [`StageSolver::shifted_bounds`] for a reward that is the same for
    /// every start and end: only the cost-to-go varies.
    fn shifted_bounds_constant(
        &self,
        shift: &Shift,
        first: usize,
        (lower, upper): (&mut [f64], &mut [f64]),
        best_lower: &mut [f64],
        reward: f64,
    ) {
        let n = upper.len();
        let (lower, best_lower) = (&mut lower[..n], &mut best_lower[..n]);
        let cell = (first as i64 + shift.offset) as usize;
        let (low, high) = (
            &self.next[cell..cell + n],
            &self.next[cell + 1..cell + 1 + n],
        );
        let w = shift.weight;
        let tolerance = self.data.weight_tolerance;
        let margin = self.value_margin;
        for i in 0..n {
            let cost_rise = high[i] - low[i];
            let value = reward + (low[i] + w * cost_rise);
            // Over a level cell the value is exact: the model's
            // interpolation gives `low` whatever the weight.
            let slack = if cost_rise == 0.0 {
                0.0
            } else {
                tolerance * cost_rise.abs() + margin
            };
            record(
                value,
                slack,
                (&mut lower[i], &mut upper[i]),
                &mut best_lower[i],
            );
        }
    }

    /// The best of the open clutch and the options at each point of
    /// `block`: the greatest value, the lowest option index among equals,
    /// evaluating exactly only the options whose upper bound reaches the
    /// point's best lower bound.
    fn reduce_block(
        &self,
        block: Range<usize>,
        scratch: &Scratch,
        current: &mut [f64],
        choice: &mut [u8],
    ) {
        let dt = &self.problem.drivetrain;
        let data = self.data;
        for (jj, j) in block.clone().enumerate() {
            current[jj] = self.plan.open_reward + self.next[j];
            choice[jj] = 0;
        }
        // The value of `slot` at `jj` with bounds `(lower, upper)`, from
        // its end when they differ.
        let mut consider =
            |jj: usize, slot: usize, (lower, upper): (f64, f64), end: &dyn Fn() -> StepEnd| {
                let (index, step) = &self.plan.steps[slot];
                let value = if lower == upper {
                    upper
                } else {
                    self.exact(step, data.energies[block.start + jj], end())
                };
                if value > current[jj] || (value == current[jj] && *index < choice[jj]) {
                    (current[jj], choice[jj]) = (value, *index);
                }
            };
        for jj in 0..block.len() {
            if scratch.torque[jj].1 >= scratch.best_lower[jj] {
                let slot = scratch.torque_slot[jj];
                let step = &self.plan.steps[slot].1;
                let start_j = data.energies[block.start + jj];
                consider(jj, slot, scratch.torque[jj], &|| {
                    dt.torque_limited_end(step, start_j)
                });
            }
        }
        for (slot, (_, step)) in self.plan.steps.iter().enumerate() {
            let span = scratch.spans[slot].clone();
            let lower = &scratch.lower[slot * BLOCK..(slot + 1) * BLOCK];
            let upper = &scratch.upper[slot * BLOCK..(slot + 1) * BLOCK];
            let crossing = self.layout.ranges[slot].of(Course::Crossing, step.is_pumping());
            if !reaches(&upper[span.clone()], &scratch.best_lower[span.clone()]) {
                continue;
            }
            for jj in span {
                if upper[jj] < scratch.best_lower[jj] {
                    continue;
                }
                let j = block.start + jj;
                let end = || {
                    if crossing.contains(&j) {
                        dt.crossing_end(step, data.volumes[j], data.energies[j])
                    } else {
                        dt.displacement_limited_end(step, data.volumes[j])
                    }
                };
                consider(jj, slot, (lower[jj], upper[jj]), &end);
            }
        }
    }

    /// Bounds `(lower, upper)` of the value of an option ending at `end`.
    #[inline(always)]
    fn bounds(&self, step: &ExactStep, start_j: f64, end: StepEnd) -> (f64, f64) {
        let grid = &self.data.grid;
        let margin = self.value_margin;
        match end {
            StepEnd::Known { .. } => {
                let value = self.exact(step, start_j, end);
                (value, value)
            }
            StepEnd::Volume(volume) => {
                let (cell, weight) = grid.locate(volume);
                let cost = VolumeGrid::blend(self.next[cell], self.next[cell + 1], weight);
                if let Some(reward) = self.plan.constant_reward {
                    let value = reward + cost;
                    return (value, value);
                }
                let energy = self.data.hermite_at(cell, weight);
                let reward = self.plan.curve.at(start_j, energy);
                let slack = self.plan.sensitivity * self.data.error_j[cell] + margin;
                (reward + cost - slack, reward + cost + slack)
            }
            StepEnd::Energy(energy) => {
                let reward = self.plan.curve.at(start_j, energy);
                let (low, high) = self.data.cost_bounds_at_energy(self.next, energy);
                (reward + low - margin, reward + high + margin)
            }
        }
    }

    /// The value of an option ending at `end`, as the model computes it.
    fn exact(&self, step: &ExactStep, start_j: f64, end: StepEnd) -> f64 {
        if let (StepEnd::Volume(volume), Some(reward)) = (end, self.plan.constant_reward) {
            // The reward does not depend on the end energy.
            return reward + self.data.grid.interpolate(self.next, volume);
        }
        let (volume, energy) = self.problem.drivetrain.finish(end);
        self.plan.reward(self.problem, step, start_j, energy)
            + self.data.grid.interpolate(self.next, volume)
    }
}

/// Stores the bounds `value ± slack` and raises `best_lower` to the lower
/// one (without a branch, so that loops of it vectorise).
#[inline(always)]
fn record(value: f64, slack: f64, (lower, upper): (&mut f64, &mut f64), best_lower: &mut f64) {
    *upper = value + slack;
    *lower = value - slack;
    *best_lower = if *lower > *best_lower {
        *lower
    } else {
        *best_lower
    };
}

/// Whether any of `upper` reaches the `lower` beside it: four running
/// maxima of the differences, which the processor keeps apart.
fn reaches(upper: &[f64], lower: &[f64]) -> bool {
    let mut gaps = [f64::NEG_INFINITY; 4];
    let (upper4, lower4) = (upper.chunks_exact(4), lower.chunks_exact(4));
    let tail = upper4.remainder().iter().zip(lower4.remainder());
    for (u, l) in upper4.zip(lower4) {
        for lane in 0..4 {
            let gap = u[lane] - l[lane];
            gaps[lane] = if gap > gaps[lane] { gap } else { gaps[lane] };
        }
    }
    gaps.iter().any(|&g| g >= 0.0) || tail.into_iter().any(|(u, l)| u >= l)
}

/// The part of `range` inside `outer`, as a range inside `outer` (empty at
/// the nearer end when they do not meet).
fn within(range: &Range<usize>, outer: &Range<usize>) -> Range<usize> {
    let start = range.start.clamp(outer.start, outer.end);
    start..range.end.clamp(start, outer.end)
}
