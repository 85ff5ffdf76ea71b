//! The tables baked into the FMU, computed from DP solves with the default
//! parameters: the schedule of each baked cycle, the cycle-independent
//! policy, and the predictions an FMU driven by each cycle must reproduce.
//!
//! Everything here is deterministic bit for bit (the solver does not depend
//! on the number of threads), so a test can regenerate the tables and fail
//! when the committed files differ.

use std::path::Path;

use super::backward::{solve, Solution};
use super::forward::{dp_forward, fixed, paper_fixed_decision, policy_run, schedule_run, Totals};
use super::problem::{Problem, DEFAULT_GRID_POINTS};
use crate::model::control::policy::Policy;
use crate::model::control::schedule::Schedule;
use crate::model::cycles::SpeedTrace;
use crate::model::objective::Objective;
use crate::model::tables::format::{CostBlock, PolicyTable, ScheduleTable, TableHeader, TableKind};
use crate::model::tables::{schedule_file_name, POLICY_FILE_NAME};
use crate::model::{Cycle, Params};
use crate::variables::names::dp_table_parameters;

/// Where the baked tables live, relative to the workspace root.
pub const TABLE_DIR: &str = "data/tables";
/// The predictions of the baked tables, next to them.
pub const PREDICTIONS_FILE_NAME: &str = "predictions.json";
/// Stage length of the baked tables.
pub const BAKED_STAGE_S: f64 = 1.0;
/// The objective of the baked tables (the default of
/// docs/model.md, "Dynamic programming").
pub const BAKED_OBJECTIVE: Objective = Objective::Reused;
/// The training cycles of the policy are driven at these fractions of their
/// speed too, so that the policy has seen a wider range of driving.
pub const POLICY_SPEED_SCALES: [f64; 3] = [0.8, 1.0, 1.25];
/// Width of the policy's speed bins, and the speed above which they merge.
pub const POLICY_SPEED_BIN_MPS: f64 = 2.0;
pub const POLICY_TOP_SPEED_MPS: f64 = 22.0;

/// The header of a table computed for `problem`.
pub fn header_for(problem: &Problem, kind: TableKind, cycle: &str) -> TableHeader {
    TableHeader {
        kind,
        cycle: cycle.to_string(),
        objective: problem.objective,
        stage_s: problem.stages[0].duration_s,
        grid_points: problem.grid.points as u32,
        full_volume_m3: problem.grid.full_volume_m3,
        empty_volume_m3: problem.grid.empty_volume_m3,
        parameters: dp_table_parameters(problem.params()),
        options: problem.options.clone(),
        ev: problem.ev,
    }
}

/// The schedule table of a solved problem.
pub fn schedule_table(problem: &Problem, solution: &Solution) -> ScheduleTable {
    let blocks = solution
        .decision_index
        .iter()
        .enumerate()
        .filter_map(|(k, d)| d.map(|d| CostBlock::quantise(k as u32, &solution.cost_to_go[d])))
        .collect();
    ScheduleTable {
        header: header_for(problem, TableKind::Schedule, &problem.cycle_name),
        boundary_speed_mps: problem
            .boundary_speed_mps
            .iter()
            .map(|&v| v as f32)
            .collect(),
        stage_torque_nm: problem
            .stages
            .iter()
            .map(|s| s.torque_demand_nm as f32)
            .collect(),
        blocks,
    }
}

/// `trace` with every speed scaled by `scale`.
pub fn scaled_trace(trace: &SpeedTrace, scale: f64) -> SpeedTrace {
    SpeedTrace {
        name: format!("{}x{scale}", trace.name),
        sample_interval_s: trace.sample_interval_s,
        speed_mps: trace.speed_mps.iter().map(|v| v * scale).collect(),
    }
}

/// The upper edges of the policy's speed bins.
pub fn policy_speed_edges() -> Vec<f64> {
    let bins = (POLICY_TOP_SPEED_MPS / POLICY_SPEED_BIN_MPS).round() as usize;
    (1..=bins)
        .map(|b| b as f64 * POLICY_SPEED_BIN_MPS)
        .collect()
}

/// Learns the policy from solved training problems: per speed bin, the
/// cost-to-go after every decision stage driven in that bin, relative to
/// the empty accumulator, averaged. A bin no training stage falls in takes
/// the average over all stages.
pub fn train_policy(name: &str, solved: &[(&Problem, &Solution)]) -> PolicyTable {
    let (first, _) = solved[0];
    let points = first.grid.points;
    let edges = policy_speed_edges();
    let bin_of = |u: f64| edges.iter().position(|&e| u < e).unwrap_or(edges.len());
    let mut sums = vec![vec![0.0; points]; edges.len() + 1];
    let mut counts = vec![0usize; edges.len() + 1];
    let mut overall = vec![0.0; points];
    let mut overall_count = 0usize;
    for (problem, solution) in solved {
        for (k, stage) in problem.stages.iter().enumerate() {
            if solution.decision_index[k].is_none() {
                continue;
            }
            let Some(d) = solution.next_decision(k) else {
                continue;
            };
            let cost = &solution.cost_to_go[d];
            let empty = cost[points - 1];
            let bin = bin_of(stage.speed_mps);
            for (i, &c) in cost.iter().enumerate() {
                sums[bin][i] += c - empty;
                overall[i] += c - empty;
            }
            counts[bin] += 1;
            overall_count += 1;
        }
    }
    let value_j = sums
        .iter()
        .zip(&counts)
        .map(|(sum, &count)| {
            let (source, n) = if count > 0 {
                (sum, count)
            } else {
                (&overall, overall_count.max(1))
            };
            source.iter().map(|s| s / n as f64).collect()
        })
        .collect();
    PolicyTable {
        header: header_for(first, TableKind::Policy, name),
        speed_edges_mps: edges,
        value_j,
    }
}

/// The problems the policy is trained on for `cycles`: each at the scales
/// of [`POLICY_SPEED_SCALES`].
pub fn policy_problems(params: &Params, cycles: &[SpeedTrace]) -> Result<Vec<Problem>, String> {
    let mut problems = Vec::new();
    for trace in cycles {
        for scale in POLICY_SPEED_SCALES {
            problems.push(Problem::for_cycle(
                params,
                &scaled_trace(trace, scale),
                BAKED_STAGE_S,
                DEFAULT_GRID_POINTS,
                BAKED_OBJECTIVE,
            )?);
        }
    }
    Ok(problems)
}

/// Trains a policy on `cycles` (with their scaled variants).
pub fn policy_for(
    params: &Params,
    cycles: &[SpeedTrace],
    threads: usize,
) -> Result<PolicyTable, String> {
    let problems = policy_problems(params, cycles)?;
    let solutions: Vec<Solution> = problems.iter().map(|p| solve(p, threads)).collect();
    let solved: Vec<(&Problem, &Solution)> = problems.iter().zip(&solutions).collect();
    let name = cycles
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join("+");
    Ok(train_policy(&name, &solved))
}

/// One baked cycle.
pub struct BakedCycle {
    pub cycle: Cycle,
    pub problem: Problem,
    pub solution: Solution,
    pub table: ScheduleTable,
}

/// Everything `cargo xtask dp --bake` writes.
pub struct Baked {
    pub cycles: Vec<BakedCycle>,
    pub policy: PolicyTable,
    /// `(file name, bytes)` for `data/tables/`.
    pub files: Vec<(String, Vec<u8>)>,
}

/// Solves the baked cycles with `params` and learns the policy from both.
pub fn bake(params: &Params, threads: usize) -> Result<Baked, String> {
    bake_with(params, |problem| solve(problem, threads))
}

/// [`bake`] with the solves done by `solver` (which must return what
/// [`solve`] returns, for instance from an earlier solve of the problem).
pub fn bake_with(
    params: &Params,
    mut solver: impl FnMut(&Problem) -> Solution,
) -> Result<Baked, String> {
    let mut cycles = Vec::new();
    for cycle in Cycle::ALL {
        let problem = Problem::for_cycle(
            params,
            &SpeedTrace::builtin(cycle),
            BAKED_STAGE_S,
            DEFAULT_GRID_POINTS,
            BAKED_OBJECTIVE,
        )?;
        let solution = solver(&problem);
        let table = schedule_table(&problem, &solution);
        cycles.push(BakedCycle {
            cycle,
            problem,
            solution,
            table,
        });
    }
    let traces: Vec<SpeedTrace> = Cycle::ALL.iter().map(|&c| SpeedTrace::builtin(c)).collect();
    let problems = policy_problems(params, &traces)?;
    // The unscaled training problems are the baked cycles: reuse their solves.
    let solutions: Vec<Solution> = problems
        .iter()
        .map(|p| {
            cycles
                .iter()
                .find(|c| c.problem.stages == p.stages)
                .map(|c| c.solution.clone())
                .unwrap_or_else(|| solver(p))
        })
        .collect();
    let solved: Vec<(&Problem, &Solution)> = problems.iter().zip(&solutions).collect();
    let name = traces
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join("+");
    let policy = train_policy(&name, &solved);
    let mut files: Vec<(String, Vec<u8>)> = cycles
        .iter()
        .map(|c| (schedule_file_name(c.cycle), c.table.encode()))
        .collect();
    files.push((POLICY_FILE_NAME.to_string(), policy.encode()));
    let mut baked = Baked {
        cycles,
        policy,
        files,
    };
    let predictions = predictions_json(&baked)?;
    baked
        .files
        .push((PREDICTIONS_FILE_NAME.to_string(), predictions.into_bytes()));
    Ok(baked)
}

/// The names of the files in `dir` that differ from `baked` (or are missing).
pub fn stale_files(dir: &Path, baked: &Baked) -> Vec<String> {
    baked
        .files
        .iter()
        .filter(|(name, bytes)| std::fs::read(dir.join(name)).ok().as_ref() != Some(bytes))
        .map(|(name, _)| name.clone())
        .collect()
}

/// Writes `baked` into `dir`.
pub fn write_files(dir: &Path, baked: &Baked) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    for (name, bytes) in &baked.files {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

/// The totals as a JSON object.
pub fn totals_json(t: &Totals) -> String {
    let e = &t.energy;
    let fields = [
        ("braking_j", e.braking_j),
        ("recovered_j", e.recovered_j),
        ("reused_j", e.reused_j),
        ("friction_j", e.friction_j),
        ("traction_j", e.traction_j),
        ("motor_j", e.motor_j),
        ("losses_j", e.losses_j),
        ("discharged_j", e.discharged_j),
        ("stored_at_end_j", t.stored_at_end_j),
        ("battery_j", t.battery_j),
        ("ev_only_battery_j", t.ev_only_battery_j),
        ("recovery_efficiency", t.recovery_efficiency()),
        ("reuse_efficiency", t.reuse_efficiency()),
        ("battery_saving", t.battery_saving()),
    ];
    let body: Vec<String> = fields
        .iter()
        .map(|(name, value)| format!("\"{name}\": {value:?}"))
        .collect();
    format!("{{{}}}", body.join(", "))
}

fn list_json(values: impl Iterator<Item = f64>) -> String {
    let items: Vec<String> = values.map(|v| format!("{v:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// What the FMU must reproduce on each baked cycle, with the cycle's inputs:
/// the schedule run as the FMU runs it (closed loop, baked cost-to-go), next
/// to the optimiser's own forward pass, the paper's fixed rule and the
/// policy.
pub fn predictions_json(baked: &Baked) -> Result<String, String> {
    let policy = Policy::new(baked.policy.clone())?;
    let mut entries = Vec::new();
    for c in &baked.cycles {
        let schedule = Schedule::new(c.table.clone())?;
        let p = &c.problem;
        let scheduled = schedule_run(p, &schedule, BAKED_STAGE_S);
        let optimum = dp_forward(p, &c.solution);
        let baseline = fixed(p, paper_fixed_decision(c.cycle));
        let policed = policy_run(p, &policy);
        entries.push(format!(
            "  \"{}\": {{\n    \"objective\": \"{}\",\n    \"stage_s\": {:?},\n    \"grid_points\": {},\n    \
             \"value_from_empty_j\": {:?},\n    \"schedule\": {},\n    \"optimum\": {},\n    \
             \"fixed\": {},\n    \"policy\": {},\n    \"speed_mps\": {},\n    \"torque_demand_nm\": {}\n  }}",
            c.cycle.name(),
            p.objective.name(),
            BAKED_STAGE_S,
            p.grid.points,
            c.solution.value_from(p.grid.empty_volume_m3),
            totals_json(&scheduled.totals),
            totals_json(&optimum.totals),
            totals_json(&baseline.totals),
            totals_json(&policed.totals),
            list_json(p.stages.iter().map(|s| s.speed_mps)),
            list_json(p.stages.iter().map(|s| s.torque_demand_nm)),
        ));
    }
    Ok(format!("{{\n{}\n}}\n", entries.join(",\n")))
}
