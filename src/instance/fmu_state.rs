//! `fmi2GetFMUstate` and its relatives: saved states held by the instance,
//! handed to the importer as opaque handles.
//!
//! A handle is a slot number, not an address: a handle the instance did not
//! hand out (or already freed) is recognised and refused instead of being
//! dereferenced.

use std::num::NonZeroUsize;

use crate::description;

use super::snapshot::{self, Snapshot};
use super::{Arg, Function, Instance, Status};

/// An FMU state saved in an instance (`fmi2FMUstate`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct StateHandle(NonZeroUsize);

impl StateHandle {
    /// The handle an importer gave back, if it is not NULL.
    pub fn from_raw(raw: usize) -> Option<StateHandle> {
        NonZeroUsize::new(raw).map(StateHandle)
    }

    pub fn raw(self) -> usize {
        self.0.get()
    }

    fn slot(self) -> usize {
        self.0.get() - 1
    }
}

impl Instance {
    fn snapshot(&self) -> Snapshot {
        Snapshot {
            lifecycle: self.lifecycle,
            clock: self.clock,
            params: *self.model.params(),
            inputs: self.model.inputs,
            model_state: self.model.state,
        }
    }

    /// Restores a snapshot field by field; name, logger and saved states
    /// stay as they are.
    fn restore(&mut self, s: &Snapshot) {
        if *self.model.params() != s.params {
            self.model.set_params(s.params);
        }
        self.model.inputs = s.inputs;
        self.model.state = s.model_state;
        self.clock = s.clock;
        self.lifecycle = s.lifecycle;
        self.outputs.invalidate();
    }

    fn saved(&self, handle: StateHandle) -> Result<&Snapshot, String> {
        self.saved_states
            .get(handle.slot())
            .and_then(Option::as_ref)
            .ok_or_else(|| {
                format!(
                    "FMU state {:#x} was not handed out by this instance or has been freed",
                    handle.raw()
                )
            })
    }

    /// Stores `snapshot` in the slot of `existing` (which must be one of
    /// this instance's states) or in a new slot.
    fn store(
        &mut self,
        existing: Option<StateHandle>,
        snapshot: Snapshot,
    ) -> Result<StateHandle, String> {
        if let Some(handle) = existing {
            self.saved(handle)?;
            self.saved_states[handle.slot()] = Some(snapshot);
            return Ok(handle);
        }
        let slot = match self.saved_states.iter().position(Option::is_none) {
            Some(free) => free,
            None => {
                self.saved_states.push(None);
                self.saved_states.len() - 1
            }
        };
        self.saved_states[slot] = Some(snapshot);
        Ok(StateHandle(NonZeroUsize::MIN.saturating_add(slot)))
    }

    /// `fmi2GetFMUstate`: `state` holds NULL (save into a new state) or a
    /// state of this instance (overwrite it).
    pub fn get_fmu_state(&mut self, state: Arg<&mut Option<StateHandle>>) -> Status {
        self.call(Function::GetFmuState, String::new, |inst| {
            let state = state?;
            *state = Some(inst.store(*state, inst.snapshot())?);
            Ok(Status::Ok)
        })
    }

    /// `fmi2SetFMUstate`.
    pub fn set_fmu_state(&mut self, state: Option<StateHandle>) -> Status {
        self.call(Function::SetFmuState, String::new, |inst| {
            let handle = state.ok_or("FMUstate is NULL")?;
            let snapshot = *inst.saved(handle)?;
            inst.restore(&snapshot);
            Ok(Status::Ok)
        })
    }

    /// `fmi2FreeFMUstate`: frees the state and sets the handle to NULL; a
    /// NULL handle is nothing to free.
    pub fn free_fmu_state(&mut self, state: Arg<&mut Option<StateHandle>>) -> Status {
        self.call(Function::FreeFmuState, String::new, |inst| {
            let state = state?;
            if let Some(handle) = *state {
                inst.saved(handle)?;
                inst.saved_states[handle.slot()] = None;
                *state = None;
            }
            Ok(Status::Ok)
        })
    }

    /// `fmi2SerializedFMUstateSize`.
    pub fn serialized_fmu_state_size(
        &mut self,
        state: Option<StateHandle>,
        size: Arg<&mut usize>,
    ) -> Status {
        self.call(Function::SerializedFmuStateSize, String::new, |inst| {
            let size = size?;
            let snapshot = inst.saved(state.ok_or("FMUstate is NULL")?)?;
            *size = snapshot::encode(snapshot, description::guid()).len();
            Ok(Status::Ok)
        })
    }

    /// `fmi2SerializeFMUstate`: `buffer` must hold at least the size
    /// `fmi2SerializedFMUstateSize` reported.
    pub fn serialize_fmu_state(
        &mut self,
        state: Option<StateHandle>,
        buffer: Arg<&mut [u8]>,
    ) -> Status {
        self.call(Function::SerializeFmuState, String::new, |inst| {
            let buffer = buffer?;
            let snapshot = inst.saved(state.ok_or("FMUstate is NULL")?)?;
            let bytes = snapshot::encode(snapshot, description::guid());
            let Some(target) = buffer.get_mut(..bytes.len()) else {
                return Err(format!(
                    "size {} is too small; the serialized FMU state needs {} bytes (fmi2SerializedFMUstateSize)",
                    buffer.len(),
                    bytes.len()
                ));
            };
            target.copy_from_slice(&bytes);
            Ok(Status::Ok)
        })
    }

    /// `fmi2DeSerializeFMUstate`: checks the blob and stores it as a state
    /// of this instance, to be applied with `fmi2SetFMUstate`.
    pub fn de_serialize_fmu_state(
        &mut self,
        bytes: Arg<&[u8]>,
        state: Arg<&mut Option<StateHandle>>,
    ) -> Status {
        self.call(Function::DeSerializeFmuState, String::new, |inst| {
            let (bytes, state) = (bytes?, state?);
            let snapshot = snapshot::decode(bytes, description::guid())?;
            *state = Some(inst.store(*state, snapshot)?);
            Ok(Status::Ok)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::Lifecycle;
    use super::*;
    use crate::variables::value_reference;

    fn drive(inst: &mut Instance, steps: u32) {
        let vrs = [
            value_reference("vehicle.speed").unwrap(),
            value_reference("vehicle.torqueDemand").unwrap(),
        ];
        for _ in 0..steps {
            let now = inst.clock().now_s();
            assert_eq!(inst.set_real(Ok(&vrs), Ok(&[10.0, -2000.0])), Status::Ok);
            assert_eq!(inst.do_step(now, 1e-3, true), Status::Ok);
        }
    }

    fn outputs(inst: &mut Instance) -> Vec<u64> {
        let vrs: Vec<u32> = (0..crate::variables::VARIABLES.len() as u32)
            .filter(|&vr| {
                crate::variables::variable(vr).unwrap().base_type()
                    == crate::variables::BaseType::Real
            })
            .collect();
        let mut values = vec![0.0; vrs.len()];
        assert_eq!(inst.get_real(Ok(&vrs), Ok(&mut values)), Status::Ok);
        values.iter().map(|v| v.to_bits()).collect()
    }

    #[test]
    fn get_and_set_resume_identically() {
        let (mut inst, _) = initialized();
        drive(&mut inst, 100);
        let mut handle = None;
        assert_eq!(inst.get_fmu_state(Ok(&mut handle)), Status::Ok);
        drive(&mut inst, 200);
        let expected = outputs(&mut inst);
        assert_eq!(inst.set_fmu_state(handle), Status::Ok);
        assert_eq!(inst.clock().now_ticks, 100_000_000);
        drive(&mut inst, 200);
        assert_eq!(outputs(&mut inst), expected);
        assert_eq!(inst.free_fmu_state(Ok(&mut handle)), Status::Ok);
        assert_eq!(handle, None);
    }

    #[test]
    fn serialized_state_restores_into_a_fresh_instance() {
        let (mut inst, _) = initialized();
        drive(&mut inst, 150);
        let mut handle = None;
        assert_eq!(inst.get_fmu_state(Ok(&mut handle)), Status::Ok);
        let mut size = 0;
        assert_eq!(
            inst.serialized_fmu_state_size(handle, Ok(&mut size)),
            Status::Ok
        );
        let mut blob = vec![0; size];
        assert_eq!(inst.serialize_fmu_state(handle, Ok(&mut blob)), Status::Ok);
        drive(&mut inst, 50);
        let expected = outputs(&mut inst);

        let (mut fresh, _) = instance();
        let mut restored = None;
        assert_eq!(
            fresh.de_serialize_fmu_state(Ok(&blob), Ok(&mut restored)),
            Status::Ok
        );
        assert_eq!(fresh.set_fmu_state(restored), Status::Ok);
        assert_eq!(fresh.lifecycle(), Lifecycle::StepComplete);
        drive(&mut fresh, 50);
        assert_eq!(outputs(&mut fresh), expected);
    }

    #[test]
    fn foreign_and_freed_handles_are_refused() {
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.set_fmu_state(StateHandle::from_raw(0xdead)),
            Status::Error
        );
        assert!(lines.messages()[0].contains("0xdead"));
        let (mut inst, _) = initialized();
        let mut handle = None;
        assert_eq!(inst.get_fmu_state(Ok(&mut handle)), Status::Ok);
        let stale = handle;
        assert_eq!(inst.free_fmu_state(Ok(&mut handle)), Status::Ok);
        assert_eq!(inst.set_fmu_state(stale), Status::Error);
        assert_eq!(inst.set_fmu_state(None), Status::Error);
    }

    #[test]
    fn restoring_recovers_from_an_error() {
        let (mut inst, _) = initialized();
        let mut handle = None;
        assert_eq!(inst.get_fmu_state(Ok(&mut handle)), Status::Ok);
        assert_eq!(inst.do_step(3.0, 1e-3, true), Status::Error);
        assert_eq!(inst.lifecycle(), Lifecycle::Error);
        assert_eq!(inst.set_fmu_state(handle), Status::Ok);
        assert_eq!(inst.lifecycle(), Lifecycle::StepComplete);
        assert_eq!(inst.do_step(0.0, 1e-3, true), Status::Ok);
    }

    #[test]
    fn short_buffer_and_bad_blob_are_refused() {
        let (mut inst, lines) = initialized();
        let mut handle = None;
        assert_eq!(inst.get_fmu_state(Ok(&mut handle)), Status::Ok);
        let mut small = [0u8; 10];
        assert_eq!(
            inst.serialize_fmu_state(handle, Ok(&mut small)),
            Status::Error
        );
        assert!(lines.messages()[0].contains("too small"));
        let (mut inst, lines) = initialized();
        let mut restored = None;
        assert_eq!(
            inst.de_serialize_fmu_state(Ok(b"not a state"), Ok(&mut restored)),
            Status::Error
        );
        assert_eq!(restored, None);
        assert!(lines.messages()[0].contains("fmi2DeSerializeFMUstate"));
    }
}
