//! The Bellman backward recursion.
//!
//! `J_k(V_j) = max_o [ r_k(V_j, o) + J_{k+1}(V'_k(V_j, o)) ]`, with the
//! transition `V'` and the reward `r` from the model's own step function and
//! `J_{k+1}` linearly interpolated on the gas-volume grid.
//!
//! Two evaluators compute the same numbers bit for bit:
//!
//! * [`solve_reference`] calls [`Drivetrain::step_from`] for every stage,
//!   option and grid point: the definition, used by the tests.
//! * [`solve`] runs the same step function in parts and bounds before it
//!   evaluates (see [`super::stage`]); `tests/dp.rs` checks that it gives
//!   what [`solve_reference`] gives.
//!
//! Stages where every option leaves the clutch open collapse to
//! `J_k = r_open + J_{k+1}`. With leakage the step has no closed form and
//! [`solve`] falls back to the reference evaluator. Stages are solved one
//! after the other, each split into blocks of grid points that the threads
//! claim.
//!
//! [`Drivetrain::step_from`]: crate::model::Drivetrain::step_from

use std::ops::Range;
use std::sync::atomic::{AtomicU64, AtomicU8, AtomicUsize, Ordering};
use std::sync::OnceLock;

use super::problem::Problem;
use super::stage::{GridData, Scratch, StageLayout, StagePlan, StageSolver, BLOCK};
use crate::model::control::grid::VolumeGrid;

/// The result of the backward recursion.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub grid: VolumeGrid,
    /// For each stage, the index of its cost-to-go and choices in
    /// `cost_to_go` / `choices`, or `None` for a stage without decision.
    pub decision_index: Vec<Option<usize>>,
    /// `J_k` on the grid at the start of each decision stage `k`, in stage order.
    pub cost_to_go: Vec<Vec<f64>>,
    /// The optimal option per grid point at each decision stage.
    pub choices: Vec<Vec<u8>>,
    /// `J_0`, the optimal value from every grid point at the start.
    pub initial_cost_to_go: Vec<f64>,
}

impl Solution {
    /// The index into `cost_to_go` of the first decision stage after stage `k`.
    pub fn next_decision(&self, k: usize) -> Option<usize> {
        self.decision_index[k + 1..].iter().find_map(|d| *d)
    }

    /// The cost-to-go after stage `k`, up to a constant (the rewards of the
    /// stages without decision in between), which leaves every comparison
    /// between options unchanged.
    pub fn cost_after(&self, k: usize, volume_m3: f64) -> f64 {
        match self.next_decision(k) {
            Some(d) => self.grid.interpolate(&self.cost_to_go[d], volume_m3),
            None => 0.0,
        }
    }

    /// The optimal value from gas volume `volume_m3` at the start.
    pub fn value_from(&self, volume_m3: f64) -> f64 {
        self.grid.interpolate(&self.initial_cost_to_go, volume_m3)
    }
}

/// One stage of the reference evaluator: every option at every point.
fn reference_point(problem: &Problem, k: usize, next: &[f64], j: usize) -> (f64, u8) {
    let stage = &problem.stages[k];
    let inputs = stage.inputs();
    let judge = problem.judge();
    let volume = problem.grid.volume(j);
    let energy = problem.drivetrain.accumulator.energy_at(volume);
    let mut best = (f64::NEG_INFINITY, 0u8);
    for (index, decision) in problem.options.iter().enumerate() {
        let (reward, end) = judge.reward(volume, energy, &inputs, decision, stage.duration_s);
        let value = reward + problem.grid.interpolate(next, end.0);
        if value > best.0 {
            best = (value, index as u8);
        }
    }
    best
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Evaluator {
    Reference,
    Fast,
}

/// Solves by the definition: every option at every grid point through
/// [`crate::model::Drivetrain::step_from`].
pub fn solve_reference(problem: &Problem) -> Solution {
    run(problem, 1, Evaluator::Reference)
}

/// Solves with the fast evaluator on `threads` threads; the result does not
/// depend on the number of threads.
pub fn solve(problem: &Problem, threads: usize) -> Solution {
    let evaluator = if problem.params().leakage_m3_per_s_per_pa == 0.0 {
        Evaluator::Fast
    } else {
        Evaluator::Reference
    };
    run(problem, threads.max(1), evaluator)
}

/// A decision stage, prepared: its plan, for the fast evaluator where its
/// options run on the grid, and the storage of its results.
struct PreparedStage {
    plan: StagePlan,
    layout: Option<StageLayout>,
    results: StageResults,
}

/// A stage, prepared.
enum Prepared {
    /// Every option leaves the clutch open: `J_k = r_open + J_{k+1}`.
    Open {
        reward: f64,
    },
    Decision(Box<PreparedStage>),
}

/// Stages to solve and where their results go.
struct Recursion<'a> {
    problem: &'a Problem,
    evaluator: Evaluator,
    data: GridData,
    /// Per stage, once prepared.
    stages: Vec<OnceLock<Prepared>>,
    /// Stages prepared ahead so far, from the last one down.
    prepared_ahead: AtomicUsize,
}

/// How one stage is solved, given `J_{k+1}`.
enum StageWork<'a> {
    Reference { k: usize, next: &'a [f64] },
    Fast(StageSolver<'a>),
}

impl StageWork<'_> {
    /// Fills `current` and `choice` for the grid points `range`.
    fn solve(
        &self,
        problem: &Problem,
        range: Range<usize>,
        current: &mut [f64],
        choice: &mut [u8],
        scratch: &mut Scratch,
    ) {
        match self {
            StageWork::Reference { k, next } => {
                for (i, j) in range.enumerate() {
                    (current[i], choice[i]) = reference_point(problem, *k, next, j);
                }
            }
            StageWork::Fast(solver) => solver.solve_range(range, current, choice, scratch),
        }
    }
}

impl Recursion<'_> {
    /// Stage `k`, prepared by this call if no thread has done so yet.
    fn stage(&self, k: usize) -> &Prepared {
        self.stages[k].get_or_init(|| self.prepare(k))
    }

    /// Everything about stage `k` that does not depend on the cost-to-go.
    fn prepare(&self, k: usize) -> Prepared {
        let fast = self.evaluator == Evaluator::Fast;
        let plan = StagePlan::new(self.problem, k, fast);
        if !plan.has_decision() {
            return Prepared::Open {
                reward: plan.open_reward(),
            };
        }
        Prepared::Decision(Box::new(PreparedStage {
            layout: fast.then(|| StageLayout::new(self.problem, &self.data, &plan)),
            plan,
            results: StageResults::new(self.problem.grid.points),
        }))
    }

    /// Prepares the next stage no thread has taken up yet, in the order the
    /// recursion needs them; false when every stage has been taken up.
    fn prepare_ahead(&self) -> bool {
        if self.prepared_ahead.load(Ordering::Relaxed) >= self.stages.len() {
            return false;
        }
        let taken = self.prepared_ahead.fetch_add(1, Ordering::Relaxed);
        let Some(k) = self.stages.len().checked_sub(taken + 1) else {
            return false;
        };
        self.stage(k);
        true
    }

    /// The work of decision stage `k` from `next` = `J_{k+1}`.
    fn stage_work<'a>(
        &'a self,
        k: usize,
        stage: &'a PreparedStage,
        next: &'a [f64],
    ) -> StageWork<'a> {
        match &stage.layout {
            None => StageWork::Reference { k, next },
            Some(layout) => StageWork::Fast(StageSolver::new(
                self.problem,
                &self.data,
                &stage.plan,
                layout,
                next,
            )),
        }
    }
}

/// The progress of the recursion over the decision stages, in the order
/// they are solved (the last stage first): their blocks are claimed and
/// finished by whichever worker comes first. The results of each stage go
/// to its own storage, so a worker that runs ahead never overwrites what a
/// slower one still reads.
struct Shared {
    /// Blocks claimed so far, over all stages in order.
    claimed: AtomicUsize,
    /// Blocks finished so far.
    finished: AtomicUsize,
    blocks_per_stage: usize,
    points: usize,
}

impl Shared {
    fn new(points: usize) -> Shared {
        Shared {
            claimed: AtomicUsize::new(0),
            finished: AtomicUsize::new(0),
            blocks_per_stage: points.div_ceil(BLOCK),
            points,
        }
    }

    /// Claims the next unclaimed block of solved-stage `s`, if any.
    fn claim(&self, s: usize) -> Option<Range<usize>> {
        let end = (s + 1) * self.blocks_per_stage;
        let mut claimed = self.claimed.load(Ordering::Acquire);
        loop {
            if claimed >= end {
                return None;
            }
            match self.claimed.compare_exchange_weak(
                claimed,
                claimed + 1,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => {
                    let start = (claimed - s * self.blocks_per_stage) * BLOCK;
                    return Some(start..(start + BLOCK).min(self.points));
                }
                Err(now) => claimed = now,
            }
        }
    }

    fn publish(&self, to: &StageResults, range: Range<usize>, values: &[f64], choices: &[u8]) {
        for (i, j) in range.enumerate() {
            to.values[j].store(values[i].to_bits(), Ordering::Relaxed);
            to.choices[j].store(choices[i], Ordering::Relaxed);
        }
        self.finished.fetch_add(1, Ordering::AcqRel);
    }

    /// Waits until every block of solved-stage `s` is finished, preparing
    /// stages ahead meanwhile; then spins briefly (a block takes
    /// microseconds), then yields.
    fn wait(&self, s: usize, recursion: &Recursion) {
        let target = (s + 1) * self.blocks_per_stage;
        let mut spins = 0u32;
        while self.finished.load(Ordering::Acquire) < target {
            if recursion.prepare_ahead() {
                continue;
            }
            if spins < 1000 {
                spins += 1;
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// The cost-to-go and choices of one decision stage.
struct StageResults {
    values: Vec<AtomicU64>,
    choices: Vec<AtomicU8>,
}

impl StageResults {
    fn new(points: usize) -> Self {
        StageResults {
            values: (0..points).map(|_| AtomicU64::new(0)).collect(),
            choices: (0..points).map(|_| AtomicU8::new(0)).collect(),
        }
    }

    fn load(&self, into: &mut [f64]) {
        for (value, stored) in into.iter_mut().zip(&self.values) {
            *value = f64::from_bits(stored.load(Ordering::Relaxed));
        }
    }
}

/// One worker: every stage in turn, solving the blocks it claims. All
/// workers apply the same operations to their copy of the cost-to-go, so
/// the copies agree bit for bit; returns `J_0`.
fn worker(recursion: &Recursion, shared: &Shared) -> Vec<f64> {
    let problem = recursion.problem;
    let mut next = vec![0.0; problem.grid.points];
    let mut current = [0.0; BLOCK];
    let mut choice = [0u8; BLOCK];
    let mut scratch = Scratch::new(problem.options.len());
    let mut s = 0;
    for k in (0..problem.stages.len()).rev() {
        let stage = match recursion.stage(k) {
            Prepared::Open { reward } => {
                // Exactly, since V' = V on the grid.
                for value in next.iter_mut() {
                    *value += reward;
                }
                continue;
            }
            Prepared::Decision(stage) => stage,
        };
        let work = recursion.stage_work(k, stage, &next);
        while let Some(range) = shared.claim(s) {
            let n = range.len();
            let (values, options) = (&mut current[..n], &mut choice[..n]);
            work.solve(problem, range.clone(), values, options, &mut scratch);
            shared.publish(&stage.results, range, &current[..n], &choice[..n]);
        }
        shared.wait(s, recursion);
        stage.results.load(&mut next);
        s += 1;
    }
    next
}

fn run(problem: &Problem, threads: usize, evaluator: Evaluator) -> Solution {
    let n = problem.grid.points;
    // Stages are prepared as the workers come to them, and ahead of them
    // while they wait for the others at the end of a stage.
    let recursion = Recursion {
        problem,
        evaluator,
        data: GridData::new(problem),
        stages: (0..problem.stages.len()).map(|_| OnceLock::new()).collect(),
        prepared_ahead: AtomicUsize::new(0),
    };
    let shared = Shared::new(n);
    let workers = threads.clamp(1, shared.blocks_per_stage);
    let initial = std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..workers)
            .map(|_| {
                let (recursion, shared) = (&recursion, &shared);
                scope.spawn(move || worker(recursion, shared))
            })
            .collect();
        let initial = worker(&recursion, &shared);
        for helper in helpers {
            helper
                .join()
                .unwrap_or_else(|e| std::panic::resume_unwind(e));
        }
        initial
    });
    assemble(recursion, initial)
}

fn assemble(recursion: Recursion, initial: Vec<f64>) -> Solution {
    let grid = recursion.problem.grid;
    let stages: Vec<Option<PreparedStage>> = recursion
        .stages
        .into_iter()
        .map(|stage| match stage.into_inner() {
            Some(Prepared::Decision(stage)) => Some(*stage),
            _ => None,
        })
        .collect();
    let mut decision_index = vec![None; stages.len()];
    let mut cost_to_go = Vec::new();
    let mut choices = Vec::new();
    for (k, stage) in stages.into_iter().enumerate() {
        let Some(stage) = stage else { continue };
        decision_index[k] = Some(cost_to_go.len());
        let results = stage.results;
        let values = results.values.into_iter();
        cost_to_go.push(values.map(|v| f64::from_bits(v.into_inner())).collect());
        choices.push(
            results
                .choices
                .into_iter()
                .map(AtomicU8::into_inner)
                .collect(),
        );
    }
    Solution {
        grid,
        decision_index,
        cost_to_go,
        choices,
        initial_cost_to_go: initial,
    }
}
