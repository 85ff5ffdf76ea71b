//! Where each option of a stage runs which course on the grid, found once
//! per stage: it does not depend on the cost-to-go.

use std::ops::Range;

use super::grid_data::GridData;
use super::plan::StagePlan;
use crate::dp::problem::Problem;
use crate::model::drivetrain::{Course, ExactStep};

/// Where each course of one option's step lies on the grid: points
/// `bounds[r]..bounds[r + 1]` run the course of rank `r`
/// ([`Course::rank`]); found by bisection, since the courses come in rank
/// order along ascending volumes.
#[derive(Clone, Copy, Debug)]
pub(super) struct CourseRanges {
    pub(super) bounds: [usize; 5],
}

impl CourseRanges {
    /// The ranges of every step of a stage. The bisections run side by
    /// side: each is a chain of dependent comparisons, and interleaving them
    /// lets the processor overlap the chains.
    pub(super) fn for_steps(
        problem: &Problem,
        data: &GridData,
        steps: &[(u8, ExactStep)],
    ) -> Vec<Self> {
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

    pub(super) fn of(&self, course: Course, pumping: bool) -> Range<usize> {
        let r = course.rank(pumping) as usize;
        self.bounds[r]..self.bounds[r + 1]
    }
}

/// The grid points where some option of a stage is torque-limited
/// throughout, split into runs with the first such option (the one the
/// maximisation keeps among equals, since they all end at the same state).
pub(super) fn torque_runs(plan: &StagePlan, ranges: &[CourseRanges]) -> Vec<TorqueRun> {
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
pub(super) fn merge_range(covered: &mut Vec<Range<usize>>, range: Range<usize>) {
    let first = covered.partition_point(|c| c.end < range.start);
    let last = covered.partition_point(|c| c.start <= range.end);
    let merged = covered[first..last]
        .iter()
        .fold(range, |m, c| m.start.min(c.start)..m.end.max(c.end));
    covered.splice(first..last, [merged]);
}

/// Grid points with the same first torque-limited option (its slot).
pub(in crate::dp) type TorqueRun = (Range<usize>, usize);

/// Everything about a stage's options on the grid that does not depend on
/// the cost-to-go.
pub(in crate::dp) struct StageLayout {
    /// Per engaged option (slot), where each course runs.
    pub(super) ranges: Vec<CourseRanges>,
    /// Per slot, the shift of its displacement-limited ends, where known.
    pub(super) shifts: Vec<Option<Shift>>,
    /// The runs of the shared torque-limited end.
    pub(super) torque_runs: Vec<TorqueRun>,
}

impl StageLayout {
    pub(in crate::dp) fn new(problem: &Problem, data: &GridData, plan: &StagePlan) -> StageLayout {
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
pub(super) struct Shift {
    pub(super) starts: Range<usize>,
    pub(super) offset: i64,
    pub(super) weight: f64,
    /// `w (1 - w)^2` and `w^2 (1 - w)`, the Hermite terms at `weight`.
    pub(super) first_term: f64,
    pub(super) second_term: f64,
}

impl Shift {
    /// The shift of `step` over its displacement-limited starts `range`:
    /// only the starts whose end cell is inside the grid, and none when the
    /// end lies so near a grid point that rounding could move it across.
    pub(super) fn new(data: &GridData, step: &ExactStep, range: Range<usize>) -> Option<Shift> {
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
