//! `fmi2Get*` and `fmi2Set*`: variables by value reference, through the
//! variable table.
//!
//! Reads take outputs from the cache of [`super::outputs`] and stop at the
//! first refused value reference (the rest of the values array is then left
//! as it was; FMI makes no promise about it). Writes check every value
//! before applying any, so a refused call changes nothing.

use crate::model::Inputs;
use crate::variables::{self, names, Access, Variable, VARIABLES};

use super::call_log;
use super::{Arg, BadArgument, Function, Instance, Lifecycle, Status};

/// The variable with value reference `vr`, if its access fits `accepts`.
#[inline(always)]
fn variable(
    vr: u32,
    wanted: &str,
    accepts: fn(&Access) -> bool,
) -> Result<&'static Variable, String> {
    match variables::variable(vr) {
        Some(v) if accepts(&v.access) => Ok(v),
        _ => Err(not_a(vr, wanted)),
    }
}

/// Why `vr` is not `wanted` (`"a Real"`, ...): it does not exist, or it
/// has another type.
#[cold]
#[inline(never)]
fn not_a(vr: u32, wanted: &str) -> String {
    let Some(v) = variables::variable(vr) else {
        return format!(
            "value reference {vr} does not exist (the FMU has value references 0 to {})",
            VARIABLES.len() - 1
        );
    };
    format!(
        "value reference {vr} ({}) is {} variable, not {wanted} variable",
        v.name,
        with_article(v.base_type().name())
    )
}

fn with_article(type_name: &str) -> String {
    let article = if type_name.starts_with(['A', 'E', 'I', 'O', 'U']) {
        "an"
    } else {
        "a"
    };
    format!("{article} {type_name}")
}

fn is_real(a: &Access) -> bool {
    matches!(
        a,
        Access::RealParameter(..)
            | Access::RealInput(..)
            | Access::RealOutput(..)
            | Access::StateOutput(..)
    )
}

fn is_integer(a: &Access) -> bool {
    matches!(a, Access::EnumParameter(..) | Access::IntegerOutput(..))
}

fn is_boolean(a: &Access) -> bool {
    matches!(a, Access::BooleanOutput(..))
}

/// Why `vr` cannot be read as `wanted` (`"a Real"`, ...).
#[cold]
fn refused(vr: u32, wanted: &str) -> String {
    not_a(vr, wanted)
}

/// Reads the value of each of `vrs` into `values`: outputs from `output`,
/// any other value reference from `other` (a parameter or an input). The
/// first value reference that neither knows ends the read as the error.
///
/// The inner loop copies outputs only, which is what a master reads after
/// every step; it is left for `other` alone, so that it stays a tight loop.
#[inline(always)]
fn read_each<T>(
    vrs: &[u32],
    values: &mut [T],
    output: impl Fn(u32) -> Option<T>,
    mut other: impl FnMut(u32) -> Option<T>,
) -> Result<Status, u32> {
    let mut pairs = vrs.iter().zip(values.iter_mut());
    loop {
        let not_output = pairs.by_ref().find_map(|(&vr, value)| match output(vr) {
            Some(v) => {
                *value = v;
                None
            }
            None => Some((vr, value)),
        });
        let Some((vr, value)) = not_output else {
            return Ok(Status::Ok);
        };
        *value = other(vr).ok_or(vr)?;
    }
}

/// A Real parameter or input, or `None`: the reads that are not outputs,
/// kept out of the loop over the cached outputs.
#[inline(never)]
fn read_real(vr: u32, inst: &Instance) -> Option<f64> {
    let model = &inst.model;
    match variables::variable(vr)?.access {
        Access::RealParameter(_, get, _) => Some(get(model.params())),
        Access::RealInput(_, get, _) => Some(get(&model.inputs)),
        _ => None,
    }
}

/// An Enumeration parameter, as [`read_real`] for Integer reads.
#[inline(never)]
fn read_enumeration(vr: u32, inst: &Instance) -> Option<i32> {
    let model = &inst.model;
    match variables::variable(vr)?.access {
        Access::EnumParameter(_, _, get, _) => Some(get(model.params())),
        _ => None,
    }
}

/// The FMU has no String variables: any value reference is refused.
fn no_strings(vrs: &[u32]) -> Result<Status, String> {
    match vrs.first() {
        Some(&vr) => Err(refused(vr, "a String")),
        None => Ok(Status::Ok),
    }
}

fn describe(vrs: Arg<&[u32]>) -> String {
    format!("vr = {}", call_log::integers(vrs))
}

/// The value references and values of a call, checked for NULL; `nvr` =
/// 0 never reaches the pointers (the glue passes empty slices).
type Pair<'a, V> = (&'a [u32], V);

#[inline(always)]
fn both<'a, V>(vrs: Arg<&'a [u32]>, values: Arg<V>) -> Result<Pair<'a, V>, String> {
    match (vrs, values) {
        (Ok(vrs), Ok(values)) => Ok((vrs, values)),
        (Err(bad), _) | (_, Err(bad)) => Err(bad.into()),
    }
}

impl Instance {
    /// Runs read call `function` on the arrays of the importer: with both
    /// present (the usual case) `body` gets them as plain slices; with a bad
    /// argument the call is refused with its problem, after the same logging
    /// and call-sequence check (out of line).
    #[inline(always)]
    fn with_arrays<'a, V>(
        &mut self,
        function: Function,
        vrs: Arg<&'a [u32]>,
        values: Arg<V>,
        body: impl FnOnce(&mut Instance, &'a [u32], V) -> Result<Status, String>,
    ) -> Status {
        match (vrs, values) {
            (Ok(vrs), Ok(values)) => self.call(
                function,
                || describe(Ok(vrs)),
                |inst| body(inst, vrs, values),
            ),
            (vrs, values) => self.bad_arrays(function, vrs, values.err()),
        }
    }

    #[cold]
    #[inline(never)]
    fn bad_arrays(
        &mut self,
        function: Function,
        vrs: Arg<&[u32]>,
        values: Option<BadArgument>,
    ) -> Status {
        self.call(
            function,
            || describe(vrs),
            |_| match (vrs, values) {
                (Err(bad), _) | (_, Some(bad)) => Err(bad.into()),
                (Ok(_), None) => Ok(Status::Ok),
            },
        )
    }

    /// `fmi2GetReal`.
    #[inline(never)]
    pub fn get_real(&mut self, vrs: Arg<&[u32]>, values: Arg<&mut [f64]>) -> Status {
        self.with_arrays(Function::GetReal, vrs, values, |inst, vrs, values| {
            let inst = inst.fresh();
            read_each(
                vrs,
                values,
                |vr| inst.outputs.real(vr),
                |vr| read_real(vr, inst),
            )
            .map_err(|vr| refused(vr, "a Real"))
        })
    }

    /// `fmi2GetInteger`: Integer outputs and Enumeration parameters.
    #[inline(never)]
    pub fn get_integer(&mut self, vrs: Arg<&[u32]>, values: Arg<&mut [i32]>) -> Status {
        self.with_arrays(Function::GetInteger, vrs, values, |inst, vrs, values| {
            let inst = inst.fresh();
            read_each(
                vrs,
                values,
                |vr| inst.outputs.integer(vr),
                |vr| read_enumeration(vr, inst),
            )
            .map_err(|vr| refused(vr, "an Integer or Enumeration"))
        })
    }

    /// `fmi2GetBoolean`; `B` is the importer's boolean type.
    #[inline(never)]
    pub fn get_boolean<B: From<bool>>(
        &mut self,
        vrs: Arg<&[u32]>,
        values: Arg<&mut [B]>,
    ) -> Status {
        self.with_arrays(Function::GetBoolean, vrs, values, |inst, vrs, values| {
            let outputs = &inst.fresh().outputs;
            read_each(vrs, values, |vr| outputs.boolean(vr).map(B::from), |_| None)
                .map_err(|vr| refused(vr, "a Boolean"))
        })
    }

    /// `fmi2GetString`. The FMU has no String variables, so any value
    /// reference is refused and the value array is never written; `values`
    /// only says whether the importer passed one.
    pub fn get_string(&mut self, vrs: Arg<&[u32]>, values: Arg<()>) -> Status {
        self.call(
            Function::GetString,
            || describe(vrs),
            |_| {
                let (vrs, ()) = both(vrs, values)?;
                no_strings(vrs)
            },
        )
    }

    /// Refuses a parameter change after initialization.
    fn check_parameter_settable(&self, vr: u32, v: &Variable) -> Result<(), String> {
        match self.lifecycle {
            Lifecycle::Instantiated | Lifecycle::InitializationMode => Ok(()),
            _ => Err(format!(
                "value reference {vr} ({}) is a fixed parameter; it can be set only before fmi2ExitInitializationMode",
                v.name
            )),
        }
    }

    fn not_settable(vr: u32, v: &Variable) -> String {
        format!(
            "value reference {vr} ({}) is an output and cannot be set",
            v.name
        )
    }

    /// `fmi2SetReal`: inputs, and parameters before initialization ends.
    pub fn set_real(&mut self, vrs: Arg<&[u32]>, values: Arg<&[f64]>) -> Status {
        self.call(
            Function::SetReal,
            || format!("{}, value = {}", describe(vrs), call_log::reals(values)),
            |inst| {
                let (vrs, values) = both(vrs, values)?;
                // The parameters are copied only when one is set: a master
                // sets inputs at every step.
                let mut params = None;
                let mut inputs = inst.model.inputs;
                for (&vr, &value) in vrs.iter().zip(values) {
                    let v = variable(vr, "a Real", is_real)?;
                    let refused = |rule: String| {
                        format!(
                            "value reference {vr} ({}): {rule}; no value was changed",
                            v.name
                        )
                    };
                    match v.access {
                        Access::RealParameter(_, _, set) => {
                            inst.check_parameter_settable(vr, v)?;
                            if !value.is_finite() {
                                return Err(refused(format!("must be finite, got {value}")));
                            }
                            set(params.get_or_insert(*inst.model.params()), value);
                        }
                        Access::RealInput(field, _, set) => {
                            Inputs::check(field, value)
                                .map_err(|e| refused(names::input_rule(&e)))?;
                            set(&mut inputs, value);
                        }
                        _ => return Err(Self::not_settable(vr, v)),
                    }
                }
                if let Some(params) = params {
                    inst.apply_params(params);
                }
                inst.apply_inputs(inputs);
                Ok(Status::Ok)
            },
        )
    }

    /// `fmi2SetInteger`: Enumeration parameters before initialization ends.
    pub fn set_integer(&mut self, vrs: Arg<&[u32]>, values: Arg<&[i32]>) -> Status {
        self.call(
            Function::SetInteger,
            || format!("{}, value = {}", describe(vrs), call_log::integers(values)),
            |inst| {
                let (vrs, values) = both(vrs, values)?;
                let mut params = *inst.model.params();
                for (&vr, &value) in vrs.iter().zip(values) {
                    let v = variable(vr, "an Integer or Enumeration", is_integer)?;
                    let Access::EnumParameter(_, t, _, set) = v.access else {
                        return Err(Self::not_settable(vr, v));
                    };
                    inst.check_parameter_settable(vr, v)?;
                    if !set(&mut params, value) {
                        let items: Vec<String> = t
                            .items
                            .iter()
                            .map(|(name, value, _)| format!("{value} = {name}"))
                            .collect();
                        return Err(format!(
                            "value reference {vr} ({}): {value} is not an item of {} ({}); no value was changed",
                            v.name,
                            t.name,
                            items.join(", ")
                        ));
                    }
                }
                let inputs = inst.model.inputs;
                inst.apply(params, inputs);
                Ok(Status::Ok)
            },
        )
    }

    /// `fmi2SetBoolean`. The FMU's only Boolean is an output, so any value
    /// reference is refused; the values themselves are never read.
    pub fn set_boolean(&mut self, vrs: Arg<&[u32]>, values: Arg<()>) -> Status {
        self.call(
            Function::SetBoolean,
            || describe(vrs),
            |_| {
                let (vrs, ()) = both(vrs, values)?;
                match vrs.first() {
                    Some(&vr) => Err(Self::not_settable(
                        vr,
                        variable(vr, "a Boolean", is_boolean)?,
                    )),
                    None => Ok(Status::Ok),
                }
            },
        )
    }

    /// `fmi2SetString`. The FMU has no String variables.
    pub fn set_string(&mut self, vrs: Arg<&[u32]>, values: Arg<()>) -> Status {
        self.call(
            Function::SetString,
            || describe(vrs),
            |_| {
                let (vrs, ()) = both(vrs, values)?;
                no_strings(vrs)
            },
        )
    }

    /// Applies checked values. A parameter change rebuilds the model, so
    /// that outputs read during initialization reflect it.
    fn apply(&mut self, params: crate::model::Params, inputs: Inputs) {
        self.apply_params(params);
        self.apply_inputs(inputs);
    }

    fn apply_params(&mut self, params: crate::model::Params) {
        if params != *self.model.params() {
            self.model.set_params(params);
        }
        self.outputs.invalidate();
    }

    #[inline]
    fn apply_inputs(&mut self, inputs: Inputs) {
        self.model.inputs = inputs;
        self.outputs.invalidate();
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::*;
    use crate::variables::value_reference;

    fn vr(name: &str) -> u32 {
        value_reference(name).unwrap()
    }

    fn real(inst: &mut Instance, name: &str) -> f64 {
        let mut value = [0.0];
        assert_eq!(inst.get_real(Ok(&[vr(name)]), Ok(&mut value)), Status::Ok);
        value[0]
    }

    #[test]
    fn zero_values_is_ok_even_without_arrays() {
        let (mut inst, lines) = initialized();
        let null = Err(super::super::BadArgument::null("vr"));
        assert_eq!(inst.get_real(Ok(&[]), Ok(&mut [])), Status::Ok);
        assert_eq!(inst.set_real(Ok(&[]), Ok(&[])), Status::Ok);
        assert_eq!(inst.get_string(Ok(&[]), Ok(())), Status::Ok);
        assert_eq!(inst.set_boolean(Ok(&[]), Ok(())), Status::Ok);
        assert!(lines.take().is_empty());
        assert_eq!(inst.get_real(null, Ok(&mut [0.0])), Status::Error);
        assert!(lines.messages()[0].contains("argument vr is NULL"));
    }

    #[test]
    fn unknown_and_mistyped_references_are_named() {
        let (mut inst, lines) = initialized();
        let mut value = [0.0];
        assert_eq!(inst.get_real(Ok(&[9999]), Ok(&mut value)), Status::Error);
        assert!(lines.messages()[0].contains("value reference 9999 does not exist"));
        let (mut inst, lines) = initialized();
        let mut int = [0];
        assert_eq!(
            inst.get_integer(Ok(&[vr("accumulator.pressure")]), Ok(&mut int)),
            Status::Error
        );
        let message = &lines.messages()[0];
        assert!(
            message.contains("accumulator.pressure") && message.contains("a Real variable"),
            "{message}"
        );
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.get_real(Ok(&[vr("phhs.mode")]), Ok(&mut value)),
            Status::Error
        );
        assert!(lines.messages()[0].contains("(phhs.mode) is an Integer variable"));
    }

    #[test]
    fn set_real_is_all_or_nothing() {
        let (mut inst, lines) = initialized();
        let vrs = [vr("vehicle.speed"), vr("vehicle.torqueDemand")];
        assert_eq!(inst.set_real(Ok(&vrs), Ok(&[10.0, -2000.0])), Status::Ok);
        assert_eq!(
            inst.set_real(Ok(&vrs), Ok(&[12.0, f64::NAN])),
            Status::Error
        );
        let message = &lines.messages()[0];
        assert!(
            message.contains("vehicle.torqueDemand") && message.contains("NaN"),
            "{message}"
        );
        assert_eq!(real(&mut inst, "vehicle.speed"), 10.0);
        assert_eq!(real(&mut inst, "vehicle.torqueDemand"), -2000.0);
    }

    #[test]
    fn outputs_and_late_parameters_are_not_settable() {
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.set_real(Ok(&[vr("accumulator.pressure")]), Ok(&[1.0])),
            Status::Error
        );
        assert!(lines.messages()[0].contains("is an output"));
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.set_real(Ok(&[vr("vehicle.mass")]), Ok(&[1000.0])),
            Status::Error
        );
        assert!(lines.messages()[0].contains("before fmi2ExitInitializationMode"));
        let (mut inst, lines) = initialized();
        assert_eq!(
            inst.set_boolean(Ok(&[vr("clutch.engaged")]), Ok(())),
            Status::Error
        );
        assert!(lines.messages()[0].contains("clutch.engaged"));
    }

    #[test]
    fn parameters_in_initialization_show_in_outputs() {
        let (mut inst, _) = instance();
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        let pressure = real(&mut inst, "accumulator.pressure");
        assert!((pressure - 5.6e6).abs() < 1e-6 * 5.6e6, "{pressure}");
        assert_eq!(
            inst.set_real(Ok(&[vr("accumulator.initialPressure")]), Ok(&[20e6])),
            Status::Ok
        );
        let pressure = real(&mut inst, "accumulator.pressure");
        assert!((pressure - 20e6).abs() < 1e-6 * 20e6, "{pressure}");
    }

    #[test]
    fn enumerations_through_integers() {
        let (mut inst, lines) = instance();
        let mode = vr("control.mode");
        assert_eq!(inst.set_integer(Ok(&[mode]), Ok(&[4])), Status::Ok);
        assert_eq!(inst.set_integer(Ok(&[mode]), Ok(&[7])), Status::Error);
        let message = &lines.messages()[0];
        assert!(
            message.contains("7 is not an item of ControlMode"),
            "{message}"
        );
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        let mut value = [0];
        assert_eq!(inst.get_integer(Ok(&[mode]), Ok(&mut value)), Status::Ok);
        assert_eq!(value, [1]);
    }

    #[test]
    fn cached_outputs_follow_every_change() {
        let (mut inst, _) = initialized();
        assert_eq!(real(&mut inst, "brake.frictionTorque"), 0.0);
        let vrs = [vr("vehicle.speed"), vr("vehicle.torqueDemand")];
        assert_eq!(inst.set_real(Ok(&vrs), Ok(&[10.0, -2000.0])), Status::Ok);
        let wheel = real(&mut inst, "phhs.wheelTorque");
        assert!(wheel < 0.0, "{wheel}");
        let pressure = real(&mut inst, "accumulator.pressure");
        assert_eq!(inst.do_step(0.0, 0.1, true), Status::Ok);
        assert!(real(&mut inst, "accumulator.pressure") > pressure);
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(real(&mut inst, "accumulator.pressure"), pressure);
    }

    #[test]
    fn strings_do_not_exist() {
        let (mut inst, lines) = initialized();
        assert_eq!(inst.get_string(Ok(&[0]), Ok(())), Status::Error);
        assert!(lines.messages()[0].contains("(vehicle.speed) is a Real variable, not a String"));
    }
}
