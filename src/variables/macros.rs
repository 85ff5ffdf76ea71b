//! The entry macros of the variable table and [`variable_table!`], which
//! declares the table and derives from the same entries what the hot path
//! needs.
//!
//! A parameter or input entry names the model field it stands for; its range
//! is the model's (`ParamField::spec`, `InputField::spec`), shown as `min`
//! and `max` where FMI can state it (an inclusive limit).

use crate::model::fields::Spec;

/// The `min` a variable of a field with `spec` declares.
pub(super) const fn declared_min(spec: Spec) -> Option<f64> {
    match spec.range {
        Some(range) => range.inclusive_min(),
        None => None,
    }
}

/// The `max` a variable of a field with `spec` declares.
pub(super) const fn declared_max(spec: Spec) -> Option<f64> {
    match spec.range {
        Some(range) => range.inclusive_max(),
        None => None,
    }
}

/// One [`Variable`](super::Variable): what every entry macro below fills in.
macro_rules! variable {
    ($name:literal, $desc:literal, $unit:expr, $display:expr, $limits:expr,
        $feedthrough:expr, $access:expr) => {{
        let (min, max): (Option<f64>, Option<f64>) = $limits;
        Variable {
            name: $name,
            description: $desc,
            unit: $unit,
            display_unit: $display,
            min,
            max,
            feedthrough: $feedthrough,
            access: $access,
        }
    }};
}

/// The `(min, max)` a variable of a model field declares: the inclusive
/// limits of the field's range.
macro_rules! field_limits {
    ($fields:ident :: $field:ident) => {
        (
            declared_min($fields::$field.spec()),
            declared_max($fields::$field.spec()),
        )
    };
}

macro_rules! real_param {
    ($name:literal, $field:ident, $unit:expr, $display:expr, $desc:literal) => {
        variable!(
            $name,
            $desc,
            $unit,
            $display,
            field_limits!(ParamField::$field),
            false,
            Access::RealParameter(ParamField::$field, |p| p.$field, |p, v| p.$field = v)
        )
    };
}

macro_rules! enum_param {
    ($name:literal, $field:ident, $type:expr, $get:expr, $set:expr, $desc:literal) => {
        variable!(
            $name,
            $desc,
            None,
            None,
            (None, None),
            false,
            Access::EnumParameter(ParamField::$field, $type, $get, $set)
        )
    };
}

macro_rules! real_input {
    ($name:literal, $field:ident, $unit:expr, $display:expr, $desc:literal) => {
        variable!(
            $name,
            $desc,
            $unit,
            $display,
            field_limits!(InputField::$field),
            false,
            Access::RealInput(InputField::$field, |i| i.$field, |i, v| i.$field = v)
        )
    };
}

macro_rules! real_output {
    ($name:literal, $unit:expr, $display:expr, $feedthrough:expr, $get:expr, $desc:literal) => {
        variable!(
            $name,
            $desc,
            $unit,
            $display,
            (None, None),
            $feedthrough,
            Access::RealOutput($get)
        )
    };
}

/// A Real output that is a field of the model's [`State`](crate::model::State)
/// (`energy.braking_j` for a nested one), read and written by the
/// snapshot of an FMU state.
macro_rules! state_output {
    ($name:literal, $unit:expr, $display:expr, $($path:ident).+, $desc:literal) => {
        variable!($name, $desc, $unit, $display, (None, None), false,
            Access::StateOutput(|s| s.$($path).+, |s, x| s.$($path).+ = x))
    };
}

macro_rules! integer_output {
    ($name:literal, $min:expr, $max:expr, $feedthrough:expr, $get:expr, $desc:literal) => {
        variable!(
            $name,
            $desc,
            None,
            None,
            ($min, $max),
            $feedthrough,
            Access::IntegerOutput($get)
        )
    };
}

macro_rules! boolean_output {
    ($name:literal, $feedthrough:expr, $get:expr, $desc:literal) => {
        variable!(
            $name,
            $desc,
            None,
            None,
            (None, None),
            $feedthrough,
            Access::BooleanOutput($get)
        )
    };
}

/// Declares [`VARIABLES`](super::VARIABLES) from one list of entries, and
/// beside it what the hot path needs from the same entries:
/// [`write_outputs`](super::write_outputs), which evaluates every output
/// accessor of the list in one straight-line function (each accessor
/// inlined, each slot a constant index), the masks of the outputs by type,
/// and [`state_values`](super::state_values), the state outputs in one array.
macro_rules! variable_table {
    ($($kind:ident!($($args:tt)*),)*) => {
        /// Every variable of the FMU; the value reference is the index.
        pub static VARIABLES: &[Variable] = &[$($kind!($($args)*),)*];

        const KINDS: &[&str] = &[$(stringify!($kind)),*];

        /// The number of variables.
        pub const VARIABLE_COUNT: usize = KINDS.len();

        /// Bit `vr` is set when value reference `vr` is a Real output.
        pub const REAL_OUTPUTS: u64 = kind_mask(KINDS, "real_output") | kind_mask(KINDS, "state_output");
        /// Bit `vr` is set when value reference `vr` is an Integer output.
        pub const INTEGER_OUTPUTS: u64 = kind_mask(KINDS, "integer_output");
        /// Bit `vr` is set when value reference `vr` is a Boolean output.
        pub const BOOLEAN_OUTPUTS: u64 = kind_mask(KINDS, "boolean_output");

        /// The number of state outputs: the fields of the model's state.
        pub const STATE_OUTPUT_COUNT: usize = kind_mask(KINDS, "state_output").count_ones() as usize;

        /// Every output at `view`, each in the slot of its value reference
        /// (the slots of other variables are left as they are). Equal, value
        /// for value, to calling the accessor of each output in
        /// [`VARIABLES`]: the formulas are the same tokens.
        #[inline]
        pub fn write_outputs(view: &View, out: &mut OutputValues) {
            let mut vr = 0;
            $(
                output_slot!($kind, out, view, vr, $($args)*);
                vr += 1;
            )*
            debug_assert_eq!(vr, VARIABLE_COUNT);
        }

        /// The state outputs of `state`, in value reference order.
        #[inline]
        pub fn state_values(state: &State) -> [f64; STATE_OUTPUT_COUNT] {
            let mut values = [0.0; STATE_OUTPUT_COUNT];
            let mut slot = 0;
            $(
                state_slot!($kind, values, state, slot, $($args)*);
            )*
            debug_assert_eq!(slot, STATE_OUTPUT_COUNT);
            values
        }
    };
}

/// The statement of [`write_outputs`](super::write_outputs) for one entry of
/// the table.
macro_rules! output_slot {
    (real_output, $out:ident, $view:ident, $vr:ident,
        $name:literal, $unit:expr, $display:expr, $feedthrough:expr, $get:expr, $desc:literal) => {
        $out.reals[$vr] = evaluate::<f64>($get, $view);
    };
    (state_output, $out:ident, $view:ident, $vr:ident,
        $name:literal, $unit:expr, $display:expr, $($path:ident).+, $desc:literal) => {
        $out.reals[$vr] = $view.state.$($path).+;
    };
    (integer_output, $out:ident, $view:ident, $vr:ident,
        $name:literal, $min:expr, $max:expr, $feedthrough:expr, $get:expr, $desc:literal) => {
        $out.integers[$vr] = evaluate::<i32>($get, $view);
    };
    (boolean_output, $out:ident, $view:ident, $vr:ident,
        $name:literal, $feedthrough:expr, $get:expr, $desc:literal) => {
        $out.booleans[$vr] = evaluate::<bool>($get, $view);
    };
    ($other:ident, $($rest:tt)*) => {};
}

/// The statement of [`state_values`](super::state_values) for one entry.
macro_rules! state_slot {
    (state_output, $values:ident, $state:ident, $slot:ident,
        $name:literal, $unit:expr, $display:expr, $($path:ident).+, $desc:literal) => {
        $values[$slot] = $state.$($path).+;
        $slot += 1;
    };
    ($other:ident, $($rest:tt)*) => {};
}

/// Calls an accessor closure of the table directly (inlined), where the
/// table itself stores it as a function pointer.
#[inline(always)]
pub(super) fn evaluate<T>(get: impl Fn(&super::View) -> T, view: &super::View) -> T {
    get(view)
}

/// The mask of the entries of `kinds` (the table's entry macros, in value
/// reference order) that are `kind`.
pub(super) const fn kind_mask(kinds: &[&str], kind: &str) -> u64 {
    let mut mask = 0;
    let mut vr = 0;
    while vr < kinds.len() {
        if str_eq(kinds[vr], kind) {
            mask |= 1 << vr;
        }
        vr += 1;
    }
    mask
}

const fn str_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}
