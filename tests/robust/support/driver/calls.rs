//! Performing a program's calls on the FMU through the raw ABI, with the
//! good and bad arguments the program asks for.

use std::ptr;

use super::super::abi::*;
use super::program::{Corruption, Nulls, Op, SizeMode};
use super::{ticks, Outcome, Run};

fn nullable<T>(items: &[T], null: bool) -> *const T {
    if null {
        ptr::null()
    } else {
        items.as_ptr()
    }
}

fn nullable_mut<T>(items: &mut [T], null: bool) -> *mut T {
    if null {
        ptr::null_mut()
    } else {
        items.as_mut_ptr()
    }
}

fn corrupt(bytes: &[u8], corruption: Corruption) -> Vec<u8> {
    let mut out = bytes.to_vec();
    match corruption {
        Corruption::None => {}
        Corruption::Truncate(keep) => out.truncate(keep % bytes.len().max(1)),
        Corruption::Flip(at, mask) => {
            if !out.is_empty() {
                let i = at % out.len();
                out[i] ^= mask;
            }
        }
        Corruption::Append(byte) => out.push(byte),
        Corruption::Empty => out.clear(),
    }
    out
}

impl Run {
    /// Makes the call.
    pub(super) fn perform(&mut self, slot: usize, op: &Op) -> Result<Outcome, String> {
        let api = self.api;
        let time_ns = self.slot(slot).expected.time_ns;
        let time_s = self.slot(slot).expected.time_s();
        let state_pointer = |run: &Run, i: usize| run.states[i].as_ref().map(|st| st.pointer);
        let own_pointer = match op {
            Op::GetState(_, i) => self.states[*i]
                .as_ref()
                .filter(|st| st.owner == slot)
                .map(|st| st.pointer),
            Op::SetState(_, i) | Op::FreeState(_, i) | Op::Serialize(_, i, _) => {
                state_pointer(self, *i)
            }
            _ => None,
        };
        let blob = match op {
            Op::Deserialize(_, i, corruption) => Some(match self.blobs[*i].as_ref() {
                Some(b) => corrupt(&b.bytes, *corruption),
                // Nothing serialized yet: a short header-like blob.
                None => vec![0x50, 0x48, 0x48, 0x53, 1, 0, 0, 0],
            }),
            _ => None,
        };
        let inst = &mut self.slot_mut(slot).inst;
        let c = inst.c;
        let outcome = match op {
            Op::Setup(_, start, stop) => Outcome::of(inst.setup_experiment(*start, *stop)),
            Op::Enter(_) => Outcome::of(inst.enter_initialization_mode()),
            Op::Exit(_) => Outcome::of(inst.exit_initialization_mode()),
            Op::Initialize(_) => {
                let s = inst.setup_experiment(0.0, None);
                if s != OK {
                    return Ok(Outcome::of(s));
                }
                let s = inst.enter_initialization_mode();
                if s != OK {
                    return Err(format!(
                        "fmi2EnterInitializationMode after a good setup: {}",
                        status_name(s)
                    ));
                }
                Outcome::of(inst.exit_initialization_mode())
            }
            Op::Terminate(_) => Outcome::of(inst.terminate()),
            Op::Reset(_) => Outcome::of(inst.reset()),
            Op::SetReal(_, items, nulls) => {
                let vrs: Vec<_> = items.iter().map(|i| i.0).collect();
                let values: Vec<_> = items.iter().map(|i| i.1).collect();
                // SAFETY: each array holds `items.len()` elements or is NULL.
                Outcome::of(unsafe {
                    (api.set_real)(
                        c,
                        nullable(&vrs, *nulls == Nulls::ValueReferences),
                        items.len(),
                        nullable(&values, *nulls == Nulls::Values),
                    )
                })
            }
            Op::GetReal(_, vrs, nulls) => {
                let mut values = vec![0.0; vrs.len()];
                // SAFETY: as above.
                Outcome::of(unsafe {
                    (api.get_real)(
                        c,
                        nullable(vrs, *nulls == Nulls::ValueReferences),
                        vrs.len(),
                        nullable_mut(&mut values, *nulls == Nulls::Values),
                    )
                })
            }
            Op::SetInteger(_, items, nulls) => {
                let vrs: Vec<_> = items.iter().map(|i| i.0).collect();
                let values: Vec<_> = items.iter().map(|i| i.1).collect();
                // SAFETY: as above.
                Outcome::of(unsafe {
                    (api.set_integer)(
                        c,
                        nullable(&vrs, *nulls == Nulls::ValueReferences),
                        items.len(),
                        nullable(&values, *nulls == Nulls::Values),
                    )
                })
            }
            Op::GetInteger(_, vrs, nulls) => {
                let mut values = vec![0; vrs.len()];
                // SAFETY: as above.
                Outcome::of(unsafe {
                    (api.get_integer)(
                        c,
                        nullable(vrs, *nulls == Nulls::ValueReferences),
                        vrs.len(),
                        nullable_mut(&mut values, *nulls == Nulls::Values),
                    )
                })
            }
            Op::SetBoolean(_, items) => {
                let vrs: Vec<_> = items.iter().map(|i| i.0).collect();
                let values: Vec<_> = items.iter().map(|i| i.1).collect();
                Outcome::of(inst.set_boolean(&vrs, &values))
            }
            Op::GetBoolean(_, vrs) => Outcome::of(inst.get_boolean(vrs).0),
            Op::SetString(_, vrs) => Outcome::of(inst.set_string(vrs, &vec!["x"; vrs.len()])),
            Op::GetString(_, vrs) => Outcome::of(inst.get_string(vrs).0),
            // SAFETY: `c` is a live instance.
            Op::DoStep(_, offset, h, no_set_prior) => Outcome::of(unsafe {
                (api.do_step)(c, time_s + offset, *h, *no_set_prior as Boolean)
            }),
            Op::Run(_, count, h) => {
                let mut t_ns = time_ns;
                // A step that warns has been done: the model may give notice
                // (a DP schedule run that leaves its cycle) at any step.
                let mut warned = false;
                for k in 0..*count {
                    let s = inst.do_step(t_ns as f64 * 1e-9, *h);
                    warned |= s == WARNING;
                    if !matches!(s, OK | WARNING) && k > 0 {
                        return Err(format!(
                            "step {k} of a run of good steps: {}",
                            status_name(s)
                        ));
                    }
                    if !matches!(s, OK | WARNING) {
                        return Ok(Outcome::of(s));
                    }
                    t_ns += ticks(*h);
                }
                Outcome::of(if warned { WARNING } else { OK })
            }
            Op::GetState(..) => {
                let mut pointer = own_pointer.unwrap_or(ptr::null_mut());
                let status = inst.get_fmu_state(&mut pointer);
                if status == OK && pointer.is_null() {
                    return Err("fmi2GetFMUstate returned OK and NULL".into());
                }
                Outcome {
                    status,
                    pointer: Some(pointer),
                    blob: None,
                }
            }
            // SAFETY: a NULL out-pointer must be rejected, not written.
            Op::GetStateNullPointer(_) => {
                Outcome::of(unsafe { (api.get_fmu_state)(c, ptr::null_mut()) })
            }
            Op::SetState(..) => Outcome::of(inst.set_fmu_state(own_pointer.expect("checked"))),
            Op::SetStateNull(_) => Outcome::of(inst.set_fmu_state(ptr::null_mut())),
            Op::FreeState(..) => {
                let mut pointer = own_pointer.expect("checked");
                let status = inst.free_fmu_state(&mut pointer);
                if status == OK && !pointer.is_null() {
                    return Err("fmi2FreeFMUstate did not set the pointer to NULL".into());
                }
                Outcome::of(status)
            }
            Op::FreeNullState(_) => {
                let mut pointer: FmuState = ptr::null_mut();
                Outcome::of(inst.free_fmu_state(&mut pointer))
            }
            Op::Serialize(_, _, mode) => {
                let pointer = own_pointer.expect("checked");
                if *mode == SizeMode::NullSizePointer {
                    // SAFETY: a NULL size pointer must be rejected, not written.
                    return Ok(Outcome::of(unsafe {
                        (api.serialized_fmu_state_size)(c, pointer, ptr::null_mut())
                    }));
                }
                let (status, size) = inst.serialized_size(pointer);
                if status != OK {
                    return Err(format!(
                        "fmi2SerializedFMUstateSize: {}",
                        status_name(status)
                    ));
                }
                match mode {
                    SizeMode::Exact => {
                        let (status, bytes) = inst.serialize_into(pointer, size);
                        Outcome {
                            status,
                            pointer: None,
                            blob: Some(bytes),
                        }
                    }
                    SizeMode::OneShort => Outcome::of(inst.serialize_into(pointer, size - 1).0),
                    SizeMode::Zero => Outcome::of(inst.serialize_into(pointer, 0).0),
                    // SAFETY: a NULL buffer must be rejected, not written.
                    SizeMode::NullBuffer => Outcome::of(unsafe {
                        (api.serialize_fmu_state)(c, pointer, ptr::null_mut(), size)
                    }),
                    SizeMode::NullSizePointer => unreachable!(),
                }
            }
            Op::Deserialize(_, _, corruption) => {
                let bytes = blob.expect("built above");
                let mut pointer = ptr::null_mut();
                let status = inst.deserialize(&bytes, &mut pointer);
                if status == OK && pointer.is_null() {
                    return Err("fmi2DeSerializeFMUstate returned OK and NULL".into());
                }
                if status == OK && *corruption != Corruption::None {
                    // Free it so the failure report is the only effect.
                    inst.free_fmu_state(&mut pointer);
                    return Err(format!(
                        "a corrupted state blob ({corruption:?}) was accepted"
                    ));
                }
                Outcome {
                    status,
                    pointer: Some(pointer),
                    blob: None,
                }
            }
            Op::DebugLogging(_, on, categories, null_array) => {
                if *null_array && !categories.is_empty() {
                    // SAFETY: a NULL array with a count must be rejected.
                    Outcome::of(unsafe {
                        (api.set_debug_logging)(c, *on as Boolean, categories.len(), ptr::null())
                    })
                } else {
                    Outcome::of(inst.set_debug_logging(*on, categories))
                }
            }
            Op::Instantiate(..) | Op::Free(..) => unreachable!("handled by step()"),
        };
        Ok(outcome)
    }
}
