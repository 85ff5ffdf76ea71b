//! The oracle: what an instance must answer to each call, written from the
//! FMI 2.0 standard and the FMU's documented rules, and what an importer may
//! rely on afterwards.

use std::collections::BTreeMap;
use std::ffi::c_int;

use phhs::model::{Inputs, Params};
use phhs::variables::{Access, VARIABLES};

use super::super::abi::*;
use super::super::vars::{self, vr};
use super::program::{Corruption, Nulls, Op, Phase, SizeMode, BLOB_POOL, STATE_POOL};
use super::{ticks, Blob, Outcome, Run, SavedState, SET_STATE_RESTORES_PHASE};

/// What the importer may rely on about one instance.
#[derive(Clone, Debug)]
pub(super) struct Expected {
    pub(super) phase: Phase,
    pub(super) time_ns: i128,
    /// Inputs and Real parameters, as last accepted.
    pub(super) reals: BTreeMap<ValueReference, f64>,
    /// Enumeration parameters, as last accepted.
    pub(super) enums: BTreeMap<ValueReference, c_int>,
    /// Cumulative energies last read, for the monotonicity check.
    pub(super) energies: Option<Vec<f64>>,
}

impl Expected {
    pub(super) fn fresh() -> Expected {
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

    pub(super) fn time_s(&self) -> f64 {
        self.time_ns as f64 * 1e-9
    }

    /// Whether the wheel power is large enough for a step to overflow the
    /// cumulative energies.
    pub(super) fn overflow_possible(&self) -> bool {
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
pub(super) enum Predict {
    Ok,
    Error,
    /// fmi2Error with "Illegal call sequence.".
    Illegal,
    OkOrError,
}

impl Run {
    /// The status the standard and the FMU's rules call for.
    pub(super) fn predict(&self, slot: usize, op: &Op) -> Predict {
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

    /// Updates the oracle after a call that succeeded.
    pub(super) fn apply(&mut self, slot: usize, op: &Op, outcome: Outcome) -> Result<(), String> {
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
    pub(super) fn check_readable(&mut self, slot: usize) -> Result<(), String> {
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
