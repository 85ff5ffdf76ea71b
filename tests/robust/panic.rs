//! Panic safety: a panic inside the model reaches the host as fmi2Fatal
//! with a log line, never as an unwind into the host or an abort; the
//! instance then refuses everything but fmi2FreeInstance, and every other
//! instance, and the process, carry on.
//!
//! The panic is forced with the test-only cargo feature `panic-hook`
//! (`cargo test --features panic-hook --test robust panic::`): with it, a
//! `vehicle.torqueDemand` of exactly `f64::MAX` makes fmi2DoStep panic
//! inside the model step. Without the feature this module is not compiled.

use std::thread;

use phhs::instance::PANIC_TRIGGER_TORQUE_NM;

use crate::support::abi::*;
use crate::support::drive::{drive, run_stages, stages};
use crate::support::host::api;
use crate::support::instance::Instance;
use crate::support::vars::{self, vr};

fn panicking_instance() -> Instance {
    let mut inst = Instance::new(api());
    inst.initialize(0.0);
    let s = inst.set_real(
        &[vr(vars::SPEED), vr(vars::TORQUE_DEMAND)],
        &[10.0, PANIC_TRIGGER_TORQUE_NM],
    );
    assert_eq!(s, OK);
    inst
}

#[test]
fn a_panic_becomes_fatal_with_a_log_line_and_the_host_survives() {
    let cycle = stages(phhs::model::Cycle::Jp1015);
    let reference = drive(&cycle, 1);

    // A bystander instance, half-way through the cycle when the panic hits.
    let mut bystander = Instance::new(api());
    bystander.initialize(0.0);
    let (first, second) = cycle.split_at(cycle.len() / 2);
    let mut trace = run_stages(&mut bystander, first, 1);

    let mut inst = panicking_instance();
    let start = inst.log_len();
    assert_eq!(inst.do_step(0.0, 1e-3), FATAL);
    let log = inst.logs_since(start);
    let fatal: Vec<_> = log.iter().filter(|r| r.status == FATAL).collect();
    assert_eq!(fatal.len(), 1, "one fmi2Fatal log line: {log:?}");
    assert_eq!(fatal[0].category.as_deref(), Some("logStatusFatal"));
    assert!(
        fatal[0].text().contains("fmi2DoStep"),
        "{:?}",
        fatal[0].text()
    );
    assert!(fatal[0].text().contains("panic"), "{:?}", fatal[0].text());

    // Fatal: nothing but freeing is accepted any more, and nothing panics.
    assert_eq!(inst.do_step(1e-3, 1e-3), ERROR);
    assert_eq!(inst.reset(), ERROR);
    assert_eq!(inst.get_real(&[vr(vars::SPEED)]).0, ERROR);
    let mut state = std::ptr::null_mut();
    assert_eq!(inst.get_fmu_state(&mut state), ERROR);
    drop(inst);

    // The bystander finishes the cycle exactly as an instance alone does.
    let offset = trace.len();
    for (k, stage) in second.iter().enumerate() {
        let s = bystander.set_real(
            &[vr(vars::SPEED), vr(vars::TORQUE_DEMAND)],
            &[stage.speed_mps, stage.torque_demand_nm],
        );
        assert_eq!(s, OK);
        assert_eq!(bystander.do_step((offset + k) as f64, 1.0), OK);
        trace.push(bystander.values().unwrap());
    }
    assert_eq!(trace, reference);
    // A new instance after the panic behaves as before it.
    assert_eq!(drive(&cycle, 1), reference);
}

/// Panics on several threads at once are each contained in their instance.
#[test]
fn simultaneous_panics_on_many_threads() {
    let handles: Vec<_> = (0..8)
        .map(|_| {
            thread::spawn(|| {
                let mut inst = panicking_instance();
                inst.do_step(0.0, 0.1)
            })
        })
        .collect();
    for handle in handles {
        assert_eq!(handle.join().expect("the host thread survives"), FATAL);
    }
}
