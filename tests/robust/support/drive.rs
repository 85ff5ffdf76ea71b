//! Drive cycles through the C ABI: the backward road-load model turns a
//! speed trace into the FMU's inputs, one stage per sample interval.

use phhs::model::cycles::SpeedTrace;
use phhs::model::vehicle::{RoadLoad, Stage};
use phhs::model::Cycle;

use super::abi::{status_name, OK};
use super::instance::Instance;
use super::vars::{self, vr, Values};

/// The stages of a built-in cycle with the default vehicle.
pub fn stages(cycle: Cycle) -> Vec<Stage> {
    RoadLoad::default().stages(&SpeedTrace::builtin(cycle))
}

/// Runs `stages` on an initialized instance from time 0 with
/// `steps_per_stage` communication steps per stage, the communication
/// points computed as multiples of the step (as masters do); returns every
/// readable value after each stage.
pub fn run_stages(inst: &mut Instance, stages: &[Stage], steps_per_stage: u32) -> Vec<Values> {
    let inputs = [vr(vars::SPEED), vr(vars::TORQUE_DEMAND)];
    let mut trace = Vec::with_capacity(stages.len());
    let mut step_index: u64 = 0;
    for stage in stages {
        let s = inst.set_real(&inputs, &[stage.speed_mps, stage.torque_demand_nm]);
        assert_eq!(s, OK, "fmi2SetReal: {}", status_name(s));
        let h = stage.duration_s / f64::from(steps_per_stage);
        for _ in 0..steps_per_stage {
            let t = step_index as f64 * h;
            let s = inst.do_step(t, h);
            assert_eq!(
                s,
                OK,
                "fmi2DoStep at {t} s: {}; log {:?}",
                status_name(s),
                inst.log.all()
            );
            step_index += 1;
        }
        trace.push(inst.values().expect("values readable after a step"));
    }
    trace
}

/// A fresh instance, initialized at time 0, run over `stages`.
pub fn drive(stages: &[Stage], steps_per_stage: u32) -> Vec<Values> {
    let mut inst = Instance::new(super::host::api());
    inst.initialize(0.0);
    run_stages(&mut inst, stages, steps_per_stage)
}

/// The `control.mode` items (modelDescription.xml, type ControlMode).
pub const FIXED: i32 = 1;
pub const DP_SCHEDULE: i32 = 2;
pub const DP_POLICY: i32 = 3;

/// A fresh instance with `control.mode` = `mode` and `control.cycle` =
/// `cycle`, initialized at time 0.
pub fn initialized_in(mode: i32, cycle: Cycle) -> Instance {
    let mut inst = Instance::new(super::host::api());
    let cycle_item = match cycle {
        Cycle::Udds => 1,
        Cycle::Jp1015 => 2,
    };
    let s = inst.set_integer(
        &[vr("control.mode"), vr("control.cycle")],
        &[mode, cycle_item],
    );
    assert_eq!(s, OK, "fmi2SetInteger(control.mode, control.cycle)");
    inst.initialize(0.0);
    let (s, set) = inst.get_integer(&[vr("control.mode"), vr("control.cycle")]);
    assert_eq!((s, set), (OK, vec![mode, cycle_item]));
    inst
}

/// [`drive`] with `control.mode` = `mode` and `control.cycle` = `cycle`.
pub fn drive_in(mode: i32, cycle: Cycle, stages: &[Stage], steps_per_stage: u32) -> Vec<Values> {
    let mut inst = initialized_in(mode, cycle);
    run_stages(&mut inst, stages, steps_per_stage)
}
