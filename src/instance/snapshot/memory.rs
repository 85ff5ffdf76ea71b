//! The section of the controller's memory in a serialized FMU state (new in
//! format version 2): what the controller remembers between steps, which is
//! no FMI variable, so its layout is written out here rather than taken
//! from the variable table.
//!
//! | bytes | field |
//! |---|---|
//! | 1 | a `dpSchedule` decision is latched (u8, 0 or 1) |
//! | 4 | the latched stage (u32; 0 when none) |
//! | 1 | the latched option (u8, index into the schedule's options; 0 when none) |
//! | 1 | the notices raised so far (u8, bits of [`Notices`]) |
//! | 8 | departure from the cycle: time since the start of the run, s (0 until departed) |
//! | 8 | departure: the vehicle speed, m/s (0 until departed) |
//! | 8 | departure: the cycle's speed, m/s (0 until departed) |

use crate::model::control::baked_schedule_shape;
use crate::model::{ControlMemory, ControlMode, Notices, Params};
use crate::variables::names;

use super::Reader;

/// Size of the controller's memory in the payload.
pub const CONTROL_MEMORY_LEN: usize = 1 + 4 + 1 + 1 + 3 * 8;

/// Writes the controller's memory (see the table in the module documentation).
pub fn write(out: &mut Vec<u8>, memory: &ControlMemory) {
    out.push(u8::from(memory.latched_stage.is_some()));
    out.extend_from_slice(&memory.latched_stage.unwrap_or(0).to_le_bytes());
    out.push(memory.latched_option);
    out.push(memory.raised.bits());
    for value in [
        memory.departure_time_s,
        memory.departure_speed_mps,
        memory.departure_cycle_speed_mps,
    ] {
        out.extend_from_slice(&value.to_le_bytes());
    }
}

/// Reads what [`write`] writes; anything it never writes (a flag other than
/// 0 or 1, a stage or option without a latch, an unknown notice) is
/// refused, so an accepted blob encodes back to itself.
pub fn read(r: &mut Reader) -> Result<ControlMemory, String> {
    let latched = r.u8("latch flag")?;
    let stage = r.u32("latched stage")?;
    let latched_option = r.u8("latched option")?;
    let latched_stage = match latched {
        0 if stage == 0 && latched_option == 0 => None,
        0 => return Err(
            "serialized FMU state has a latched stage or option although no decision is latched"
                .to_owned(),
        ),
        1 => Some(stage),
        other => {
            return Err(format!(
                "serialized FMU state has latch flag {other}; 0 or 1 expected"
            ))
        }
    };
    let bits = r.u8("notices")?;
    let raised = Notices::from_bits(bits);
    if raised.bits() != bits {
        return Err(format!(
            "serialized FMU state has notice bits {bits:#04x}; only {:#04x} are defined",
            Notices::from_bits(u8::MAX).bits()
        ));
    }
    let departure_time_s = r.real("departure time")?;
    let departure_speed_mps = r.real("departure speed")?;
    let departure_cycle_speed_mps = r.real("departure cycle speed")?;
    Ok(ControlMemory {
        latched_stage,
        latched_option,
        raised,
        departure_time_s,
        departure_speed_mps,
        departure_cycle_speed_mps,
    })
}

/// The controller's memory is one that a run in `params`' control mode can
/// have: a latched decision only in `dpSchedule`, on a stage of its cycle
/// and an option of its schedule; each notice only in a mode that raises
/// it; the departure only once it is noticed.
pub fn validate(memory: &ControlMemory, params: &Params) -> Result<(), String> {
    let mode = params.control_mode;
    let schedule_only = [Notices::DEPARTED_FROM_CYCLE, Notices::PAST_END_OF_CYCLE];
    let dp_mode = matches!(mode, ControlMode::DpSchedule | ControlMode::DpPolicy);
    let raised_elsewhere = memory.raised.iter().find(|&notice| {
        let schedule_notice = schedule_only.contains(&notice);
        !dp_mode || (schedule_notice && mode != ControlMode::DpSchedule)
    });
    if let Some(notice) = raised_elsewhere {
        return Err(format!(
            "serialized FMU state has notice {:#04x} raised, which {} never raises",
            notice.bits(),
            names::mode_setting(mode)
        ));
    }
    let departure = [
        memory.departure_time_s,
        memory.departure_speed_mps,
        memory.departure_cycle_speed_mps,
    ];
    let departed = memory.raised.contains(Notices::DEPARTED_FROM_CYCLE);
    if departure
        .iter()
        .any(|&v| v < 0.0 || (!departed && v != 0.0))
    {
        return Err(format!(
            "serialized FMU state has a departure from the cycle (t = {} s, {} m/s, cycle {} m/s) \
             that {}",
            departure[0],
            departure[1],
            departure[2],
            if departed {
                "is negative"
            } else {
                "was never noticed"
            }
        ));
    }
    let Some(stage) = memory.latched_stage else {
        return Ok(());
    };
    if mode != ControlMode::DpSchedule {
        return Err(format!(
            "serialized FMU state has a latched dpSchedule decision, but {}",
            names::mode_setting(mode)
        ));
    }
    let cycle = params.control_cycle;
    let (stages, options) =
        baked_schedule_shape(cycle).map_err(|e| format!("serialized FMU state: {e}"))?;
    if stage as usize >= stages || usize::from(memory.latched_option) >= options {
        return Err(format!(
            "serialized FMU state has option {} latched at stage {stage}; the {} schedule has \
             {stages} stages of {options} options",
            memory.latched_option,
            cycle.name(),
        ));
    }
    Ok(())
}

#[cfg(test)]
pub mod tests {
    use super::super::tests::{sample, GUID};
    use super::super::{checksum, decode, encode, Snapshot, CHECKSUM_LEN};
    use super::*;

    /// A `dpSchedule` run mid-stage, having departed from its cycle.
    pub fn scheduled() -> Snapshot {
        let mut s = sample();
        s.params.control_mode = ControlMode::DpSchedule;
        s.model_state.control = ControlMemory {
            latched_stage: Some(200),
            latched_option: 17,
            raised: Notices::DEPARTED_FROM_CYCLE,
            departure_time_s: 150.25,
            departure_speed_mps: 10.5,
            departure_cycle_speed_mps: 9.75,
        };
        s
    }

    /// Where the controller's memory starts in `blob`: the last section.
    fn memory_start(blob: &[u8]) -> usize {
        blob.len() - CHECKSUM_LEN - CONTROL_MEMORY_LEN
    }

    #[test]
    fn the_controller_memory_round_trips() {
        let s = scheduled();
        let blob = encode(&s, GUID);
        assert_eq!(decode(&blob, GUID), Ok(s));
        let memory = &blob[memory_start(&blob)..][..CONTROL_MEMORY_LEN];
        assert_eq!(memory[0], 1);
        assert_eq!(memory[1..5], 200u32.to_le_bytes());
        assert_eq!(memory[5], 17);
        assert_eq!(memory[6], Notices::DEPARTED_FROM_CYCLE.bits());
        assert_eq!(memory[7..15], 150.25f64.to_le_bytes());
        let mut policy = sample();
        policy.params.control_mode = ControlMode::DpPolicy;
        policy.model_state.control.raised = Notices::PARAMETERS_DIFFER;
        assert_eq!(decode(&encode(&policy, GUID), GUID), Ok(policy));
    }

    #[test]
    fn impossible_controller_memories_are_refused() {
        type Change = fn(&mut Snapshot);
        let cases: [(Change, &str); 9] = [
            (
                |s| s.model_state.control.latched_stage = Some(1_000_000),
                "stages",
            ),
            (|s| s.model_state.control.latched_option = 200, "options"),
            (
                |s| s.params.control_mode = ControlMode::Fixed,
                "never raises",
            ),
            (
                |s| {
                    s.params.control_mode = ControlMode::DpPolicy;
                    s.model_state.control.raised = Notices::NONE;
                    s.model_state.control.departure_time_s = 0.0;
                    s.model_state.control.departure_speed_mps = 0.0;
                    s.model_state.control.departure_cycle_speed_mps = 0.0;
                },
                "latched dpSchedule decision",
            ),
            (
                |s| s.model_state.control.raised = Notices::NONE,
                "never noticed",
            ),
            (
                |s| s.model_state.control.departure_speed_mps = -1.0,
                "negative",
            ),
            (
                |s| s.model_state.control.raised = Notices::PAST_END_OF_CYCLE,
                "never noticed",
            ),
            (
                |s| {
                    s.params.control_mode = ControlMode::DpPolicy;
                    s.model_state.control.latched_stage = None;
                    s.model_state.control.latched_option = 0;
                },
                "never raises",
            ),
            (
                |s| s.model_state.control.departure_time_s = f64::INFINITY,
                "non-finite departure",
            ),
        ];
        for (change, reason) in cases {
            let mut s = scheduled();
            change(&mut s);
            let err = decode(&encode(&s, GUID), GUID).unwrap_err();
            assert!(err.contains(reason), "{reason}: {err}");
        }
        // What the encoder never writes.
        let blob = encode(&scheduled(), GUID);
        let memory = memory_start(&blob);
        let reseal = |mut bytes: Vec<u8>| {
            let n = bytes.len() - CHECKSUM_LEN;
            let sum = checksum(&bytes[..n]);
            bytes[n..].copy_from_slice(&sum);
            bytes
        };
        let mut flag = blob.clone();
        flag[memory] = 2;
        assert!(decode(&reseal(flag), GUID)
            .unwrap_err()
            .contains("latch flag 2"));
        let mut unlatched = blob.clone();
        unlatched[memory] = 0;
        assert!(decode(&reseal(unlatched), GUID)
            .unwrap_err()
            .contains("no decision is latched"));
        let mut unknown = blob.clone();
        unknown[memory + 6] |= 0x80;
        assert!(decode(&reseal(unknown), GUID)
            .unwrap_err()
            .contains("notice bits 0x81"));
    }
}
