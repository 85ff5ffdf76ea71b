//! Programs: random FMI call sequences decoded from arbitrary bytes, so that
//! the same driver serves proptest and libFuzzer.

use std::ffi::c_int;

use super::super::abi::*;
use super::super::vars::{self, vr};

/// The life-cycle phase of an instance, as the oracle tracks it; the
/// decoder leans towards the calls each phase allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
}

impl Phase {
    pub(super) fn values_readable(self) -> bool {
        matches!(
            self,
            Phase::InitializationMode | Phase::StepComplete | Phase::Terminated
        )
    }

    pub(super) fn settable(self) -> bool {
        matches!(
            self,
            Phase::Instantiated | Phase::InitializationMode | Phase::StepComplete
        )
    }
}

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
pub(super) struct Bytes<'a> {
    pub(super) data: &'a [u8],
    pub(super) pos: usize,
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

    pub(super) fn done(&self) -> bool {
        self.pos >= self.data.len()
    }
}

pub const SLOTS: usize = 2;
pub const STATE_POOL: usize = 3;
pub const BLOB_POOL: usize = 3;
pub(super) const MAX_OPS: usize = 48;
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
pub(super) fn next_op(b: &mut Bytes, phase_of: impl Fn(usize) -> Option<Phase>) -> Op {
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
