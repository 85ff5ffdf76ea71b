//! The FMU's variables as an importer sees them: value references by name
//! and by base type, as `modelDescription.xml` declares them.

use phhs::variables::{BaseType, Causality, VARIABLES};

use super::abi::ValueReference;

pub const SPEED: &str = "vehicle.speed";
pub const TORQUE_DEMAND: &str = "vehicle.torqueDemand";
pub const DISPLACEMENT_COMMAND: &str = "control.displacementCommand";
pub const RATIO_COMMAND: &str = "control.ratioCommand";

pub fn vr(name: &str) -> ValueReference {
    phhs::variables::value_reference(name).unwrap_or_else(|| panic!("no variable {name}"))
}

/// A value reference that no variable has.
pub fn unknown_vr() -> ValueReference {
    VARIABLES.len() as ValueReference
}

fn select(keep: impl Fn(BaseType, Causality) -> bool) -> Vec<ValueReference> {
    VARIABLES
        .iter()
        .enumerate()
        .filter(|(_, v)| keep(v.base_type(), v.causality()))
        .map(|(i, _)| i as ValueReference)
        .collect()
}

/// Every variable read with fmi2GetReal.
pub fn reals() -> Vec<ValueReference> {
    select(|t, _| t == BaseType::Real)
}

/// Every variable read with fmi2GetInteger (Integer and Enumeration).
pub fn integers() -> Vec<ValueReference> {
    select(|t, _| matches!(t, BaseType::Integer | BaseType::Enumeration))
}

pub fn booleans() -> Vec<ValueReference> {
    select(|t, _| t == BaseType::Boolean)
}

pub fn real_inputs() -> Vec<ValueReference> {
    select(|t, c| t == BaseType::Real && c == Causality::Input)
}

#[allow(dead_code)] // The state decoder's fuzz target reads them.
pub fn real_outputs() -> Vec<ValueReference> {
    select(|t, c| t == BaseType::Real && c == Causality::Output)
}

pub fn name(vr: ValueReference) -> &'static str {
    VARIABLES.get(vr as usize).map_or("<unknown>", |v| v.name)
}

/// Every readable value of an instance, bit for bit, for before/after checks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Values {
    pub real_bits: Vec<u64>,
    pub integers: Vec<i32>,
    pub booleans: Vec<i32>,
}

impl Values {
    /// Names and values of the entries that differ from `other`.
    pub fn differences(&self, other: &Values) -> Vec<String> {
        let mut out = Vec::new();
        for ((vr, a), b) in reals().iter().zip(&self.real_bits).zip(&other.real_bits) {
            if a != b {
                out.push(format!(
                    "{} {} -> {}",
                    name(*vr),
                    f64::from_bits(*a),
                    f64::from_bits(*b)
                ));
            }
        }
        for ((vr, a), b) in integers().iter().zip(&self.integers).zip(&other.integers) {
            if a != b {
                out.push(format!("{} {a} -> {b}", name(*vr)));
            }
        }
        for ((vr, a), b) in booleans().iter().zip(&self.booleans).zip(&other.booleans) {
            if a != b {
                out.push(format!("{} {a} -> {b}", name(*vr)));
            }
        }
        out
    }
}
