//! Parameters and inputs of the PHHS model, each declared once with its
//! default and the values the model accepts (docs/model.md, "Parameters"),
//! and the rules between parameters, all in one place: [`CROSS_RULES`].
//!
//! The errors name fields as the model does ([`ParamField`],
//! [`InputField`]); the FMU gives them its variable names through the
//! variable table.

use std::f64::consts::PI;
use std::fmt;

use super::fields::{plain_data, AsNumber, FieldNames, Names, OutOfRange, Range, Spec};

/// Revolutions per minute to radians per second.
pub const RPM_TO_RAD_PER_S: f64 = 2.0 * PI / 60.0;

/// How the supervisory controller chooses displacement and coupler ratio.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControlMode {
    /// The paper's "without DP" rule: fixed displacement and ratio.
    Fixed = 1,
    /// The DP optimum for a baked drive cycle, closed loop in the gas volume.
    DpSchedule = 2,
    /// A cycle-independent state-feedback policy derived from DP.
    DpPolicy = 3,
    /// Displacement and ratio come from the command inputs.
    External = 4,
}

impl ControlMode {
    pub const ALL: [ControlMode; 4] = [
        ControlMode::Fixed,
        ControlMode::DpSchedule,
        ControlMode::DpPolicy,
        ControlMode::External,
    ];

    pub fn from_index(value: i32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| *m as i32 == value)
    }

    pub const fn name(self) -> &'static str {
        match self {
            ControlMode::Fixed => "fixed",
            ControlMode::DpSchedule => "dpSchedule",
            ControlMode::DpPolicy => "dpPolicy",
            ControlMode::External => "external",
        }
    }
}

/// The drive cycles whose DP optimum is baked into the FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cycle {
    Udds = 1,
    Jp1015 = 2,
}

impl Cycle {
    pub const ALL: [Cycle; 2] = [Cycle::Udds, Cycle::Jp1015];

    pub fn from_index(value: i32) -> Option<Self> {
        Self::ALL.into_iter().find(|c| *c as i32 == value)
    }

    pub const fn name(self) -> &'static str {
        match self {
            Cycle::Udds => "udds",
            Cycle::Jp1015 => "jp1015",
        }
    }
}

impl AsNumber for ControlMode {
    fn as_number(&self) -> Option<f64> {
        None
    }
}

impl AsNumber for Cycle {
    fn as_number(&self) -> Option<f64> {
        None
    }
}

plain_data! {
    /// All parameters, in SI units; the defaults are the vehicle case of
    /// docs/model.md, "Parameters".
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Params, fields ParamField {
        control_mode: ControlMode = ControlMode::Fixed, Spec::CHOICE;
        control_cycle: Cycle = Cycle::Udds, Spec::CHOICE;
        fixed_displacement_m3_per_rev: f64 = 0.035e-3, Spec::at_least(0.0);
        fixed_ratio: f64 = 2.5, Spec::positive();
        ratio_low: f64 = 2.5, Spec::positive().in_dp_tables();
        ratio_high: f64 = 5.0, Spec::positive().in_dp_tables();
        /// The clutch stays open at or below this vehicle speed.
        min_speed_mps: f64 = 0.5, Spec::at_least(0.0).in_dp_tables();
        vehicle_mass_kg: f64 = 3600.0, Spec::positive().in_dp_tables();
        tire_radius_m: f64 = 0.36, Spec::positive().in_dp_tables();
        /// Transmission ratio `i0`.
        transmission_ratio: f64 = 1.0, Spec::positive().in_dp_tables();
        /// Final drive ratio `ig`.
        final_drive_ratio: f64 = 3.0, Spec::positive().in_dp_tables();
        max_displacement_m3_per_rev: f64 = 0.05e-3, Spec::positive().in_dp_tables();
        rated_speed_rad_per_s: f64 = 4000.0 * RPM_TO_RAD_PER_S, Spec::positive().in_dp_tables();
        /// Mechanical efficiency of the pump/motor.
        pump_efficiency: f64 = 0.95, Spec::positive().up_to(1.0).in_dp_tables();
        /// Leakage flow per unit pressure, `Q_leak = k * p`.
        leakage_m3_per_s_per_pa: f64 = 0.0, Spec::at_least(0.0).in_dp_tables();
        precharge_pressure_pa: f64 = 5e6, Spec::positive().in_dp_tables();
        precharge_volume_m3: f64 = 0.025, Spec::positive().in_dp_tables();
        min_pressure_pa: f64 = 5.6e6, Spec::FINITE.in_dp_tables();
        max_pressure_pa: f64 = 31.5e6, Spec::FINITE.in_dp_tables();
        polytropic_exponent: f64 = 1.4, Spec::at_least(1.0).in_dp_tables();
        /// The tables cover every state, so they do not depend on where it starts.
        initial_pressure_pa: f64 = 5.6e6, Spec::FINITE;
    }
}

/// How one parameter must relate to others.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Relation {
    AtLeast(ParamField),
    Above(ParamField),
    AtMost(ParamField),
    /// Within the closed interval from the first to the second.
    Within(ParamField, ParamField),
}

/// A rule between parameters: `field` must stand in `relation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrossRule {
    pub field: ParamField,
    pub relation: Relation,
}

/// Every rule between parameters, in the order they are checked (after each
/// parameter's own range).
pub const CROSS_RULES: &[CrossRule] = &[
    CrossRule {
        field: ParamField::min_pressure_pa,
        relation: Relation::AtLeast(ParamField::precharge_pressure_pa),
    },
    CrossRule {
        field: ParamField::max_pressure_pa,
        relation: Relation::Above(ParamField::min_pressure_pa),
    },
    CrossRule {
        field: ParamField::initial_pressure_pa,
        relation: Relation::Within(ParamField::min_pressure_pa, ParamField::max_pressure_pa),
    },
];

impl Relation {
    /// The parameters `self` compares with.
    fn others(self) -> [Option<ParamField>; 2] {
        match self {
            Relation::AtLeast(a) | Relation::Above(a) | Relation::AtMost(a) => [Some(a), None],
            Relation::Within(a, b) => [Some(a), Some(b)],
        }
    }

    /// Whether `value` stands in this relation to `others`.
    fn holds(self, value: f64, others: [f64; 2]) -> bool {
        let [a, b] = others;
        match self {
            Relation::AtLeast(_) => value >= a,
            Relation::Above(_) => value > a,
            Relation::AtMost(_) => value <= a,
            Relation::Within(..) => value >= a && value <= b,
        }
    }
}

/// Which rule a parameter breaks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Broken {
    /// Its own range.
    Range(Range),
    /// A rule between parameters, with the values of the others.
    Relation(Relation, [f64; 2]),
}

/// A parameter set that breaks one of the rules.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamError {
    pub field: ParamField,
    pub value: f64,
    pub broken: Broken,
}

impl ParamError {
    /// What is wrong, with the parameters named by `names`:
    /// `must be >= precharge_pressure_pa (5000000), got 4000000`.
    pub fn rule(&self, names: &impl Names<ParamField>) -> String {
        let (field, value) = (self.field, self.value);
        let quantity = |f: ParamField, v: f64| names.quantity(f, v);
        match self.broken {
            Broken::Range(range) => OutOfRange {
                field,
                value,
                range,
            }
            .rule(names),
            Broken::Relation(relation, [a, b]) => {
                let got = quantity(field, value);
                match relation {
                    Relation::AtLeast(other) => {
                        format!(
                            "must be >= {} ({}), got {got}",
                            names.name(other),
                            quantity(other, a)
                        )
                    }
                    Relation::Above(other) => {
                        format!(
                            "must be > {} ({}), got {got}",
                            names.name(other),
                            quantity(other, a)
                        )
                    }
                    Relation::AtMost(other) => {
                        format!(
                            "must be <= {} ({}), got {got}",
                            names.name(other),
                            quantity(other, a)
                        )
                    }
                    Relation::Within(low, high) => format!(
                        "must lie in [{}, {}] = [{a}, {}], got {got}",
                        names.name(low),
                        names.name(high),
                        quantity(high, b)
                    ),
                }
            }
        }
    }

    /// The whole message, with the parameters named by `names`.
    pub fn describe(&self, names: &impl Names<ParamField>) -> String {
        format!("parameter {}: {}", names.name(self.field), self.rule(names))
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe(&FieldNames))
    }
}

impl std::error::Error for ParamError {}

impl Params {
    /// Checks every rule: each parameter's own range, then
    /// [`CROSS_RULES`]; the first broken one is returned.
    pub fn validate(&self) -> Result<(), ParamError> {
        if let Some(e) = self.first_out_of_range() {
            return Err(ParamError {
                field: e.field,
                value: e.value,
                broken: Broken::Range(e.range),
            });
        }
        let number = |field: ParamField| self.number(field).unwrap_or(f64::NAN);
        for rule in CROSS_RULES {
            let value = number(rule.field);
            let others = rule.relation.others().map(|o| o.map_or(f64::NAN, number));
            if !rule.relation.holds(value, others) {
                return Err(ParamError {
                    field: rule.field,
                    value,
                    broken: Broken::Relation(rule.relation, others),
                });
            }
        }
        Ok(())
    }

    /// The parameters the baked DP tables depend on, with their values, in
    /// field order.
    pub fn dp_table_values(&self) -> impl Iterator<Item = (ParamField, f64)> + '_ {
        ParamField::ALL
            .iter()
            .filter(|f| f.spec().in_dp_tables)
            .filter_map(|&f| Some((f, self.number(f)?)))
    }

    /// Pump shaft speed per unit vehicle speed at coupler ratio `ratio`
    /// (eq. 19): `w_p = (u/r) * i0 * ig * i`.
    pub fn pump_speed_per_vehicle_speed(&self, ratio: f64) -> f64 {
        self.transmission_ratio * self.final_drive_ratio * ratio / self.tire_radius_m
    }
}

plain_data! {
    /// The inputs, held constant over a communication step.
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Inputs, fields InputField {
        speed_mps: f64 = 0.0, Spec::at_least(0.0).because("the model drives forwards");
        /// Wheel torque demand, > 0 traction, < 0 braking.
        torque_demand_nm: f64 = 0.0, Spec::FINITE;
        displacement_command_m3_per_rev: f64 = 0.0, Spec::at_least(0.0);
        ratio_command: f64 = 2.5, Spec::positive();
    }
}

/// An input value that the model cannot accept.
pub type InputError = OutOfRange<InputField>;

impl OutOfRange<InputField> {
    /// The whole message, with the inputs named by `names`.
    pub fn describe(&self, names: &impl Names<InputField>) -> String {
        format!("input {}: {}", names.name(self.field), self.rule(names))
    }
}

impl fmt::Display for OutOfRange<InputField> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe(&FieldNames))
    }
}

impl std::error::Error for OutOfRange<InputField> {}

impl Inputs {
    /// Checks one input value before it is applied.
    #[inline]
    pub fn check(field: InputField, value: f64) -> Result<(), InputError> {
        match field.spec().range {
            Some(range) if !range.contains(value) => Err(OutOfRange {
                field,
                value,
                range,
            }),
            _ => Ok(()),
        }
    }

    /// Checks every input: the first out of its range.
    pub fn check_all(&self) -> Result<(), InputError> {
        self.first_out_of_range().map_or(Ok(()), Err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        Params::default().validate().unwrap();
        Inputs::default().check_all().unwrap();
    }

    #[test]
    fn bench_convention_precharge_equals_minimum_is_accepted() {
        let p = Params {
            precharge_pressure_pa: 5.6e6,
            ..Params::default()
        };
        p.validate().unwrap();
    }

    #[test]
    fn rules_name_the_parameter() {
        let cases: [(Params, ParamField); 5] = [
            (
                Params {
                    min_pressure_pa: 4e6,
                    ..Params::default()
                },
                ParamField::min_pressure_pa,
            ),
            (
                Params {
                    max_pressure_pa: 5.6e6,
                    ..Params::default()
                },
                ParamField::max_pressure_pa,
            ),
            (
                Params {
                    initial_pressure_pa: 40e6,
                    ..Params::default()
                },
                ParamField::initial_pressure_pa,
            ),
            (
                Params {
                    pump_efficiency: 1.2,
                    ..Params::default()
                },
                ParamField::pump_efficiency,
            ),
            (
                Params {
                    polytropic_exponent: 0.9,
                    ..Params::default()
                },
                ParamField::polytropic_exponent,
            ),
        ];
        for (params, field) in cases {
            assert_eq!(params.validate().unwrap_err().field, field);
        }
    }

    #[test]
    fn errors_speak_the_model_s_names() {
        let p = Params {
            min_pressure_pa: 4e6,
            ..Params::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "parameter min_pressure_pa: must be >= precharge_pressure_pa (5000000), got 4000000"
        );
        let p = Params {
            initial_pressure_pa: 40e6,
            ..Params::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "parameter initial_pressure_pa: must lie in [min_pressure_pa, max_pressure_pa] = \
             [5600000, 31500000], got 40000000"
        );
        let p = Params {
            vehicle_mass_kg: 0.0,
            ..Params::default()
        };
        assert_eq!(
            p.validate().unwrap_err().to_string(),
            "parameter vehicle_mass_kg: must be > 0, got 0"
        );
    }

    #[test]
    fn every_cross_rule_breaks_on_its_own() {
        for rule in CROSS_RULES {
            let mut p = Params::default();
            // Just beyond the first parameter it is compared with.
            let [other, _] = rule.relation.others();
            let limit = p.number(other.unwrap()).unwrap();
            let value = match rule.relation {
                Relation::AtLeast(_) | Relation::Above(_) | Relation::Within(..) => limit * 0.9,
                Relation::AtMost(_) => limit * 1.1,
            };
            let field = rule.field;
            set_number(&mut p, field, value);
            assert_eq!(p.validate().unwrap_err().field, field, "{rule:?}");
        }
    }

    #[test]
    fn relations_hold_as_named() {
        use ParamField::{max_displacement_m3_per_rev as max_q, min_pressure_pa as pmin};
        let none = f64::NAN;
        assert!(Relation::AtLeast(pmin).holds(1.0, [1.0, none]));
        assert!(!Relation::Above(pmin).holds(1.0, [1.0, none]));
        assert!(Relation::AtMost(max_q).holds(1.0, [1.0, none]));
        assert!(!Relation::AtMost(max_q).holds(1.5, [1.0, none]));
        assert!(Relation::Within(pmin, max_q).holds(2.0, [1.0, 2.0]));
        assert!(!Relation::Within(pmin, max_q).holds(2.5, [1.0, 2.0]));
        let error = ParamError {
            field: ParamField::fixed_displacement_m3_per_rev,
            value: 6e-5,
            broken: Broken::Relation(Relation::AtMost(max_q), [5e-5, none]),
        };
        assert_eq!(
            error.to_string(),
            "parameter fixed_displacement_m3_per_rev: must be <= max_displacement_m3_per_rev \
             (0.00005), got 0.00006"
        );
    }

    fn set_number(p: &mut Params, field: ParamField, value: f64) {
        match field {
            ParamField::min_pressure_pa => p.min_pressure_pa = value,
            ParamField::max_pressure_pa => p.max_pressure_pa = value,
            ParamField::initial_pressure_pa => p.initial_pressure_pa = value,
            other => panic!("no setter for {other:?} in this test"),
        }
    }

    #[test]
    fn the_dp_tables_depend_on_the_physics_but_not_on_the_start() {
        let fields: Vec<ParamField> = Params::default()
            .dp_table_values()
            .map(|(f, _)| f)
            .collect();
        assert_eq!(fields.len(), 16);
        assert!(fields.contains(&ParamField::pump_efficiency));
        for independent in [
            ParamField::control_mode,
            ParamField::fixed_displacement_m3_per_rev,
            ParamField::initial_pressure_pa,
        ] {
            assert!(!fields.contains(&independent), "{independent:?}");
        }
    }

    #[test]
    fn inputs_reject_nan_and_negative_speed() {
        assert!(Inputs::check(InputField::speed_mps, f64::NAN).is_err());
        assert!(Inputs::check(InputField::speed_mps, -1.0).is_err());
        assert!(Inputs::check(InputField::torque_demand_nm, -500.0).is_ok());
        assert!(Inputs::check(InputField::torque_demand_nm, f64::INFINITY).is_err());
        assert!(Inputs::check(InputField::ratio_command, 0.0).is_err());
        assert_eq!(
            Inputs::check(InputField::speed_mps, -3.0)
                .unwrap_err()
                .to_string(),
            "input speed_mps: must be >= 0 (the model drives forwards), got -3"
        );
    }
}
