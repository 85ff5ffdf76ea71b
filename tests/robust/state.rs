//! FMU state portability and the serialized-state decoder seen from the C
//! ABI: a state serialized by one instance continues bit for bit in another;
//! the same history gives the same bytes in any instance (no addresses,
//! names or callbacks in a blob); every truncation and every single-bit
//! change of a blob is refused with fmi2Error, leaving the instance as it
//! was; handles the FMU did not hand out are refused, not dereferenced.

use std::ptr;

use phhs::model::Cycle;

use crate::support::abi::*;
use crate::support::drive::{initialized_in, run_stages, stages, DP_POLICY, DP_SCHEDULE, FIXED};
use crate::support::host::api;
use crate::support::instance::{Instance, Setup};

/// An instance after the first half of JP 10-15, and the second half.
fn half_way() -> (Instance, Vec<phhs::model::vehicle::Stage>, usize) {
    let cycle = stages(Cycle::Jp1015);
    let (first, second) = cycle.split_at(cycle.len() / 2);
    let mut inst = Instance::new(api());
    inst.initialize(0.0);
    run_stages(&mut inst, first, 1);
    (inst, second.to_vec(), first.len())
}

fn continue_run(
    inst: &mut Instance,
    stages: &[phhs::model::vehicle::Stage],
    offset: usize,
) -> Vec<crate::support::vars::Values> {
    let inputs = [
        crate::support::vars::vr(crate::support::vars::SPEED),
        crate::support::vars::vr(crate::support::vars::TORQUE_DEMAND),
    ];
    stages
        .iter()
        .enumerate()
        .map(|(k, stage)| {
            assert_eq!(
                inst.set_real(&inputs, &[stage.speed_mps, stage.torque_demand_nm]),
                OK
            );
            assert_eq!(inst.do_step((offset + k) as f64, stage.duration_s), OK);
            inst.values().unwrap()
        })
        .collect()
}

#[test]
fn a_serialized_state_continues_bit_for_bit_in_another_instance() {
    let (mut original, rest, offset) = half_way();
    let blob = original.snapshot_bytes();

    // Another instance, with another name and its own history, takes over.
    let setup = Setup {
        instance_name: Some("importer side B".into()),
        ..Setup::default()
    };
    let mut other = Instance::try_new(api(), &setup).unwrap();
    other.initialize(0.0);
    run_stages(&mut other, &stages(Cycle::Udds)[..50], 1);
    let mut state = ptr::null_mut();
    assert_eq!(other.deserialize(&blob, &mut state), OK);
    assert_eq!(other.set_fmu_state(state), OK);
    assert_eq!(other.free_fmu_state(&mut state), OK);
    assert_eq!(other.values(), original.values());

    let expected = continue_run(&mut original, &rest, offset);
    let got = continue_run(&mut other, &rest, offset);
    assert_eq!(got, expected);
}

/// The DP tables are not part of a state: an instance in another mode (no
/// tables decoded) that takes over a dpSchedule or dpPolicy state decodes
/// the ones it now needs and continues bit for bit, and an instance set
/// back to an earlier state of its own repeats what it did from there.
#[test]
fn a_dp_state_continues_bit_for_bit_in_an_instance_without_tables() {
    let cycle = stages(Cycle::Jp1015);
    let (first, second) = cycle.split_at(cycle.len() / 2);
    for mode in [DP_SCHEDULE, DP_POLICY] {
        let mut original = initialized_in(mode, Cycle::Jp1015);
        run_stages(&mut original, first, 1);
        let blob = original.snapshot_bytes();
        let mut here = ptr::null_mut();
        assert_eq!(original.get_fmu_state(&mut here), OK);

        let mut other = initialized_in(FIXED, Cycle::Udds);
        run_stages(&mut other, &stages(Cycle::Udds)[..20], 1);
        let mut state = ptr::null_mut();
        assert_eq!(other.deserialize(&blob, &mut state), OK);
        assert_eq!(other.set_fmu_state(state), OK);
        assert_eq!(other.free_fmu_state(&mut state), OK);
        assert_eq!(other.values(), original.values());

        let expected = continue_run(&mut original, second, first.len());
        let got = continue_run(&mut other, second, first.len());
        assert_eq!(got, expected, "mode {mode}");

        assert_eq!(original.set_fmu_state(here), OK);
        assert_eq!(original.free_fmu_state(&mut here), OK);
        let again = continue_run(&mut original, second, first.len());
        assert_eq!(again, expected, "mode {mode}, set back");
    }
}

#[test]
fn the_same_history_gives_the_same_bytes_in_any_instance() {
    let (mut a, _, _) = half_way();
    let (mut b, _, _) = half_way();
    let blob = a.snapshot_bytes();
    assert_eq!(blob, b.snapshot_bytes());
    // Serializing is repeatable and does not depend on the handle's slot.
    let mut extra = ptr::null_mut();
    assert_eq!(b.get_fmu_state(&mut extra), OK);
    assert_eq!(b.snapshot_bytes(), blob);
    assert_eq!(b.free_fmu_state(&mut extra), OK);
}

#[test]
fn every_truncation_and_every_bit_flip_is_refused() {
    let (mut inst, _, _) = half_way();
    let blob = inst.snapshot_bytes();
    let values = inst.values().unwrap();
    let mut accepted = Vec::new();
    let mut silent = Vec::new();
    let mut check = |inst: &mut Instance, bytes: &[u8], what: String| {
        let start = inst.log_len();
        let mut state = ptr::null_mut();
        let status = inst.deserialize(bytes, &mut state);
        if status != ERROR {
            accepted.push(format!("{what}: {}", status_name(status)));
            inst.free_fmu_state(&mut state);
        } else if !inst.logs_since(start).iter().any(|r| r.status == ERROR) {
            silent.push(what);
        }
    };
    for len in 0..blob.len() {
        check(&mut inst, &blob[..len], format!("truncated to {len} bytes"));
    }
    check(
        &mut inst,
        &[blob.clone(), vec![0]].concat(),
        "one byte appended".into(),
    );
    for i in 0..blob.len() {
        for bit in 0..8 {
            let mut flipped = blob.clone();
            flipped[i] ^= 1 << bit;
            check(&mut inst, &flipped, format!("byte {i} bit {bit} flipped"));
        }
    }
    assert!(
        accepted.is_empty(),
        "{} altered blobs accepted: {accepted:?}",
        accepted.len()
    );
    assert!(silent.is_empty(), "refused without a log line: {silent:?}");
    // The refusals changed no value, and the intact blob still restores.
    assert_eq!(inst.values().unwrap(), values);
    let mut state = ptr::null_mut();
    assert_eq!(inst.deserialize(&blob, &mut state), OK);
    assert_eq!(inst.set_fmu_state(state), OK);
    assert_eq!(inst.free_fmu_state(&mut state), OK);
}

#[test]
fn serializing_checks_buffer_and_handle() {
    let (mut inst, _, _) = half_way();
    let mut state = ptr::null_mut();
    assert_eq!(inst.get_fmu_state(&mut state), OK);
    let (status, size) = inst.serialized_size(state);
    assert_eq!(status, OK);
    let guard = 0xA5u8;
    // A buffer one byte short is refused and left untouched.
    let (status, bytes) = inst.serialize_into(state, size - 1);
    assert_eq!(status, ERROR);
    assert!(bytes.iter().all(|b| *b == guard));
    // Handles the instance did not hand out are refused, not dereferenced.
    for bogus in [0xdead_beef_usize, usize::MAX, 4096] {
        let handle = bogus as FmuState;
        assert_eq!(inst.set_fmu_state(handle), ERROR, "{bogus:#x}");
        assert_eq!(inst.serialized_size(handle).0, ERROR, "{bogus:#x}");
        let mut h = handle;
        assert_eq!(inst.free_fmu_state(&mut h), ERROR, "{bogus:#x}");
    }
    // A freed handle is refused too.
    let mut freed = state;
    assert_eq!(inst.free_fmu_state(&mut freed), OK);
    assert_eq!(inst.set_fmu_state(state), ERROR);
}
