//! Arguments as the call log (`logCalls`) and the error messages show them:
//! the way a C programmer reads them, never in Rust's debug forms.
//!
//! Reals are printed like `%g` with every significant digit (the shortest
//! text that reads back to the same double), booleans as `fmi2True` and
//! `fmi2False`, arrays in brackets and a NULL array as `NULL`.

use super::Arg;

/// `x` as C prints it with full precision: fixed notation from 1e-4 up to
/// 1e16, `1.5e-13`-style with a signed exponent of at least two digits
/// beyond; `NaN`, `inf` and `-inf` for the values that are no numbers.
pub fn real(x: f64) -> String {
    if x.is_nan() {
        return "NaN".to_owned();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.to_owned();
    }
    let magnitude = x.abs();
    if magnitude == 0.0 || (1e-4..1e16).contains(&magnitude) {
        return format!("{x}");
    }
    // Rust's shortest scientific form, `2.5e-13`, with C's exponent `e-13`.
    let text = format!("{x:e}");
    let (mantissa, exponent) = text
        .split_once('e')
        .expect("the exponential form has an exponent");
    let (sign, digits) = match exponent.strip_prefix('-') {
        Some(digits) => ('-', digits),
        None => ('+', exponent),
    };
    format!("{mantissa}e{sign}{digits:0>2}")
}

/// `fmi2True` or `fmi2False`.
pub fn boolean(value: bool) -> &'static str {
    if value {
        "fmi2True"
    } else {
        "fmi2False"
    }
}

/// An array argument: `[a, b]`, or `NULL` when the importer passed none.
pub fn array<T>(values: Arg<&[T]>, item: impl Fn(&T) -> String) -> String {
    match values {
        Ok(values) => {
            let items: Vec<String> = values.iter().map(item).collect();
            format!("[{}]", items.join(", "))
        }
        Err(bad) if bad.is_null() => "NULL".to_owned(),
        Err(bad) => format!("<{bad}>"),
    }
}

/// An array of reals, as [`array`].
pub fn reals(values: Arg<&[f64]>) -> String {
    array(values, |&x| real(x))
}

/// An array of integers or value references, as [`array`].
pub fn integers<T: ToString>(values: Arg<&[T]>) -> String {
    array(values, T::to_string)
}

#[cfg(test)]
mod tests {
    use super::super::BadArgument;
    use super::*;

    #[test]
    fn reals_read_as_in_c() {
        let cases = [
            (0.0, "0"),
            (-0.0, "-0"),
            (1.0, "1"),
            (0.1, "0.1"),
            (299.9999999999997, "299.9999999999997"),
            (2.8421709430404007e-13, "2.8421709430404007e-13"),
            (1e-5, "1e-05"),
            (1e-4, "0.0001"),
            (-2000.25, "-2000.25"),
            (1e16, "1e+16"),
            (1.7e308, "1.7e+308"),
            (5e-324, "5e-324"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ];
        for (x, text) in cases {
            assert_eq!(real(x), text, "{x:e}");
            if x.is_finite() {
                assert_eq!(real(x).parse::<f64>().unwrap().to_bits(), x.to_bits());
            }
        }
    }

    #[test]
    fn arrays_and_booleans() {
        assert_eq!(reals(Ok(&[f64::NAN, 2.5])), "[NaN, 2.5]");
        assert_eq!(integers(Ok(&[0u32, 7])), "[0, 7]");
        assert_eq!(integers::<i32>(Ok(&[])), "[]");
        assert_eq!(reals(Err(BadArgument::null("value"))), "NULL");
        let too_long = BadArgument {
            argument: "value",
            problem: "has a length no array can have",
        };
        assert_eq!(
            reals(Err(too_long)),
            "<argument value has a length no array can have>"
        );
        assert_eq!(boolean(true), "fmi2True");
        assert_eq!(boolean(false), "fmi2False");
    }
}

/// The call log of the instance's FMI functions: C forms, no Rust ones.
#[cfg(test)]
mod instance_tests {
    use super::super::test_support::*;
    use super::super::*;

    #[test]
    fn call_log_shows_arguments_as_c_values() {
        let (mut inst, lines) = instance();
        let calls = [Some("logCalls".to_owned()), None];
        assert_eq!(inst.set_debug_logging(true, Ok(&calls[..1])), Status::Ok);
        assert_eq!(inst.setup_experiment(0.5, None), Status::Ok);
        assert_eq!(inst.set_debug_logging(true, Ok(&calls)), Status::Error);
        let messages = lines.messages();
        assert_eq!(
            messages[0],
            "fmi2SetupExperiment(startTime = 0.5, stopTimeDefined = fmi2False)"
        );
        assert_eq!(
            messages[1],
            "fmi2SetDebugLogging(loggingOn = fmi2True, categories = [\"logCalls\", NULL])"
        );
        let (mut inst, lines) = instance();
        assert_eq!(inst.set_debug_logging(true, Ok(&calls[..1])), Status::Ok);
        assert_eq!(inst.setup_experiment(0.0, Some(10.0)), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        let speed = crate::variables::value_reference("vehicle.speed").unwrap();
        assert_eq!(inst.set_real(Ok(&[speed]), Ok(&[f64::NAN])), Status::Error);
        let null = Err(BadArgument::null("value"));
        assert_eq!(inst.set_real(Ok(&[speed]), null), Status::Error);
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(
            inst.set_integer(Ok(&[speed, 7]), Ok(&[3, -1])),
            Status::Error
        );
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.setup_experiment(0.0, Some(10.0)), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        assert_eq!(inst.do_step(0.0, 2.8421709430404007e-13, false), Status::Ok);
        let calls: Vec<String> = lines
            .take()
            .into_iter()
            .filter(|(_, category, _)| category == "logCalls")
            .map(|(_, _, message)| message)
            .collect();
        assert_eq!(
            calls,
            [
                "fmi2SetupExperiment(startTime = 0, stopTimeDefined = fmi2True, stopTime = 10)",
                "fmi2EnterInitializationMode()",
                "fmi2ExitInitializationMode()",
                &format!("fmi2SetReal(vr = [{speed}], value = [NaN])"),
                &format!("fmi2SetReal(vr = [{speed}], value = NULL)"),
                "fmi2Reset()",
                &format!("fmi2SetInteger(vr = [{speed}, 7], value = [3, -1])"),
                "fmi2Reset()",
                "fmi2SetupExperiment(startTime = 0, stopTimeDefined = fmi2True, stopTime = 10)",
                "fmi2EnterInitializationMode()",
                "fmi2ExitInitializationMode()",
                "fmi2DoStep(currentCommunicationPoint = 0, communicationStepSize = 2.8421709430404007e-13, \
                 noSetFMUStatePriorToCurrentPoint = fmi2False)",
            ]
        );
    }

    /// Every FMI function of the instance with logging of every category
    /// on, good arguments and bad: no line shows a Rust form (`Ok(..)`,
    /// `Some(..)`, a debug-printed struct), and the call lines show
    /// booleans as `fmi2True`/`fmi2False`.
    #[test]
    fn no_log_line_shows_a_rust_form() {
        let lines = Lines::default();
        let mut logged = request(description::guid());
        logged.logging_on = true;
        let mut inst = Instance::instantiate(&logged, lines.sink()).unwrap();
        let vrs: Vec<u32> = (0..crate::variables::VARIABLES.len() as u32).collect();
        let mut reals = vec![0.0; vrs.len()];
        let mut integers = vec![0; vrs.len()];
        let mut booleans = vec![false; vrs.len()];
        let null = BadArgument::null("value");
        inst.set_debug_logging(true, Ok(&[]));
        inst.set_debug_logging(false, Err(null));
        inst.set_debug_logging(true, Ok(&[None]));
        inst.reset();
        inst.setup_experiment(f64::NAN, Some(f64::INFINITY));
        inst.reset();
        inst.setup_experiment(1e-300, Some(1e300));
        inst.reset();
        inst.setup_experiment(1e-300, Some(1e3));
        inst.set_real(Ok(&vrs[..2]), Ok(&[f64::NAN, -0.0]));
        inst.set_real(Ok(&vrs[..2]), Ok(&[1.0, 1e-320]));
        inst.set_integer(Ok(&vrs[..1]), Err(null));
        inst.enter_initialization_mode();
        inst.exit_initialization_mode();
        inst.get_real(Ok(&vrs), Ok(&mut reals));
        inst.get_integer(Ok(&vrs), Ok(&mut integers));
        inst.get_boolean(Ok(&vrs), Ok(&mut booleans));
        inst.get_string(Ok(&vrs), Err(null));
        inst.set_boolean(Err(null), Ok(()));
        inst.set_string(Ok(&vrs), Ok(()));
        let mut state = None;
        inst.get_fmu_state(Ok(&mut state));
        let mut size = 0;
        inst.serialized_fmu_state_size(state, Ok(&mut size));
        inst.serialize_fmu_state(state, Ok(&mut [0; 4]));
        inst.de_serialize_fmu_state(Ok(b"PHHSSTAT"), Ok(&mut None));
        inst.set_fmu_state(StateHandle::from_raw(77));
        inst.free_fmu_state(Err(null));
        inst.reset();
        inst.setup_experiment(0.0, Some(1.0));
        inst.enter_initialization_mode();
        inst.exit_initialization_mode();
        inst.set_fmu_state(state);
        inst.do_step(0.0, 0.5, true);
        inst.do_step(0.5, 1e-9, false);
        inst.do_step(0.5, 0.0, false);
        inst.reset();
        inst.setup_experiment(0.0, Some(1.0));
        inst.enter_initialization_mode();
        inst.exit_initialization_mode();
        inst.do_step(0.0, 2.0, true);
        let mut time = 0.0;
        let mut flag = false;
        let mut status = Status::Ok;
        let mut text = EMPTY_C_STRING;
        inst.get_status(StatusKind::DoStepStatus, Ok(&mut status));
        inst.get_real_status(StatusKind::LastSuccessfulTime, Ok(&mut time));
        inst.get_integer_status(StatusKind::Other(42), Ok(&mut 0));
        inst.get_boolean_status(StatusKind::Terminated, Ok(&mut flag));
        inst.get_string_status(StatusKind::PendingStatus, Ok(&mut text));
        inst.cancel_step();
        inst.set_real_input_derivatives(Ok(&vrs[..1]), Ok(&[1]), Ok(&[0.0]));
        inst.get_real_output_derivatives(Ok(&vrs[..1]), Ok(&[1]), Ok(&mut [0.0]));
        inst.get_directional_derivative(Ok(&vrs[..1]), Ok(&vrs[..1]), Ok(&[1.0]), Err(null));
        inst.reset();
        inst.terminate();
        inst.free_instance();
        let logged = lines.take();
        assert!(logged.len() > 60, "{}", logged.len());
        for (_, category, message) in &logged {
            for rust in ["Ok(", "Err(", "Some(", "None", "BadArgument", "{ "] {
                assert!(!message.contains(rust), "{rust} in {message}");
            }
            if category == "logCalls" {
                let words = message.split(|c: char| !c.is_alphanumeric());
                assert!(
                    words.clone().all(|w| w != "true" && w != "false"),
                    "{message}"
                );
            }
        }
        let calls = logged.iter().filter(|(_, c, _)| c == "logCalls").count();
        assert!(calls >= 50, "{calls} call lines");
    }
}
