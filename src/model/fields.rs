//! The machinery behind [`Params`](super::Params) and
//! [`Inputs`](super::Inputs): plain-data structs declared one field at a
//! time, each field with its default and its [`Spec`] (the values the model
//! accepts, and for a parameter whether the baked DP tables depend on it),
//! and the errors of a value outside them, in the model's own names.
//!
//! The FMU's variable table refers to these fields by their field enums
//! ([`ParamField`](super::ParamField), [`InputField`](super::InputField)):
//! it declares no range of its own, it shows the model's, and it gives the
//! model's errors the FMU's names through [`Names`].

use std::fmt;

/// One end of a [`Range`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    pub value: f64,
    /// Whether the limit itself is allowed.
    pub inclusive: bool,
}

/// The values a number may take: finite, and within its limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub min: Option<Limit>,
    pub max: Option<Limit>,
    /// Why the range is what it is, where that is not obvious; shown in errors.
    pub reason: Option<&'static str>,
}

impl Range {
    /// Any finite value.
    pub const FINITE: Range = Range {
        min: None,
        max: None,
        reason: None,
    };

    /// `value` and above.
    pub const fn at_least(value: f64) -> Range {
        Range {
            min: Some(Limit {
                value,
                inclusive: true,
            }),
            ..Range::FINITE
        }
    }

    /// Above `value`.
    pub const fn above(value: f64) -> Range {
        Range {
            min: Some(Limit {
                value,
                inclusive: false,
            }),
            ..Range::FINITE
        }
    }

    /// `self`, up to and including `value`.
    pub const fn up_to(self, value: f64) -> Range {
        Range {
            max: Some(Limit {
                value,
                inclusive: true,
            }),
            ..self
        }
    }

    pub const fn because(self, reason: &'static str) -> Range {
        Range {
            reason: Some(reason),
            ..self
        }
    }

    #[inline]
    pub fn contains(&self, value: f64) -> bool {
        let above_min = match self.min {
            None => true,
            Some(Limit {
                value: m,
                inclusive,
            }) => value > m || (inclusive && value == m),
        };
        let below_max = match self.max {
            None => true,
            Some(Limit {
                value: m,
                inclusive,
            }) => value < m || (inclusive && value == m),
        };
        value.is_finite() && above_min && below_max
    }

    /// The lower limit when it is inclusive: the only kind `min` in
    /// `modelDescription.xml` can state.
    pub const fn inclusive_min(&self) -> Option<f64> {
        match self.min {
            Some(Limit {
                value,
                inclusive: true,
            }) => Some(value),
            _ => None,
        }
    }

    /// As [`Range::inclusive_min`], for the upper limit.
    pub const fn inclusive_max(&self) -> Option<f64> {
        match self.max {
            Some(Limit {
                value,
                inclusive: true,
            }) => Some(value),
            _ => None,
        }
    }
}

impl fmt::Display for Range {
    /// `> 0`, `>= 1`, `in (0, 1]` or `finite`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.min, self.max) {
            (None, None) => write!(f, "finite"),
            (Some(min), None) => write!(
                f,
                "{} {}",
                if min.inclusive { ">=" } else { ">" },
                min.value
            ),
            (None, Some(max)) => write!(
                f,
                "{} {}",
                if max.inclusive { "<=" } else { "<" },
                max.value
            ),
            (Some(min), Some(max)) => write!(
                f,
                "in {}{}, {}{}",
                if min.inclusive { '[' } else { '(' },
                min.value,
                max.value,
                if max.inclusive { ']' } else { ')' }
            ),
        }
    }
}

/// What the model knows of one field besides its type and default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spec {
    /// The values a numeric field accepts; `None` for a field that is not a
    /// number (an enumeration, whose type admits its items only).
    pub range: Option<Range>,
    /// Whether the baked DP tables were computed with the field's value, so
    /// that another value makes them less than optimal (parameters only).
    pub in_dp_tables: bool,
}

impl Spec {
    /// A choice among the items of an enumeration.
    pub const CHOICE: Spec = Spec {
        range: None,
        in_dp_tables: false,
    };
    /// Any finite number.
    pub const FINITE: Spec = Spec::number(Range::FINITE);

    pub const fn number(range: Range) -> Spec {
        Spec {
            range: Some(range),
            in_dp_tables: false,
        }
    }

    pub const fn at_least(value: f64) -> Spec {
        Spec::number(Range::at_least(value))
    }

    pub const fn above(value: f64) -> Spec {
        Spec::number(Range::above(value))
    }

    pub const fn positive() -> Spec {
        Spec::above(0.0)
    }

    pub const fn up_to(self, value: f64) -> Spec {
        match self.range {
            Some(range) => Spec {
                range: Some(range.up_to(value)),
                ..self
            },
            None => self,
        }
    }

    pub const fn because(self, reason: &'static str) -> Spec {
        match self.range {
            Some(range) => Spec {
                range: Some(range.because(reason)),
                ..self
            },
            None => self,
        }
    }

    /// The baked DP tables depend on the field.
    pub const fn in_dp_tables(self) -> Spec {
        Spec {
            in_dp_tables: true,
            ..self
        }
    }
}

/// A field's value as a number, for the check of its range.
pub trait AsNumber {
    /// `None` for a value that is not a number.
    fn as_number(&self) -> Option<f64>;
}

impl AsNumber for f64 {
    #[inline]
    fn as_number(&self) -> Option<f64> {
        Some(*self)
    }
}

impl AsNumber for i32 {
    #[inline]
    fn as_number(&self) -> Option<f64> {
        Some(f64::from(*self))
    }
}

/// How a message names the fields of `F` and the units of their values:
/// [`FieldNames`] for the model's own names, the variable table for the
/// FMU's.
pub trait Names<F> {
    fn name(&self, field: F) -> &'static str;
    /// The unit a value of `field` is shown in, if any.
    fn unit(&self, field: F) -> Option<&'static str>;

    /// `value` of `field` with its unit.
    fn quantity(&self, field: F, value: f64) -> String {
        match self.unit(field) {
            Some(unit) => format!("{value} {unit}"),
            None => format!("{value}"),
        }
    }
}

/// The model's own names: each field by its name in the struct, values
/// without units (the field names carry them).
pub struct FieldNames;

/// A value outside the range of its field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutOfRange<F> {
    pub field: F,
    pub value: f64,
    pub range: Range,
}

impl<F: Copy> OutOfRange<F> {
    /// What is wrong, with `names`' unit: `must be > 0, got -1 kg`.
    pub fn rule(&self, names: &impl Names<F>) -> String {
        if !self.value.is_finite() {
            return format!("must be finite, got {}", self.value);
        }
        let got = names.quantity(self.field, self.value);
        let range = &self.range;
        let verb = if range.min.is_some() && range.max.is_some() {
            "lie"
        } else {
            "be"
        };
        match range.reason {
            Some(reason) => format!("must {verb} {range} ({reason}), got {got}"),
            None => format!("must {verb} {range}, got {got}"),
        }
    }
}

/// Declares a struct of plain data one field at a time: its type, default
/// and [`Spec`]. Besides the struct and its `Default` this gives an enum of
/// its fields, named as the fields themselves so that the declarations of
/// the variable table can name them, with each field's name and spec, and
/// the struct's fields by that enum.
macro_rules! plain_data {
    (
        $(#[$meta:meta])*
        pub struct $name:ident, fields $fields:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident: $ty:ty = $default:expr, $spec:expr;
            )*
        }
    ) => {
        $(#[$meta])*
        pub struct $name {
            $($(#[doc = $doc])* pub $field: $ty,)*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $($field: $default,)* }
            }
        }

        #[doc = concat!("A field of [`", stringify!($name), "`], named as the field.")]
        #[allow(non_camel_case_types)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $fields {
            $($(#[doc = $doc])* $field,)*
        }

        impl $fields {
            /// Every field, in the order of the struct.
            pub const ALL: &'static [$fields] = &[$($fields::$field,)*];

            pub const fn name(self) -> &'static str {
                match self {
                    $($fields::$field => stringify!($field),)*
                }
            }

            pub const fn spec(self) -> $crate::model::fields::Spec {
                match self {
                    $($fields::$field => $spec,)*
                }
            }
        }

        impl $name {
            /// The value of `field` as a number; `None` for a field that is
            /// not a number.
            pub fn number(&self, field: $fields) -> Option<f64> {
                use $crate::model::fields::AsNumber;
                match field {
                    $($fields::$field => self.$field.as_number(),)*
                }
            }

            /// The first field whose value is outside its range.
            pub fn first_out_of_range(&self) -> Option<$crate::model::fields::OutOfRange<$fields>> {
                $fields::ALL.iter().find_map(|&field| {
                    let range = field.spec().range?;
                    let value = self.number(field)?;
                    (!range.contains(value)).then_some($crate::model::fields::OutOfRange {
                        field,
                        value,
                        range,
                    })
                })
            }
        }

        impl $crate::model::fields::Names<$fields> for $crate::model::fields::FieldNames {
            fn name(&self, field: $fields) -> &'static str {
                field.name()
            }

            fn unit(&self, _: $fields) -> Option<&'static str> {
                None
            }
        }
    };
}

pub(crate) use plain_data;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_hold_their_limits() {
        let fraction = Range::above(0.0).up_to(1.0);
        assert!(fraction.contains(1.0) && fraction.contains(1e-300));
        assert!(!fraction.contains(0.0) && !fraction.contains(1.0 + 1e-15));
        assert!(!Range::FINITE.contains(f64::NAN) && !Range::FINITE.contains(f64::INFINITY));
        assert!(Range::at_least(1.0).contains(1.0));
        assert_eq!(fraction.to_string(), "in (0, 1]");
        assert_eq!(Range::at_least(0.0).to_string(), ">= 0");
        assert_eq!(
            (fraction.inclusive_min(), fraction.inclusive_max()),
            (None, Some(1.0))
        );
    }

    #[test]
    fn an_out_of_range_value_says_which_rule_it_breaks() {
        struct Kilograms;
        impl Names<()> for Kilograms {
            fn name(&self, _: ()) -> &'static str {
                "mass"
            }
            fn unit(&self, _: ()) -> Option<&'static str> {
                Some("kg")
            }
        }
        let error = |value, range| OutOfRange {
            field: (),
            value,
            range,
        };
        let positive = Range::above(0.0);
        assert_eq!(
            error(-1.0, positive).rule(&Kilograms),
            "must be > 0, got -1 kg"
        );
        assert_eq!(
            error(f64::NAN, positive).rule(&Kilograms),
            "must be finite, got NaN"
        );
        let forwards = Range::at_least(0.0).because("the model drives forwards");
        assert_eq!(
            error(-3.0, forwards).rule(&Kilograms),
            "must be >= 0 (the model drives forwards), got -3 kg"
        );
        assert_eq!(
            error(1.5, positive.up_to(1.0)).rule(&Kilograms),
            "must lie in (0, 1], got 1.5 kg"
        );
    }
}
