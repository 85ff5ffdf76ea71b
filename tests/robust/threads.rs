//! Threads: instances are independent whatever thread they run on. Eight
//! instances in eight threads, each driving a cycle, give results
//! bit-identical to one instance alone, in the fixed mode and in the DP
//! modes (each instance decoding its own tables); an instance can be created, stepped
//! and freed on different threads; instantiating and freeing concurrently
//! from many threads leaves every instance intact.

use std::sync::{mpsc, Arc, Barrier};
use std::thread;

use phhs::model::Cycle;

use crate::support::abi::*;
use crate::support::drive::{drive, drive_in, run_stages, stages, DP_POLICY, DP_SCHEDULE};
use crate::support::host::api;
use crate::support::instance::Instance;
use crate::support::vars::{self, vr};

const THREADS: usize = 8;
/// Ten steps of 0.1 s per 1 s stage: 13 690 steps on UDDS.
const STEPS_PER_STAGE: u32 = 10;

#[test]
fn eight_threads_match_one_instance_alone_bit_for_bit() {
    let cycles = [Cycle::Udds, Cycle::Jp1015];
    let alone: Vec<_> = cycles
        .iter()
        .map(|c| drive(&stages(*c), STEPS_PER_STAGE))
        .collect();
    let start = Arc::new(Barrier::new(THREADS));
    let handles: Vec<_> = (0..THREADS)
        .map(|i| {
            let start = Arc::clone(&start);
            thread::spawn(move || {
                let cycle = [Cycle::Udds, Cycle::Jp1015][i % 2];
                let stages = stages(cycle);
                // Start together so the instances really run side by side.
                start.wait();
                drive(&stages, STEPS_PER_STAGE)
            })
        })
        .collect();
    for (i, handle) in handles.into_iter().enumerate() {
        let trace = handle.join().expect("a driving thread panicked");
        let reference = &alone[i % 2];
        assert_eq!(trace.len(), reference.len());
        for (k, (got, want)) in trace.iter().zip(reference).enumerate() {
            assert!(
                got == want,
                "thread {i}, stage {k}: differs from the instance alone: {:?}",
                want.differences(got)
            );
        }
    }
}

/// The DP modes, each instance with tables of its own: dpSchedule on both
/// baked cycles and dpPolicy on both, two threads each, side by side.
#[test]
fn eight_threads_in_the_dp_modes_match_one_instance_alone_bit_for_bit() {
    let runs = [
        (DP_SCHEDULE, Cycle::Udds),
        (DP_SCHEDULE, Cycle::Jp1015),
        (DP_POLICY, Cycle::Udds),
        (DP_POLICY, Cycle::Jp1015),
    ];
    let alone: Vec<_> = runs
        .iter()
        .map(|&(mode, cycle)| drive_in(mode, cycle, &stages(cycle), 1))
        .collect();
    let start = Arc::new(Barrier::new(THREADS));
    let handles: Vec<_> = (0..THREADS)
        .map(|i| {
            let start = Arc::clone(&start);
            let (mode, cycle) = runs[i % runs.len()];
            thread::spawn(move || {
                let stages = stages(cycle);
                start.wait();
                drive_in(mode, cycle, &stages, 1)
            })
        })
        .collect();
    for (i, handle) in handles.into_iter().enumerate() {
        let trace = handle.join().expect("a driving thread panicked");
        let reference = &alone[i % runs.len()];
        assert_eq!(trace.len(), reference.len());
        for (k, (got, want)) in trace.iter().zip(reference).enumerate() {
            assert!(
                got == want,
                "thread {i} ({:?}), stage {k}: differs from the instance alone: {:?}",
                runs[i % runs.len()],
                want.differences(got)
            );
        }
    }
}

/// Each phase of an instance's life on another thread: instantiate on the
/// first, initialize on the second, step half the cycle on the third and
/// the rest on the fourth, free on the fifth. The result equals a run on
/// one thread.
#[test]
fn an_instance_can_move_between_threads() {
    let stages = stages(Cycle::Jp1015);
    let reference = drive(&stages, 1);
    let (first, second) = stages.split_at(stages.len() / 2);
    let (first, second) = (first.to_vec(), second.to_vec());

    let inst = thread::spawn(|| Instance::new(api())).join().unwrap();
    let inst = thread::spawn(move || {
        let mut inst = inst;
        inst.initialize(0.0);
        inst
    })
    .join()
    .unwrap();
    let (mut inst, mut trace) = thread::spawn(move || {
        let mut inst = inst;
        let trace = run_stages(&mut inst, &first, 1);
        (inst, trace)
    })
    .join()
    .unwrap();
    let offset = trace.len();
    let (inst, rest) = thread::spawn(move || {
        let inputs = [vr(vars::SPEED), vr(vars::TORQUE_DEMAND)];
        let mut rest = Vec::new();
        for (k, stage) in second.iter().enumerate() {
            let t = (offset + k) as f64 * stage.duration_s;
            assert_eq!(
                inst.set_real(&inputs, &[stage.speed_mps, stage.torque_demand_nm]),
                OK
            );
            assert_eq!(inst.do_step(t, stage.duration_s), OK);
            rest.push(inst.values().unwrap());
        }
        (inst, rest)
    })
    .join()
    .unwrap();
    trace.extend(rest);
    thread::spawn(move || drop(inst)).join().unwrap();
    assert_eq!(trace, reference);
}

/// Many threads instantiate, use and free instances at once, and hand
/// instances to each other to free; every instance works throughout.
#[test]
fn concurrent_instantiate_and_free() {
    const CYCLES: usize = 150;
    let (to_freer, freer_inbox) = mpsc::channel::<Instance>();
    let freer = thread::spawn(move || {
        let mut freed = 0;
        for inst in freer_inbox {
            drop(inst);
            freed += 1;
        }
        freed
    });
    let workers: Vec<_> = (0..THREADS)
        .map(|i| {
            let to_freer = to_freer.clone();
            thread::spawn(move || {
                for k in 0..CYCLES {
                    let mut inst = Instance::new(api());
                    inst.initialize(0.0);
                    let speed = 5.0 + i as f64;
                    let s = inst.set_real(
                        &[vr(vars::SPEED), vr(vars::TORQUE_DEMAND)],
                        &[speed, -1500.0],
                    );
                    assert_eq!(s, OK);
                    assert_eq!(inst.do_step(0.0, 0.5), OK);
                    assert_eq!(inst.get_real_one(vr(vars::SPEED)), speed);
                    assert!(inst.get_real_one(vr("energy.braking")) > 0.0);
                    if k % 2 == 0 {
                        to_freer.send(inst).expect("the freeing thread is alive");
                    }
                }
            })
        })
        .collect();
    drop(to_freer);
    for worker in workers {
        worker.join().expect("a worker thread panicked");
    }
    assert_eq!(freer.join().unwrap(), THREADS * CYCLES / 2);
}
