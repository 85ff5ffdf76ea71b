//! Co-Simulation: `fmi2DoStep`, the status queries and the capabilities the
//! FMU declares it does not have (asynchronous steps, input interpolation,
//! output derivatives, directional derivatives).

use std::ffi::CStr;

use crate::model::State;
use crate::variables::{self, names, Access, VARIABLES};

use super::call_log;
use super::clock::seconds;
use super::{Arg, Category, Function, Instance, Lifecycle, Status, EMPTY_C_STRING};

/// The `fmi2StatusKind` argument of the `fmi2Get*Status` functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatusKind {
    DoStepStatus,
    PendingStatus,
    LastSuccessfulTime,
    Terminated,
    /// A value the standard does not define.
    Other(i32),
}

impl StatusKind {
    fn name(self) -> String {
        match self {
            StatusKind::DoStepStatus => "fmi2DoStepStatus".to_owned(),
            StatusKind::PendingStatus => "fmi2PendingStatus".to_owned(),
            StatusKind::LastSuccessfulTime => "fmi2LastSuccessfulTime".to_owned(),
            StatusKind::Terminated => "fmi2Terminated".to_owned(),
            StatusKind::Other(value) => format!("{value}"),
        }
    }
}

/// Test-only fault injection, compiled into unit tests and into builds with
/// the cargo feature `panic-hook` (never into the default build): a
/// `vehicle.torqueDemand` of exactly this value makes `fmi2DoStep` panic
/// where the model step runs, to show that a panic inside the FMU becomes
/// `fmi2Fatal` with a log line instead of aborting the importer.
#[cfg(any(test, feature = "panic-hook"))]
pub const PANIC_TRIGGER_TORQUE_NM: f64 = f64::MAX;

/// Whether every state output of `state` is finite, without a branch per
/// field: `x - x` is +0 (all bits clear) for a finite `x` and NaN for an
/// infinite or NaN one, so the bits of all differences or-ed together are
/// zero exactly when every field is finite.
#[inline]
#[allow(clippy::eq_op)] // `x - x` is the point: it is not 0 for every `x`.
fn is_finite(state: &State) -> bool {
    let bits = variables::state_values(state)
        .iter()
        .fold(0, |bits, x| bits | (x - x).to_bits());
    bits == 0
}

/// The first state output of `state` that is not finite.
#[cold]
fn non_finite_output(state: &State) -> &'static str {
    VARIABLES
        .iter()
        .find_map(|v| match v.access {
            Access::StateOutput(get, _) if !get(state).is_finite() => Some(v.name),
            _ => None,
        })
        .unwrap_or("the state")
}

const NO_ASYNC: &str = "fmi2DoStep runs synchronously (canRunAsynchronuously = false)";

impl Instance {
    /// `fmi2DoStep`. `noSetFMUStatePriorToCurrentPoint` needs no action: the
    /// FMU keeps no history for rollback beyond the saved FMU states.
    ///
    /// The step ends on the tick [`super::Clock::step_end`] gives; the model
    /// advances by the ticks in between, from the time since the start of
    /// the run (its time axis). A step that ends on the current tick (a
    /// residual below the resolution) leaves the model as it is.
    #[inline(always)]
    pub fn do_step(
        &mut self,
        current_point_s: f64,
        step_s: f64,
        no_set_state_prior_to_current_point: bool,
    ) -> Status {
        self.call(
            Function::DoStep,
            || {
                format!(
                    "currentCommunicationPoint = {}, communicationStepSize = {}, noSetFMUStatePriorToCurrentPoint = {}",
                    call_log::real(current_point_s),
                    call_log::real(step_s),
                    call_log::boolean(no_set_state_prior_to_current_point)
                )
            },
            |inst| {
                // The usual step ends after the current tick; only the
                // checked path can end on it (a residual step), which
                // leaves the model as it is.
                let clock = &inst.clock;
                let end_ticks = match clock.usual_step_end(current_point_s, step_s) {
                    Some(end_ticks) => end_ticks,
                    None => match clock.step_end_checked(current_point_s, step_s)? {
                        end_ticks if end_ticks == clock.now_ticks => return Ok(Status::Ok),
                        end_ticks => end_ticks,
                    },
                };
                #[cfg(any(test, feature = "panic-hook"))]
                if inst.model.inputs.torque_demand_nm == PANIC_TRIGGER_TORQUE_NM {
                    panic!("panic-hook: vehicle.torqueDemand is the panic trigger value");
                }
                let now_ticks = inst.clock.now_ticks;
                let before = inst.model.state;
                // The model judges a stage boundary near the step's end with
                // the clock's tolerance there (set with the clock).
                let notices = inst
                    .model
                    .step(inst.run_time_s, seconds(end_ticks - now_ticks));
                // Finite but absurd inputs or parameters (a torque demand of
                // 1e308 N.m) can overflow; refuse rather than report infinity.
                if !is_finite(&inst.model.state) {
                    let name = non_finite_output(&inst.model.state);
                    inst.model.state = before;
                    return Err(format!(
                        "the step to {} s would make {name} non-finite: the inputs or parameters are far outside any physical range; no value was changed",
                        call_log::real(seconds(end_ticks))
                    ));
                }
                inst.clock.now_ticks = end_ticks;
                inst.run_time_s = inst.clock.run_time_s();
                inst.outputs.invalidate();
                // Each notice is raised once per run (the model keeps the record).
                for notice in notices.iter() {
                    let (model, clock) = (&inst.model, &inst.clock);
                    inst.log.message_with(Status::Warning, Category::Warning, || {
                        names::notice(&model.notice(notice), clock.start_s())
                    });
                }
                Ok(if notices.is_empty() { Status::Ok } else { Status::Warning })
            },
        )
    }

    /// `fmi2CancelStep`: there is never a step in progress to cancel.
    pub fn cancel_step(&mut self) -> Status {
        self.call(Function::CancelStep, String::new, |_| {
            Err(format!(
                "{NO_ASYNC}: there is no step in progress to cancel"
            ))
        })
    }

    /// `fmi2GetStatus`.
    pub fn get_status(&mut self, kind: StatusKind, value: Arg<&mut Status>) -> Status {
        self.call(
            Function::GetStatus,
            || kind.name(),
            |inst| {
                let _ = value?;
                match kind {
                    StatusKind::DoStepStatus | StatusKind::PendingStatus => inst.discard(
                        Function::GetStatus,
                        &format!("{NO_ASYNC}: {} is never available", kind.name()),
                    ),
                    other => inst.wrong_kind(Function::GetStatus, other),
                }
            },
        )
    }

    /// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is the end of the last
    /// completed step (the start time before the first).
    pub fn get_real_status(&mut self, kind: StatusKind, value: Arg<&mut f64>) -> Status {
        self.call(
            Function::GetRealStatus,
            || kind.name(),
            |inst| {
                let value = value?;
                match kind {
                    StatusKind::LastSuccessfulTime => {
                        *value = inst.clock.now_s();
                        Ok(Status::Ok)
                    }
                    other => inst.wrong_kind(Function::GetRealStatus, other),
                }
            },
        )
    }

    /// `fmi2GetIntegerStatus`: FMI 2.0 defines no Integer status.
    pub fn get_integer_status(&mut self, kind: StatusKind, value: Arg<&mut i32>) -> Status {
        self.call(
            Function::GetIntegerStatus,
            || kind.name(),
            |inst| {
                let _ = value?;
                inst.wrong_kind(Function::GetIntegerStatus, kind)
            },
        )
    }

    /// `fmi2GetBooleanStatus`: `fmi2Terminated` is true once the instance
    /// has terminated, or failed with an error.
    pub fn get_boolean_status(&mut self, kind: StatusKind, value: Arg<&mut bool>) -> Status {
        self.call(
            Function::GetBooleanStatus,
            || kind.name(),
            |inst| {
                let value = value?;
                match kind {
                    StatusKind::Terminated => {
                        *value = matches!(inst.lifecycle, Lifecycle::Terminated | Lifecycle::Error);
                        Ok(Status::Ok)
                    }
                    other => inst.wrong_kind(Function::GetBooleanStatus, other),
                }
            },
        )
    }

    /// `fmi2GetStringStatus`: `fmi2PendingStatus` describes an asynchronous
    /// step, which never exists: the answer is "" with `fmi2Discard`.
    pub fn get_string_status(
        &mut self,
        kind: StatusKind,
        value: Arg<&mut &'static CStr>,
    ) -> Status {
        self.call(
            Function::GetStringStatus,
            || kind.name(),
            |inst| {
                let value = value?;
                match kind {
                    StatusKind::PendingStatus => {
                        *value = EMPTY_C_STRING;
                        inst.discard(
                            Function::GetStringStatus,
                            &format!("{NO_ASYNC}: there is no pending step to describe"),
                        )
                    }
                    other => inst.wrong_kind(Function::GetStringStatus, other),
                }
            },
        )
    }

    /// A status kind the function cannot deliver: `fmi2Discard` for a kind
    /// of another type (as the standard asks), an error for an undefined one.
    fn wrong_kind(&self, function: Function, kind: StatusKind) -> Result<Status, String> {
        match kind {
            StatusKind::Other(value) => Err(format!("fmi2StatusKind {value} is not defined")),
            kind => self.discard(
                function,
                &format!(
                    "{} is not available through {}",
                    kind.name(),
                    function.name()
                ),
            ),
        }
    }

    /// `fmi2SetRealInputDerivatives`.
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: Arg<&[u32]>,
        orders: Arg<&[i32]>,
        values: Arg<&[f64]>,
    ) -> Status {
        self.call(Function::SetRealInputDerivatives, String::new, |_| {
            if vrs?.is_empty() {
                return Ok(Status::Ok);
            }
            let (_, _) = (orders?, values?);
            Err("the FMU does not interpolate inputs (canInterpolateInputs = false); inputs are held constant over a step".to_owned())
        })
    }

    /// `fmi2GetRealOutputDerivatives`.
    pub fn get_real_output_derivatives(
        &mut self,
        vrs: Arg<&[u32]>,
        orders: Arg<&[i32]>,
        values: Arg<&mut [f64]>,
    ) -> Status {
        self.call(Function::GetRealOutputDerivatives, String::new, |_| {
            if vrs?.is_empty() {
                return Ok(Status::Ok);
            }
            let (_, _) = (orders?, values?);
            Err("the FMU provides no output derivatives (maxOutputDerivativeOrder = 0)".to_owned())
        })
    }

    /// `fmi2GetDirectionalDerivative`.
    pub fn get_directional_derivative(
        &mut self,
        unknown_vrs: Arg<&[u32]>,
        known_vrs: Arg<&[u32]>,
        known_deltas: Arg<&[f64]>,
        unknown_deltas: Arg<&mut [f64]>,
    ) -> Status {
        self.call(Function::GetDirectionalDerivative, String::new, |_| {
            if unknown_vrs?.is_empty() {
                return Ok(Status::Ok);
            }
            let (_, _, _) = (known_vrs?, known_deltas?, unknown_deltas?);
            Err("the FMU provides no directional derivatives (providesDirectionalDerivative = false)".to_owned())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::*;
    use crate::variables::value_reference;

    fn set(inst: &mut Instance, name: &str, value: f64) {
        let vr = value_reference(name).unwrap();
        assert_eq!(inst.set_real(Ok(&[vr]), Ok(&[value])), Status::Ok);
    }

    fn get(inst: &mut Instance, name: &str) -> f64 {
        let vr = value_reference(name).unwrap();
        let mut value = [0.0];
        assert_eq!(inst.get_real(Ok(&[vr]), Ok(&mut value)), Status::Ok);
        value[0]
    }

    #[test]
    fn braking_charges_the_accumulator() {
        let (mut inst, _) = initialized();
        set(&mut inst, "vehicle.speed", 10.0);
        set(&mut inst, "vehicle.torqueDemand", -2000.0);
        for k in 0..1000 {
            assert_eq!(inst.do_step(k as f64 * 1e-3, 1e-3, true), Status::Ok);
        }
        assert_eq!(inst.clock().now_ticks, 1_000_000_000);
        assert!(get(&mut inst, "accumulator.pressure") > 5.6e6);
        let recovered = get(&mut inst, "energy.recovered");
        assert!(recovered > 0.0 && recovered <= get(&mut inst, "energy.braking"));
    }

    #[test]
    fn a_step_that_would_overflow_is_refused_and_changes_nothing() {
        let (mut inst, lines) = initialized();
        set(&mut inst, "vehicle.speed", 30.0);
        set(&mut inst, "vehicle.torqueDemand", 1.7e308);
        let state = inst.model().state;
        assert_eq!(inst.do_step(0.0, 10.0, true), Status::Error);
        assert!(lines.messages()[0].contains("energy.traction non-finite"));
        assert_eq!(inst.model().state, state);
        assert_eq!(inst.clock().now_ticks, 0);
    }

    #[test]
    fn communication_point_must_match() {
        let (mut inst, lines) = initialized();
        assert_eq!(inst.do_step(0.5, 1e-3, true), Status::Error);
        let message = &lines.messages()[0];
        assert!(
            message.contains("0.5 s") && message.contains("FMU time 0 s"),
            "{message}"
        );
    }

    #[test]
    fn stop_time_is_enforced() {
        let (mut inst, lines) = instance();
        assert_eq!(inst.setup_experiment(0.0, Some(1.0)), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        assert_eq!(inst.do_step(0.0, 1.0, true), Status::Ok);
        assert_eq!(inst.do_step(1.0, 1e-3, true), Status::Error);
        assert!(lines.messages()[0].contains("stop time 1 s"));
    }

    #[test]
    fn status_queries() {
        let (mut inst, _) = initialized();
        assert_eq!(inst.do_step(0.0, 0.25, true), Status::Ok);
        let mut time = 0.0;
        assert_eq!(
            inst.get_real_status(StatusKind::LastSuccessfulTime, Ok(&mut time)),
            Status::Ok
        );
        assert_eq!(time, 0.25);
        let mut terminated = true;
        assert_eq!(
            inst.get_boolean_status(StatusKind::Terminated, Ok(&mut terminated)),
            Status::Ok
        );
        assert!(!terminated);
        let mut text = c"x";
        assert_eq!(
            inst.get_string_status(StatusKind::PendingStatus, Ok(&mut text)),
            Status::Discard
        );
        assert_eq!(text, c"");
        let mut status = Status::Ok;
        assert_eq!(
            inst.get_status(StatusKind::DoStepStatus, Ok(&mut status)),
            Status::Discard
        );
        assert_eq!(
            inst.get_real_status(StatusKind::Terminated, Ok(&mut time)),
            Status::Discard
        );
        assert_eq!(inst.lifecycle(), Lifecycle::StepComplete);
        assert_eq!(inst.terminate(), Status::Ok);
        assert_eq!(
            inst.get_boolean_status(StatusKind::Terminated, Ok(&mut terminated)),
            Status::Ok
        );
        assert!(terminated);
        assert_eq!(
            inst.get_real_status(StatusKind::Other(9), Ok(&mut time)),
            Status::Error
        );
    }

    #[test]
    fn unsupported_capabilities_give_reasons() {
        let (mut inst, lines) = initialized();
        assert_eq!(inst.cancel_step(), Status::Error);
        assert_eq!(lines.messages(), ["fmi2CancelStep: Illegal call sequence."]);
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.get_real_output_derivatives(Ok(&[4]), Ok(&[1]), Ok(&mut [0.0])),
            Status::Error
        );
        assert!(lines.messages()[0].contains("maxOutputDerivativeOrder = 0"));
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.set_real_input_derivatives(Ok(&[0]), Ok(&[1]), Ok(&[0.0])),
            Status::Error
        );
        assert!(lines.messages()[0].contains("canInterpolateInputs = false"));
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.get_directional_derivative(Ok(&[4]), Ok(&[0]), Ok(&[1.0]), Ok(&mut [0.0])),
            Status::Error
        );
        assert!(lines.messages()[0].contains("providesDirectionalDerivative = false"));
    }

    #[test]
    #[should_panic(expected = "panic-hook")]
    fn panic_hook_panics_in_do_step() {
        let (mut inst, _) = initialized();
        set(&mut inst, "vehicle.torqueDemand", PANIC_TRIGGER_TORQUE_NM);
        inst.do_step(0.0, 1e-3, true);
    }
}

#[cfg(test)]
mod time_tests;
