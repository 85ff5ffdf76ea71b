//! The variable table: the one source of truth for the FMU's variables.
//!
//! A variable's value reference is its index in [`VARIABLES`];
//! `modelDescription.xml` is generated from the same table
//! ([`crate::description`]). Accessors read and write the model's plain data;
//! a parameter or input names the model field it stands for, whose default
//! and range the model declares ([`crate::model::Params`]), so that a new
//! parameter is one entry here and its field in the model. Everything else
//! that names a variable is derived from the table: the serialized FMU state
//! (the parameters, inputs and state outputs in value reference order), the
//! parameter list of the baked DP tables, and the model's errors and notices
//! in the FMU's names ([`names`]).

#[macro_use]
mod macros;
pub mod names;
mod table;

pub use table::{
    state_values, write_outputs, BOOLEAN_OUTPUTS, CONTROL_MODE_TYPE, CYCLE_TYPE, INTEGER_OUTPUTS,
    REAL_OUTPUTS, STATE_OUTPUT_COUNT, VARIABLES, VARIABLE_COUNT,
};

use crate::model::fields::Names;
use crate::model::{Accumulator, InputField, Inputs, OperatingPoint, ParamField, Params, State};

/// Everything an output is computed from.
pub struct View<'a> {
    pub params: &'a Params,
    pub inputs: &'a Inputs,
    pub state: &'a State,
    pub accumulator: &'a Accumulator,
    pub op: &'a OperatingPoint,
}

/// An enumeration type of the interface.
pub struct EnumType {
    pub name: &'static str,
    /// `(item name, value, description)`.
    pub items: &'static [(&'static str, i32, &'static str)],
}

impl EnumType {
    /// The name of the item with `value`.
    pub fn item_name(&self, value: i32) -> Option<&'static str> {
        self.items
            .iter()
            .find(|(_, v, _)| *v == value)
            .map(|(name, ..)| *name)
    }
}

/// How a variable is read and written; a parameter or input with the model
/// field it stands for.
#[derive(Clone, Copy)]
pub enum Access {
    RealParameter(ParamField, fn(&Params) -> f64, fn(&mut Params, f64)),
    /// An enumeration parameter; the setter refuses values outside the type.
    EnumParameter(
        ParamField,
        &'static EnumType,
        fn(&Params) -> i32,
        fn(&mut Params, i32) -> bool,
    ),
    RealInput(InputField, fn(&Inputs) -> f64, fn(&mut Inputs, f64)),
    RealOutput(fn(&View) -> f64),
    /// A Real output that is a field of the model's state, with the setter
    /// that puts it back (for the serialized FMU state).
    StateOutput(fn(&State) -> f64, fn(&mut State, f64)),
    /// An Integer output with the values of an enumeration's items.
    IntegerOutput(fn(&View) -> i32),
    BooleanOutput(fn(&View) -> bool),
}

/// The FMI base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    Enumeration,
}

impl BaseType {
    pub fn name(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::Enumeration => "Enumeration",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
}

/// The model field a parameter or an input stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelField {
    Parameter(ParamField),
    Input(InputField),
}

/// One variable of the interface.
pub struct Variable {
    pub name: &'static str,
    pub description: &'static str,
    pub unit: Option<&'static str>,
    pub display_unit: Option<&'static str>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// Whether an output changes instantly with the inputs (direct feedthrough).
    pub feedthrough: bool,
    pub access: Access,
}

impl Variable {
    pub fn base_type(&self) -> BaseType {
        match self.access {
            Access::RealParameter(..)
            | Access::RealInput(..)
            | Access::RealOutput(..)
            | Access::StateOutput(..) => BaseType::Real,
            Access::EnumParameter(..) => BaseType::Enumeration,
            Access::IntegerOutput(..) => BaseType::Integer,
            Access::BooleanOutput(..) => BaseType::Boolean,
        }
    }

    pub fn causality(&self) -> Causality {
        match self.access {
            Access::RealParameter(..) | Access::EnumParameter(..) => Causality::Parameter,
            Access::RealInput(..) => Causality::Input,
            Access::RealOutput(..)
            | Access::StateOutput(..)
            | Access::IntegerOutput(..)
            | Access::BooleanOutput(..) => Causality::Output,
        }
    }

    /// The enumeration type of an enumeration or enumerated Integer variable.
    pub fn enum_type(&self) -> Option<&'static EnumType> {
        match self.access {
            Access::EnumParameter(_, t, ..) => Some(t),
            _ => None,
        }
    }

    /// The model field of a parameter or an input.
    pub fn field(&self) -> Option<ModelField> {
        match self.access {
            Access::RealParameter(f, ..) | Access::EnumParameter(f, ..) => {
                Some(ModelField::Parameter(f))
            }
            Access::RealInput(f, ..) => Some(ModelField::Input(f)),
            _ => None,
        }
    }

    /// The unit a value of the variable is shown in by messages (none for
    /// the unit "1").
    pub fn message_unit(&self) -> Option<&'static str> {
        self.unit.filter(|u| *u != "1")
    }
}

/// Value references are below this bound, so that a set of them fits a
/// `u64` and output slots are a fixed-size array.
pub const MAX_VARIABLES: usize = 64;

const _: () = assert!(VARIABLE_COUNT <= MAX_VARIABLES);

/// The value of every output, in the slot of its value reference.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputValues {
    pub reals: [f64; MAX_VARIABLES],
    pub integers: [i32; MAX_VARIABLES],
    pub booleans: [bool; MAX_VARIABLES],
}

impl Default for OutputValues {
    fn default() -> Self {
        OutputValues {
            reals: [0.0; MAX_VARIABLES],
            integers: [0; MAX_VARIABLES],
            booleans: [false; MAX_VARIABLES],
        }
    }
}

/// The value reference of the variable called `name`.
pub fn value_reference(name: &str) -> Option<u32> {
    VARIABLES
        .iter()
        .position(|v| v.name == name)
        .map(|i| i as u32)
}

/// The variable with value reference `vr`.
pub fn variable(vr: u32) -> Option<&'static Variable> {
    VARIABLES.get(vr as usize)
}

/// The variable of the model field `field`.
pub fn of_field(field: ModelField) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.field() == Some(field))
}

/// The variable of parameter `field`.
pub fn parameter(field: ParamField) -> Option<&'static Variable> {
    of_field(ModelField::Parameter(field))
}

/// The variable of input `field`.
pub fn input(field: InputField) -> Option<&'static Variable> {
    of_field(ModelField::Input(field))
}

/// The FMU's names for the model's fields: the variable names and units of
/// the table. Every field has a variable (a test holds the table to that);
/// the field's own name stands in should one be missing.
pub struct FmuNames;

impl Names<ParamField> for FmuNames {
    fn name(&self, field: ParamField) -> &'static str {
        parameter(field).map_or(field.name(), |v| v.name)
    }

    fn unit(&self, field: ParamField) -> Option<&'static str> {
        parameter(field).and_then(Variable::message_unit)
    }
}

impl Names<InputField> for FmuNames {
    fn name(&self, field: InputField) -> &'static str {
        input(field).map_or(field.name(), |v| v.name)
    }

    fn unit(&self, field: InputField) -> Option<&'static str> {
        input(field).and_then(Variable::message_unit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Energies;
    use std::collections::HashSet;

    #[test]
    fn names_are_unique_and_described() {
        let mut seen = HashSet::new();
        for v in VARIABLES {
            assert!(seen.insert(v.name), "duplicate {}", v.name);
            assert!(!v.description.is_empty());
        }
    }

    /// The interface users and tests depend on
    /// (docs/model.md, "Interface"): no variable of it may go missing.
    #[test]
    fn every_variable_of_the_interface_is_present() {
        let names = [
            "vehicle.speed",
            "vehicle.torqueDemand",
            "control.displacementCommand",
            "control.ratioCommand",
            "phhs.wheelTorque",
            "brake.frictionTorque",
            "motor.torqueDemand",
            "accumulator.pressure",
            "accumulator.gasVolume",
            "accumulator.energy",
            "accumulator.stateOfCharge",
            "pump.displacement",
            "pump.speed",
            "pump.flow",
            "coupler.ratio",
            "clutch.engaged",
            "phhs.mode",
            "energy.braking",
            "energy.recovered",
            "energy.reused",
            "energy.friction",
            "energy.recoveryEfficiency",
            "control.mode",
            "control.cycle",
            "control.fixedDisplacement",
            "control.fixedRatio",
            "control.ratioLow",
            "control.ratioHigh",
            "control.minSpeed",
            "vehicle.mass",
            "vehicle.tireRadius",
            "vehicle.transmissionRatio",
            "vehicle.finalDriveRatio",
            "pump.maxDisplacement",
            "pump.ratedSpeed",
            "pump.efficiency",
            "pump.leakage",
            "accumulator.prechargePressure",
            "accumulator.prechargeVolume",
            "accumulator.minPressure",
            "accumulator.maxPressure",
            "accumulator.polytropicExponent",
            "accumulator.initialPressure",
        ];
        for name in names {
            assert!(value_reference(name).is_some(), "missing {name}");
        }
    }

    #[test]
    fn parameter_accessors_round_trip() {
        let mut params = Params::default();
        for v in VARIABLES {
            if let Access::RealParameter(_, get, set) = v.access {
                let old = get(&params);
                set(&mut params, old * 2.0 + 1.0);
                assert_eq!(get(&params), old * 2.0 + 1.0, "{}", v.name);
                set(&mut params, old);
            }
        }
        assert_eq!(params, Params::default());
    }

    /// What makes a new field of the model one entry here: every parameter
    /// and input field has exactly one variable, of the right causality,
    /// whose accessors reach that field.
    #[test]
    fn every_model_field_has_its_variable() {
        for &field in ParamField::ALL {
            let matching = VARIABLES
                .iter()
                .filter(|v| v.field() == Some(ModelField::Parameter(field)))
                .count();
            assert_eq!(matching, 1, "{field:?}");
            let v = parameter(field).unwrap();
            assert_eq!(v.causality(), Causality::Parameter, "{}", v.name);
            if let Access::RealParameter(_, get, set) = v.access {
                let mut params = Params::default();
                set(&mut params, 1234.5);
                assert_eq!(params.number(field), Some(1234.5), "{}", v.name);
                assert_eq!(get(&params), 1234.5);
            }
        }
        for &field in InputField::ALL {
            let v = input(field).unwrap_or_else(|| panic!("{field:?} has no variable"));
            let Access::RealInput(_, get, set) = v.access else {
                panic!("{} is not an input", v.name);
            };
            let mut inputs = Inputs::default();
            set(&mut inputs, 1234.5);
            assert_eq!(inputs.number(field), Some(1234.5), "{}", v.name);
            assert_eq!(get(&inputs), 1234.5);
        }
    }

    #[test]
    fn ranges_are_the_model_s() {
        for v in VARIABLES {
            let spec = match v.field() {
                Some(ModelField::Parameter(f)) => f.spec(),
                Some(ModelField::Input(f)) => f.spec(),
                None => continue,
            };
            let range = spec.range;
            assert_eq!(v.min, range.and_then(|r| r.inclusive_min()), "{}", v.name);
            assert_eq!(v.max, range.and_then(|r| r.inclusive_max()), "{}", v.name);
        }
    }

    /// The state outputs are the whole state but the controller's memory:
    /// the serialized FMU state relies on it. (A new field of `State` stops
    /// this test from compiling until it is placed here.)
    #[test]
    fn the_state_outputs_cover_the_state() {
        let mut state = State {
            gas_volume_m3: 0.0,
            stored_energy_j: 0.0,
            energy: Energies::default(),
            control: Default::default(),
        };
        let mut count = 0u32;
        for v in VARIABLES {
            if let Access::StateOutput(get, set) = v.access {
                count += 1;
                set(&mut state, f64::from(count));
                assert_eq!(get(&state), f64::from(count), "{}", v.name);
            }
        }
        assert_eq!(count as usize, STATE_OUTPUT_COUNT);
        // Each field set once, in value reference order; a literal names
        // every field, so a new one cannot be left out here.
        let expected = State {
            gas_volume_m3: 1.0,
            stored_energy_j: 2.0,
            energy: Energies {
                braking_j: 3.0,
                recovered_j: 4.0,
                reused_j: 5.0,
                friction_j: 6.0,
                traction_j: 7.0,
                motor_j: 8.0,
                losses_j: 9.0,
                discharged_j: 10.0,
            },
            control: Default::default(),
        };
        assert_eq!(
            state, expected,
            "each state field is exactly one state output"
        );
        assert_eq!(
            state_values(&state).to_vec(),
            (1..=count).map(f64::from).collect::<Vec<_>>()
        );
    }
}
