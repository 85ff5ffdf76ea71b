//! The call-state matrix: every exported FMI 2.0 function, called with valid
//! arguments in every state an instance can be in, against the rules of the
//! standard's co-simulation state machine (FMI 2.0.x, section 4.2.4, "state
//! machine of calling sequence from master to slave").
//!
//! The expected outcome of each cell is written out below as data, read off
//! the standard's table, not derived from the implementation. Columns:
//!
//! * `Inst`  - instantiated (after fmi2Instantiate);
//! * `Init`  - initialization mode (after fmi2EnterInitializationMode);
//! * `Step`  - stepComplete (after fmi2ExitInitializationMode and one step);
//! * `Term`  - terminated (after fmi2Terminate);
//! * `Err`   - error: this FMU, like the Reference FMUs, moves an instance to
//!   terminated when a call returns fmi2Error, so the error column holds the
//!   terminated rules. They allow everything the standard's error column
//!   allows, plus the fmi2Get*Status queries (allowed in terminated only);
//!   the state is reached by an fmi2DoStep with a negative step size;
//! * `Reset` - after fmi2Reset from stepComplete: instantiated again.
//!
//! stepInProgress, stepFailed and stepCanceled are never entered: the FMU
//! steps synchronously (`canRunAsynchronuously="false"`) and never returns
//! fmi2Discard or fmi2Pending from fmi2DoStep.

use std::ffi::{c_int, CStr};
use std::ptr;

use crate::support::abi::*;
use crate::support::host::api;
use crate::support::instance::{has_format_directive, Instance, Setup};
use crate::support::vars::{self, vr};

/// What a call with valid arguments must return in a given state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Expect {
    /// fmi2OK.
    Ok,
    /// fmi2Error and the log line "fmi2X: Illegal call sequence.".
    Ill,
    /// The state allows the call but the variable refuses it (a fixed
    /// parameter after initialization): fmi2Error with a logged message that
    /// is not the call-sequence one.
    Ref,
    /// Allowed by the state, but the capability is declared absent in
    /// modelDescription.xml (directional derivatives, input interpolation,
    /// output derivatives): fmi2Error or fmi2Discard with a logged message
    /// that is not the call-sequence one.
    Uns,
    /// A status query with nothing to report (no asynchronous step):
    /// fmi2OK or fmi2Discard, never an error.
    Query,
    /// A `void` function: it must return, and leave the process intact.
    Void,
}
use Expect::*;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    Inst,
    Init,
    Step,
    Term,
    Err,
    Reset,
}

const STATES: [State; 6] = [
    State::Inst,
    State::Init,
    State::Step,
    State::Term,
    State::Err,
    State::Reset,
];

/// The matrix. A row is a function, and for fmi2SetReal/fmi2SetInteger the
/// kind of variable, whose rules differ (footnotes 1, 3 and 6 of the table:
/// inputs are settable in stepComplete, fixed parameters only before
/// initialization ends).
#[rustfmt::skip]
const MATRIX: &[(&str, [Expect; 6])] = &[
    //                                       Inst   Init   Step   Term   Err    Reset
    ("fmi2GetTypesPlatform",               [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2GetVersion",                     [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2SetDebugLogging",                [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2Instantiate",                    [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2FreeInstance",                   [Void,  Void,  Void,  Void,  Void,  Void ]),
    ("fmi2SetupExperiment",                [Ok,    Ill,   Ill,   Ill,   Ill,   Ok   ]),
    ("fmi2EnterInitializationMode",        [Ok,    Ill,   Ill,   Ill,   Ill,   Ok   ]),
    ("fmi2ExitInitializationMode",         [Ill,   Ok,    Ill,   Ill,   Ill,   Ill  ]),
    ("fmi2Terminate",                      [Ill,   Ill,   Ok,    Ill,   Ill,   Ill  ]),
    ("fmi2Reset",                          [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2GetReal",                        [Ill,   Ok,    Ok,    Ok,    Ok,    Ill  ]),
    ("fmi2GetInteger",                     [Ill,   Ok,    Ok,    Ok,    Ok,    Ill  ]),
    ("fmi2GetBoolean",                     [Ill,   Ok,    Ok,    Ok,    Ok,    Ill  ]),
    ("fmi2GetString",                      [Ill,   Ok,    Ok,    Ok,    Ok,    Ill  ]),
    ("fmi2SetReal(input)",                 [Ok,    Ok,    Ok,    Ill,   Ill,   Ok   ]),
    ("fmi2SetReal(parameter)",             [Ok,    Ok,    Ref,   Ill,   Ill,   Ok   ]),
    ("fmi2SetInteger(parameter)",          [Ok,    Ok,    Ref,   Ill,   Ill,   Ok   ]),
    ("fmi2SetBoolean",                     [Ok,    Ok,    Ok,    Ill,   Ill,   Ok   ]),
    ("fmi2SetString",                      [Ok,    Ok,    Ok,    Ill,   Ill,   Ok   ]),
    ("fmi2GetFMUstate",                    [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2SetFMUstate",                    [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2FreeFMUstate",                   [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2SerializedFMUstateSize",         [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2SerializeFMUstate",              [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2DeSerializeFMUstate",            [Ok,    Ok,    Ok,    Ok,    Ok,    Ok   ]),
    ("fmi2GetDirectionalDerivative",       [Ill,   Uns,   Uns,   Uns,   Uns,   Ill  ]),
    ("fmi2SetRealInputDerivatives",        [Uns,   Uns,   Uns,   Ill,   Ill,   Uns  ]),
    ("fmi2GetRealOutputDerivatives",       [Ill,   Ill,   Uns,   Uns,   Uns,   Ill  ]),
    ("fmi2DoStep",                         [Ill,   Ill,   Ok,    Ill,   Ill,   Ill  ]),
    ("fmi2CancelStep",                     [Ill,   Ill,   Ill,   Ill,   Ill,   Ill  ]),
    ("fmi2GetStatus",                      [Ill,   Ill,   Query, Query, Query, Ill  ]),
    ("fmi2GetRealStatus",                  [Ill,   Ill,   Query, Query, Query, Ill  ]),
    ("fmi2GetIntegerStatus",               [Ill,   Ill,   Query, Query, Query, Ill  ]),
    ("fmi2GetBooleanStatus",               [Ill,   Ill,   Query, Query, Query, Ill  ]),
    ("fmi2GetStringStatus",                [Ill,   Ill,   Query, Query, Query, Ill  ]),
];

const STEP_S: f64 = 0.5;

/// A fresh instance brought into `state`, and the time of its next step.
fn instance_in(state: State) -> (Instance, f64) {
    let mut inst = Instance::new(api());
    let ok = |name: &str, status: Status, inst: &Instance| {
        assert_eq!(
            status,
            OK,
            "setting up {state:?}: {name} returned {}; log {:?}",
            status_name(status),
            inst.log.all()
        );
    };
    if state == State::Inst {
        return (inst, 0.0);
    }
    let s = inst.setup_experiment(0.0, None);
    ok("fmi2SetupExperiment", s, &inst);
    let s = inst.enter_initialization_mode();
    ok("fmi2EnterInitializationMode", s, &inst);
    if state == State::Init {
        return (inst, 0.0);
    }
    let s = inst.set_real(&[vr(vars::SPEED), vr(vars::TORQUE_DEMAND)], &[10.0, -800.0]);
    ok("fmi2SetReal", s, &inst);
    let s = inst.exit_initialization_mode();
    ok("fmi2ExitInitializationMode", s, &inst);
    let s = inst.do_step(0.0, STEP_S);
    ok("fmi2DoStep", s, &inst);
    match state {
        State::Step => (inst, STEP_S),
        State::Term => {
            let s = inst.terminate();
            ok("fmi2Terminate", s, &inst);
            (inst, STEP_S)
        }
        State::Err => {
            let s = inst.do_step(STEP_S, -1.0);
            assert_eq!(
                s, ERROR,
                "a negative step size must be rejected with fmi2Error"
            );
            (inst, STEP_S)
        }
        State::Reset => {
            let s = inst.reset();
            ok("fmi2Reset", s, &inst);
            (inst, 0.0)
        }
        State::Inst | State::Init => unreachable!(),
    }
}

/// Calls `row`'s function on `inst` with valid arguments; `None` for void.
fn call(row: &str, inst: &mut Instance, next_time_s: f64) -> Option<Status> {
    let api = inst.api;
    let c = inst.c;
    let output = vr("phhs.wheelTorque");
    let input = vr(vars::SPEED);
    // SAFETY (all blocks below): `c` is a live instance and every array
    // passed holds as many elements as the count passed with it.
    let status = match row {
        "fmi2GetTypesPlatform" => {
            let text = unsafe { CStr::from_ptr((api.get_types_platform)()) };
            assert_eq!(text.to_str().ok(), Some("default"));
            OK
        }
        "fmi2GetVersion" => {
            let text = unsafe { CStr::from_ptr((api.get_version)()) };
            assert_eq!(text.to_str().ok(), Some("2.0"));
            OK
        }
        "fmi2SetDebugLogging" => inst.set_debug_logging(true, &["logError"]),
        "fmi2Instantiate" => {
            let other = Instance::try_new(api, &Setup::default());
            assert!(
                other.is_ok(),
                "a second instance must not depend on the first's state"
            );
            OK
        }
        "fmi2FreeInstance" => {
            unsafe { (api.free_instance)(c) };
            inst.c = ptr::null_mut();
            return None;
        }
        "fmi2SetupExperiment" => inst.setup_experiment(0.0, None),
        "fmi2EnterInitializationMode" => inst.enter_initialization_mode(),
        "fmi2ExitInitializationMode" => inst.exit_initialization_mode(),
        "fmi2Terminate" => inst.terminate(),
        "fmi2Reset" => inst.reset(),
        "fmi2GetReal" => inst.get_real(&[output]).0,
        "fmi2GetInteger" => inst.get_integer(&[vr("phhs.mode")]).0,
        "fmi2GetBoolean" => inst.get_boolean(&[vr("clutch.engaged")]).0,
        // The FMU has no String variables: an empty request is the valid one.
        "fmi2GetString" => inst.get_string(&[]).0,
        "fmi2SetReal(input)" => inst.set_real(&[input], &[3.0]),
        "fmi2SetReal(parameter)" => inst.set_real(&[vr("vehicle.mass")], &[3700.0]),
        "fmi2SetInteger(parameter)" => inst.set_integer(&[vr("control.mode")], &[1]),
        "fmi2SetBoolean" => inst.set_boolean(&[], &[]),
        "fmi2SetString" => inst.set_string(&[], &[]),
        "fmi2GetFMUstate" => {
            let mut state = ptr::null_mut();
            let status = inst.get_fmu_state(&mut state);
            if status == OK {
                assert!(!state.is_null(), "fmi2GetFMUstate returned OK and NULL");
                inst.free_fmu_state(&mut state);
            }
            status
        }
        "fmi2SetFMUstate" => with_state(inst, |inst, state| inst.set_fmu_state(state)),
        "fmi2FreeFMUstate" => {
            let mut state = acquire_state(inst);
            let status = inst.free_fmu_state(&mut state);
            assert!(
                state.is_null(),
                "fmi2FreeFMUstate must set the pointer to NULL"
            );
            status
        }
        "fmi2SerializedFMUstateSize" => {
            with_state(inst, |inst, state| inst.serialized_size(state).0)
        }
        "fmi2SerializeFMUstate" => with_state(inst, |inst, state| {
            let (status, size) = inst.serialized_size(state);
            assert_eq!(status, OK);
            inst.serialize_into(state, size).0
        }),
        "fmi2DeSerializeFMUstate" => with_state(inst, |inst, state| {
            let bytes = inst.serialize(state);
            let mut copy = ptr::null_mut();
            let status = inst.deserialize(&bytes, &mut copy);
            if status == OK {
                assert_eq!(inst.free_fmu_state(&mut copy), OK);
            }
            status
        }),
        "fmi2GetDirectionalDerivative" => {
            let (unknown, known, seed) = ([output], [input], [1.0]);
            let mut sensitivity = [0.0];
            unsafe {
                (api.get_directional_derivative)(
                    c,
                    unknown.as_ptr(),
                    1,
                    known.as_ptr(),
                    1,
                    seed.as_ptr(),
                    sensitivity.as_mut_ptr(),
                )
            }
        }
        "fmi2SetRealInputDerivatives" => {
            let (vrs, order, value) = ([input], [1 as c_int], [0.0]);
            unsafe {
                (api.set_real_input_derivatives)(c, vrs.as_ptr(), 1, order.as_ptr(), value.as_ptr())
            }
        }
        "fmi2GetRealOutputDerivatives" => {
            let (vrs, order) = ([output], [1 as c_int]);
            let mut value = [0.0];
            unsafe {
                (api.get_real_output_derivatives)(
                    c,
                    vrs.as_ptr(),
                    1,
                    order.as_ptr(),
                    value.as_mut_ptr(),
                )
            }
        }
        "fmi2DoStep" => inst.do_step(next_time_s, STEP_S),
        "fmi2CancelStep" => unsafe { (api.cancel_step)(c) },
        "fmi2GetStatus" => {
            let mut value = -1;
            unsafe { (api.get_status)(c, DO_STEP_STATUS, &mut value) }
        }
        "fmi2GetRealStatus" => {
            let mut value = f64::NAN;
            unsafe { (api.get_real_status)(c, LAST_SUCCESSFUL_TIME, &mut value) }
        }
        "fmi2GetIntegerStatus" => {
            let mut value = -1;
            unsafe { (api.get_integer_status)(c, PENDING_STATUS, &mut value) }
        }
        "fmi2GetBooleanStatus" => {
            let mut value = -1;
            unsafe { (api.get_boolean_status)(c, TERMINATED, &mut value) }
        }
        "fmi2GetStringStatus" => {
            let mut value = ptr::null();
            unsafe { (api.get_string_status)(c, PENDING_STATUS, &mut value) }
        }
        other => panic!("no call for matrix row {other}"),
    };
    Some(status)
}

fn acquire_state(inst: &mut Instance) -> FmuState {
    let mut state = ptr::null_mut();
    let status = inst.get_fmu_state(&mut state);
    assert_eq!(
        status, OK,
        "fmi2GetFMUstate is allowed in every state of this matrix"
    );
    state
}

fn with_state(inst: &mut Instance, f: impl FnOnce(&mut Instance, FmuState) -> Status) -> Status {
    let mut state = acquire_state(inst);
    let status = f(inst, state);
    assert_eq!(inst.free_fmu_state(&mut state), OK);
    status
}

fn function_name(row: &str) -> &str {
    row.split('(').next().unwrap_or(row)
}

/// Checks one cell; returns a description of the mismatch, if any.
fn check_cell(row: &str, state: State, expect: Expect) -> Option<String> {
    let (mut inst, next_time) = instance_in(state);
    let readable = matches!(state, State::Init | State::Step | State::Term | State::Err);
    let before = if readable { inst.values().ok() } else { None };
    let log_start = inst.log_len();
    let status = call(row, &mut inst, next_time);
    let log = inst.logs_since(log_start);
    let illegal_line = format!("{}: Illegal call sequence.", function_name(row));
    let has_illegal_line = log
        .iter()
        .any(|r| r.status == ERROR && r.text().contains(&illegal_line));
    let cell = format!("{row} in {state:?}");
    if let Some(r) = log.iter().find(|r| has_format_directive(r.text())) {
        return Some(format!(
            "{cell}: log message with a printf directive: {:?}",
            r.text()
        ));
    }
    let Some(status) = status else {
        return (expect != Void).then(|| format!("{cell}: returned nothing"));
    };
    let logged_other = log
        .iter()
        .any(|r| r.status >= WARNING && !r.text().contains(&illegal_line));
    let verdict = match expect {
        Ok => status == OK,
        Ill => status == ERROR && has_illegal_line,
        Ref => status == ERROR && !has_illegal_line && logged_other,
        Uns => matches!(status, ERROR | DISCARD) && !has_illegal_line && logged_other,
        Query => matches!(status, OK | DISCARD),
        Void => false,
    };
    if !verdict {
        return Some(format!(
            "{cell}: expected {expect:?}, got {}; log {:?}",
            status_name(status),
            log.iter().map(|r| r.text().to_string()).collect::<Vec<_>>()
        ));
    }
    // A refused call must leave every value as it was.
    if status != OK {
        if let Some(before) = before {
            match inst.values() {
                Result::Ok(after) if after != before => {
                    return Some(format!(
                        "{cell}: rejected call changed values: {:?}",
                        before.differences(&after)
                    ));
                }
                Result::Ok(_) => {}
                Result::Err(s) => {
                    return Some(format!(
                        "{cell}: values unreadable after the rejected call: {}",
                        status_name(s)
                    ))
                }
            }
        }
    }
    None
}

#[test]
fn matrix_covers_all_34_functions() {
    let rows: std::collections::BTreeSet<&str> =
        MATRIX.iter().map(|(r, _)| function_name(r)).collect();
    for name in FUNCTION_NAMES {
        assert!(rows.contains(name), "{name} missing from the matrix");
    }
    assert_eq!(rows.len(), 34);
}

#[test]
fn every_function_in_every_state_follows_the_standard() {
    let failures: Vec<String> = MATRIX
        .iter()
        .flat_map(|(row, expects)| {
            STATES
                .iter()
                .zip(expects)
                .filter_map(|(state, expect)| check_cell(row, *state, *expect))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} cells differ from the standard:\n{}",
        failures.len(),
        MATRIX.len() * STATES.len(),
        failures.join("\n")
    );
}

/// After an error the instance is terminated; fmi2Reset brings it back and a
/// full run works again with the same results as a fresh instance.
#[test]
fn error_then_reset_recovers() {
    let run = |inst: &mut Instance| {
        inst.initialize(0.0);
        let s = inst.set_real(&[vr(vars::SPEED), vr(vars::TORQUE_DEMAND)], &[12.0, -900.0]);
        assert_eq!(s, OK);
        for k in 0..20 {
            assert_eq!(inst.do_step(k as f64 * 0.25, 0.25), OK);
        }
        inst.values().expect("values readable after stepping")
    };
    let mut fresh = Instance::new(api());
    let reference = run(&mut fresh);

    let (mut inst, t) = instance_in(State::Err);
    assert_eq!(
        inst.do_step(t, STEP_S),
        ERROR,
        "stepping after an error must be refused"
    );
    assert_eq!(inst.reset(), OK);
    let again = run(&mut inst);
    assert_eq!(again, reference, "{:?}", reference.differences(&again));
}

/// Requests of zero elements are legal with NULL arrays in every state that
/// allows the call.
#[test]
fn empty_requests_accept_null_arrays() {
    let (inst, _) = instance_in(State::Step);
    let (api, c) = (inst.api, inst.c);
    // SAFETY: with a count of 0 the FMU must not touch the arrays.
    let statuses = unsafe {
        [
            (api.get_real)(c, ptr::null(), 0, ptr::null_mut()),
            (api.get_integer)(c, ptr::null(), 0, ptr::null_mut()),
            (api.get_boolean)(c, ptr::null(), 0, ptr::null_mut()),
            (api.get_string)(c, ptr::null(), 0, ptr::null_mut()),
            (api.set_real)(c, ptr::null(), 0, ptr::null()),
            (api.set_integer)(c, ptr::null(), 0, ptr::null()),
            (api.set_boolean)(c, ptr::null(), 0, ptr::null()),
            (api.set_string)(c, ptr::null(), 0, ptr::null()),
            (api.set_debug_logging)(c, TRUE, 0, ptr::null()),
        ]
    };
    assert!(statuses.iter().all(|s| *s == OK), "{statuses:?}");
}
