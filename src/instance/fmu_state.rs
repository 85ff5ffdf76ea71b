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

/// A state handle as the call log shows it: the `fmi2FMUstate` pointer.
fn handle_text(handle: Option<StateHandle>) -> String {
    handle.map_or("NULL".to_owned(), |h| format!("{:#x}", h.raw()))
}

/// The `FMUstate*` argument of `fmi2GetFMUstate` and `fmi2FreeFMUstate`: what
/// it points to on entry, `None` when the pointer itself is NULL.
fn state_argument(on_entry: Option<Option<StateHandle>>) -> String {
    match on_entry {
        Some(handle) => format!("*FMUstate = {}", handle_text(handle)),
        None => "FMUstate = NULL".to_owned(),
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
        self.set_clock(s.clock);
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
        let on_entry = state.as_deref().ok().copied();
        let shown = move || state_argument(on_entry);
        self.call(Function::GetFmuState, shown, |inst| {
            let state = state?;
            *state = Some(inst.store(*state, inst.snapshot())?);
            Ok(Status::Ok)
        })
    }

    /// `fmi2SetFMUstate`.
    pub fn set_fmu_state(&mut self, state: Option<StateHandle>) -> Status {
        let shown = || format!("FMUstate = {}", handle_text(state));
        self.call(Function::SetFmuState, shown, |inst| {
            let handle = state.ok_or("FMUstate is NULL")?;
            let snapshot = *inst.saved(handle)?;
            inst.restore(&snapshot);
            Ok(Status::Ok)
        })
    }

    /// `fmi2FreeFMUstate`: frees the state and sets the handle to NULL; a
    /// NULL handle is nothing to free.
    pub fn free_fmu_state(&mut self, state: Arg<&mut Option<StateHandle>>) -> Status {
        let on_entry = state.as_deref().ok().copied();
        let shown = move || state_argument(on_entry);
        self.call(Function::FreeFmuState, shown, |inst| {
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
        let shown = || format!("FMUstate = {}", handle_text(state));
        self.call(Function::SerializedFmuStateSize, shown, |inst| {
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
        let size = buffer.as_deref().map_or(0, <[u8]>::len);
        let shown = move || format!("FMUstate = {}, size = {size}", handle_text(state));
        self.call(Function::SerializeFmuState, shown, |inst| {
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
        let shown = || format!("size = {}", bytes.map_or(0, <[u8]>::len));
        self.call(Function::DeSerializeFmuState, shown, |inst| {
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
        let blob = super::super::master::serialized(&mut inst);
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

/// FMU states taken inside 1 s stages, serialized and restored into other
/// instances, in every control mode over whole cycles.
#[cfg(test)]
mod continuation_tests {
    use super::super::master::{fingerprint, serialized, stage_inputs, started, Master};
    use super::super::Lifecycle;
    use super::*;
    use crate::model::{ControlMode, Cycle};

    /// `blob` restored into `inst`.
    fn restore(inst: &mut Instance, blob: &[u8]) {
        let mut handle = None;
        assert_eq!(
            inst.de_serialize_fmu_state(Ok(blob), Ok(&mut handle)),
            Status::Ok
        );
        assert_eq!(inst.set_fmu_state(handle), Status::Ok);
        assert_eq!(inst.free_fmu_state(Ok(&mut handle)), Status::Ok);
        assert_eq!(inst.lifecycle(), Lifecycle::StepComplete);
    }

    /// What a run shows after every step: its status, its outputs and what
    /// it logged.
    type Record = (Status, Vec<u64>, Vec<String>);

    /// The whole of `cycle` in `mode` with steps of 0.1 s summed by the
    /// master, on `stages`; with `cut_every`, the run moves to another
    /// instance through its serialized state every that many steps (a fresh
    /// instance every `fresh_every`-th time, else the one it left the last
    /// time).
    fn drive(
        (mode, cycle): (ControlMode, Cycle),
        stages: &[crate::model::Inputs],
        cut_every: Option<usize>,
        fresh_every: usize,
    ) -> Vec<Record> {
        let stop_s = stages.len() as f64;
        let start = || {
            let (mut inst, lines) = started(mode, cycle, 0.0, stop_s);
            let warnings = [Some("logWarning".to_owned())];
            assert_eq!(inst.set_debug_logging(true, Ok(&warnings)), Status::Ok);
            (inst, lines)
        };
        let (mut inst, mut lines) = start();
        let mut spare = None;
        let mut master = Master::new(0.0, 0.1);
        let mut records = Vec::new();
        let mut cuts = 0;
        while !master.done(stop_s) {
            let k = records.len();
            if cut_every.is_some_and(|n| k % n == n - 1) {
                let blob = serialized(&mut inst);
                cuts += 1;
                let (mut next, next_lines) = match spare.take() {
                    Some(pair) if cuts % fresh_every != 0 => pair,
                    _ => start(),
                };
                restore(&mut next, &blob);
                spare = Some((
                    std::mem::replace(&mut inst, next),
                    std::mem::replace(&mut lines, next_lines),
                ));
            }
            let status = master.step(&mut inst, stages, stop_s);
            let logged = lines.messages();
            records.push((status, fingerprint(&mut inst), logged));
        }
        records
    }

    #[test]
    fn restored_states_continue_bit_for_bit_from_inside_stages() {
        let modes = [
            (ControlMode::Fixed, Cycle::Udds),
            (ControlMode::DpSchedule, Cycle::Udds),
            (ControlMode::DpSchedule, Cycle::Jp1015),
            (ControlMode::DpPolicy, Cycle::Udds),
            (ControlMode::External, Cycle::Jp1015),
        ];
        for (mode, cycle) in modes {
            let stages = stage_inputs(cycle, mode);
            let whole = drive((mode, cycle), &stages, None, 1);
            // Cuts every 3.7 s: at every tenth of a stage in turn.
            let cut = drive((mode, cycle), &stages, Some(37), 40);
            assert_eq!(whole.len(), cut.len());
            let first_difference = whole.iter().zip(&cut).position(|(a, b)| a != b);
            assert_eq!(first_difference, None, "{mode:?} on {cycle:?}");
            assert!(
                whole.iter().all(|(status, _, _)| *status == Status::Ok),
                "{mode:?}"
            );
        }
    }

    #[test]
    fn a_restored_run_raises_no_notice_twice() {
        // dpSchedule off its cycle from 100 s: the departure is noticed
        // once, in the uninterrupted run and in the one moved around.
        let mode = (ControlMode::DpSchedule, Cycle::Jp1015);
        let mut stages = stage_inputs(mode.1, mode.0);
        for inputs in &mut stages[100..] {
            inputs.speed_mps += 3.0;
        }
        let whole = drive(mode, &stages, None, 1);
        let cut = drive(mode, &stages, Some(53), 4);
        let first_difference = whole.iter().zip(&cut).position(|(a, b)| a != b);
        assert_eq!(first_difference, None);
        let warned: Vec<usize> = (0..whole.len())
            .filter(|&k| whole[k].0 == Status::Warning)
            .collect();
        assert_eq!(warned, [1000]);
        assert!(
            whole[1000].2[0].contains("at t = 100.000 s"),
            "{:?}",
            whole[1000].2
        );
    }
}
