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

use std::collections::BTreeMap;
use std::ffi::c_int;
use std::fmt::Write;
use std::ptr;

use phhs::model::{Inputs, Params};
use phhs::variables::{Access, VARIABLES};

use super::abi::*;
use super::instance::{has_format_directive, Instance, Setup};
use super::vars::{self, vr, Values};

// ---------------------------------------------------------------------------
// Programs
// ---------------------------------------------------------------------------

/// Values offered to every setter; the oracle knows which are valid where.
const VALUES: [f64; 30] = [
    0.0,
    // Finite, so accepted, but enough to overflow the energies of a step.
    1.7e308,
    -f64::MAX,
    -0.0,
    0.3,
    1.0,
    2.5,
    5.0,
    12.5,
    30.0,
    80.0,
    -1.0,
    -500.0,
    -2000.0,
    1500.0,
    1e-5,
    3.5e-5,
    0.95,
    3600.0,
    5.6e6,
    10e6,
    31.5e6,
    40e6,
    1e12,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1.5,
    1e-12,
    -1e-12,
];

/// Integer values offered to fmi2SetInteger.
const INTEGERS: [c_int; 10] = [1, 4, 0, 5, -1, c_int::MAX, c_int::MIN, 1, 2, 3];

/// Variables the program addresses: inputs, some outputs and parameters of
/// every type, and two value references no variable has.
fn vr_choices() -> Vec<ValueReference> {
    let names = [
        vars::SPEED,
        vars::TORQUE_DEMAND,
        vars::DISPLACEMENT_COMMAND,
        vars::RATIO_COMMAND,
        "phhs.wheelTorque",
        "accumulator.pressure",
        "energy.recovered",
        "clutch.engaged",
        "phhs.mode",
        "control.mode",
        "control.cycle",
        "vehicle.mass",
        "vehicle.tireRadius",
        "pump.efficiency",
        "pump.leakage",
        "control.fixedDisplacement",
        "accumulator.initialPressure",
    ];
    let mut out: Vec<ValueReference> = names.iter().map(|n| vr(n)).collect();
    out.push(vars::unknown_vr());
    out.push(ValueReference::MAX);
    out
}

const STEP_SIZES: [f64; 12] = [
    1e-3,
    0.01,
    0.1,
    0.25,
    1.0,
    10.0,
    0.0,
    -1e-3,
    -1.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
];

/// Offsets of the communication point from the instance's current time.
const TIME_OFFSETS: [f64; 9] = [
    0.0,
    0.0,
    0.0,
    1e-3,
    -1e-3,
    1.0,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
];

const START_TIMES: [f64; 6] = [0.0, 0.5, 1000.0, 12345.678, f64::NAN, f64::INFINITY];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InstantiateKind {
    Normal,
    /// An instance name full of printf directives.
    PercentName,
    WrongGuid,
    ModelExchange,
    /// Without the optional memory callbacks.
    NoMemoryCallbacks,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Nulls {
    None,
    ValueReferences,
    Values,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SizeMode {
    Exact,
    OneShort,
    Zero,
    NullBuffer,
    NullSizePointer,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Corruption {
    None,
    Truncate(usize),
    Flip(usize, u8),
    Append(u8),
    Empty,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    Instantiate(usize, InstantiateKind),
    Free(usize),
    Setup(usize, f64, Option<f64>),
    Enter(usize),
    Exit(usize),
    /// Setup, enter and exit in a row: the common path, so that programs
    /// reach stepComplete often.
    Initialize(usize),
    Terminate(usize),
    Reset(usize),
    SetReal(usize, Vec<(ValueReference, f64)>, Nulls),
    GetReal(usize, Vec<ValueReference>, Nulls),
    SetInteger(usize, Vec<(ValueReference, c_int)>, Nulls),
    GetInteger(usize, Vec<ValueReference>, Nulls),
    SetBoolean(usize, Vec<(ValueReference, c_int)>),
    GetBoolean(usize, Vec<ValueReference>),
    SetString(usize, Vec<ValueReference>),
    GetString(usize, Vec<ValueReference>),
    DoStep(usize, f64, f64, bool),
    /// Several good steps of one size.
    Run(usize, u8, f64),
    GetState(usize, usize),
    GetStateNullPointer(usize),
    SetState(usize, usize),
    SetStateNull(usize),
    FreeState(usize, usize),
    FreeNullState(usize),
    Serialize(usize, usize, SizeMode),
    Deserialize(usize, usize, Corruption),
    DebugLogging(usize, bool, Vec<&'static str>, bool),
}

/// Reads the program bytes; past the end everything reads as zero.
struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }

    fn below(&mut self, n: usize) -> usize {
        self.u8() as usize % n
    }

    fn pick<T: Copy>(&mut self, items: &[T]) -> T {
        items[self.below(items.len())]
    }

    /// True most of the time (about 85 %): take the good choice.
    fn likely(&mut self) -> bool {
        self.u8() < 218
    }

    fn done(&self) -> bool {
        self.pos >= self.data.len()
    }
}

pub const SLOTS: usize = 2;
pub const STATE_POOL: usize = 3;
pub const BLOB_POOL: usize = 3;
const MAX_OPS: usize = 48;
const CATEGORIES: [&str; 6] = [
    "logEvents",
    "logWarning",
    "logError",
    "logStatusFatal",
    "logCalls",
    "noSuchCategory",
];

/// Good values per variable, offered most of the time so that programs get
/// deep into a simulation; `VALUES` (good and bad alike) the rest.
fn good_values(vr: ValueReference) -> &'static [f64] {
    match vars::name(vr) {
        vars::SPEED => &[0.0, 0.3, 5.0, 12.5, 30.0, 80.0],
        vars::TORQUE_DEMAND => &[0.0, -500.0, -2000.0, -4000.0, 300.0, 1500.0, 1e12],
        vars::DISPLACEMENT_COMMAND => &[0.0, 1e-5, 3.5e-5, 1.0],
        vars::RATIO_COMMAND => &[1.0, 2.5, 5.0],
        "vehicle.mass" => &[3000.0, 3600.0],
        "vehicle.tireRadius" => &[0.3, 0.36],
        "pump.efficiency" => &[0.8, 0.95, 1.0],
        "pump.leakage" => &[0.0, 1e-12],
        "control.fixedDisplacement" => &[0.0, 2e-5, 3.5e-5],
        "accumulator.initialPressure" => &[5.6e6, 10e6, 31.5e6],
        _ => &VALUES,
    }
}

/// Kinds of call most likely to be legal in each phase, by the numbers of
/// [`make_op`]; a slot without an instance gets instantiated.
fn likely_kinds(phase: Option<Phase>) -> &'static [usize] {
    match phase {
        None => &[0],
        Some(Phase::Instantiated) => &[2, 3, 5, 5, 5, 14, 14, 20, 22, 24, 31, 33, 35, 36, 38],
        Some(Phase::InitializationMode) => &[4, 4, 14, 14, 19, 20, 21, 23, 31, 33, 35, 36, 11],
        Some(Phase::StepComplete) => &[
            25, 25, 25, 25, 29, 29, 29, 14, 14, 14, 19, 21, 23, 31, 31, 33, 33, 35, 35, 36, 36, 10,
            38,
        ],
        Some(Phase::Terminated) => &[11, 11, 11, 19, 21, 23, 31, 33, 35, 36, 1, 0],
    }
}

/// Number of kinds of call [`make_op`] knows.
const KINDS: usize = 40;

/// The next call of a program. Most of the time it is one the instance's
/// phase allows, with good arguments; the rest of the time anything goes.
/// Without this bias nearly every program would fail its first call and sit
/// in the error state.
fn next_op(b: &mut Bytes, phase_of: impl Fn(usize) -> Option<Phase>) -> Op {
    let slot = if b.u8() < 200 { 0 } else { 1 };
    let kind = if b.likely() {
        b.pick(likely_kinds(phase_of(slot)))
    } else {
        b.below(KINDS)
    };
    make_op(b, slot, kind)
}

/// Decodes a program without knowing the phases (every call kind equally
/// likely); the driver itself uses [`next_op`] as it goes.
pub fn decode(data: &[u8]) -> Vec<Op> {
    let mut b = Bytes { data, pos: 0 };
    let mut ops = vec![Op::Instantiate(0, InstantiateKind::Normal)];
    while !b.done() && ops.len() < MAX_OPS {
        ops.push(next_op(&mut b, |_| None));
    }
    ops
}

/// The call of kind `kind` (0 to [`KINDS`] - 1) on `slot`, its arguments
/// read from `b`.
fn make_op(b: &mut Bytes, slot: usize, kind: usize) -> Op {
    let vrs = vr_choices();
    let inputs = vars::real_inputs();
    match kind {
        0 => Op::Instantiate(
            slot,
            b.pick(&[
                InstantiateKind::Normal,
                InstantiateKind::Normal,
                InstantiateKind::PercentName,
                InstantiateKind::WrongGuid,
                InstantiateKind::ModelExchange,
                InstantiateKind::NoMemoryCallbacks,
            ]),
        ),
        1 => Op::Free(slot),
        2 => {
            let start = if b.likely() {
                b.pick(&START_TIMES[..4])
            } else {
                b.pick(&START_TIMES)
            };
            let stop = match b.below(4) {
                0 => Some(start + 1e6),
                1 => Some(start - 1.0),
                _ => None,
            };
            Op::Setup(slot, start, stop)
        }
        3 => Op::Enter(slot),
        4 => Op::Exit(slot),
        5..=9 => Op::Initialize(slot),
        10 => Op::Terminate(slot),
        11..=13 => Op::Reset(slot),
        14..=18 => {
            let n = 1 + b.below(3);
            let items = (0..n)
                .map(|_| {
                    let vr = if b.likely() {
                        b.pick(&inputs)
                    } else {
                        b.pick(&vrs)
                    };
                    let value = if b.likely() {
                        b.pick(good_values(vr))
                    } else {
                        b.pick(&VALUES)
                    };
                    (vr, value)
                })
                .collect();
            Op::SetReal(slot, items, nulls(b))
        }
        19 => {
            let n = 1 + b.below(4);
            Op::GetReal(slot, (0..n).map(|_| b.pick(&vrs)).collect(), nulls(b))
        }
        20 => {
            let n = 1 + b.below(2);
            let items = (0..n).map(|_| (b.pick(&vrs), b.pick(&INTEGERS))).collect();
            Op::SetInteger(slot, items, nulls(b))
        }
        21 => {
            let n = 1 + b.below(3);
            Op::GetInteger(slot, (0..n).map(|_| b.pick(&vrs)).collect(), nulls(b))
        }
        22 => {
            let n = b.below(2);
            Op::SetBoolean(slot, (0..n).map(|_| (b.pick(&vrs), 1)).collect())
        }
        23 => {
            let n = b.below(3);
            Op::GetBoolean(slot, (0..n).map(|_| b.pick(&vrs)).collect())
        }
        24 => {
            let n = b.below(2);
            if b.u8() < 128 {
                Op::SetString(slot, (0..n).map(|_| b.pick(&vrs)).collect())
            } else {
                Op::GetString(slot, (0..n).map(|_| b.pick(&vrs)).collect())
            }
        }
        25..=28 => {
            let offset = if b.likely() {
                0.0
            } else {
                b.pick(&TIME_OFFSETS)
            };
            let h = if b.likely() {
                b.pick(&STEP_SIZES[..6])
            } else {
                b.pick(&STEP_SIZES)
            };
            Op::DoStep(slot, offset, h, b.u8() & 1 == 1)
        }
        29..=30 => Op::Run(slot, 1 + b.below(20) as u8, b.pick(&STEP_SIZES[..6])),
        31 | 32 => match b.below(6) {
            0 => Op::GetStateNullPointer(slot),
            _ => Op::GetState(slot, b.below(STATE_POOL)),
        },
        33 => match b.below(6) {
            0 => Op::SetStateNull(slot),
            _ => Op::SetState(slot, b.below(STATE_POOL)),
        },
        34 => match b.below(4) {
            0 => Op::FreeNullState(slot),
            _ => Op::FreeState(slot, b.below(STATE_POOL)),
        },
        35 => {
            let mode = if b.likely() {
                SizeMode::Exact
            } else {
                b.pick(&[
                    SizeMode::OneShort,
                    SizeMode::Zero,
                    SizeMode::NullBuffer,
                    SizeMode::NullSizePointer,
                ])
            };
            Op::Serialize(slot, b.below(STATE_POOL), mode)
        }
        36 | 37 => {
            let corruption = match b.below(10) {
                0 => Corruption::Truncate(b.u8() as usize),
                1 | 2 => Corruption::Flip(
                    b.u8() as usize * 7 + b.u8() as usize,
                    1 + b.below(255) as u8,
                ),
                3 => Corruption::Append(b.u8()),
                4 => Corruption::Empty,
                _ => Corruption::None,
            };
            Op::Deserialize(slot, b.below(BLOB_POOL), corruption)
        }
        _ => {
            let n = b.below(3);
            let categories = (0..n).map(|_| b.pick(&CATEGORIES)).collect();
            Op::DebugLogging(slot, b.u8() & 1 == 1, categories, b.below(8) == 0)
        }
    }
}

fn nulls(b: &mut Bytes) -> Nulls {
    match b.below(24) {
        0 => Nulls::ValueReferences,
        1 => Nulls::Values,
        _ => Nulls::None,
    }
}

// ---------------------------------------------------------------------------
// The oracle
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
}

impl Phase {
    fn values_readable(self) -> bool {
        matches!(
            self,
            Phase::InitializationMode | Phase::StepComplete | Phase::Terminated
        )
    }

    fn settable(self) -> bool {
        matches!(
            self,
            Phase::Instantiated | Phase::InitializationMode | Phase::StepComplete
        )
    }
}

/// What the importer may rely on about one instance.
#[derive(Clone, Debug)]
struct Expected {
    phase: Phase,
    time_ns: i128,
    /// Inputs and Real parameters, as last accepted.
    reals: BTreeMap<ValueReference, f64>,
    /// Enumeration parameters, as last accepted.
    enums: BTreeMap<ValueReference, c_int>,
    /// Cumulative energies last read, for the monotonicity check.
    energies: Option<Vec<f64>>,
}

impl Expected {
    fn fresh() -> Expected {
        let params = Params::default();
        let inputs = Inputs::default();
        let mut reals = BTreeMap::new();
        let mut enums = BTreeMap::new();
        for (i, v) in VARIABLES.iter().enumerate() {
            let vr = i as ValueReference;
            match v.access {
                Access::RealParameter(_, get, _) => {
                    reals.insert(vr, get(&params));
                }
                Access::RealInput(_, get, _) => {
                    reals.insert(vr, get(&inputs));
                }
                Access::EnumParameter(_, _, get, _) => {
                    enums.insert(vr, get(&params));
                }
                _ => {}
            }
        }
        Expected {
            phase: Phase::Instantiated,
            time_ns: 0,
            reals,
            enums,
            energies: None,
        }
    }

    fn time_s(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Whether the wheel power is large enough for a step to overflow the
    /// cumulative energies.
    fn overflow_possible(&self) -> bool {
        let r = |name: &str| self.reals[&vr(name)];
        let power_w = r(vars::TORQUE_DEMAND).abs() * r(vars::SPEED) / r("vehicle.tireRadius");
        power_w.is_nan() || power_w >= 1e290
    }

    /// Whether `control.mode` is one of the DP modes (dpSchedule, dpPolicy).
    fn needs_dp_tables(&self) -> bool {
        matches!(self.enums[&vr("control.mode")], 2 | 3)
    }

    /// Whether the parameter values satisfy the rules of
    /// docs/model.md, "Parameters", for the parameters the programs change.
    fn parameters_valid(&self) -> bool {
        let p = |name: &str| self.reals[&vr(name)];
        let positive = |x: f64| x.is_finite() && x > 0.0;
        let non_negative = |x: f64| x.is_finite() && x >= 0.0;
        let (pmin, pmax) = (p("accumulator.minPressure"), p("accumulator.maxPressure"));
        let pinit = p("accumulator.initialPressure");
        let eta = p("pump.efficiency");
        positive(p("vehicle.mass"))
            && positive(p("vehicle.tireRadius"))
            && eta.is_finite()
            && eta > 0.0
            && eta <= 1.0
            && non_negative(p("pump.leakage"))
            && non_negative(p("control.fixedDisplacement"))
            && pinit.is_finite()
            && pinit >= pmin
            && pinit <= pmax
    }
}

/// What a value may be set to, by the FMU's rules for that variable.
#[derive(Debug, PartialEq)]
enum SetRule {
    Accept,
    /// Always rejected: bad value for an input, wrong type, not settable.
    Reject,
    /// A parameter value outside the rules of docs/model.md, "Parameters":
    /// rejected either
    /// here or at fmi2ExitInitializationMode.
    RejectNowOrAtExit,
}

fn real_set_rule(vr: ValueReference, value: f64, phase: Phase) -> SetRule {
    let Some(v) = phhs::variables::variable(vr) else {
        return SetRule::Reject;
    };
    match v.access {
        Access::RealInput(..) => {
            let ok = value.is_finite()
                && match v.name {
                    vars::SPEED | vars::DISPLACEMENT_COMMAND => value >= 0.0,
                    vars::RATIO_COMMAND => value > 0.0,
                    _ => true,
                };
            if ok {
                SetRule::Accept
            } else {
                SetRule::Reject
            }
        }
        // Parameters are fixed: settable until initialization ends.
        Access::RealParameter(..) if phase == Phase::StepComplete => SetRule::Reject,
        Access::RealParameter(..) => {
            let mut probe = Expected::fresh();
            probe.reals.insert(vr, value);
            if probe.parameters_valid() {
                SetRule::Accept
            } else {
                SetRule::RejectNowOrAtExit
            }
        }
        _ => SetRule::Reject,
    }
}

fn integer_set_ok(vr: ValueReference, value: c_int, phase: Phase) -> bool {
    if phase == Phase::StepComplete {
        return false;
    }
    match phhs::variables::variable(vr).map(|v| v.name) {
        Some("control.mode") => (1..=4).contains(&value),
        Some("control.cycle") => matches!(value, 1 | 2),
        _ => false,
    }
}

fn is_real(vr: ValueReference) -> bool {
    vars::reals().contains(&vr)
}

fn is_integer(vr: ValueReference) -> bool {
    vars::integers().contains(&vr)
}

fn is_boolean(vr: ValueReference) -> bool {
    vars::booleans().contains(&vr)
}

/// The predicted status.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Predict {
    Ok,
    Error,
    /// fmi2Error with "Illegal call sequence.".
    Illegal,
    OkOrError,
}

// ---------------------------------------------------------------------------
// Running a program
// ---------------------------------------------------------------------------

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

    /// The status the standard and the FMU's rules call for.
    fn predict(&self, slot: usize, op: &Op) -> Predict {
        use Phase::*;
        let e = &self.slot(slot).expected;
        let phase = e.phase;
        let allowed = match op {
            Op::Setup(..) | Op::Enter(..) | Op::Initialize(..) => phase == Instantiated,
            Op::Exit(..) => phase == InitializationMode,
            Op::Terminate(..) | Op::DoStep(..) | Op::Run(..) => phase == StepComplete,
            Op::SetReal(..) | Op::SetInteger(..) | Op::SetBoolean(..) | Op::SetString(..) => {
                phase.settable()
            }
            Op::GetReal(..) | Op::GetInteger(..) | Op::GetBoolean(..) | Op::GetString(..) => {
                phase.values_readable()
            }
            _ => true,
        };
        if !allowed {
            return Predict::Illegal;
        }
        let ok_if = |ok: bool| if ok { Predict::Ok } else { Predict::Error };
        match op {
            Op::Setup(_, start, stop) => ok_if(
                start.is_finite() && stop.is_none_or(|stop| stop.is_finite() && stop >= *start),
            ),
            Op::Exit(..) | Op::Initialize(..) => {
                if !e.parameters_valid() {
                    Predict::Error
                } else if e.needs_dp_tables() {
                    // Accepted when this build carries the DP tables, else
                    // refused with the reason.
                    Predict::OkOrError
                } else {
                    Predict::Ok
                }
            }
            Op::DoStep(_, offset, h, _) => {
                if !(*offset == 0.0 && h.is_finite() && *h > 0.0) {
                    Predict::Error
                } else if e.overflow_possible() {
                    // Refused, values unchanged, if the step would overflow.
                    Predict::OkOrError
                } else {
                    Predict::Ok
                }
            }
            Op::SetReal(_, items, nulls) => {
                if *nulls != Nulls::None {
                    return Predict::Error;
                }
                let rules: Vec<SetRule> = items
                    .iter()
                    .map(|(vr, v)| real_set_rule(*vr, *v, phase))
                    .collect();
                if rules.contains(&SetRule::Reject) {
                    Predict::Error
                } else if rules.contains(&SetRule::RejectNowOrAtExit) {
                    Predict::OkOrError
                } else {
                    Predict::Ok
                }
            }
            Op::GetReal(_, vrs, nulls) => {
                ok_if(*nulls == Nulls::None && vrs.iter().all(|v| is_real(*v)))
            }
            Op::SetInteger(_, items, nulls) => ok_if(
                *nulls == Nulls::None && items.iter().all(|(vr, v)| integer_set_ok(*vr, *v, phase)),
            ),
            Op::GetInteger(_, vrs, nulls) => {
                ok_if(*nulls == Nulls::None && vrs.iter().all(|v| is_integer(*v)))
            }
            // No Boolean variable can be set; Boolean outputs can be read.
            Op::SetBoolean(_, items) => ok_if(items.is_empty()),
            Op::GetBoolean(_, vrs) => ok_if(vrs.iter().all(|v| is_boolean(*v))),
            Op::SetString(_, vrs) | Op::GetString(_, vrs) => ok_if(vrs.is_empty()),
            Op::GetStateNullPointer(..) | Op::SetStateNull(..) => Predict::Error,
            Op::SetState(_, i) => {
                let saved = self.states[*i].as_ref().expect("checked by step()");
                let restored_phase = if SET_STATE_RESTORES_PHASE {
                    saved.expected.phase
                } else {
                    phase
                };
                // A snapshot whose parameters would not pass initialization
                // may be refused once the instance is initialized.
                let initialized = matches!(restored_phase, StepComplete | Terminated);
                if initialized && !saved.expected.parameters_valid() {
                    Predict::OkOrError
                } else {
                    Predict::Ok
                }
            }
            Op::Serialize(_, _, mode) => ok_if(*mode == SizeMode::Exact),
            Op::Deserialize(_, i, corruption) => {
                ok_if(self.blobs[*i].is_some() && *corruption == Corruption::None)
            }
            Op::DebugLogging(_, _, categories, null_array) => ok_if(
                (!*null_array || categories.is_empty())
                    && categories.iter().all(|c| *c != "noSuchCategory"),
            ),
            _ => Predict::Ok,
        }
    }

    /// Makes the call.
    fn perform(&mut self, slot: usize, op: &Op) -> Result<Outcome, String> {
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

    /// Updates the oracle after a call that succeeded.
    fn apply(&mut self, slot: usize, op: &Op, outcome: Outcome) -> Result<(), String> {
        // fmi2GetFMUstate changes nothing, so what is readable now is what
        // the snapshot holds. Other calls may leave a state where reading
        // is not allowed, so nothing is read for them here.
        let current_values = match op {
            Op::GetState(..) if self.slot(slot).expected.phase.values_readable() => {
                self.slot_mut(slot).inst.values().ok()
            }
            _ => None,
        };
        if let Op::DebugLogging(_, on, categories, _) = op {
            self.slot_mut(slot).warnings_logged =
                *on && (categories.is_empty() || categories.contains(&"logWarning"));
        }
        let e = &mut self.slot_mut(slot).expected;
        match op {
            Op::Setup(_, start, _) => e.time_ns = ticks(*start),
            Op::Enter(_) => e.phase = Phase::InitializationMode,
            Op::Exit(_) => e.phase = Phase::StepComplete,
            Op::Initialize(_) => {
                e.time_ns = 0;
                e.phase = Phase::StepComplete;
            }
            Op::Terminate(_) => e.phase = Phase::Terminated,
            Op::Reset(_) => *e = Expected::fresh(),
            Op::SetReal(_, items, _) => {
                for (vr, value) in items {
                    e.reals.insert(*vr, *value);
                }
            }
            Op::SetInteger(_, items, _) => {
                for (vr, value) in items {
                    e.enums.insert(*vr, *value);
                }
            }
            Op::DoStep(_, _, h, _) => e.time_ns += ticks(*h),
            Op::Run(_, count, h) => e.time_ns += *count as i128 * ticks(*h),
            Op::GetState(_, i) => {
                let expected = e.clone();
                let pointer = outcome.pointer.expect("set by perform()");
                // A state of this slot was passed in for reuse: the FMU now
                // owns what it points to. A state of the other slot was not
                // passed, so it is freed through its owner.
                let passed_in = self.states[*i].as_ref().is_some_and(|st| st.owner == slot);
                if !passed_in {
                    self.release_state(*i);
                }
                self.states[*i] = Some(SavedState {
                    pointer,
                    owner: slot,
                    expected,
                    values: current_values,
                });
            }
            Op::SetState(_, i) => {
                let saved = self.states[*i].as_ref().expect("checked by step()");
                let (restored, want) = (saved.expected.clone(), saved.values.clone());
                let e = &mut self.slot_mut(slot).expected;
                let phase = e.phase;
                *e = restored;
                e.energies = None;
                if !SET_STATE_RESTORES_PHASE {
                    e.phase = phase;
                }
                let phase = e.phase;
                if let (Some(want), true) = (want, phase.values_readable()) {
                    let got = self.slot_mut(slot).inst.values().map_err(|s| {
                        format!(
                            "values unreadable after fmi2SetFMUstate: {}",
                            status_name(s)
                        )
                    })?;
                    if got != want {
                        return Err(format!(
                            "fmi2SetFMUstate did not restore the values: {:?}",
                            want.differences(&got)
                        ));
                    }
                }
            }
            Op::FreeState(_, i) => self.states[*i] = None,
            Op::Serialize(_, i, _) => {
                let saved = self.states[*i].as_ref().expect("checked by step()");
                self.blobs[*i % BLOB_POOL] = Some(Blob {
                    bytes: outcome.blob.expect("set by perform()"),
                    expected: saved.expected.clone(),
                    values: saved.values.clone(),
                });
            }
            Op::Deserialize(_, i, _) => {
                let blob = self.blobs[*i]
                    .as_ref()
                    .expect("predicted OK only with a blob");
                let (expected, values) = (blob.expected.clone(), blob.values.clone());
                self.release_state(*i % STATE_POOL);
                self.states[*i % STATE_POOL] = Some(SavedState {
                    pointer: outcome.pointer.expect("set by perform()"),
                    owner: slot,
                    expected,
                    values,
                });
            }
            _ => {}
        }
        Ok(())
    }

    /// Checks everything readable against the oracle and physics.
    fn check_readable(&mut self, slot: usize) -> Result<(), String> {
        if !self.slot(slot).expected.phase.values_readable() {
            return Ok(());
        }
        let values = self
            .slot_mut(slot)
            .inst
            .values()
            .map_err(|s| format!("values unreadable: {}", status_name(s)))?;
        let e = &mut self.slot_mut(slot).expected;
        let reals = vars::reals();
        for (vr, bits) in reals.iter().zip(&values.real_bits) {
            let got = f64::from_bits(*bits);
            if let Some(want) = e.reals.get(vr) {
                if !(got == *want || (got.is_nan() && want.is_nan())) {
                    return Err(format!(
                        "{} reads {got}, last accepted {want}",
                        vars::name(*vr)
                    ));
                }
            } else if !got.is_finite() {
                return Err(format!("output {} is {got}", vars::name(*vr)));
            }
        }
        for (vr, got) in vars::integers().iter().zip(&values.integers) {
            if let Some(want) = e.enums.get(vr) {
                if got != want {
                    return Err(format!(
                        "{} reads {got}, last accepted {want}",
                        vars::name(*vr)
                    ));
                }
            } else if !(0..=5).contains(got) {
                return Err(format!("{} = {got} is not a mode", vars::name(*vr)));
            }
        }
        if let Some(b) = values.booleans.iter().find(|b| !matches!(b, 0 | 1)) {
            return Err(format!("a Boolean output reads {b}"));
        }
        let real = |name: &str| {
            let i = reals
                .iter()
                .position(|v| *v == vr(name))
                .expect("a Real variable");
            f64::from_bits(values.real_bits[i])
        };
        let (pmin, pmax) = (
            e.reals[&vr("accumulator.minPressure")],
            e.reals[&vr("accumulator.maxPressure")],
        );
        let p = real("accumulator.pressure");
        if !(p >= pmin * (1.0 - 1e-9) && p <= pmax * (1.0 + 1e-9)) {
            return Err(format!(
                "accumulator.pressure {p} Pa outside [{pmin}, {pmax}]"
            ));
        }
        let soc = real("accumulator.stateOfCharge");
        if !(-1e-9..=1.0 + 1e-9).contains(&soc) {
            return Err(format!("accumulator.stateOfCharge {soc} outside [0, 1]"));
        }
        let energy_names = [
            "energy.braking",
            "energy.recovered",
            "energy.reused",
            "energy.friction",
            "energy.traction",
            "energy.motor",
            "energy.discharged",
        ];
        let energies: Vec<f64> = energy_names.iter().map(|n| real(n)).collect();
        let scale = 1.0 + real("energy.braking") + real("energy.traction");
        for (name, value) in energy_names.iter().zip(&energies) {
            if *value < -1e-9 * scale {
                return Err(format!("{name} = {value} J is negative"));
            }
        }
        if let Some(last) = &e.energies {
            for ((name, now), then) in energy_names.iter().zip(&energies).zip(last) {
                if *now < then - 1e-9 * scale {
                    return Err(format!("cumulative {name} fell from {then} to {now} J"));
                }
            }
        }
        e.energies = Some(energies);
        Ok(())
    }
}

/// Decodes and runs one program on the library behind `api`; returns the
/// transcript, or the first broken invariant with the transcript so far.
pub fn run_program(api: &'static Api, bytes: &[u8]) -> Result<String, String> {
    Run::new(api).execute_bytes(bytes)
}
