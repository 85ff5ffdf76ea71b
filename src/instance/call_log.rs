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
