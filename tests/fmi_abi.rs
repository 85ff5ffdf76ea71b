//! The FMU through its C ABI: the built cdylib loaded with libloading and
//! driven as an importer drives it.

#[macro_use]
mod common;
/// The raw ABI of the robustness tests, for its list of the 34 functions.
#[path = "robust/support/abi.rs"]
#[allow(dead_code)]
mod raw_abi;

use std::ffi::CStr;
use std::ptr;

use common::*;
use fmi_sys::fmi2 as sys;
use phhs::variables::BaseType;
use raw_abi::FUNCTION_NAMES;

fn errors(lines: &[Line]) -> Vec<String> {
    lines
        .iter()
        .filter(|l| l.status == ERROR)
        .map(|l| l.text())
        .collect()
}

#[test]
fn full_lifecycle() {
    let api = api();
    let (platform, version) = (
        call!(api.fmi2GetTypesPlatform()),
        call!(api.fmi2GetVersion()),
    );
    // SAFETY: static NUL-terminated strings.
    let (platform, version) = unsafe { (CStr::from_ptr(platform), CStr::from_ptr(version)) };
    assert_eq!(platform, c"default");
    assert_eq!(version, c"2.0");

    let slave = Slave::new("lifecycle");
    assert_eq!(slave.setup_experiment(0.0, Some(10.0)), OK);
    assert_eq!(slave.enter_initialization_mode(), OK);
    assert_eq!(
        slave.set_real(&[vr("control.fixedDisplacement")], &[0.02e-3]),
        OK
    );
    assert_eq!(slave.real("control.fixedDisplacement"), 0.02e-3);
    assert_eq!(slave.exit_initialization_mode(), OK);
    brake(&slave);
    run(&slave, 500, 1e-3);
    assert_eq!(slave.get_integer(&[vr("phhs.mode")]), [1]);
    assert_eq!(slave.get_boolean(&[vr("clutch.engaged")]), [1]);
    assert!(slave.real("pump.flow") > 0.0);
    let all_reals = vrs_of(BaseType::Real);
    assert!(slave.get_real(&all_reals).iter().all(|v| v.is_finite()));
    assert_eq!(slave.terminate(), OK);
    assert_eq!(slave.terminated(), (OK, true));
    assert_eq!(slave.reset(), OK);
    slave.initialize(0.0, None);
    assert_eq!(slave.real("energy.braking"), 0.0);
    assert!(errors(&slave.take_lines()).is_empty());
}

#[test]
fn braking_event_of_the_design_card() {
    let slave = Slave::initialized("brake");
    brake(&slave);
    run(&slave, 1000, 1e-3);
    assert_eq!(slave.last_successful_time(), 1.0);
    let pressure = slave.real("accumulator.pressure");
    let recovered = slave.real("energy.recovered");
    let braking = slave.real("energy.braking");
    assert!(pressure > 5.6e6, "{pressure}");
    assert!(
        recovered > 0.0 && recovered <= braking,
        "{recovered} {braking}"
    );
    // 10 m/s at 2000 N.m on a 0.36 m tyre for 1 s.
    assert!((braking - 2000.0 * 10.0 / 0.36).abs() < 1e-6 * braking);
}

#[test]
fn guid_mismatch_gives_null_and_a_message() {
    let lines = Slave::try_new(&Request {
        guid: "{00000000-0000-0000-0000-000000000000}",
        ..Request::default()
    })
    .err()
    .expect("instantiation must fail");
    let errors = errors(&lines);
    assert_eq!(errors.len(), 1);
    assert!(errors[0].starts_with("fmi2Instantiate: fmuGUID {00000000"));
    assert!(errors[0].contains(phhs::description::guid()));
    assert_eq!(lines[0].instance, "slave");
}

#[test]
fn model_exchange_is_refused() {
    let lines = Slave::try_new(&Request {
        fmu_type: sys::fmi2Type_fmi2ModelExchange,
        ..Request::default()
    })
    .err()
    .expect("instantiation must fail");
    assert!(errors(&lines)[0].contains("Co-Simulation only"));
}

#[test]
fn illegal_call_sequence() {
    let slave = Slave::new("sequence");
    assert_eq!(slave.do_step(0.0, 1e-3), ERROR);
    let lines = slave.take_lines();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0].message, "fmi2DoStep: Illegal call sequence.");
    assert_eq!(lines[0].category, "logError");
    assert_eq!(lines[0].instance, "sequence");
}

#[test]
fn an_error_terminates_the_instance() {
    let slave = Slave::initialized("error");
    brake(&slave);
    run(&slave, 10, 1e-3);
    let before = slave.fingerprint();
    assert_eq!(slave.do_step(5.0, 1e-3), ERROR);
    // Terminated: no more steps, the master is told, values stay readable.
    assert_eq!(slave.terminated(), (OK, true));
    assert_eq!(slave.do_step(0.01, 1e-3), ERROR);
    assert_eq!(slave.set_real(&[vr("vehicle.speed")], &[1.0]), ERROR);
    assert_eq!(slave.fingerprint(), before);
    let errors = errors(&slave.take_lines());
    assert!(
        errors[0].contains("does not match the FMU time"),
        "{errors:?}"
    );
    assert_eq!(errors[1], "fmi2DoStep: Illegal call sequence.");
    // Reset starts over.
    assert_eq!(slave.reset(), OK);
    slave.initialize(0.0, None);
    assert_eq!(slave.terminated(), (OK, false));
}

#[test]
fn nan_input_is_refused_and_changes_nothing() {
    let slave = Slave::initialized("nan");
    brake(&slave);
    let vrs = [vr("vehicle.speed"), vr("vehicle.torqueDemand")];
    assert_eq!(slave.set_real(&vrs, &[20.0, f64::NAN]), ERROR);
    assert_eq!(slave.get_real(&vrs), [10.0, -2000.0]);
    let errors = errors(&slave.take_lines());
    assert!(
        errors[0].contains("value reference 1 (vehicle.torqueDemand)") && errors[0].contains("NaN"),
        "{errors:?}"
    );
}

#[test]
fn unknown_value_reference_is_named() {
    let slave = Slave::initialized("unknown");
    let (status, _) = slave.try_get_real(&[vr("vehicle.speed"), 4242]);
    assert_eq!(status, ERROR);
    assert!(errors(&slave.take_lines())[0].contains("value reference 4242 does not exist"));
    let slave = Slave::initialized("wrong type");
    let (status, _) = slave.try_get_real(&[vr("clutch.engaged")]);
    assert_eq!(status, ERROR);
    assert!(errors(&slave.take_lines())[0].contains("(clutch.engaged) is a Boolean variable"));
}

#[test]
fn negative_speed_is_refused() {
    let slave = Slave::initialized("reverse");
    assert_eq!(slave.set_real(&[vr("vehicle.speed")], &[-3.0]), ERROR);
    let errors = errors(&slave.take_lines());
    assert!(
        errors[0].contains("vehicle.speed") && errors[0].contains("must be >= 0"),
        "{errors:?}"
    );
    assert_eq!(slave.real("vehicle.speed"), 0.0);
}

#[test]
fn inconsistent_parameters_are_refused_at_exit_initialization() {
    let slave = Slave::new("params");
    assert_eq!(slave.setup_experiment(0.0, None), OK);
    assert_eq!(slave.enter_initialization_mode(), OK);
    // Below the 5 MPa precharge: each value alone is a number, together invalid.
    assert_eq!(
        slave.set_real(&[vr("accumulator.minPressure")], &[4.0e6]),
        OK
    );
    assert_eq!(slave.exit_initialization_mode(), ERROR);
    let errors = errors(&slave.take_lines());
    assert!(
        errors[0].contains("accumulator.minPressure")
            && errors[0].contains("accumulator.prechargePressure"),
        "{errors:?}"
    );
}

#[test]
fn enumeration_parameter_through_integer() {
    let slave = Slave::new("enum");
    assert_eq!(slave.set_integer(&[vr("control.mode")], &[9]), ERROR);
    assert!(errors(&slave.take_lines())[0].contains("not an item of ControlMode"));
    let slave = Slave::new("enum");
    assert_eq!(slave.set_integer(&[vr("control.mode")], &[4]), OK);
    slave.initialize(0.0, None);
    assert_eq!(slave.get_integer(&[vr("control.mode")]), [4]);
}

#[test]
fn fmu_state_round_trip_continues_bit_identically() {
    let slave = Slave::initialized("state");
    brake(&slave);
    run(&slave, 300, 1e-3);
    let state = slave.get_state();
    run(&slave, 400, 1e-3);
    let expected = slave.fingerprint();
    assert_eq!(slave.set_state(state), OK);
    assert_eq!(slave.last_successful_time(), 0.3);
    run(&slave, 400, 1e-3);
    assert_eq!(slave.fingerprint(), expected);
    slave.free_state(state);
}

#[test]
fn serialized_state_continues_in_a_fresh_instance() {
    let original = Slave::initialized("original");
    brake(&original);
    run(&original, 250, 1e-3);
    let state = original.get_state();
    let blob = original.serialize(state);
    original.free_state(state);
    run(&original, 500, 1e-3);
    let expected = original.fingerprint();

    let fresh = Slave::new("fresh");
    let (status, restored) = fresh.deserialize(&blob);
    assert_eq!(status, OK, "{:?}", fresh.peek_lines());
    assert_eq!(fresh.set_state(restored), OK);
    run(&fresh, 500, 1e-3);
    assert_eq!(fresh.fingerprint(), expected);
    fresh.free_state(restored);
}

#[test]
fn truncated_and_corrupt_blobs_are_refused() {
    let slave = Slave::initialized("blob");
    let state = slave.get_state();
    let blob = slave.serialize(state);
    let probe = Slave::new("probe");
    let refuse = |bytes: &[u8], what: &str| {
        let probe_slave = Slave::new("probe");
        let (status, restored) = probe_slave.deserialize(bytes);
        assert_eq!(status, ERROR, "{what}");
        assert!(restored.is_null(), "{what}");
        let errors = errors(&probe_slave.take_lines());
        assert!(
            errors[0].starts_with("fmi2DeSerializeFMUstate: "),
            "{errors:?}"
        );
        errors[0].clone()
    };
    for len in 0..blob.len() {
        refuse(&blob[..len], "truncated");
    }
    assert!(refuse(&blob[..30], "truncated").contains("truncated"));
    let mut magic = blob.clone();
    magic[3] = b'X';
    assert!(refuse(&magic, "magic").contains("magic"));
    let mut version = blob.clone();
    version[8] = 99;
    assert!(refuse(&version, "version").contains("version 99"));
    let mut guid = blob.clone();
    guid[20] ^= 0x20;
    assert!(refuse(&guid, "guid").contains("GUID"));
    let mut lifecycle = blob.clone();
    let payload = phhs::instance::snapshot::payload_offset(phhs::description::guid().len());
    lifecycle[payload] = 200;
    assert!(refuse(&lifecycle, "lifecycle").contains("lifecycle"));
    // The intact blob still works.
    let (status, restored) = probe.deserialize(&blob);
    assert_eq!(status, OK);
    assert_eq!(probe.set_state(restored), OK);
}

#[test]
fn reset_equals_fresh() {
    let drive = |slave: &Slave| {
        brake(slave);
        run(slave, 200, 1e-3);
        slave.fingerprint()
    };
    let used = Slave::initialized("used");
    assert_eq!(
        used.set_real(
            &[vr("vehicle.speed"), vr("vehicle.torqueDemand")],
            &[15.0, 900.0]
        ),
        OK
    );
    run(&used, 123, 1e-3);
    assert_eq!(used.reset(), OK);
    used.initialize(0.0, None);
    let fresh = Slave::initialized("fresh");
    assert_eq!(drive(&used), drive(&fresh));
}

#[test]
fn two_instances_interleaved_equal_one_alone() {
    let a = Slave::initialized("a");
    let b = Slave::initialized("b");
    let alone = Slave::initialized("alone");
    let inputs = [vr("vehicle.speed"), vr("vehicle.torqueDemand")];
    assert_eq!(b.set_real(&inputs, &[20.0, 1500.0]), OK);
    for k in 0..400u32 {
        let torque = if k < 200 { -2500.0 } else { 800.0 };
        let t = f64::from(k) * 1e-3;
        for slave in [&a, &alone] {
            assert_eq!(slave.set_real(&inputs, &[12.0, torque]), OK);
        }
        assert_eq!(a.do_step(t, 1e-3), OK);
        assert_eq!(b.do_step(t, 1e-3), OK);
        assert_eq!(alone.do_step(t, 1e-3), OK);
    }
    assert_eq!(a.fingerprint(), alone.fingerprint());
    assert_ne!(a.fingerprint(), b.fingerprint());
}

#[test]
fn status_queries() {
    let slave = Slave::initialized("status");
    assert_eq!(slave.last_successful_time(), 0.0);
    run(&slave, 3, 0.125);
    assert_eq!(slave.last_successful_time(), 0.375);
    assert_eq!(slave.terminated(), (OK, false));
    let api = slave.api;
    let mut text: sys::fmi2String = ptr::null();
    assert_eq!(
        call!(api.fmi2GetStringStatus(slave.c, sys::fmi2StatusKind_fmi2PendingStatus, &mut text)),
        DISCARD
    );
    // SAFETY: the FMU wrote a static string.
    assert_eq!(unsafe { CStr::from_ptr(text) }, c"");
    let mut status = 99;
    assert_eq!(
        call!(api.fmi2GetStatus(slave.c, sys::fmi2StatusKind_fmi2DoStepStatus, &mut status)),
        DISCARD
    );
    assert_eq!(call!(api.fmi2CancelStep(slave.c)), ERROR);
    assert_eq!(slave.terminated(), (OK, true));
}

#[test]
fn hundred_thousand_millisecond_steps_end_at_exactly_100_s() {
    let slave = Slave::initialized("long");
    run(&slave, 100_000, 1e-3);
    assert_eq!(slave.last_successful_time(), 100.0);
    assert_eq!(slave.do_step(100.0, 1e-3), OK);
}

#[test]
fn stop_time_is_enforced() {
    let slave = Slave::new("stop");
    slave.initialize(0.0, Some(0.01));
    run(&slave, 10, 1e-3);
    assert_eq!(slave.do_step(0.01, 1e-3), ERROR);
    assert!(errors(&slave.take_lines())[0].contains("stop time 0.01 s"));
}

#[test]
fn log_messages_contain_no_printf_directive() {
    let slave = Slave::try_new(&Request {
        name: "percent",
        resource_location: Some("file:///tmp/100%25%20sure/resources"),
        logging_on: true,
        ..Request::default()
    })
    .unwrap();
    assert_eq!(slave.set_real(&[vr("vehicle.speed")], &[f64::NAN]), ERROR);
    assert_eq!(slave.reset(), OK);
    assert_eq!(slave.set_debug_logging(true, &["logNo%sCategory"]), ERROR);
    assert_eq!(slave.reset(), OK);
    slave.initialize(0.0, None);
    brake(&slave);
    run(&slave, 5, 1e-3);
    let _ = slave.try_get_real(&[77_777]);
    let lines = slave.take_lines();
    assert!(lines.len() > 10);
    let mut doubled = 0;
    for line in &lines {
        let unescaped = line.message.replace("%%", "");
        assert!(
            !unescaped.contains('%'),
            "unescaped % in {:?}",
            line.message
        );
        doubled += line.message.matches("%%").count();
    }
    // The resource location and the category name carry a `%` through.
    assert!(doubled >= 2, "{lines:?}");
    assert!(lines.iter().any(|l| l.text().contains("logNo%sCategory")));
}

#[test]
fn every_resource_location_form_is_accepted() {
    for location in [
        "file:///tmp/fmu/resources",
        "file:///tmp/fmu/resources/",
        "file://localhost/tmp/fmu/resources",
        "file:/tmp/fmu/resources",
        "file:///tmp/my%20fmu/100%25/%7Bx%7D/caf%C3%A9/resources/",
        "file:///tmp/my fmu/{x}/café/resources",
        "/tmp/fmu/resources",
    ] {
        let slave = Slave::try_new(&Request {
            resource_location: Some(location),
            logging_on: true,
            ..Request::default()
        })
        .unwrap_or_else(|lines| panic!("{location}: {lines:?}"));
        let warnings: Vec<Line> = slave
            .take_lines()
            .into_iter()
            .filter(|l| l.status != OK)
            .collect();
        assert!(warnings.is_empty(), "{location}: {warnings:?}");
    }
    // No resource location at all is fine too.
    assert!(Slave::try_new(&Request {
        resource_location: None,
        ..Request::default()
    })
    .is_ok());
}

#[test]
fn strings_are_refused_and_empty_calls_succeed() {
    let slave = Slave::initialized("strings");
    let api = slave.api;
    let vr0 = vr("vehicle.speed");
    let mut text: sys::fmi2String = ptr::null();
    assert_eq!(call!(api.fmi2GetString(slave.c, &vr0, 1, &mut text)), ERROR);
    let slave = Slave::initialized("empty");
    let api = slave.api;
    assert_eq!(
        call!(api.fmi2GetReal(slave.c, ptr::null(), 0, ptr::null_mut())),
        OK
    );
    assert_eq!(
        call!(api.fmi2SetString(slave.c, ptr::null(), 0, ptr::null())),
        OK
    );
    assert_eq!(
        call!(api.fmi2GetReal(slave.c, &vr0, 1, ptr::null_mut())),
        ERROR
    );
    assert!(errors(&slave.take_lines())[0].contains("argument value is NULL"));
    assert_eq!(call!(api.fmi2DoStep(ptr::null_mut(), 0.0, 1e-3, 1)), ERROR);
}

/// Built with the `panic-hook` feature (`cargo test --features panic-hook`),
/// the model panics on a marker input: the importer gets `fmi2Fatal` and a
/// `logStatusFatal` line instead of an aborted process, and can still free
/// the instance.
#[cfg(feature = "panic-hook")]
#[test]
fn a_panic_inside_the_fmu_is_fatal_not_an_abort() {
    let slave = Slave::initialized("panic");
    let trigger = phhs::instance::PANIC_TRIGGER_TORQUE_NM;
    assert_eq!(
        slave.set_real(&[vr("vehicle.torqueDemand")], &[trigger]),
        OK
    );
    assert_eq!(slave.do_step(0.0, 1e-3), FATAL);
    let lines = slave.take_lines();
    assert_eq!(lines.len(), 1, "{lines:?}");
    assert_eq!(lines[0].status, FATAL);
    assert_eq!(lines[0].category, "logStatusFatal");
    assert!(
        lines[0].text().starts_with("fmi2DoStep: internal error"),
        "{lines:?}"
    );
    // Only fmi2FreeInstance (when `slave` drops) is left.
    assert_eq!(slave.do_step(0.0, 1e-3), ERROR);
    assert_eq!(slave.reset(), ERROR);
    assert_eq!(
        slave.take_lines()[0].message,
        "fmi2DoStep: Illegal call sequence."
    );
}

/// The names of the defined symbols in the dynamic symbol table of a
/// little-endian ELF64 file.
fn elf64_dynamic_symbols(elf: &[u8]) -> Vec<String> {
    let u16_at = |o: usize| u16::from_le_bytes(elf[o..o + 2].try_into().unwrap());
    let u32_at = |o: usize| u32::from_le_bytes(elf[o..o + 4].try_into().unwrap());
    let u64_at = |o: usize| u64::from_le_bytes(elf[o..o + 8].try_into().unwrap()) as usize;
    assert_eq!(&elf[..4], b"\x7fELF");
    assert_eq!((elf[4], elf[5]), (2, 1), "ELF64 little-endian expected");
    let section_headers = u64_at(0x28);
    let section_header_size = usize::from(u16_at(0x3a));
    let section_count = usize::from(u16_at(0x3c));
    let section = |i: usize| section_headers + i * section_header_size;
    const SHT_DYNSYM: u32 = 11;
    let dynsym = (0..section_count)
        .map(section)
        .find(|&s| u32_at(s + 4) == SHT_DYNSYM)
        .expect("a .dynsym section");
    let strings = u64_at(section(u32_at(dynsym + 0x28) as usize) + 0x18);
    let (offset, size, entry_size) = (
        u64_at(dynsym + 0x18),
        u64_at(dynsym + 0x20),
        u64_at(dynsym + 0x38),
    );
    (1..size / entry_size)
        .map(|i| offset + i * entry_size)
        .filter(|&sym| u16_at(sym + 6) != 0) // st_shndx: 0 = undefined
        .map(|sym| {
            let name_start = strings + u32_at(sym) as usize;
            let name_len = elf[name_start..].iter().position(|&b| b == 0).unwrap();
            String::from_utf8(elf[name_start..name_start + name_len].to_vec()).unwrap()
        })
        .collect()
}

#[cfg(target_os = "linux")]
#[test]
fn exports_exactly_the_34_fmi_functions() {
    let elf = std::fs::read(library_path()).unwrap();
    let mut exported = elf64_dynamic_symbols(&elf);
    exported.sort();
    let mut expected: Vec<String> = FUNCTION_NAMES.iter().map(|n| n.to_string()).collect();
    expected.sort();
    assert_eq!(exported, expected);
    let mut table: Vec<&str> = phhs::instance::Function::ALL
        .iter()
        .map(|f| f.name())
        .collect();
    table.sort_unstable();
    assert_eq!(table, expected);
}
