//! Long runs: 10^7 communication steps of 1 ms (10^4 s, seven UDDS cycles
//! back to back) keep the FMU's time exact and its energy balance closed,
//! and end where the same drive in 1 s steps ends. The accumulating-master
//! run takes 10^6 steps, 10^7 with `PHHS_LONG=1`.

use phhs::model::Cycle;

use crate::support::abi::*;
use crate::support::drive::stages;
use crate::support::host::api;
use crate::support::instance::Instance;
use crate::support::vars::{self, vr};

const LONG_RUN_STEPS: u64 = 10_000_000;

fn accumulating_run_steps() -> u64 {
    if std::env::var_os("PHHS_LONG").is_some() {
        10_000_000
    } else {
        1_000_000
    }
}

const STEP_S: f64 = 1e-3;

fn last_successful_time(inst: &Instance) -> f64 {
    let mut time = f64::NAN;
    // SAFETY: `time` is a valid out-pointer.
    let s = unsafe { (inst.api.get_real_status)(inst.c, LAST_SUCCESSFUL_TIME, &mut time) };
    assert_eq!(s, OK);
    time
}

/// The UDDS stages, repeated as often as `total_s` needs.
fn repeated_udds(total_s: f64) -> Vec<(f64, f64)> {
    let cycle = stages(Cycle::Udds);
    cycle
        .iter()
        .cycle()
        .take(total_s.round() as usize)
        .map(|s| (s.speed_mps, s.torque_demand_nm))
        .collect()
}

struct Energies {
    accumulator_j: f64,
    braking_j: f64,
    recovered_j: f64,
    reused_j: f64,
    friction_j: f64,
    traction_j: f64,
    losses_j: f64,
    discharged_j: f64,
}

fn energies(inst: &mut Instance) -> Energies {
    let names = [
        "accumulator.energy",
        "energy.braking",
        "energy.recovered",
        "energy.reused",
        "energy.friction",
        "energy.traction",
        "energy.losses",
        "energy.discharged",
    ];
    let vrs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let (s, v) = inst.get_real(&vrs);
    assert_eq!(s, OK);
    assert!(v.iter().all(|x| x.is_finite()), "{names:?} = {v:?}");
    Energies {
        accumulator_j: v[0],
        braking_j: v[1],
        recovered_j: v[2],
        reused_j: v[3],
        friction_j: v[4],
        traction_j: v[5],
        losses_j: v[6],
        discharged_j: v[7],
    }
}

/// Drives `inputs` (one pair per second) in steps of `step_s`; the master
/// computes each communication point as a multiple of its step, or, with
/// `accumulate`, adds the step to a running sum as many masters do.
fn run(inputs: &[(f64, f64)], step_s: f64, accumulate: bool) -> (Instance, u64, f64) {
    let mut inst = Instance::new(api());
    inst.initialize(0.0);
    let per_second = (1.0 / step_s).round() as u64;
    let vrs = [vr(vars::SPEED), vr(vars::TORQUE_DEMAND)];
    let (mut k, mut t_sum) = (0u64, 0.0f64);
    for &(speed, torque) in inputs {
        assert_eq!(inst.set_real(&vrs, &[speed, torque]), OK);
        for _ in 0..per_second {
            let t = if accumulate { t_sum } else { k as f64 * step_s };
            let s = inst.do_step(t, step_s);
            if s != OK {
                panic!(
                    "step {k} at {t} s: {}; log {:?}",
                    status_name(s),
                    inst.log.all()
                );
            }
            k += 1;
            t_sum += step_s;
        }
    }
    (inst, k, t_sum)
}

#[test]
fn ten_million_millisecond_steps_keep_time_exact_and_energy_balanced() {
    let steps = LONG_RUN_STEPS;
    let inputs = repeated_udds(steps as f64 * STEP_S);
    let (mut inst, done, _) = run(&inputs, STEP_S, false);
    assert_eq!(done, steps);
    // Integer ticks: the end is exactly the double nearest to steps * 1 ms.
    let expected_end_s = steps as f64 / 1000.0;
    assert_eq!(last_successful_time(&inst), expected_end_s);
    assert_eq!(inst.do_step(expected_end_s, STEP_S), OK);

    let e = energies(&mut inst);
    let start = {
        let mut fresh = Instance::new(api());
        fresh.initialize(0.0);
        energies(&mut fresh).accumulator_j
    };
    let stored_change = e.accumulator_j - start;
    let throughput = e.braking_j + e.traction_j;
    assert!(e.braking_j > 0.0 && e.recovered_j > 0.0 && e.reused_j > 0.0);
    // What went in at the wheels minus what left equals what is stored.
    let implied = e.braking_j - e.friction_j - e.losses_j - e.reused_j;
    let tolerance = 1e-9 * throughput;
    assert!(
        (implied - stored_change).abs() <= tolerance,
        "energy balance off by {} J after {steps} steps (throughput {throughput} J)",
        implied - stored_change
    );
    assert!(
        (e.recovered_j - e.discharged_j - stored_change).abs() <= tolerance,
        "recovered - discharged = {} J, stored change = {stored_change} J",
        e.recovered_j - e.discharged_j
    );

    // The same drive in 1 s steps ends in the same place: the result does
    // not depend on how the master splits time.
    let (mut coarse, _, _) = run(&inputs, 1.0, false);
    let c = energies(&mut coarse);
    for (name, fine, coarse) in [
        ("accumulator.energy", e.accumulator_j, c.accumulator_j),
        ("energy.recovered", e.recovered_j, c.recovered_j),
        ("energy.reused", e.reused_j, c.reused_j),
        ("energy.friction", e.friction_j, c.friction_j),
    ] {
        assert!(
            (fine - coarse).abs() <= 1e-9 * throughput,
            "{name}: {fine} J in 1 ms steps, {coarse} J in 1 s steps"
        );
    }
}

/// A master that accumulates its time in floating point drifts off the
/// exact multiples; the FMU follows it within its 1e-9 relative tolerance
/// and never refuses a step.
#[test]
fn an_accumulating_master_is_followed() {
    let steps = accumulating_run_steps();
    let inputs = repeated_udds(steps as f64 * STEP_S);
    let (inst, done, t_sum) = run(&inputs, STEP_S, true);
    assert_eq!(done, steps);
    let end = last_successful_time(&inst);
    assert!(
        (end - t_sum).abs() <= 1e-9,
        "FMU at {end} s, master at {t_sum} s"
    );
}
