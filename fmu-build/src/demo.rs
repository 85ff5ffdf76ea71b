//! `cargo xtask demo`: builds the FMU, loads the library packed inside it
//! through the FMI 2.0 ABI and drives it over UDDS and JP 10-15 with the
//! paper's fixed rule (no DP), the baked DP optimum (`dpSchedule`) and the
//! DP-derived policy (`dpPolicy`), printing the paper's comparison (its
//! Tables 3-4): recovered and reused energy, their efficiencies and the EV's
//! battery energy. Every FMU run is checked against the optimiser's own run
//! of the same strategy in process, and its energy balance must close.

use std::fs;
use std::io;
use std::path::Path;

use phhs::dp::bake::{BAKED_OBJECTIVE, BAKED_STAGE_S};
use phhs::dp::forward::{
    dp_forward, fixed, paper_fixed_decision, policy_run, run_with, StageStart,
};
use phhs::dp::{solve, Problem, Run, DEFAULT_GRID_POINTS};
use phhs::model::control::baked_policy;
use phhs::model::cycles::SpeedTrace;
use phhs::model::objective::ElectricVehicle;
use phhs::model::{ControlMode, Cycle, Decision, InputField, ParamField, Params, State};
use phhs::variables::{names, Access, VARIABLES};

use crate::dp_cli::{self, ev_alone_row, strategy_row, COMPARISON_HEADER};
use crate::host::{Fmu, Instance};
use crate::model_xml::ScalarType;
use crate::package;
use crate::workspace::{self, display};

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

/// What one FMU run over a cycle produced.
struct FmuRun {
    /// The FMU's outputs at the end of every stage, totalled by the
    /// optimiser's own bookkeeping (`forward::run_with`): the same battery
    /// model, the same EV alone.
    run: Run,
    start_energy_j: f64,
    end_energy_j: f64,
    end_pressure_pa: f64,
    /// Seconds spent in each `phhs.mode` (0..=5) at the start of a stage.
    mode_seconds: [f64; 6],
}

impl FmuRun {
    /// `braking - friction - losses - reused` against the change of
    /// `accumulator.energy`.
    fn balance_error_j(&self) -> f64 {
        self.run.totals.energy.implied_storage_change_j()
            - (self.end_energy_j - self.start_energy_j)
    }

    fn balanced(&self) -> bool {
        let scale = self.run.totals.energy.braking_j.max(1.0);
        self.balance_error_j().abs() <= RELATIVE_TOLERANCE * scale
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

/// Extracts the FMU archive into `dir`, replacing what was there.
fn unpack(fmu: &Path, dir: &Path) -> Result<(), String> {
    if dir.exists() {
        fs::remove_dir_all(dir).map_err(|err| format!("cannot clear {}: {err}", dir.display()))?;
    }
    let file =
        fs::File::open(fmu).map_err(|err| format!("cannot open {}: {err}", fmu.display()))?;
    let mut archive = zip::ZipArchive::new(file)
        .map_err(|err| format!("{} is not a zip archive: {err}", fmu.display()))?;
    for index in 0..archive.len() {
        let mut entry = archive
            .by_index(index)
            .map_err(|err| format!("cannot read entry {index} of the FMU: {err}"))?;
        let relative = entry
            .enclosed_name()
            .ok_or_else(|| format!("FMU entry `{}` escapes the archive", entry.name()))?;
        let path = dir.join(relative);
        if entry.is_dir() {
            fs::create_dir_all(&path)
                .map_err(|err| format!("cannot create {}: {err}", path.display()))?;
            continue;
        }
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent)
                .map_err(|err| format!("cannot create {}: {err}", parent.display()))?;
        }
        let mut out = fs::File::create(&path)
            .map_err(|err| format!("cannot create {}: {err}", path.display()))?;
        io::copy(&mut entry, &mut out)
            .map_err(|err| format!("cannot extract {}: {err}", path.display()))?;
    }
    Ok(())
}

/// The log categories to enable: problems always, events with `--verbose`;
/// never the per-call trace.
fn log_categories(fmu: &Fmu, verbose: bool) -> Vec<&str> {
    fmu.description
        .log_categories
        .iter()
        .map(String::as_str)
        .filter(|c| *c != "logCalls" && (verbose || *c != "logEvents"))
        .collect()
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

/// Sets the parameters of `strategy` on `cycle`.
fn configure(instance: &Instance, cycle: Cycle, strategy: Strategy) -> Result<(), String> {
    let name = names::parameter_name;
    instance.set_enumeration_by_name(name(ParamField::control_mode), strategy.mode().name())?;
    match strategy {
        Strategy::Fixed => {
            let rule = paper_fixed_decision(cycle);
            instance.set_reals_by_name(&[
                (
                    name(ParamField::fixed_displacement_m3_per_rev),
                    rule.displacement_m3_per_rev,
                ),
                (name(ParamField::fixed_ratio), rule.ratio),
            ])
        }
        Strategy::Schedule => {
            instance.set_enumeration_by_name(name(ParamField::control_cycle), cycle.name())
        }
        Strategy::Policy => Ok(()),
    }
}

/// Puts one output's value where it belongs in the state.
type Setter = fn(&mut State, f64);

/// The outputs read after every stage: the state outputs of the variable
/// table, with their place in the state the optimiser's bookkeeping
/// (`forward::run_with`) works on.
fn state_outputs() -> Vec<(&'static str, Setter)> {
    VARIABLES
        .iter()
        .filter_map(|v| match v.access {
            Access::StateOutput(_, set) => Some((v.name, set)),
            _ => None,
        })
        .collect()
}

/// The value references used at every stage.
struct Probes {
    inputs: Vec<u32>,
    mode: u32,
    clutch: u32,
    /// `pump.displacement`, `coupler.ratio`: the decision at the stage start.
    decision: Vec<u32>,
    state: Vec<u32>,
    /// Where each of `state` goes in the state.
    state_setters: Vec<Setter>,
}

impl Probes {
    fn look_up(fmu: &Fmu) -> Result<Probes, String> {
        let reals = |names: &[&str]| {
            names
                .iter()
                .map(|name| fmu.value_reference(name, ScalarType::Real))
                .collect::<Result<Vec<_>, _>>()
        };
        let input = names::input_name;
        let (state, state_setters): (Vec<&str>, Vec<Setter>) = state_outputs().into_iter().unzip();
        Ok(Probes {
            inputs: reals(&[
                input(InputField::speed_mps),
                input(InputField::torque_demand_nm),
            ])?,
            mode: fmu.value_reference("phhs.mode", ScalarType::Integer)?,
            clutch: fmu.value_reference("clutch.engaged", ScalarType::Boolean)?,
            decision: reals(&["pump.displacement", "coupler.ratio"])?,
            state: reals(&state)?,
            state_setters,
        })
    }
}

fn run_fmu(
    fmu: &Fmu,
    problem: &Problem,
    cycle: Cycle,
    strategy: Strategy,
    verbose: bool,
) -> Result<FmuRun, String> {
    let instance = fmu.instantiate(&format!("demo-{}-{}", cycle.name(), strategy.mode().name()))?;
    instance.set_debug_logging(&log_categories(fmu, verbose))?;
    configure(&instance, cycle, strategy)?;
    instance.setup_experiment(0.0, Some(SpeedTrace::builtin(cycle).duration_s()))?;
    instance.enter_initialization_mode()?;
    instance.exit_initialization_mode()?;
    let start_energy_j = instance.get_reals_by_name(&["accumulator.energy"])?[0];
    let probes = Probes::look_up(fmu)?;
    let mut mode_seconds = [0.0; 6];
    let mut failure = None;
    let run = run_with(problem, |start, state| {
        if failure.is_some() {
            return (None, Decision::CLUTCH_OPEN);
        }
        let duration_s = problem.stages[start.stage].duration_s;
        match step_stage(&instance, &probes, start, duration_s, state) {
            Ok((decision, mode)) => {
                mode_seconds[mode] += duration_s;
                (None, decision)
            }
            Err(message) => {
                failure = Some(message);
                (None, Decision::CLUTCH_OPEN)
            }
        }
    });
    if let Some(message) = failure {
        return Err(format!(
            "{} {}: {message}",
            cycle_label(cycle),
            strategy.label()
        ));
    }
    let end = instance.get_reals_by_name(&["accumulator.energy", "accumulator.pressure"])?;
    instance.terminate()?;
    Ok(FmuRun {
        run,
        start_energy_j,
        end_energy_j: end[0],
        end_pressure_pa: end[1],
        mode_seconds,
    })
}

/// Steps the FMU over one stage with the stage's inputs and puts what its
/// outputs say into `state`. Returns the decision and `phhs.mode` the
/// outputs show at the start of the stage.
fn step_stage(
    instance: &Instance,
    probes: &Probes,
    start: &StageStart,
    duration_s: f64,
    state: &mut State,
) -> Result<(Decision, usize), String> {
    let time_s = start.time_s;
    instance.set_real(
        &probes.inputs,
        &[start.inputs.speed_mps, start.inputs.torque_demand_nm],
    )?;
    let mode = instance.get_integer(&[probes.mode])?[0];
    let engaged = instance.get_boolean(&[probes.clutch])?[0];
    // Regenerating (1) and motoring (2) are the only engaged modes.
    if engaged != matches!(mode, 1 | 2) {
        return Err(format!(
            "at t = {time_s} s the FMU reports phhs.mode = {mode} with clutch.engaged = {engaged}"
        ));
    }
    let slot = usize::try_from(mode)
        .ok()
        .filter(|m| *m < 6)
        .ok_or_else(|| format!("at t = {time_s} s phhs.mode = {mode} is outside 0..=5"))?;
    let shown = instance.get_real(&probes.decision)?;
    instance.do_step(time_s, duration_s)?;
    let values = instance.get_real(&probes.state)?;
    for (set, value) in probes.state_setters.iter().zip(values) {
        set(state, value);
    }
    let decision = if engaged {
        Decision {
            engage: true,
            displacement_m3_per_rev: shown[0],
            ratio: shown[1],
        }
    } else {
        Decision::CLUTCH_OPEN
    };
    Ok((decision, slot))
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
