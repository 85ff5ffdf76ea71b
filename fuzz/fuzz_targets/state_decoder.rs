//! The serialized-FMU-state decoder, fed bytes an importer could hand to
//! fmi2DeSerializeFMUstate. The first byte picks how the rest is used:
//!
//! * 0: the bytes as they are (framing: magic, version, GUID, lengths);
//! * 1: a genuine blob from a short run, altered by the bytes (flips,
//!   overwrites, truncation); an altered blob must be refused;
//! * 2: the bytes as the payload of a correctly framed blob with a correct
//!   checksum, as a deliberate forger would write it: the decoder's value
//!   checks are all that stand between it and the model.
//!
//! Whatever is accepted must serialize back to the same bytes, restore with
//! fmi2SetFMUstate and run on without fmi2Fatal or a non-finite output;
//! whatever is refused is refused with fmi2Error and a log line.
#![no_main]

mod linked;

use std::ptr;

use libfuzzer_sys::fuzz_target;
use sha2::{Digest, Sha256};

use linked::robust::abi::*;
use linked::robust::instance::Instance;
use linked::robust::vars::{self, vr};
use phhs::instance::snapshot::{payload_offset, CHECKSUM_LEN, FORMAT_VERSION, MAGIC};

fn stepped() -> Instance {
    let mut inst = Instance::new(&linked::API);
    inst.initialize(0.0);
    let s = inst.set_real(
        &[vr(vars::SPEED), vr(vars::TORQUE_DEMAND)],
        &[15.0, -2500.0],
    );
    assert_eq!(s, OK);
    for k in 0..3 {
        assert_eq!(inst.do_step(f64::from(k), 1.0), OK);
    }
    inst
}

/// The payload length of a genuine blob of this build.
fn genuine_payload_len(genuine: &[u8]) -> usize {
    genuine.len() - payload_offset(phhs::description::guid().len()) - CHECKSUM_LEN
}

fn header(payload_len: usize) -> Vec<u8> {
    let guid = phhs::description::guid();
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(guid.len() as u16).to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(payload_len as u32).to_le_bytes());
    out
}

/// `payload` padded or cut to `payload_len` bytes, framed and sealed.
fn sealed(payload: &[u8], payload_len: usize) -> Vec<u8> {
    let mut out = header(payload_len);
    let mut body = payload.to_vec();
    body.resize(payload_len, 0);
    out.extend_from_slice(&body);
    let digest = Sha256::digest(&out);
    out.extend_from_slice(&digest[..CHECKSUM_LEN]);
    out
}

fn altered(original: &[u8], edits: &[u8]) -> Vec<u8> {
    let mut blob = original.to_vec();
    for edit in edits.chunks(3) {
        match edit {
            [0, len, _] => blob.truncate(usize::from(*len) * blob.len() / 256),
            [at, mask, ..] => {
                if !blob.is_empty() {
                    let i = usize::from(*at) * 2 % blob.len();
                    blob[i] ^= *mask;
                }
            }
            [byte] => blob.push(*byte),
            [] => {}
        }
    }
    blob
}

/// Outputs finite wherever the state allows reading them.
fn check_values(inst: &mut Instance, when: &str) {
    let (status, values) = inst.get_real(&vars::real_outputs());
    assert!(status != FATAL, "fmi2GetReal fatal {when}");
    if status == OK {
        if let Some((vr, v)) = vars::real_outputs()
            .iter()
            .zip(&values)
            .find(|(_, v)| !v.is_finite())
        {
            panic!("{} = {v} {when}", vars::name(*vr));
        }
    }
}

/// Runs an instance on from a restored state: nothing may be fatal.
fn run_on(inst: &mut Instance) {
    check_values(inst, "after fmi2SetFMUstate");
    let mut now = f64::NAN;
    // SAFETY: `now` is a valid out-pointer.
    let status = unsafe { (inst.api.get_real_status)(inst.c, LAST_SUCCESSFUL_TIME, &mut now) };
    assert!(status != FATAL);
    for h in [1e-3, 0.5, 10.0] {
        if !now.is_finite() {
            break;
        }
        let status = inst.do_step(now, h);
        assert!(
            matches!(status, OK | ERROR),
            "fmi2DoStep: {}",
            status_name(status)
        );
        check_values(inst, "after a step from a restored state");
        if status != OK {
            break;
        }
        // SAFETY: as above.
        unsafe { (inst.api.get_real_status)(inst.c, LAST_SUCCESSFUL_TIME, &mut now) };
    }
    assert_eq!(inst.reset(), OK, "fmi2Reset after a restored state");
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut inst = stepped();
    let original = inst.snapshot_bytes();
    let blob = match mode % 3 {
        0 => rest.to_vec(),
        1 => altered(&original, rest),
        _ => sealed(rest, genuine_payload_len(&original)),
    };
    let start = inst.log_len();
    let mut state = ptr::null_mut();
    let status = inst.deserialize(&blob, &mut state);
    match status {
        OK => {
            assert!(
                mode % 3 != 1 || blob == original,
                "an altered blob was accepted ({} bytes)",
                blob.len()
            );
            let again = inst.serialize(state);
            assert_eq!(
                again, blob,
                "an accepted blob does not serialize back to itself"
            );
            assert_eq!(inst.set_fmu_state(state), OK);
            assert_eq!(inst.free_fmu_state(&mut state), OK);
            run_on(&mut inst);
        }
        ERROR => assert!(
            inst.logs_since(start).iter().any(|r| r.status == ERROR),
            "refused without a log line"
        ),
        other => panic!("fmi2DeSerializeFMUstate returned {}", status_name(other)),
    }
});
