//! Test support: a co-simulation master written the way common importers
//! are written, driving an instance over a drive cycle.
//!
//! The master keeps its time as a double and adds its step to it (`t +=
//! h`), so its communication points drift off the multiples of `h` by
//! rounding, and it closes on the stop time with whatever residual is left.
//! The inputs are the cycle's stage inputs from the road-load model (those
//! the DP tables were baked from), each held over the stage its steps lie in.

use crate::dp::road_load;
use crate::model::cycles::SpeedTrace;
use crate::model::{ControlMode, Cycle, Inputs, Params};
use crate::variables::{
    value_reference, Access, BOOLEAN_OUTPUTS, INTEGER_OUTPUTS, REAL_OUTPUTS, VARIABLES,
};

use super::test_support::{instance, Lines};
use super::{Instance, Status};

/// The inputs of every 1 s stage of a cycle.
pub fn stage_inputs(cycle: Cycle, mode: ControlMode) -> Vec<Inputs> {
    let stages = road_load(&Params::default()).stages(&SpeedTrace::builtin(cycle));
    (0u32..)
        .zip(stages)
        .map(|(k, stage)| {
            let mut inputs = stage.inputs();
            if mode == ControlMode::External {
                // A vehicle controller of its own: changing displacements,
                // the clutch open one stage in five, both ratios.
                inputs.displacement_command_m3_per_rev = 0.01e-3 * f64::from(k % 5);
                inputs.ratio_command = if k % 7 < 4 { 2.5 } else { 5.0 };
            }
            inputs
        })
        .collect()
}

/// An instance in `mode` (with `cycle` for `dpSchedule`), initialized from
/// `start_s` with the stop time `stop_s`.
pub fn started(mode: ControlMode, cycle: Cycle, start_s: f64, stop_s: f64) -> (Instance, Lines) {
    let (mut inst, lines) = instance();
    let vrs = [
        value_reference("control.mode").unwrap(),
        value_reference("control.cycle").unwrap(),
    ];
    let values = [mode as i32, cycle as i32];
    assert_eq!(inst.set_integer(Ok(&vrs), Ok(&values)), Status::Ok);
    assert_eq!(inst.setup_experiment(start_s, Some(stop_s)), Status::Ok);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    assert_eq!(inst.exit_initialization_mode(), Status::Ok);
    (inst, lines)
}

/// Sets every input of `inst` (every input of the variable table) to
/// `inputs`.
pub fn set_inputs(inst: &mut Instance, inputs: &Inputs) {
    let (vrs, values): (Vec<u32>, Vec<f64>) = (0u32..)
        .zip(VARIABLES)
        .filter_map(|(vr, v)| match v.access {
            Access::RealInput(_, get, _) => Some((vr, get(inputs))),
            _ => None,
        })
        .unzip();
    assert_eq!(inst.set_real(Ok(&vrs), Ok(&values)), Status::Ok);
}

/// The FMU state of `inst`, serialized (the state itself freed again).
pub fn serialized(inst: &mut Instance) -> Vec<u8> {
    let mut handle = None;
    assert_eq!(inst.get_fmu_state(Ok(&mut handle)), Status::Ok);
    let mut size = 0;
    assert_eq!(
        inst.serialized_fmu_state_size(handle, Ok(&mut size)),
        Status::Ok
    );
    let mut blob = vec![0; size];
    assert_eq!(inst.serialize_fmu_state(handle, Ok(&mut blob)), Status::Ok);
    assert_eq!(inst.free_fmu_state(Ok(&mut handle)), Status::Ok);
    blob
}

/// Every output, as bits: what "the same outputs" compares.
pub fn fingerprint(inst: &mut Instance) -> Vec<u64> {
    let outputs = |mask: u64| -> Vec<u32> { (0..64).filter(|vr| mask >> vr & 1 == 1).collect() };
    let (reals, integers, booleans) = (
        outputs(REAL_OUTPUTS),
        outputs(INTEGER_OUTPUTS),
        outputs(BOOLEAN_OUTPUTS),
    );
    let mut real_values = vec![0.0; reals.len()];
    let mut integer_values = vec![0; integers.len()];
    let mut boolean_values = vec![false; booleans.len()];
    assert_eq!(inst.get_real(Ok(&reals), Ok(&mut real_values)), Status::Ok);
    assert_eq!(
        inst.get_integer(Ok(&integers), Ok(&mut integer_values)),
        Status::Ok
    );
    assert_eq!(
        inst.get_boolean(Ok(&booleans), Ok(&mut boolean_values)),
        Status::Ok
    );
    let integers = integer_values.iter().map(|&v| u64::from(v as u32));
    let booleans = boolean_values.iter().map(|&v| u64::from(v));
    real_values
        .iter()
        .map(|v| v.to_bits())
        .chain(integers)
        .chain(booleans)
        .collect()
}

/// A master that accumulates its time.
#[derive(Clone, Copy, Debug)]
pub struct Master {
    pub start_s: f64,
    pub step_s: f64,
    /// The master's time, a sum of steps.
    pub time_s: f64,
}

impl Master {
    pub fn new(start_s: f64, step_s: f64) -> Master {
        Master {
            start_s,
            step_s,
            time_s: start_s,
        }
    }

    /// The stage a step of `h` from the master's time lies in (by its
    /// midpoint, so that a point a rounding short of a stage boundary takes
    /// the inputs of the stage that starts there).
    fn stage(&self, h: f64) -> usize {
        (self.time_s - self.start_s + 0.5 * h).floor() as usize
    }

    /// One step of at most `step_s` that ends no later than `stop_s`, with
    /// the inputs of its stage; the status of `fmi2DoStep`.
    pub fn step(&mut self, inst: &mut Instance, stages: &[Inputs], stop_s: f64) -> Status {
        let h = self.step_s.min(stop_s - self.time_s);
        set_inputs(inst, &stages[self.stage(h).min(stages.len() - 1)]);
        let status = inst.do_step(self.time_s, h, false);
        self.time_s += h;
        status
    }

    /// Whether the master has reached `stop_s` (as it would test it).
    pub fn done(&self, stop_s: f64) -> bool {
        self.time_s >= stop_s
    }
}

/// The statuses of `steps` accumulated steps of `step_s` from `start_s`, and
/// of the residual step to `start_s + steps * step_s` if one is left.
pub fn run(
    inst: &mut Instance,
    stages: &[Inputs],
    start_s: f64,
    step_s: f64,
    steps: u32,
) -> Vec<Status> {
    let mut master = Master::new(start_s, step_s);
    let stop_s = start_s + f64::from(steps) * step_s;
    let mut statuses = Vec::new();
    for _ in 0..steps {
        statuses.push(master.step(inst, stages, f64::INFINITY));
    }
    if !master.done(stop_s) {
        statuses.push(master.step(inst, stages, stop_s));
    }
    statuses
}
