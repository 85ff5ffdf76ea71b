//! Random FMI call sequences and the oracle that judges them.
//!
//! A program is decoded from arbitrary bytes (so the same driver serves
//! proptest and libFuzzer) into calls on up to two instances: life-cycle
//! calls, value get/set, steps, FMU state get/set/serialize, with good and
//! bad arguments. An oracle written from the FMI 2.0 standard and the FMU's
//! documented rules (`docs/guarantees.md`) predicts every status and tracks
//! the values an importer may rely on. After each call the driver checks:
//!
//! * the status is the one predicted; nothing returns fmi2Fatal;
//! * every fmi2Error came with a logged message, and no message contains a
//!   printf directive;
//! * a rejected call left every readable value bit-identical;
//! * readable inputs and parameters are what was last accepted, outputs are
//!   finite and physical (pressure inside the window, energies cumulative).
//!
//! The parts: [`program`] decodes the calls, [`oracle`] predicts and tracks,
//! [`calls`] performs them; this module runs a program and keeps the books.

mod calls;
mod oracle;
mod program;

pub use program::{decode, Op, BLOB_POOL, SLOTS, STATE_POOL};

use std::fmt::Write;

use super::abi::*;
use super::instance::{has_format_directive, Instance, Setup};
use super::vars::Values;
use oracle::{Expected, Predict};
use program::{next_op, Bytes, InstantiateKind, Phase, SizeMode, MAX_OPS};

/// fmi2SetFMUstate restores everything the snapshot holds, the life-cycle
/// state included (docs/guarantees.md): a state saved before initialization
/// brings the instance back to before initialization.
const SET_STATE_RESTORES_PHASE: bool = true;

struct Slot {
    inst: Instance,
    expected: Expected,
    /// Whether the logger gets warnings: logging on with `logWarning`
    /// among the categories. Errors it always gets.
    warnings_logged: bool,
}

struct SavedState {
    pointer: FmuState,
    owner: usize,
    expected: Expected,
    values: Option<Values>,
}

struct Blob {
    bytes: Vec<u8>,
    expected: Expected,
    values: Option<Values>,
}

/// What a call produced besides its status.
#[derive(Default)]
struct Outcome {
    status: Status,
    pointer: Option<FmuState>,
    blob: Option<Vec<u8>>,
}

impl Outcome {
    fn of(status: Status) -> Outcome {
        Outcome {
            status,
            ..Outcome::default()
        }
    }
}

pub struct Run {
    api: &'static Api,
    slots: Vec<Option<Slot>>,
    states: Vec<Option<SavedState>>,
    blobs: Vec<Option<Blob>>,
    transcript: String,
}

fn op_slot(op: &Op) -> usize {
    match op {
        Op::Instantiate(s, ..)
        | Op::Free(s)
        | Op::Setup(s, ..)
        | Op::Enter(s)
        | Op::Exit(s)
        | Op::Initialize(s)
        | Op::Terminate(s)
        | Op::Reset(s)
        | Op::SetReal(s, ..)
        | Op::GetReal(s, ..)
        | Op::SetInteger(s, ..)
        | Op::GetInteger(s, ..)
        | Op::SetBoolean(s, ..)
        | Op::GetBoolean(s, ..)
        | Op::SetString(s, ..)
        | Op::GetString(s, ..)
        | Op::DoStep(s, ..)
        | Op::Run(s, ..)
        | Op::GetState(s, ..)
        | Op::GetStateNullPointer(s)
        | Op::SetState(s, ..)
        | Op::SetStateNull(s)
        | Op::FreeState(s, ..)
        | Op::FreeNullState(s)
        | Op::Serialize(s, ..)
        | Op::Deserialize(s, ..)
        | Op::DebugLogging(s, ..) => *s,
    }
}

/// The exported function an op calls (the last one, for composite ops).
fn function_of(op: &Op) -> &'static str {
    match op {
        Op::Instantiate(..) => "fmi2Instantiate",
        Op::Free(..) => "fmi2FreeInstance",
        Op::Setup(..) => "fmi2SetupExperiment",
        Op::Enter(..) => "fmi2EnterInitializationMode",
        Op::Exit(..) => "fmi2ExitInitializationMode",
        // Composite: the first call decides the call-sequence verdict.
        Op::Initialize(..) => "fmi2SetupExperiment",
        Op::Terminate(..) => "fmi2Terminate",
        Op::Reset(..) => "fmi2Reset",
        Op::SetReal(..) => "fmi2SetReal",
        Op::GetReal(..) => "fmi2GetReal",
        Op::SetInteger(..) => "fmi2SetInteger",
        Op::GetInteger(..) => "fmi2GetInteger",
        Op::SetBoolean(..) => "fmi2SetBoolean",
        Op::GetBoolean(..) => "fmi2GetBoolean",
        Op::SetString(..) => "fmi2SetString",
        Op::GetString(..) => "fmi2GetString",
        Op::DoStep(..) | Op::Run(..) => "fmi2DoStep",
        Op::GetState(..) | Op::GetStateNullPointer(..) => "fmi2GetFMUstate",
        Op::SetState(..) | Op::SetStateNull(..) => "fmi2SetFMUstate",
        Op::FreeState(..) | Op::FreeNullState(..) => "fmi2FreeFMUstate",
        Op::Serialize(_, _, SizeMode::NullSizePointer) => "fmi2SerializedFMUstateSize",
        Op::Serialize(..) => "fmi2SerializeFMUstate",
        Op::Deserialize(..) => "fmi2DeSerializeFMUstate",
        Op::DebugLogging(..) => "fmi2SetDebugLogging",
    }
}

/// Ticks of 1 ns in a step size the program uses (all are whole ns).
fn ticks(step_s: f64) -> i128 {
    (step_s * 1e9).round() as i128
}

fn check_messages(log: &[super::instance::LogRecord]) -> Result<(), String> {
    match log.iter().find(|r| has_format_directive(r.text())) {
        Some(r) => Err(format!(
            "log message with a printf directive: {:?}",
            r.text()
        )),
        None => Ok(()),
    }
}

impl Run {
    pub fn new(api: &'static Api) -> Run {
        Run {
            api,
            slots: (0..SLOTS).map(|_| None).collect(),
            states: (0..STATE_POOL).map(|_| None).collect(),
            blobs: (0..BLOB_POOL).map(|_| None).collect(),
            transcript: String::new(),
        }
    }

    /// Decodes calls from `data` one at a time, each with the phases
    /// reached so far, and runs them (see [`Run::execute`]).
    pub fn execute_bytes(mut self, data: &[u8]) -> Result<String, String> {
        let mut b = Bytes { data, pos: 0 };
        let mut ops = vec![Op::Instantiate(0, InstantiateKind::Normal)];
        loop {
            let op = ops.last().expect("never empty").clone();
            let _ = write!(self.transcript, "{op:?}");
            let result = self.step(&op);
            self.transcript.push('\n');
            if let Err(problem) = result {
                let transcript = std::mem::take(&mut self.transcript);
                return Err(format!("{problem}\ncalls so far:\n{transcript}"));
            }
            if b.done() || ops.len() >= MAX_OPS {
                break;
            }
            let phases: Vec<Option<Phase>> = self
                .slots
                .iter()
                .map(|s| s.as_ref().map(|s| s.expected.phase))
                .collect();
            ops.push(next_op(&mut b, |slot| phases[slot]));
        }
        for slot in 0..SLOTS {
            self.free(slot);
        }
        Ok(std::mem::take(&mut self.transcript))
    }

    fn step(&mut self, op: &Op) -> Result<(), String> {
        let slot = op_slot(op);
        match op {
            Op::Instantiate(_, kind) => return self.instantiate(slot, *kind),
            Op::Free(_) => {
                self.free(slot);
                return Ok(());
            }
            _ => {}
        }
        if self.slots[slot].is_none() {
            self.transcript.push_str(" (no instance)");
            return Ok(());
        }
        // A run of steps that may overflow part-way is made one step, whose
        // refusal the oracle can judge.
        let slot_state = &self.slot(slot).expected;
        let op = match op {
            Op::Run(s, _, h) if slot_state.overflow_possible() => Op::DoStep(*s, 0.0, *h, false),
            other => other.clone(),
        };
        let op = &op;
        match self.resolve(slot, op) {
            Some(op) => self.call(slot, &op),
            None => {
                self.transcript.push_str(" (no state)");
                Ok(())
            }
        }
    }

    /// Points a call's state or blob number at the n-th one that exists
    /// (the slot's own states, any blob), so that programs use what they
    /// saved; `None` if the call needs a state and the slot has none.
    fn resolve(&self, slot: usize, op: &Op) -> Option<Op> {
        let own: Vec<usize> = (0..STATE_POOL)
            .filter(|&i| self.states[i].as_ref().is_some_and(|st| st.owner == slot))
            .collect();
        let blobs: Vec<usize> = (0..BLOB_POOL)
            .filter(|&i| self.blobs[i].is_some())
            .collect();
        let pick = |from: &[usize], i: usize| from.get(i % from.len().max(1)).copied();
        Some(match op {
            Op::SetState(s, i) => Op::SetState(*s, pick(&own, *i)?),
            Op::FreeState(s, i) => Op::FreeState(*s, pick(&own, *i)?),
            Op::Serialize(s, i, mode) => Op::Serialize(*s, pick(&own, *i)?, *mode),
            Op::Deserialize(s, i, c) => Op::Deserialize(*s, pick(&blobs, *i).unwrap_or(*i), *c),
            other => other.clone(),
        })
    }

    fn instantiate(&mut self, slot: usize, kind: InstantiateKind) -> Result<(), String> {
        self.free(slot);
        let mut setup = Setup::default();
        match kind {
            InstantiateKind::Normal => {}
            InstantiateKind::PercentName => setup.instance_name = Some("%s%n%d%%x{}".into()),
            InstantiateKind::WrongGuid => {
                setup.guid = Some("{00000000-0000-0000-0000-000000000000}".into())
            }
            InstantiateKind::ModelExchange => setup.fmu_type = MODEL_EXCHANGE,
            InstantiateKind::NoMemoryCallbacks => setup.with_memory_callbacks = false,
        }
        let should_work = matches!(
            kind,
            InstantiateKind::Normal
                | InstantiateKind::PercentName
                | InstantiateKind::NoMemoryCallbacks
        );
        match Instance::try_new(self.api, &setup) {
            Ok(inst) => {
                self.transcript.push_str(" -> instance");
                if !should_work {
                    return Err(format!("{kind:?}: fmi2Instantiate must return NULL"));
                }
                self.slots[slot] = Some(Slot {
                    inst,
                    expected: Expected::fresh(),
                    warnings_logged: setup.logging_on != 0,
                });
                Ok(())
            }
            Err(log) => {
                self.transcript.push_str(" -> NULL");
                if should_work {
                    return Err(format!(
                        "{kind:?}: fmi2Instantiate returned NULL; log {log:?}"
                    ));
                }
                check_messages(&log)?;
                if !log
                    .iter()
                    .any(|r| r.status == ERROR && !r.text().is_empty())
                {
                    return Err(format!("{kind:?}: rejected without a logged error"));
                }
                Ok(())
            }
        }
    }

    /// Frees a slot the way a careful importer does: its FMU states first.
    fn free(&mut self, slot: usize) {
        let Some(mut s) = self.slots[slot].take() else {
            return;
        };
        for entry in self.states.iter_mut() {
            if entry.as_ref().is_some_and(|e| e.owner == slot) {
                let mut saved = entry.take().expect("checked above");
                s.inst.free_fmu_state(&mut saved.pointer);
            }
        }
    }

    /// Frees pool entry `i` through its owner, if it holds a state.
    fn release_state(&mut self, i: usize) {
        if let Some(mut saved) = self.states[i].take() {
            if let Some(owner) = self.slots[saved.owner].as_mut() {
                owner.inst.free_fmu_state(&mut saved.pointer);
            }
        }
    }

    fn slot(&self, slot: usize) -> &Slot {
        self.slots[slot].as_ref().expect("slot checked by step()")
    }

    fn slot_mut(&mut self, slot: usize) -> &mut Slot {
        self.slots[slot].as_mut().expect("slot checked by step()")
    }

    fn call(&mut self, slot: usize, op: &Op) -> Result<(), String> {
        let predict = self.predict(slot, op);
        let readable_before = self.slot(slot).expected.phase.values_readable();
        let before = if readable_before {
            self.slot_mut(slot).inst.values().ok()
        } else {
            None
        };
        let log_start = self.slot(slot).inst.log_len();
        let outcome = self.perform(slot, op)?;
        let status = outcome.status;
        let _ = write!(self.transcript, " -> {}", status_name(status));
        let log = self.slot(slot).inst.logs_since(log_start);
        check_messages(&log)?;
        if status == FATAL {
            return Err(format!("fmi2Fatal; log {log:?}"));
        }
        let function = function_of(op);
        let illegal_line = format!("{function}: Illegal call sequence.");
        let illegal = log
            .iter()
            .any(|r| r.status == ERROR && r.text().contains(&illegal_line));
        // A warning must be explained in the log, where the log gets it.
        let warned = log.iter().any(|r| r.status == WARNING) || !self.slot(slot).warnings_logged;
        let as_predicted = match predict {
            Predict::Ok => status == OK || (status == WARNING && warned),
            Predict::Error => status == ERROR && !illegal,
            Predict::Illegal => status == ERROR && illegal,
            Predict::OkOrError => matches!(status, OK | ERROR) && !illegal,
        };
        if !as_predicted {
            let e = &self.slot(slot).expected;
            return Err(format!(
                "{function} in {:?} at t = {} s: predicted {predict:?}, got {}; log {:?}",
                e.phase,
                e.time_s(),
                status_name(status),
                log.iter().map(|r| r.text().to_string()).collect::<Vec<_>>()
            ));
        }
        if status == ERROR {
            return self.after_error(slot, function, &log, before);
        }
        self.apply(slot, op, outcome)?;
        self.check_readable(slot)
    }

    fn after_error(
        &mut self,
        slot: usize,
        function: &str,
        log: &[super::instance::LogRecord],
        before: Option<Values>,
    ) -> Result<(), String> {
        if !log
            .iter()
            .any(|r| r.status == ERROR && !r.text().is_empty())
        {
            return Err(format!("{function}: fmi2Error without a logged message"));
        }
        self.slot_mut(slot).expected.phase = Phase::Terminated;
        let Some(before) = before else {
            return Ok(());
        };
        let after = self.slot_mut(slot).inst.values().map_err(|s| {
            format!(
                "values unreadable after a rejected {function}: {}",
                status_name(s)
            )
        })?;
        if after != before {
            return Err(format!(
                "rejected {function} changed values: {:?}",
                before.differences(&after)
            ));
        }
        Ok(())
    }
}

/// transcript, or the first broken invariant with the transcript so far.
pub fn run_program(api: &'static Api, bytes: &[u8]) -> Result<String, String> {
    Run::new(api).execute_bytes(bytes)
}
