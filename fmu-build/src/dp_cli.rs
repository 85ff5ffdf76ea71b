//! `cargo xtask dp`: the optimiser from the command line.
//!
//! ```text
//! cargo xtask dp --cycle FILE [--objective recovered|reused|battery] [--grid N] [--dt S]
//!                [--threads N] [--json OUT] [--csv OUT]
//! cargo xtask dp --bake        rewrite data/tables/ from the default parameters
//! cargo xtask dp --check       fail if data/tables/ is not what --bake writes
//! cargo xtask dp --compare     fixed rule against DP on the baked cycles
//! ```
//!
//! `FILE` is a `time_s,speed_mps` CSV such as `data/cycles/udds.csv`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use phhs::dp::bake::{self, TABLE_DIR};
use phhs::dp::forward::{constant_option, dp_forward, fixed, paper_fixed_decision, policy_run};
use phhs::dp::{solve, Problem, Run, StageRecord, Totals, DEFAULT_GRID_POINTS};
use phhs::model::cycles::SpeedTrace;
use phhs::model::objective::Objective;
use phhs::model::{Cycle, Params};
use serde::Serialize;

const USAGE: &str = "usage: cargo xtask dp --cycle FILE [--objective recovered|reused|battery] \
[--grid N] [--dt S] [--threads N] [--json OUT] [--csv OUT]\n       cargo xtask dp --bake | --check | --compare";

/// Runs `cargo xtask dp` with the arguments after `dp`.
pub fn run(args: &[String]) -> Result<(), String> {
    match args.first().map(String::as_str) {
        Some("--bake") => bake_tables(),
        Some("--check") => check_tables(),
        Some("--compare") => {
            print!("{}", comparison()?);
            Ok(())
        }
        Some("--help") | Some("-h") | None => {
            println!("{USAGE}");
            Ok(())
        }
        _ => solve_cycle(&Options::parse(args)?),
    }
}

/// The workspace root (the `phhs` package).
fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The threads a solve uses: all the machine offers.
pub fn threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

struct Options {
    cycle: PathBuf,
    objective: Objective,
    grid: usize,
    dt_s: f64,
    threads: usize,
    json: Option<PathBuf>,
    csv: Option<PathBuf>,
}

impl Options {
    fn parse(args: &[String]) -> Result<Options, String> {
        let mut options = Options {
            cycle: PathBuf::new(),
            objective: Objective::Reused,
            grid: DEFAULT_GRID_POINTS,
            dt_s: 1.0,
            threads: threads(),
            json: None,
            csv: None,
        };
        let mut have_cycle = false;
        let mut it = args.iter();
        while let Some(flag) = it.next() {
            let mut value = || {
                it.next()
                    .cloned()
                    .ok_or_else(|| format!("{flag} needs a value\n{USAGE}"))
            };
            match flag.as_str() {
                "--cycle" => {
                    options.cycle = PathBuf::from(value()?);
                    have_cycle = true;
                }
                "--objective" => {
                    let name = value()?;
                    options.objective = Objective::from_name(&name).ok_or_else(|| {
                        format!("--objective must be recovered, reused or battery, got {name}")
                    })?;
                }
                "--grid" => options.grid = parse_number(flag, &value()?)?,
                "--dt" => options.dt_s = parse_number(flag, &value()?)?,
                "--threads" => options.threads = parse_number(flag, &value()?)?,
                "--json" => options.json = Some(PathBuf::from(value()?)),
                "--csv" => options.csv = Some(PathBuf::from(value()?)),
                _ => return Err(format!("unknown argument {flag}\n{USAGE}")),
            }
        }
        if !have_cycle {
            return Err(format!("--cycle FILE is required\n{USAGE}"));
        }
        Ok(options)
    }
}

fn parse_number<T: std::str::FromStr>(flag: &str, text: &str) -> Result<T, String> {
    text.parse()
        .map_err(|_| format!("{flag}: not a valid number: {text}"))
}

#[derive(Serialize)]
struct TotalsReport {
    braking_j: f64,
    recovered_j: f64,
    reused_j: f64,
    friction_j: f64,
    traction_j: f64,
    motor_j: f64,
    losses_j: f64,
    discharged_j: f64,
    stored_at_end_j: f64,
    recovery_efficiency: f64,
    reuse_efficiency: f64,
    round_trip_efficiency: f64,
    battery_j: f64,
    ev_only_battery_j: f64,
    battery_saving: f64,
    objective_j: f64,
}

impl From<&Totals> for TotalsReport {
    fn from(t: &Totals) -> Self {
        let e = &t.energy;
        TotalsReport {
            braking_j: e.braking_j,
            recovered_j: e.recovered_j,
            reused_j: e.reused_j,
            friction_j: e.friction_j,
            traction_j: e.traction_j,
            motor_j: e.motor_j,
            losses_j: e.losses_j,
            discharged_j: e.discharged_j,
            stored_at_end_j: t.stored_at_end_j,
            recovery_efficiency: t.recovery_efficiency(),
            reuse_efficiency: t.reuse_efficiency(),
            round_trip_efficiency: t.round_trip_efficiency(),
            battery_j: t.battery_j,
            ev_only_battery_j: t.ev_only_battery_j,
            battery_saving: t.battery_saving(),
            objective_j: t.objective_j,
        }
    }
}

/// One stage of the optimal trajectory: the paper's Figs 4-5 and more.
#[derive(Serialize)]
struct StageReport {
    stage: usize,
    time_s: f64,
    speed_mps: f64,
    torque_demand_nm: f64,
    option: usize,
    displacement_m3_per_rev: f64,
    ratio: f64,
    mode: u8,
    effective_displacement_m3_per_rev: f64,
    pressure_pa: f64,
    end_pressure_pa: f64,
    gas_volume_m3: f64,
    braking_j: f64,
    recovered_j: f64,
    reused_j: f64,
    friction_j: f64,
    battery_j: f64,
}

impl StageReport {
    fn rows(run: &Run) -> Vec<StageReport> {
        let mut cumulative = phhs::model::Energies::default();
        let mut battery = 0.0;
        run.records
            .iter()
            .map(|r: &StageRecord| {
                cumulative.accumulate(&r.delta);
                battery += r.battery_j;
                StageReport {
                    stage: r.stage,
                    time_s: r.time_s,
                    speed_mps: r.speed_mps,
                    torque_demand_nm: r.torque_demand_nm,
                    option: r.option.unwrap_or(0),
                    displacement_m3_per_rev: r.displacement_m3_per_rev,
                    ratio: r.ratio,
                    mode: r.mode as u8,
                    effective_displacement_m3_per_rev: r.effective_displacement_m3_per_rev,
                    pressure_pa: r.start_pressure_pa,
                    end_pressure_pa: r.end_pressure_pa,
                    gas_volume_m3: r.end_volume_m3,
                    braking_j: cumulative.braking_j,
                    recovered_j: cumulative.recovered_j,
                    reused_j: cumulative.reused_j,
                    friction_j: cumulative.friction_j,
                    battery_j: battery,
                }
            })
            .collect()
    }
}

#[derive(Serialize)]
struct Report {
    cycle: String,
    cycle_file: String,
    objective: &'static str,
    grid_points: usize,
    stage_s: f64,
    stages: usize,
    decision_stages: usize,
    options: usize,
    threads: usize,
    /// Backward recursion, wall clock.
    solve_time_s: f64,
    forward_time_s: f64,
    /// The DP's own estimate of the optimum from the initial (empty) state.
    value_from_empty_j: f64,
    optimum: TotalsReport,
    /// The fixed rule of docs/model.md, "Controller modes"
    /// (`control.fixedDisplacement` and
    /// `control.fixedRatio` at their defaults).
    fixed_rule: TotalsReport,
    trajectory: Vec<StageReport>,
}

fn solve_cycle(options: &Options) -> Result<(), String> {
    let text = std::fs::read_to_string(&options.cycle)
        .map_err(|e| format!("{}: {e}", options.cycle.display()))?;
    let name = options
        .cycle
        .file_stem()
        .map_or("cycle".to_string(), |s| s.to_string_lossy().into_owned());
    let trace = SpeedTrace::parse_csv(&name, &text)?;
    let params = Params::default();
    let problem = Problem::for_cycle(
        &params,
        &trace,
        options.dt_s,
        options.grid,
        options.objective,
    )?;
    let started = Instant::now();
    let solution = solve(&problem, options.threads);
    let solve_time_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let optimum = dp_forward(&problem, &solution);
    let forward_time_s = started.elapsed().as_secs_f64();
    let fixed_decision = phhs::model::Decision {
        engage: true,
        displacement_m3_per_rev: params.fixed_displacement_m3_per_rev,
        ratio: params.fixed_ratio,
    };
    let baseline = fixed(&problem, fixed_decision);
    let report = Report {
        cycle: name,
        cycle_file: options.cycle.display().to_string(),
        objective: options.objective.name(),
        grid_points: options.grid,
        stage_s: options.dt_s,
        stages: problem.stages.len(),
        decision_stages: solution.cost_to_go.len(),
        options: problem.options.len(),
        threads: options.threads,
        solve_time_s,
        forward_time_s,
        value_from_empty_j: solution.value_from(problem.grid.empty_volume_m3),
        optimum: TotalsReport::from(&optimum.totals),
        fixed_rule: TotalsReport::from(&baseline.totals),
        trajectory: StageReport::rows(&optimum),
    };
    print_summary(&report);
    if let Some(path) = &options.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("report: {}", path.display());
    }
    if let Some(path) = &options.csv {
        std::fs::write(path, trajectory_csv(&report.trajectory))
            .map_err(|e| format!("{}: {e}", path.display()))?;
        println!("trajectory: {}", path.display());
    }
    Ok(())
}

fn print_summary(r: &Report) {
    println!(
        "{}: {} stages of {} s ({} with a decision), grid {}, objective {}",
        r.cycle, r.stages, r.stage_s, r.decision_stages, r.grid_points, r.objective
    );
    println!(
        "solve {:.3} s on {} threads, forward pass {:.3} s; DP value from empty {:.1} kJ",
        r.solve_time_s,
        r.threads,
        r.forward_time_s,
        r.value_from_empty_j / 1e3
    );
    for (label, t) in [("optimum", &r.optimum), ("fixed rule", &r.fixed_rule)] {
        println!(
            "{label:>10}: braking {:.1} kJ, recovered {:.1} kJ ({:.1} %), reused {:.1} kJ ({:.1} %), \
             stored at end {:.1} kJ, EV battery {:.4} kWh",
            t.braking_j / 1e3,
            t.recovered_j / 1e3,
            100.0 * t.recovery_efficiency,
            t.reused_j / 1e3,
            100.0 * t.reuse_efficiency,
            t.stored_at_end_j / 1e3,
            t.battery_j / 3.6e6
        );
    }
}

fn trajectory_csv(rows: &[StageReport]) -> String {
    let mut out = String::from(
        "stage,time_s,speed_mps,torque_demand_nm,option,displacement_m3_per_rev,ratio,mode,\
         effective_displacement_m3_per_rev,pressure_pa,end_pressure_pa,gas_volume_m3,braking_j,\
         recovered_j,reused_j,friction_j,battery_j\n",
    );
    for r in rows {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.stage,
            r.time_s,
            r.speed_mps,
            r.torque_demand_nm,
            r.option,
            r.displacement_m3_per_rev,
            r.ratio,
            r.mode,
            r.effective_displacement_m3_per_rev,
            r.pressure_pa,
            r.end_pressure_pa,
            r.gas_volume_m3,
            r.braking_j,
            r.recovered_j,
            r.reused_j,
            r.friction_j,
            r.battery_j
        ));
    }
    out
}

fn bake_tables() -> Result<(), String> {
    let started = Instant::now();
    let baked = bake::bake(&Params::default(), threads())?;
    let dir = workspace_root().join(TABLE_DIR);
    let stale = bake::stale_files(&dir, &baked);
    bake::write_files(&dir, &baked)?;
    for (name, bytes) in &baked.files {
        let mark = if stale.contains(name) {
            "written"
        } else {
            "unchanged"
        };
        println!(
            "{:>9} {} ({} bytes)",
            mark,
            dir.join(name).display(),
            bytes.len()
        );
    }
    println!("baked in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// Fails when the committed tables are not exactly what `--bake` writes.
pub fn check_tables() -> Result<(), String> {
    let baked = bake::bake(&Params::default(), threads())?;
    let dir = workspace_root().join(TABLE_DIR);
    let stale = bake::stale_files(&dir, &baked);
    if stale.is_empty() {
        println!("{} is up to date", dir.display());
        Ok(())
    } else {
        Err(format!(
            "stale DP tables in {}: {} (run `cargo xtask dp --bake`)",
            dir.display(),
            stale.join(", ")
        ))
    }
}

/// The header of the strategy comparison (the paper's Tables 3-4 in
/// numbers); [`ev_alone_row`] and [`strategy_row`] are its rows. `eff` is
/// `recovered / braking`, `reuse` is `reused / braking`, the battery energy
/// is the EV's (`model::objective`) and the saving is against the EV
/// alone.
pub const COMPARISON_HEADER: &str = "cycle    strategy              braking kJ  recovered kJ  eff %  reused kJ  reuse %  battery kWh  saving %\n";

/// The EV without the PHHS (clutch always open): the reference of the savings.
pub fn ev_alone_row(cycle: &str, ev_only_battery_j: f64) -> String {
    format!(
        "{cycle:<8} {:<21} {:>10} {:>13} {:>6} {:>10} {:>8} {:>12.4}\n",
        "EV alone (no PHHS)",
        "",
        "",
        "",
        "",
        "",
        ev_only_battery_j / 3.6e6
    )
}

/// One strategy's totals over a cycle.
pub fn strategy_row(cycle: &str, label: &str, t: &Totals) -> String {
    format!(
        "{cycle:<8} {label:<21} {:>10.1} {:>13.1} {:>6.1} {:>10.1} {:>8.1} {:>12.4} {:>9.2}\n",
        t.energy.braking_j / 1e3,
        t.energy.recovered_j / 1e3,
        100.0 * t.recovery_efficiency(),
        t.energy.reused_j / 1e3,
        100.0 * t.reuse_efficiency(),
        t.battery_j / 3.6e6,
        100.0 * t.battery_saving()
    )
}

/// The paper-style comparison (its Table 4 and Figs 12-13, in numbers):
/// per baked cycle, the fixed rule against the DP schedule and the policy,
/// with the EV's battery energy.
pub fn comparison() -> Result<String, String> {
    let params = Params::default();
    let policy = &phhs::model::control::baked_policy()?;
    let mut out = String::from(COMPARISON_HEADER);
    for cycle in Cycle::ALL {
        let trace = SpeedTrace::builtin(cycle);
        let problem =
            Problem::for_cycle(&params, &trace, 1.0, DEFAULT_GRID_POINTS, Objective::Reused)?;
        let solution = solve(&problem, threads());
        let battery = problem.with_objective(Objective::Battery);
        let battery_solution = solve(&battery, threads());
        let best_constant = (1..problem.options.len())
            .map(|o| (o, constant_option(&problem, o)))
            .max_by(|a, b| {
                let reused = |run: &Run| run.totals.energy.reused_j;
                reused(&a.1).total_cmp(&reused(&b.1))
            })
            .map(|(_, run)| run);
        let mut rows: Vec<(String, Run)> = vec![(
            "fixed (paper)".to_string(),
            fixed(&problem, paper_fixed_decision(cycle)),
        )];
        if let Some(run) = best_constant {
            rows.push(("best constant option".to_string(), run));
        }
        rows.push(("DP, reused".to_string(), dp_forward(&problem, &solution)));
        rows.push((
            "DP, battery".to_string(),
            dp_forward(&battery, &battery_solution),
        ));
        rows.push(("dpPolicy".to_string(), policy_run(&problem, policy)));
        out.push_str(&ev_alone_row(
            cycle.name(),
            rows[0].1.totals.ev_only_battery_j,
        ));
        for (label, run) in &rows {
            out.push_str(&strategy_row(cycle.name(), label, &run.totals));
        }
    }
    Ok(out)
}
