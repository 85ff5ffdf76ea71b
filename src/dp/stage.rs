//! The fast evaluator of one decision stage: `J_k` on a block of grid
//! points from `J_{k+1}`, bit for bit what every option through
//! [`Drivetrain::step_from`] gives, with far fewer gas-law evaluations.
//!
//! It runs the three parts of the model's step function
//! ([`Drivetrain::exact_step`], [`Drivetrain::step_end`],
//! [`Drivetrain::finish`]) and shares and defers work:
//!
//! * The per-option part is computed once per stage, and where each option
//!   runs which course (torque-limited, crossing the switch pressure,
//!   displacement-limited) once per stage by bisection.
//! * All torque-limited options end at the same state, so only the first
//!   one (the one the maximisation keeps among equals) is evaluated.
//! * Every other option is first bounded: the costly half of the gas law
//!   (`energy_at` after a displacement-limited phase, `volume_for_energy`
//!   after a torque-limited one) is replaced by the cubic Hermite
//!   interpolant of the stored energy between grid points, exact in value
//!   and slope (`dE/dV = -p`) at both, within `h^4/384 * max |d4E/dV4|`
//!   (about 1e-6 J on the default grid) inside. A displacement-limited step
//!   moves the gas volume by the same amount from every start, so its end
//!   lies at the same place in the cell a fixed number of cells away: its
//!   bounds over a block are one loop over contiguous arrays.
//!   An end given by its stored energy is bounded by the chord of the
//!   cell it lies in and the chord lowered by the cell's sag.
//! * Only the options whose upper bound reaches the best lower bound at a
//!   point are finished exactly, so the maximum and the first maximising
//!   option are those of the full evaluation. Values the bounds already
//!   give exactly (ends at a known state, a constant reward over a level
//!   cell) are not evaluated again, and a known end an earlier option
//!   reached from the same start is not evaluated at all: same value, later
//!   index.
//!
//! [`Drivetrain::step_from`]: crate::model::Drivetrain::step_from
//! [`Drivetrain::exact_step`]: crate::model::Drivetrain::exact_step
//! [`Drivetrain::step_end`]: crate::model::Drivetrain::step_end
//! [`Drivetrain::finish`]: crate::model::Drivetrain::finish

use std::ops::Range;

use super::problem::Problem;
use crate::model::control::grid::VolumeGrid;
use crate::model::drivetrain::{Course, ExactStep, StepEnd};
use crate::model::objective::Objective;
use crate::model::Inputs;

/// One stage's inputs and rewards.
pub(super) struct StagePlan {
    inputs: Inputs,
    duration_s: f64,
    regen_limit_j: f64,
    open_reward: f64,
    /// The options that engage, with their option index.
    steps: Vec<(u8, ExactStep)>,
    /// Bound of the reward's sensitivity to the end energy.
    sensitivity: f64,
    /// The reward as a closed-form function of the end energy, for bounds.
    curve: RewardCurve,
    /// The reward of every engaged option, when it depends on neither the
    /// start nor the end energy (sensitivity 0).
    constant_reward: Option<f64>,
}

impl StagePlan {
    pub(super) fn new(problem: &Problem, k: usize, precompute_switch: bool) -> StagePlan {
        let stage = &problem.stages[k];
        let inputs = stage.inputs();
        let dt = &problem.drivetrain;
        let regen_limit_j =
            problem
                .ev
                .regen_limit_j(&inputs, stage.duration_s, dt.params.tire_radius_m);
        let open = dt.step_energies(&inputs, stage.duration_s, None, 0.0, 0.0);
        let steps: Vec<(u8, ExactStep)> = problem
            .options
            .iter()
            .enumerate()
            .filter_map(|(index, decision)| {
                let step = dt.exact_step(&inputs, decision, stage.duration_s).ok()?;
                let step = if precompute_switch {
                    step.with_switch(dt)
                } else {
                    step
                };
                Some((index as u8, step))
            })
            .collect();
        let pumping = steps.first().is_some_and(|(_, s)| s.is_pumping());
        let curve = RewardCurve::new(problem, &inputs, stage.duration_s, pumping, regen_limit_j);
        let sensitivity = problem.objective.end_energy_sensitivity(
            pumping,
            dt.params.pump_efficiency,
            &problem.ev,
        );
        let constant_reward = (sensitivity == 0.0).then(|| {
            steps.first().map_or(0.0, |(_, step)| {
                let delta = dt.step_energies(&inputs, stage.duration_s, Some(step), 0.0, 0.0);
                problem.objective.reward(&delta, &problem.ev, regen_limit_j)
            })
        });
        StagePlan {
            curve,
            constant_reward,
            inputs,
            duration_s: stage.duration_s,
            regen_limit_j,
            open_reward: problem.objective.reward(&open, &problem.ev, regen_limit_j),
            sensitivity,
            steps,
        }
    }

    /// The reward of the open clutch.
    pub(super) fn open_reward(&self) -> f64 {
        self.open_reward
    }

    /// Whether any option engages: otherwise the stage has no decision.
    pub(super) fn has_decision(&self) -> bool {
        !self.steps.is_empty()
    }

    fn reward(&self, problem: &Problem, step: &ExactStep, start_j: f64, end_j: f64) -> f64 {
        let delta = problem.drivetrain.step_energies(
            &self.inputs,
            self.duration_s,
            Some(step),
            start_j,
            end_j,
        );
        problem
            .objective
            .reward(&delta, &problem.ev, self.regen_limit_j)
    }
}

/// The reward of a step as a function of its start and end stored energy,
/// in closed form: the same arithmetic as [`Objective::reward`] of
/// [`crate::model::Drivetrain::step_energies`] for one stage and direction,
/// without the bookkeeping of every energy flow. Used for bounds only, with
/// a margin for rounding; exact values always come from the model.
#[derive(Clone, Copy, Debug)]
enum RewardCurve {
    /// `slope * (end - start)`.
    Linear(f64),
    /// Battery objective while pumping: the motor regenerates what the
    /// PHHS leaves of the braking, up to its limit.
    BatteryPumping {
        demanded_j: f64,
        pump_efficiency: f64,
        motor_efficiency: f64,
        regen_limit_j: f64,
    },
    /// Battery objective while motoring: the motor supplies what the PHHS
    /// leaves of the traction.
    BatteryMotoring {
        demanded_j: f64,
        pump_efficiency: f64,
        motor_efficiency: f64,
    },
}

impl RewardCurve {
    fn new(
        problem: &Problem,
        inputs: &Inputs,
        duration_s: f64,
        pumping: bool,
        regen_limit_j: f64,
    ) -> Self {
        let params = problem.params();
        let eta = params.pump_efficiency;
        let demanded_j =
            (inputs.torque_demand_nm * inputs.speed_mps / params.tire_radius_m).abs() * duration_s;
        let motor_efficiency = problem.ev.motor_efficiency;
        match (problem.objective, pumping) {
            (Objective::Recovered, true) => RewardCurve::Linear(1.0),
            (Objective::Recovered, false) | (Objective::Reused, true) => RewardCurve::Linear(0.0),
            (Objective::Reused, false) => RewardCurve::Linear(-eta),
            (Objective::Battery, true) => RewardCurve::BatteryPumping {
                demanded_j,
                pump_efficiency: eta,
                motor_efficiency,
                regen_limit_j,
            },
            (Objective::Battery, false) => RewardCurve::BatteryMotoring {
                demanded_j,
                pump_efficiency: eta,
                motor_efficiency,
            },
        }
    }

    fn at(&self, start_j: f64, end_j: f64) -> f64 {
        match *self {
            RewardCurve::Linear(slope) => slope * (end_j - start_j),
            RewardCurve::BatteryPumping {
                demanded_j,
                pump_efficiency,
                motor_efficiency,
                regen_limit_j,
            } => {
                let friction = (demanded_j - (end_j - start_j) / pump_efficiency).max(0.0);
                motor_efficiency * friction.min(regen_limit_j)
            }
            RewardCurve::BatteryMotoring {
                demanded_j,
                pump_efficiency,
                motor_efficiency,
            } => -(demanded_j - (start_j - end_j) * pump_efficiency).max(0.0) / motor_efficiency,
        }
    }
}

/// Grid data shared by all stages: volumes, energies, and the cubic
/// Hermite interpolant of the energy between grid points with its error
/// bound, one array per coefficient so that loops over cells vectorise.
pub(super) struct GridData {
    grid: VolumeGrid,
    volumes: Vec<f64>,
    energies: Vec<f64>,
    /// Per cell `a`: `H(w) = E_a + w rise + w (1 - w) ((1 - w) c1 - w c2)`,
    /// with `rise = E_{a+1} - E_a` and `c = h dE/dV - rise` at either end.
    rise: Vec<f64>,
    c1: Vec<f64>,
    c2: Vec<f64>,
    /// Per cell, a bound of `|energy_at - H|` inside it, with rounding slack.
    error_j: Vec<f64>,
    /// Per cell, `error_j` plus the most `H` changes when its weight is off
    /// by up to `weight_tolerance`.
    shifted_error_j: Vec<f64>,
    /// A bound of how far the weight `locate` finds for an end volume can
    /// be from the weight of the exact shift between grid points: the
    /// rounding of the volumes, in grid steps.
    weight_tolerance: f64,
    /// Per cell, `1 / rise`, and the weight by which the cell's sag (an
    /// upper bound of `chord - energy_at` inside it, `h^2/8 * max E''`, the
    /// energy being convex in the volume) moves the chord's inverse.
    inverse_rise: Vec<f64>,
    sag_weight: Vec<f64>,
    /// Per energy bucket, a cell whose upper energy is at least the bucket's top.
    bucket_cell: Vec<u32>,
    buckets_per_joule: f64,
    capacity_j: f64,
}

impl GridData {
    pub(super) fn new(problem: &Problem) -> GridData {
        let grid = problem.grid;
        let acc = &problem.drivetrain.accumulator;
        let volumes: Vec<f64> = (0..grid.points).map(|j| grid.volume(j)).collect();
        let energies: Vec<f64> = volumes.iter().map(|&v| acc.energy_at(v)).collect();
        let pressures: Vec<f64> = volumes.iter().map(|&v| acc.pressure_at(v)).collect();
        let h = grid.step_m3();
        let n = acc.exponent;
        let capacity_j = acc.capacity_j;
        let rounding_j = 1e-12 * capacity_j;
        let cells = grid.points - 1;
        // A few roundings of volumes up to the empty one and of positions up
        // to the grid's size, in grid steps, with a wide factor.
        let weight_tolerance =
            64.0 * f64::EPSILON * (grid.empty_volume_m3 / h.abs() + grid.points as f64 + 1.0);
        let mut data = GridData {
            grid,
            rise: Vec::with_capacity(cells),
            c1: Vec::with_capacity(cells),
            c2: Vec::with_capacity(cells),
            error_j: Vec::with_capacity(cells),
            shifted_error_j: Vec::with_capacity(cells),
            weight_tolerance,
            inverse_rise: Vec::with_capacity(cells),
            sag_weight: Vec::with_capacity(cells),
            bucket_cell: Vec::new(),
            buckets_per_joule: 0.0,
            capacity_j,
            volumes,
            energies,
        };
        for a in 0..cells {
            let rise = data.energies[a + 1] - data.energies[a];
            let c1 = -h * pressures[a] - rise;
            let c2 = -h * pressures[a + 1] - rise;
            // The fourth derivative n (n+1) (n+2) p / V^3 is largest at the
            // cell's smaller volume.
            let v = data.volumes[a];
            let fourth = n * (n + 1.0) * (n + 2.0) * pressures[a] / (v * v * v);
            let error = h.powi(4) / 384.0 * fourth * (1.0 + 1e-6) + rounding_j;
            // |H'(w)| <= |rise| + |c1| + |c2| + |c1 + c2| / 4 on [0, 1].
            let steepest = rise.abs() + 1.25 * (c1.abs() + c2.abs());
            data.rise.push(rise);
            data.c1.push(c1);
            data.c2.push(c2);
            data.error_j.push(error);
            data.shifted_error_j
                .push(error + weight_tolerance * steepest * (1.0 + 1e-6));
            // E'' = n p / V, largest at the cell's smaller volume.
            let sag_j = h * h / 8.0 * n * pressures[a] / v * (1.0 + 1e-6) + rounding_j;
            data.inverse_rise.push(1.0 / rise);
            data.sag_weight.push(sag_j / rise.abs());
        }
        data.index_energy_buckets();
        data
    }

    /// Fills the buckets [`GridData::cell_of_energy`] starts from.
    fn index_energy_buckets(&mut self) {
        let cells = self.grid.points - 1;
        let buckets = 4 * self.grid.points;
        self.buckets_per_joule = buckets as f64 / self.capacity_j;
        let mut cell = 0usize;
        self.bucket_cell = (0..=buckets)
            .map(|b| {
                let top = self.capacity_j - b as f64 / self.buckets_per_joule;
                while cell + 1 < cells && self.energies[cell + 1] >= top {
                    cell += 1;
                }
                cell as u32
            })
            .collect();
    }

    /// The Hermite estimate of the energy at weight `w` in `cell`.
    fn hermite_at(&self, cell: usize, w: f64) -> f64 {
        let (c1, c2) = (self.c1[cell], self.c2[cell]);
        self.energies[cell] + w * self.rise[cell] + w * (1.0 - w) * ((1.0 - w) * c1 - w * c2)
    }

    /// The cell `a` with `E[a] >= energy >= E[a+1]`.
    fn cell_of_energy(&self, energy: f64) -> usize {
        let last_cell = self.grid.points - 2;
        let bucket = ((self.capacity_j - energy) * self.buckets_per_joule) as i64;
        let bucket = bucket.clamp(0, self.bucket_cell.len() as i64 - 1) as usize;
        let mut cell = self.bucket_cell[bucket] as usize;
        while cell > 0 && self.energies[cell] < energy {
            cell -= 1;
        }
        while cell < last_cell && self.energies[cell + 1] > energy {
            cell += 1;
        }
        cell
    }

    /// Bounds of `cost` (one value per grid point, interpolated linearly) at
    /// the gas volume that holds `energy`. The energy is convex in the
    /// volume, so inside its cell that volume lies between where the chord
    /// and where the chord lowered by the cell's sag reach `energy`.
    fn cost_bounds_at_energy(&self, cost: &[f64], energy: f64) -> (f64, f64) {
        let cell = self.cell_of_energy(energy);
        let chord_w = ((energy - self.energies[cell]) * self.inverse_rise[cell]).clamp(0.0, 1.0);
        let low_w = (chord_w - self.sag_weight[cell]).max(0.0);
        let (low, high) = (cost[cell], cost[cell + 1]);
        let a = VolumeGrid::blend(low, high, low_w);
        let b = VolumeGrid::blend(low, high, chord_w);
        // The volumes the model computes are within rounding of the true one.
        let slack = 1e-9 * (high - low).abs();
        (a.min(b) - slack, a.max(b) + slack)
    }
}

/// Grid points per block of the range-based evaluation.
pub(super) const BLOCK: usize = 128;

/// Where each course of one option's step lies on the grid: points
/// `bounds[r]..bounds[r + 1]` run the course of rank `r`
/// ([`Course::rank`]); found by bisection, since the courses come in rank
/// order along ascending volumes.
#[derive(Clone, Copy, Debug)]
struct CourseRanges {
    bounds: [usize; 5],
}

impl CourseRanges {
    /// The ranges of every step of a stage. The bisections run side by
    /// side: each is a chain of dependent comparisons, and interleaving them
    /// lets the processor overlap the chains.
    fn for_steps(problem: &Problem, data: &GridData, steps: &[(u8, ExactStep)]) -> Vec<Self> {
        let n = data.grid.points;
        let rank = |step: &ExactStep, j: usize| {
            problem
                .drivetrain
                .course(step, data.volumes[j], data.energies[j])
                .rank(step.is_pumping())
        };
        let mut all = vec![
            CourseRanges {
                bounds: [0, 0, 0, 0, n]
            };
            steps.len()
        ];
        for r in 1..4 {
            let mut searches: Vec<(usize, usize)> =
                all.iter().map(|c| (c.bounds[r - 1], n)).collect();
            while searches.iter().any(|(lo, hi)| lo < hi) {
                for ((lo, hi), (_, step)) in searches.iter_mut().zip(steps) {
                    if *lo < *hi {
                        let mid = *lo + (*hi - *lo) / 2;
                        if usize::from(rank(step, mid)) >= r {
                            *hi = mid;
                        } else {
                            *lo = mid + 1;
                        }
                    }
                }
            }
            for (c, (lo, _)) in all.iter_mut().zip(&searches) {
                c.bounds[r] = *lo;
            }
        }
        all
    }

    fn of(&self, course: Course, pumping: bool) -> Range<usize> {
        let r = course.rank(pumping) as usize;
        self.bounds[r]..self.bounds[r + 1]
    }
}

/// The grid points where some option of a stage is torque-limited
/// throughout, split into runs with the first such option (the one the
/// maximisation keeps among equals, since they all end at the same state).
fn torque_runs(plan: &StagePlan, ranges: &[CourseRanges]) -> Vec<TorqueRun> {
    let mut runs: Vec<TorqueRun> = Vec::new();
    // What earlier options cover: disjoint ranges in ascending order.
    let mut covered: Vec<Range<usize>> = Vec::new();
    for (slot, ((_, step), r)) in plan.steps.iter().zip(ranges).enumerate() {
        let range = r.of(Course::TorqueLimited, step.is_pumping());
        if range.is_empty() {
            continue;
        }
        // Paint the gaps of `covered` inside `range`.
        let mut from = range.start;
        for c in &covered {
            if c.start >= range.end {
                break;
            }
            if c.start > from {
                runs.push((from..c.start, slot));
            }
            from = from.max(c.end);
        }
        if from < range.end {
            runs.push((from..range.end, slot));
        }
        merge_range(&mut covered, range);
    }
    runs.sort_by_key(|(run, _)| run.start);
    runs
}

/// Adds `range` to the disjoint ascending ranges `covered`, merging where
/// they meet.
fn merge_range(covered: &mut Vec<Range<usize>>, range: Range<usize>) {
    let first = covered.partition_point(|c| c.end < range.start);
    let last = covered.partition_point(|c| c.start <= range.end);
    let merged = covered[first..last]
        .iter()
        .fold(range, |m, c| m.start.min(c.start)..m.end.max(c.end));
    covered.splice(first..last, [merged]);
}

/// Grid points with the same first torque-limited option (its slot).
pub(super) type TorqueRun = (Range<usize>, usize);

/// Everything about a stage's options on the grid that does not depend on
/// the cost-to-go.
pub(super) struct StageLayout {
    /// Per engaged option (slot), where each course runs.
    ranges: Vec<CourseRanges>,
    /// Per slot, the shift of its displacement-limited ends, where known.
    shifts: Vec<Option<Shift>>,
    /// The runs of the shared torque-limited end.
    torque_runs: Vec<TorqueRun>,
}

impl StageLayout {
    pub(super) fn new(problem: &Problem, data: &GridData, plan: &StagePlan) -> StageLayout {
        let ranges = CourseRanges::for_steps(problem, data, &plan.steps);
        let shifts = plan
            .steps
            .iter()
            .zip(&ranges)
            .map(|((_, step), r)| {
                Shift::new(
                    data,
                    step,
                    r.of(Course::DisplacementLimited, step.is_pumping()),
                )
            })
            .collect();
        let torque_runs = torque_runs(plan, &ranges);
        StageLayout {
            ranges,
            shifts,
            torque_runs,
        }
    }
}

/// A displacement-limited option whose end from every start `j` of
/// `starts` lies in cell `j + offset` at weight `weight` of the cell, up to
/// the grid's weight tolerance: its steps move the gas volume by the same
/// amount from every start, and grid points are evenly spaced.
#[derive(Clone, Debug)]
struct Shift {
    starts: Range<usize>,
    offset: i64,
    weight: f64,
    /// `w (1 - w)^2` and `w^2 (1 - w)`, the Hermite terms at `weight`.
    first_term: f64,
    second_term: f64,
}

impl Shift {
    /// The shift of `step` over its displacement-limited starts `range`:
    /// only the starts whose end cell is inside the grid, and none when the
    /// end lies so near a grid point that rounding could move it across.
    fn new(data: &GridData, step: &ExactStep, range: Range<usize>) -> Option<Shift> {
        let travel = if step.is_pumping() {
            -step.travel_m3()
        } else {
            step.travel_m3()
        };
        let position = travel / data.grid.step_m3();
        let offset = position.floor();
        let weight = position - offset;
        let tolerance = 4.0 * data.weight_tolerance;
        if !(tolerance..=1.0 - tolerance).contains(&weight) {
            return None;
        }
        let offset = offset as i64;
        // The end cell `j + offset` runs from 0 to the last cell.
        let last_start = data.grid.points as i64 - 1 - offset;
        let first = (range.start as i64).max(-offset);
        let end = (range.end as i64).min(last_start);
        (first < end).then_some(Shift {
            starts: first as usize..end as usize,
            offset,
            weight,
            first_term: weight * (1.0 - weight) * (1.0 - weight),
            second_term: weight * weight * (1.0 - weight),
        })
    }
}

/// Scratch for one block of grid points. Bounds come in pairs
/// `(lower, upper)`, equal when the value is known exactly.
pub(super) struct Scratch {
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
    pub(super) fn new(slots: usize) -> Self {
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
pub(super) struct StageSolver<'a> {
    problem: &'a Problem,
    data: &'a GridData,
    plan: &'a StagePlan,
    layout: &'a StageLayout,
    next: &'a [f64],
    /// Rounding allowance of a value computed from the bounds.
    value_margin: f64,
}

impl<'a> StageSolver<'a> {
    pub(super) fn new(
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
    pub(super) fn solve_range(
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
