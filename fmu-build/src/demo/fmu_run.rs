//! One run of the FMU over a cycle through its FMI 2.0 ABI, as an importer
//! drives it: the archive unpacked, a strategy configured, the cycle's stage
//! inputs set and its outputs read back into the state the optimiser's
//! bookkeeping works on.

use std::fs;
use std::io;
use std::path::Path;

use phhs::dp::forward::{paper_fixed_decision, run_with, StageStart};
use phhs::dp::{Problem, Run};
use phhs::model::cycles::SpeedTrace;
use phhs::model::{Cycle, Decision, InputField, ParamField, State};
use phhs::variables::{names, Access, VARIABLES};

use super::{cycle_label, Strategy, RELATIVE_TOLERANCE};
use crate::host::{Fmu, Instance};
use crate::model_xml::ScalarType;

/// What one FMU run over a cycle produced.
pub(super) struct FmuRun {
    /// The FMU's outputs at the end of every stage, totalled by the
    /// optimiser's own bookkeeping (`forward::run_with`): the same battery
    /// model, the same EV alone.
    pub(super) run: Run,
    pub(super) start_energy_j: f64,
    pub(super) end_energy_j: f64,
    pub(super) end_pressure_pa: f64,
    /// Seconds spent in each `phhs.mode` (0..=5) at the start of a stage.
    pub(super) mode_seconds: [f64; 6],
}

impl FmuRun {
    /// `braking - friction - losses - reused` against the change of
    /// `accumulator.energy`.
    pub(super) fn balance_error_j(&self) -> f64 {
        self.run.totals.energy.implied_storage_change_j()
            - (self.end_energy_j - self.start_energy_j)
    }

    pub(super) fn balanced(&self) -> bool {
        let scale = self.run.totals.energy.braking_j.max(1.0);
        self.balance_error_j().abs() <= RELATIVE_TOLERANCE * scale
    }
}

/// Extracts the FMU archive into `dir`, replacing what was there.
pub(super) fn unpack(fmu: &Path, dir: &Path) -> Result<(), String> {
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
pub(super) fn log_categories(fmu: &Fmu, verbose: bool) -> Vec<&str> {
    fmu.description
        .log_categories
        .iter()
        .map(String::as_str)
        .filter(|c| *c != "logCalls" && (verbose || *c != "logEvents"))
        .collect()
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

pub(super) fn run_fmu(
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
