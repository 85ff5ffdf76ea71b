//! Bad input, one case at a time, through the C ABI: each is refused with
//! fmi2Error and a log line that names the problem, and leaves every value
//! as it was. (The random sequences cover the combinations; these cases
//! make each rule fail loudly on its own.)

use std::ptr;

use crate::support::abi::*;
use crate::support::host::api;
use crate::support::instance::{has_format_directive, Instance, Setup};
use crate::support::vars::{self, vr};

/// A stepped instance at t = 1 s, braking.
fn stepped() -> Instance {
    let mut inst = Instance::new(api());
    inst.initialize(0.0);
    let s = inst.set_real(
        &[vr(vars::SPEED), vr(vars::TORQUE_DEMAND)],
        &[12.0, -1200.0],
    );
    assert_eq!(s, OK);
    assert_eq!(inst.do_step(0.0, 1.0), OK);
    inst
}

/// Runs `call` on a fresh stepped instance and checks the refusal.
fn refused(what: &str, mentions: &str, call: impl FnOnce(&mut Instance) -> Status) {
    let mut inst = stepped();
    let before = inst.values().unwrap();
    let start = inst.log_len();
    let status = call(&mut inst);
    let log = inst.logs_since(start);
    assert_eq!(
        status,
        ERROR,
        "{what}: {}; log {log:?}",
        status_name(status)
    );
    let line = log
        .iter()
        .find(|r| r.status == ERROR)
        .unwrap_or_else(|| panic!("{what}: no error logged"));
    assert!(
        line.text().contains(mentions),
        "{what}: the message should mention {mentions:?}: {:?}",
        line.text()
    );
    assert_eq!(inst.values().unwrap(), before, "{what}: values changed");
}

#[test]
fn bad_input_values_are_refused() {
    let speed = vr(vars::SPEED);
    for (value, label) in [
        (f64::NAN, "NaN"),
        (f64::INFINITY, "inf"),
        (f64::NEG_INFINITY, "-inf"),
        (-1.0, "-1"),
    ] {
        refused(&format!("vehicle.speed = {label}"), "vehicle.speed", |i| {
            i.set_real(&[speed], &[value])
        });
    }
    refused("vehicle.torqueDemand = NaN", "vehicle.torqueDemand", |i| {
        i.set_real(&[vr(vars::TORQUE_DEMAND)], &[f64::NAN])
    });
    refused("control.ratioCommand = 0", "control.ratioCommand", |i| {
        i.set_real(&[vr(vars::RATIO_COMMAND)], &[0.0])
    });
    // Atomic: one bad value in a call changes none of the others.
    refused("a good and a bad value", "vehicle.speed", |i| {
        i.set_real(&[vr(vars::TORQUE_DEMAND), speed], &[500.0, -3.0])
    });
}

#[test]
fn bad_value_references_and_arrays_are_refused() {
    let unknown = vars::unknown_vr();
    refused("unknown vr in fmi2SetReal", &unknown.to_string(), |i| {
        i.set_real(&[unknown], &[1.0])
    });
    refused("unknown vr in fmi2GetReal", &unknown.to_string(), |i| {
        i.get_real(&[0, unknown]).0
    });
    refused("vr u32::MAX", &u32::MAX.to_string(), |i| {
        i.get_real(&[u32::MAX]).0
    });
    refused("Real vr in fmi2GetInteger", "Real", |i| {
        i.get_integer(&[vr(vars::SPEED)]).0
    });
    refused("output in fmi2SetReal", "output", |i| {
        i.set_real(&[vr("accumulator.pressure")], &[1e7])
    });
    refused(
        "fixed parameter after initialization",
        "vehicle.mass",
        |i| i.set_real(&[vr("vehicle.mass")], &[4000.0]),
    );
    refused("invalid enumeration value", "control.mode", |i| {
        i.set_integer(&[vr("control.mode")], &[17])
    });
    // SAFETY (closures below): the non-NULL arrays hold the count given.
    refused("NULL vr array with nvr = 1", "NULL", |i| unsafe {
        (i.api.set_real)(i.c, ptr::null(), 1, [1.0].as_ptr())
    });
    refused("NULL value array with nvr = 1", "NULL", |i| unsafe {
        (i.api.get_real)(i.c, [0u32].as_ptr(), 1, ptr::null_mut())
    });
    refused("NULL value array in fmi2GetInteger", "NULL", |i| unsafe {
        (i.api.get_integer)(i.c, [vr("phhs.mode")].as_ptr(), 1, ptr::null_mut())
    });
    refused("NULL category entry", "NULL", |i| unsafe {
        (i.api.set_debug_logging)(i.c, TRUE, 1, [ptr::null()].as_ptr())
    });
    refused("unknown log category", "noSuchCategory", |i| {
        i.set_debug_logging(true, &["noSuchCategory"])
    });
    refused("NULL FMU state", "NULL", |i| {
        i.set_fmu_state(ptr::null_mut())
    });
    refused("NULL size pointer", "NULL", |i| {
        let mut state = ptr::null_mut();
        assert_eq!(i.get_fmu_state(&mut state), OK);
        unsafe { (i.api.serialized_fmu_state_size)(i.c, state, ptr::null_mut()) }
    });
}

#[test]
fn bad_steps_are_refused() {
    for (h, label) in [
        (0.0, "0"),
        (-0.1, "-0.1"),
        (f64::NAN, "NaN"),
        (f64::INFINITY, "inf"),
    ] {
        refused(
            &format!("step size {label}"),
            "communicationStepSize",
            |i| i.do_step(1.0, h),
        );
    }
    for (t, label) in [
        (0.0, "the previous point"),
        (1.001, "1 ms ahead"),
        (0.999, "1 ms behind"),
        (f64::NAN, "NaN"),
    ] {
        refused(
            &format!("communication point {label}"),
            "currentCommunicationPoint",
            |i| i.do_step(t, 0.1),
        );
    }
    // Past the stop time set by fmi2SetupExperiment.
    let mut inst = Instance::new(api());
    assert_eq!(inst.setup_experiment(0.0, Some(1.0)), OK);
    assert_eq!(inst.enter_initialization_mode(), OK);
    assert_eq!(inst.exit_initialization_mode(), OK);
    assert_eq!(inst.do_step(0.0, 1.0), OK);
    let before = inst.values().unwrap();
    assert_eq!(inst.do_step(1.0, 0.5), ERROR);
    assert!(inst
        .log
        .all()
        .iter()
        .any(|r| r.text().contains("stop time")));
    assert_eq!(inst.values().unwrap(), before);
}

#[test]
fn bad_instantiation_is_refused_without_crashing() {
    let api = api();
    let rejected = |setup: Setup, mentions: &str| {
        let log = match Instance::try_new(api, &setup) {
            Ok(_) => panic!("{setup:?} must be refused"),
            Err(log) => log,
        };
        assert!(
            log.iter()
                .any(|r| r.status == ERROR && r.text().contains(mentions)),
            "{setup:?}: expected a logged error mentioning {mentions:?}, got {log:?}"
        );
    };
    rejected(
        Setup {
            guid: Some("{wrong}".into()),
            ..Setup::default()
        },
        "{wrong}",
    );
    rejected(
        Setup {
            guid: None,
            ..Setup::default()
        },
        "GUID",
    );
    rejected(
        Setup {
            fmu_type: MODEL_EXCHANGE,
            ..Setup::default()
        },
        "Co-Simulation",
    );
    rejected(
        Setup {
            fmu_type: 7,
            ..Setup::default()
        },
        "7",
    );
    rejected(
        Setup {
            instance_name: None,
            ..Setup::default()
        },
        "instanceName",
    );
    // No callbacks at all, and a NULL logger: refused or working, never a crash.
    let guid = crate::support::instance::c_string(phhs::description::guid());
    // SAFETY: every string is valid for the call; the callbacks are NULL.
    let c = unsafe {
        (api.instantiate)(
            c"x".as_ptr(),
            CO_SIMULATION,
            guid.as_ptr(),
            ptr::null(),
            ptr::null(),
            FALSE,
            FALSE,
        )
    };
    assert!(c.is_null(), "NULL callbacks must be refused");
    if let Ok(mut inst) = Instance::try_new(
        api,
        &Setup {
            with_logger: false,
            ..Setup::default()
        },
    ) {
        // Errors have nowhere to go but must not call a NULL logger.
        assert_eq!(inst.do_step(0.0, -1.0), ERROR);
        inst.initialize(0.0);
    }
}

/// Names and locations an importer may pass: printf directives in the
/// name, a very long name, odd resource URIs. All instantiate; no log
/// message carries a live printf directive.
#[test]
fn odd_names_and_resource_locations_are_harmless() {
    let long_name = "n".repeat(1 << 20);
    let names = [
        "%s%s%s%n%n",
        "%",
        "100%",
        "ünïcødé name {with braces}",
        long_name.as_str(),
        "",
    ];
    let locations: [Option<&str>; 6] = [
        None,
        Some(""),
        Some("not a uri"),
        Some("http://example.invalid/resources"),
        Some("file:///no/such/dir%20with%25/resources"),
        Some("file:///tmp/%ZZ/%"),
    ];
    for (k, name) in names.iter().enumerate() {
        for location in locations {
            let setup = Setup {
                instance_name: Some(name.to_string()),
                resource_location: location.map(str::to_string),
                logging_on: TRUE,
                ..Setup::default()
            };
            let label = format!("name #{k}, location {location:?}");
            let mut inst = match Instance::try_new(api(), &setup) {
                Ok(inst) => inst,
                // An empty name may be refused; nothing else may.
                Err(log) if name.is_empty() => {
                    assert!(log.iter().any(|r| r.status == ERROR), "{label}: {log:?}");
                    continue;
                }
                Err(log) => panic!("{label}: refused: {log:?}"),
            };
            inst.initialize(0.0);
            assert_eq!(inst.do_step(0.0, -1.0), ERROR);
            let log = inst.log.all();
            assert!(
                log.iter().all(|r| !has_format_directive(r.text())),
                "{label}: printf directive in {:?}",
                log.iter().find(|r| has_format_directive(r.text()))
            );
        }
    }
}
