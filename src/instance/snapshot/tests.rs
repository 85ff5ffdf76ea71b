//! The tests of the serialized form: framing, the table's sections, the
//! checks of what a blob may hold.

use super::memory::tests::scheduled;
use super::*;
use crate::model::{ControlMode, Cycle};

pub const GUID: &str = "{01234567-89ab-cdef-0123-456789abcdef}";

/// A snapshot in step-complete state, in `external` mode.
pub fn sample() -> Snapshot {
    let params = Params {
        control_mode: ControlMode::External,
        control_cycle: Cycle::Jp1015,
        vehicle_mass_kg: 4000.5,
        initial_pressure_pa: 12.25e6,
        ..Params::default()
    };
    Snapshot {
        lifecycle: Lifecycle::StepComplete,
        clock: Clock {
            now_ticks: 12_345_678_901,
            start_ticks: -5,
            stop_ticks: Some(99_000_000_000),
        },
        params,
        inputs: Inputs {
            speed_mps: 10.5,
            torque_demand_nm: -2000.25,
            displacement_command_m3_per_rev: 3e-5,
            ratio_command: 5.0,
        },
        model_state: State {
            gas_volume_m3: 0.0187,
            stored_energy_j: 20e3,
            energy: Energies {
                braking_j: 1.0,
                recovered_j: 0.5,
                reused_j: 0.25,
                friction_j: 0.125,
                traction_j: 2.0,
                motor_j: 1.5,
                losses_j: 0.0625,
                discharged_j: 0.3,
            },
            control: ControlMemory::default(),
        },
    }
}

/// `blob` in the layout of format version 1: without the controller's
/// memory (its last section), resealed.
fn as_version_1(blob: &[u8]) -> Vec<u8> {
    let payload_start = payload_offset(GUID.len());
    let memory_start = blob.len() - CHECKSUM_LEN - CONTROL_MEMORY_LEN;
    let mut old = blob[..memory_start].to_vec();
    old[8..10].copy_from_slice(&1u16.to_le_bytes());
    let old_len = (memory_start - payload_start) as u32;
    old[payload_start - 4..payload_start].copy_from_slice(&old_len.to_le_bytes());
    let sum = checksum(&old);
    old.extend_from_slice(&sum);
    old
}

#[test]
fn payload_length_matches_the_documented_table() {
    assert_eq!(CONTROL_MEMORY_LEN, 31);
    assert_eq!(payload_offset(GUID.len()), 8 + 2 + 2 + 38 + 4);
    assert_eq!(
        encode(&sample(), GUID).len(),
        8 + 2 + 2 + 38 + 4 + 298 + 31 + 8
    );
    let payload_len = &encode(&sample(), GUID)[payload_offset(GUID.len()) - 4..][..4];
    assert_eq!(payload_len, 329u32.to_le_bytes());
}

#[test]
fn version_1_blobs_are_refused_with_the_reason() {
    for s in [sample(), scheduled()] {
        let old = as_version_1(&encode(&s, GUID));
        let err = decode(&old, GUID).unwrap_err();
        assert!(
            err.starts_with(
                "serialized FMU state has format version 1, written by an earlier build"
            ) && err.contains("controller's memory")
                && err.contains("reads version 2"),
            "{err}"
        );
    }
}

#[test]
fn round_trip() {
    let s = sample();
    let blob = encode(&s, GUID);
    assert_eq!(decode(&blob, GUID), Ok(s));
    let mut no_stop = s;
    no_stop.clock.stop_ticks = None;
    assert_eq!(decode(&encode(&no_stop, GUID), GUID), Ok(no_stop));
}

/// Every parameter, input and state output of the variable table
/// travels in a blob: the layout is the table's.
#[test]
fn every_variable_of_the_table_round_trips() {
    let mut s = sample();
    // Parameters are checked only once initialization has ended.
    s.lifecycle = Lifecycle::Instantiated;
    for (vr, v) in VARIABLES.iter().enumerate() {
        let value = vr as f64 + 0.25;
        match v.access {
            Access::RealParameter(_, _, set) => set(&mut s.params, value),
            Access::RealInput(_, _, set) => set(&mut s.inputs, value),
            Access::StateOutput(_, set) => set(&mut s.model_state, value),
            Access::EnumParameter(_, t, _, set) => {
                assert!(set(&mut s.params, t.items[t.items.len() - 1].1));
            }
            _ => {}
        }
    }
    assert_eq!(decode(&encode(&s, GUID), GUID), Ok(s));
}

#[test]
fn every_truncation_is_rejected() {
    let blob = encode(&sample(), GUID);
    for len in 0..blob.len() {
        assert!(decode(&blob[..len], GUID).is_err(), "length {len}");
    }
    let mut longer = blob.clone();
    longer.push(0);
    assert!(decode(&longer, GUID).is_err());
}

#[test]
fn corrupt_framing_is_rejected() {
    let blob = encode(&sample(), GUID);
    let mut magic = blob.clone();
    magic[0] ^= 0xff;
    assert!(decode(&magic, GUID).unwrap_err().contains("magic"));
    let mut version = blob.clone();
    version[8] = 3;
    assert!(decode(&version, GUID).unwrap_err().contains("version"));
    let mut guid = blob.clone();
    guid[13] ^= 0x01;
    assert!(decode(&guid, GUID).unwrap_err().contains("GUID"));
    let other = "{11111111-89ab-cdef-0123-456789abcdef}";
    assert!(decode(&blob, other).unwrap_err().contains("GUID"));
    let mut guid_len = blob.clone();
    guid_len[10] = 200;
    assert!(decode(&guid_len, GUID).is_err());
    let payload_len_at = 12 + GUID.len();
    let mut payload_len = blob.clone();
    payload_len[payload_len_at] ^= 0x01;
    assert!(decode(&payload_len, GUID).unwrap_err().contains("payload"));
}

#[test]
fn times_out_of_order_are_rejected() {
    for (now_ticks, start_ticks, stop_ticks) in [
        (-6, -5, None),
        (5, 0, Some(4)),
        (0, 5, Some(4)),
        (0, 0, Some(-1)),
    ] {
        let mut s = sample();
        s.clock = Clock {
            now_ticks,
            start_ticks,
            stop_ticks,
        };
        let err = decode(&encode(&s, GUID), GUID).unwrap_err();
        assert!(err.contains("before its start time"), "{err}");
    }
}

#[test]
fn the_most_negative_time_is_rejected() {
    let mut s = sample();
    s.clock.start_ticks = i64::MIN;
    let err = decode(&encode(&s, GUID), GUID).unwrap_err();
    assert!(err.contains("time beyond"), "{err}");
}

#[test]
fn every_bit_flip_is_rejected() {
    let blob = encode(&sample(), GUID);
    for i in 0..blob.len() {
        for bit in 0..8 {
            let mut flipped = blob.clone();
            flipped[i] ^= 1 << bit;
            assert!(decode(&flipped, GUID).is_err(), "byte {i} bit {bit}");
        }
    }
}

#[test]
fn invalid_values_are_rejected() {
    let blob = encode(&sample(), GUID);
    let p = payload_offset(GUID.len());
    let mut lifecycle = blob.clone();
    lifecycle[p] = 42;
    assert!(decode(&lifecycle, GUID).unwrap_err().contains("lifecycle"));
    let mut fatal = blob.clone();
    fatal[p] = Lifecycle::Fatal as u8;
    assert!(decode(&fatal, GUID).unwrap_err().contains("fatal"));
    let mut stop_flag = blob.clone();
    stop_flag[p + 17] = 7;
    assert!(decode(&stop_flag, GUID).unwrap_err().contains("stop"));
    let mut mode = blob.clone();
    mode[p + 26] = 9;
    assert!(decode(&mode, GUID).unwrap_err().contains("control.mode"));
    let mut cycle = blob.clone();
    cycle[p + 30] = 0;
    assert!(decode(&cycle, GUID).unwrap_err().contains("control.cycle"));
    let first_real = p + 34;
    let mut nan = blob.clone();
    nan[first_real..first_real + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(decode(&nan, GUID).unwrap_err().contains("non-finite"));
}

#[test]
fn inconsistent_parameters_are_rejected_after_initialization_only() {
    let mut s = sample();
    s.params.min_pressure_pa = 1e6;
    let err = decode(&encode(&s, GUID), GUID).unwrap_err();
    assert!(err.contains("accumulator.minPressure"), "{err}");
    s.lifecycle = Lifecycle::Instantiated;
    assert_eq!(decode(&encode(&s, GUID), GUID), Ok(s));
    // The error state after a refused initialization holds such
    // parameters too, and its saved state must read back.
    s.lifecycle = Lifecycle::Error;
    assert_eq!(decode(&encode(&s, GUID), GUID), Ok(s));
}

#[test]
fn negative_speed_and_empty_gas_are_rejected() {
    let mut s = sample();
    s.inputs.speed_mps = -1.0;
    assert!(decode(&encode(&s, GUID), GUID)
        .unwrap_err()
        .contains("vehicle.speed"));
    let mut s = sample();
    s.model_state.gas_volume_m3 = 0.0;
    assert!(decode(&encode(&s, GUID), GUID)
        .unwrap_err()
        .contains("gas volume"));
}
