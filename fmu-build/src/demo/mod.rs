//! `cargo xtask demo`: builds the FMU, loads the library packed inside it
//! through the FMI 2.0 ABI and drives it over UDDS and JP 10-15 with the
//! paper's fixed rule (no DP), the baked DP optimum (`dpSchedule`) and the
//! DP-derived policy (`dpPolicy`), printing the paper's comparison (its
//! Tables 3-4): recovered and reused energy, their efficiencies and the EV's
//! battery energy. Every FMU run is checked against the optimiser's own run
//! of the same strategy in process, and its energy balance must close.

mod fmu_run;

use phhs::dp::bake::{BAKED_OBJECTIVE, BAKED_STAGE_S};
use phhs::dp::forward::{dp_forward, fixed, paper_fixed_decision, policy_run};
use phhs::dp::{solve, Problem, Run, DEFAULT_GRID_POINTS};
use phhs::model::control::baked_policy;
use phhs::model::cycles::SpeedTrace;
use phhs::model::objective::ElectricVehicle;
use phhs::model::{ControlMode, Cycle, Params};

use crate::dp_cli::{self, ev_alone_row, strategy_row, COMPARISON_HEADER};
use crate::host::Fmu;
use crate::package;
use crate::workspace::{self, display};
use fmu_run::{run_fmu, unpack, FmuRun};

/// Relative tolerance of the energy balance, and of the FMU against the
/// optimiser where both take the same decisions by the same step function.
const RELATIVE_TOLERANCE: f64 = 1e-9;

/// The FMU in `dpSchedule` must reproduce the optimiser's recovered and
/// reused energy within 0.5 %: its cost-to-go is baked to 16 bits, the
/// optimiser's forward pass uses the full-precision one.
const SCHEDULE_TOLERANCE: f64 = 5e-3;

/// A controller the demo runs the FMU with.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Strategy {
    /// The paper's rule without DP (docs/model.md, "Controller modes").
    Fixed,
    /// The baked DP optimum of the cycle, closed loop in the state.
    Schedule,
    /// The DP-derived state feedback, which needs no cycle.
    Policy,
}

impl Strategy {
    const ALL: [Strategy; 3] = [Strategy::Fixed, Strategy::Schedule, Strategy::Policy];

    fn mode(self) -> ControlMode {
        match self {
            Strategy::Fixed => ControlMode::Fixed,
            Strategy::Schedule => ControlMode::DpSchedule,
            Strategy::Policy => ControlMode::DpPolicy,
        }
    }

    fn label(self) -> &'static str {
        match self {
            Strategy::Fixed => "fixed (paper)",
            Strategy::Schedule => "dpSchedule",
            Strategy::Policy => "dpPolicy",
        }
    }

    /// The optimiser's run the FMU is checked against.
    fn reference(self) -> &'static str {
        match self {
            Strategy::Fixed => "fixed rule",
            Strategy::Schedule => "DP forward pass",
            Strategy::Policy => "policy",
        }
    }

    fn tolerance(self) -> f64 {
        match self {
            Strategy::Schedule => SCHEDULE_TOLERANCE,
            Strategy::Fixed | Strategy::Policy => RELATIVE_TOLERANCE,
        }
    }
}

fn cycle_label(cycle: Cycle) -> &'static str {
    match cycle {
        Cycle::Udds => "UDDS",
        Cycle::Jp1015 => "JP 10-15",
    }
}

/// `measured` relative to `expected` (signed), against at least 1 J.
fn relative_difference(measured: f64, expected: f64) -> f64 {
    (measured - expected) / expected.abs().max(1.0)
}

/// One strategy on one cycle: the FMU against the optimiser.
struct Comparison {
    strategy: Strategy,
    fmu: FmuRun,
    /// The optimiser's run of the same strategy, in process.
    expected: Run,
}

impl Comparison {
    /// Relative differences of the FMU's recovered, reused and battery
    /// energy from the optimiser's.
    fn differences(&self) -> [f64; 3] {
        let (fmu, expected) = (&self.fmu.run.totals, &self.expected.totals);
        [
            relative_difference(fmu.energy.recovered_j, expected.energy.recovered_j),
            relative_difference(fmu.energy.reused_j, expected.energy.reused_j),
            relative_difference(fmu.battery_j, expected.battery_j),
        ]
    }

    fn agrees(&self) -> bool {
        let tolerance = self.strategy.tolerance();
        self.differences().iter().all(|d| d.abs() <= tolerance)
    }
}

/// The three strategies on one cycle.
struct CycleRuns {
    cycle: Cycle,
    /// The EV of the battery energy.
    ev: ElectricVehicle,
    comparisons: Vec<Comparison>,
}

pub fn run(args: &[String]) -> Result<(), String> {
    let mut verbose = false;
    for arg in args {
        match arg.as_str() {
            "--verbose" => verbose = true,
            other => return Err(format!("demo: unknown option `{other}`")),
        }
    }
    let built = package::build(false)?;
    built.print();
    let unpacked = workspace::fmu_dir().join("demo");
    unpack(&built.path, &unpacked)?;
    let fmu = Fmu::load(&unpacked)?;
    println!(
        "loaded {} (GUID {})\n",
        display(&unpacked.join(package::BINARY_ENTRY)),
        fmu.description.guid
    );
    let cycles = Cycle::ALL
        .iter()
        .map(|&cycle| run_cycle(&fmu, cycle, verbose))
        .collect::<Result<Vec<_>, _>>()?;
    print_comparison(&cycles);
    print_details(&cycles);
    print_checks(&cycles)
}

/// Runs the FMU with every strategy on `cycle`, and the optimiser beside it.
fn run_cycle(fmu: &Fmu, cycle: Cycle, verbose: bool) -> Result<CycleRuns, String> {
    // The problem the tables were baked from: the cycle's stage inputs, the
    // EV, the options.
    let problem = Problem::for_cycle(
        &Params::default(),
        &SpeedTrace::builtin(cycle),
        BAKED_STAGE_S,
        DEFAULT_GRID_POINTS,
        BAKED_OBJECTIVE,
    )?;
    let comparisons = Strategy::ALL
        .iter()
        .map(|&strategy| {
            Ok(Comparison {
                strategy,
                fmu: run_fmu(fmu, &problem, cycle, strategy, verbose)?,
                expected: optimiser_run(&problem, cycle, strategy)?,
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(CycleRuns {
        cycle,
        ev: problem.ev,
        comparisons,
    })
}

/// The optimiser's run of `strategy` in process: what the FMU must reproduce.
fn optimiser_run(problem: &Problem, cycle: Cycle, strategy: Strategy) -> Result<Run, String> {
    Ok(match strategy {
        Strategy::Fixed => fixed(problem, paper_fixed_decision(cycle)),
        Strategy::Schedule => dp_forward(problem, &solve(problem, dp_cli::threads())),
        Strategy::Policy => policy_run(problem, &baked_policy()?),
    })
}

fn print_comparison(cycles: &[CycleRuns]) {
    println!(
        "The FMU through its FMI 2.0 ABI, 1 s stages of the cycle's inputs. fixed (paper): \
         0.035 L/rev on UDDS, 0.02 L/rev on JP 10-15, ratio 2.5.\n"
    );
    print!("{COMPARISON_HEADER}");
    for c in cycles {
        let label = cycle_label(c.cycle);
        if let Some(first) = c.comparisons.first() {
            print!(
                "{}",
                ev_alone_row(label, first.fmu.run.totals.ev_only_battery_j)
            );
        }
        for r in &c.comparisons {
            print!(
                "{}",
                strategy_row(label, r.strategy.label(), &r.fmu.run.totals)
            );
        }
    }
    if let Some(ev) = cycles.first().map(|c| c.ev) {
        println!(
            "eff = recovered / braking, reuse = reused / braking. EV battery: motor at {:.2}, \
             regenerating up to {:.0} N.m at the wheels (docs/optimiser.md).",
            ev.motor_efficiency, ev.regen_torque_limit_nm
        );
    }
    for c in cycles {
        let find = |s: Strategy| c.comparisons.iter().find(|r| r.strategy == s);
        if let (Some(fixed), Some(dp)) = (find(Strategy::Fixed), find(Strategy::Schedule)) {
            let (f, d) = (&fixed.fmu.run.totals, &dp.fmu.run.totals);
            println!(
                "{:<8} dpSchedule against fixed: reused {:.1} -> {:.1} kJ ({:+.1} %), EV battery {:.4} -> {:.4} kWh ({:+.2} %)",
                cycle_label(c.cycle),
                f.energy.reused_j / 1e3,
                d.energy.reused_j / 1e3,
                100.0 * relative_difference(d.energy.reused_j, f.energy.reused_j),
                f.battery_j / 3.6e6,
                d.battery_j / 3.6e6,
                100.0 * relative_difference(d.battery_j, f.battery_j)
            );
        }
    }
    println!();
}

/// Friction, final pressure and the time in each mode, per run.
fn print_details(cycles: &[CycleRuns]) {
    println!(
        "{:<8} {:<14} {:>11} {:>9} {:>7} {:>7} {:>10} {:>6} {:>10} {:>12}",
        "cycle",
        "strategy",
        "friction kJ",
        "final MPa",
        "idle s",
        "regen s",
        "motoring s",
        "full s",
        "depleted s",
        "over-speed s"
    );
    for c in cycles {
        for r in &c.comparisons {
            let s = &r.fmu.mode_seconds;
            println!(
                "{:<8} {:<14} {:>11.1} {:>9.3} {:>7.0} {:>7.0} {:>10.0} {:>6.0} {:>10.0} {:>12.0}",
                cycle_label(c.cycle),
                r.strategy.label(),
                r.fmu.run.totals.energy.friction_j / 1e3,
                r.fmu.end_pressure_pa / 1e6,
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                s[5]
            );
        }
    }
    println!();
}

/// Each FMU run against the optimiser's run of the same strategy, and its
/// energy balance; fails if any does not hold.
fn print_checks(cycles: &[CycleRuns]) -> Result<(), String> {
    println!(
        "checks: the FMU against the optimiser in process (relative difference), and the energy balance\n\
         (braking - friction - losses - reused against the change of accumulator.energy)"
    );
    println!(
        "{:<8} {:<14} {:<16} {:>10} {:>10} {:>10} {:>9} {:>10}  result",
        "cycle", "strategy", "against", "recovered", "reused", "battery", "tolerance", "balance J"
    );
    let mut failures = Vec::new();
    for c in cycles {
        for r in &c.comparisons {
            let [recovered, reused, battery] = r.differences();
            let (agrees, balanced) = (r.agrees(), r.fmu.balanced());
            let verdict = match (agrees, balanced) {
                (true, true) => "ok",
                (false, true) => "DISAGREE",
                (true, false) => "UNBALANCED",
                (false, false) => "DISAGREE, UNBALANCED",
            };
            println!(
                "{:<8} {:<14} {:<16} {:>10.1e} {:>10.1e} {:>10.1e} {:>9.0e} {:>10.1e}  {verdict}",
                cycle_label(c.cycle),
                r.strategy.label(),
                r.strategy.reference(),
                recovered,
                reused,
                battery,
                r.strategy.tolerance(),
                r.fmu.balance_error_j()
            );
            if !(agrees && balanced) {
                failures.push(format!(
                    "{} {}: {verdict}",
                    cycle_label(c.cycle),
                    r.strategy.label()
                ));
            }
        }
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!("demo checks failed: {}", failures.join("; ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use phhs::dp::Totals;
    use phhs::model::Energies;

    fn run_with_totals(recovered_j: f64, reused_j: f64, battery_j: f64) -> Run {
        Run {
            records: Vec::new(),
            totals: Totals {
                energy: Energies {
                    braking_j: 5.0e6,
                    recovered_j,
                    reused_j,
                    friction_j: 1.0e6,
                    losses_j: 0.2e6,
                    ..Energies::default()
                },
                battery_j,
                ..Totals::default()
            },
        }
    }

    fn comparison(strategy: Strategy, fmu: Run, expected: Run, end_energy_j: f64) -> Comparison {
        Comparison {
            strategy,
            fmu: FmuRun {
                run: fmu,
                start_energy_j: 0.0,
                end_energy_j,
                end_pressure_pa: 0.0,
                mode_seconds: [0.0; 6],
            },
            expected,
        }
    }

    #[test]
    fn relative_difference_is_signed_and_guarded_near_zero() {
        assert_eq!(relative_difference(101.0, 100.0), 0.01);
        assert_eq!(relative_difference(99.0, 100.0), -0.01);
        assert_eq!(relative_difference(-99.0, -100.0), 0.01);
        // Below 1 J the difference is taken in joules.
        assert_eq!(relative_difference(0.5, 0.0), 0.5);
    }

    #[test]
    fn the_schedule_must_reproduce_the_optimiser_within_half_a_percent() {
        let expected = run_with_totals(4.0e6, 3.0e6, 8.0e6);
        let close = run_with_totals(4.0e6 * 1.004, 3.0e6 * 0.996, 8.0e6 * 1.004);
        let off = run_with_totals(4.0e6, 3.0e6 * 1.006, 8.0e6);
        let schedule = |fmu| comparison(Strategy::Schedule, fmu, expected.clone(), 0.0);
        assert!(schedule(close.clone()).agrees());
        assert!(!schedule(off).agrees());
        // The fixed rule and the policy take the optimiser's own decisions:
        // they must agree to rounding.
        assert!(!comparison(Strategy::Fixed, close.clone(), expected.clone(), 0.0).agrees());
        assert!(!comparison(Strategy::Policy, close, expected.clone(), 0.0).agrees());
        assert!(comparison(Strategy::Policy, expected.clone(), expected, 0.0).agrees());
    }

    #[test]
    fn the_balance_closes_only_when_the_stored_energy_matches_the_flows() {
        // braking 5.0 - friction 1.0 - losses 0.2 - reused 3.0 = 0.8 MJ.
        let run = || run_with_totals(4.0e6, 3.0e6, 8.0e6);
        let closes = comparison(Strategy::Fixed, run(), run(), 0.8e6);
        assert!(closes.fmu.balance_error_j().abs() < 1e-6);
        assert!(closes.fmu.balanced());
        let leaks = comparison(Strategy::Fixed, run(), run(), 0.8e6 - 1.0);
        assert!((leaks.fmu.balance_error_j() - 1.0).abs() < 1e-6);
        assert!(!leaks.fmu.balanced());
    }

    #[test]
    fn comparison_rows_line_up_with_the_header() {
        let header = COMPARISON_HEADER.trim_end();
        let battery_end = header.find("battery kWh").map(|i| i + "battery kWh".len());
        let totals = run_with_totals(4.0e6, 3.0e6, 7.788e6).totals;
        let row = strategy_row(
            cycle_label(Cycle::Jp1015),
            Strategy::Schedule.label(),
            &totals,
        );
        let ev = ev_alone_row(cycle_label(Cycle::Jp1015), 8.8e6);
        assert_eq!(row.trim_end().len(), header.len());
        assert_eq!(row.find("2.1633").map(|i| i + 6), battery_end);
        assert_eq!(ev.find("2.4444").map(|i| i + 6), battery_end);
        assert_eq!(ev.trim_end().len(), ev.len() - 1, "no trailing blanks");
    }
}
