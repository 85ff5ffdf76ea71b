//! What the DP maximises, and the electric vehicle behind the `battery`
//! objective.
//!
//! The EV (the paper's Table 3 vehicle, beyond what the paper models): the
//! electric motor supplies the traction the PHHS leaves (`motor.torqueDemand`)
//! at an efficiency of 0.92, and regenerates the braking the PHHS leaves
//! (`brake.frictionTorque`) at the same efficiency, up to a regenerative
//! torque limit at the wheels equal to a braking strength of z = 0.1 (the
//! light braking the paper sizes the pump for, eq. 9): `m * g * 0.1 * r`,
//! 1271 N.m for the 3600 kg vehicle. Per step the energies are taken as
//! step totals: the regenerated energy is `min(friction energy, limit torque
//! * wheel speed * duration)`, and the battery energy is
//! `motor energy / 0.92 - 0.92 * regenerated energy`.

use crate::model::drivetrain::Energies;
use crate::model::params::{Inputs, Params};
use crate::model::vehicle::GRAVITY_MPS2;

/// The quantity the optimiser maximises over the cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Objective {
    /// Energy stored while braking (the paper's eqs 11-13, exact integral).
    Recovered = 0,
    /// Energy delivered back to the wheels by motoring.
    Reused = 1,
    /// Minus the battery energy of the EV.
    Battery = 2,
}

impl Objective {
    pub const ALL: [Objective; 3] = [Objective::Recovered, Objective::Reused, Objective::Battery];

    pub fn name(self) -> &'static str {
        match self {
            Objective::Recovered => "recovered",
            Objective::Reused => "reused",
            Objective::Battery => "battery",
        }
    }

    pub fn from_name(name: &str) -> Option<Objective> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }

    pub fn from_index(index: u32) -> Option<Objective> {
        Self::ALL.into_iter().find(|o| *o as u32 == index)
    }

    /// The reward of one step with energy flows `delta`; `regen_limit_j` is
    /// what the EV's motor can regenerate at most in that step.
    pub fn reward(self, delta: &Energies, ev: &ElectricVehicle, regen_limit_j: f64) -> f64 {
        match self {
            Objective::Recovered => delta.recovered_j,
            Objective::Reused => delta.reused_j,
            Objective::Battery => -ev.battery_j(delta, regen_limit_j),
        }
    }

    /// An upper bound of how fast the reward of a step changes with the
    /// stored energy at its end, for a pumping or a motoring step; 0 means
    /// the reward does not depend on it at all.
    pub fn end_energy_sensitivity(
        self,
        pumping: bool,
        pump_efficiency: f64,
        ev: &ElectricVehicle,
    ) -> f64 {
        let eta_m = ev.motor_efficiency;
        match (self, pumping) {
            (Objective::Recovered, true) => 1.0,
            (Objective::Recovered, false) | (Objective::Reused, true) => 0.0,
            (Objective::Reused, false) => pump_efficiency,
            (Objective::Battery, true) => eta_m / pump_efficiency,
            (Objective::Battery, false) => pump_efficiency / eta_m,
        }
    }
}

/// The battery-electric vehicle the PHHS is added to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElectricVehicle {
    /// Motor (and regeneration) efficiency, Table 3.
    pub motor_efficiency: f64,
    /// Most regenerative braking torque the motor takes, at the wheels.
    pub regen_torque_limit_nm: f64,
}

/// Braking strength up to which the motor regenerates (eq. 9's light braking).
pub const REGEN_BRAKING_STRENGTH: f64 = 0.1;
pub const MOTOR_EFFICIENCY: f64 = 0.92;

impl ElectricVehicle {
    pub fn for_params(params: &Params) -> Self {
        ElectricVehicle {
            motor_efficiency: MOTOR_EFFICIENCY,
            regen_torque_limit_nm: params.vehicle_mass_kg
                * GRAVITY_MPS2
                * REGEN_BRAKING_STRENGTH
                * params.tire_radius_m,
        }
    }

    /// The most energy the motor can regenerate in a step of `duration_s`
    /// at the inputs' speed.
    pub fn regen_limit_j(&self, inputs: &Inputs, duration_s: f64, tire_radius_m: f64) -> f64 {
        self.regen_torque_limit_nm * inputs.speed_mps / tire_radius_m * duration_s
    }

    /// Battery energy of a step (negative when it charges).
    pub fn battery_j(&self, delta: &Energies, regen_limit_j: f64) -> f64 {
        let regenerated = delta.friction_j.min(regen_limit_j);
        delta.motor_j / self.motor_efficiency - self.motor_efficiency * regenerated
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Decision, Drivetrain};

    #[test]
    fn regen_limit_is_a_tenth_of_g_at_the_wheels() {
        let ev = ElectricVehicle::for_params(&Params::default());
        assert!((ev.regen_torque_limit_nm - 3600.0 * 9.81 * 0.1 * 0.36).abs() < 1e-9);
    }

    /// The sensitivities bound the reward's change with the end energy, as
    /// the optimiser's pruning relies on.
    #[test]
    fn sensitivities_bound_the_reward_slope() {
        let params = Params::default();
        let drivetrain = Drivetrain::new(&params);
        let ev = ElectricVehicle::for_params(&params);
        let acc = drivetrain.accumulator;
        for torque in [-1500.0, -300.0, 200.0, 1800.0] {
            let inputs = Inputs {
                speed_mps: 8.0,
                torque_demand_nm: torque,
                ..Inputs::default()
            };
            let decision = Decision {
                engage: true,
                displacement_m3_per_rev: 0.04e-3,
                ratio: 2.5,
            };
            let step = drivetrain.exact_step(&inputs, &decision, 1.0).unwrap();
            let limit = ev.regen_limit_j(&inputs, 1.0, params.tire_radius_m);
            let start = 0.5 * acc.capacity_j;
            for objective in Objective::ALL {
                let slope = objective.end_energy_sensitivity(step.is_pumping(), 0.95, &ev);
                let reward = |end: f64| {
                    let delta = drivetrain.step_energies(&inputs, 1.0, Some(&step), start, end);
                    objective.reward(&delta, &ev, limit)
                };
                for k in 0..200 {
                    let a = acc.capacity_j * k as f64 / 200.0;
                    let b = a + 37.0;
                    let change = (reward(b) - reward(a)).abs();
                    assert!(
                        change <= slope * 37.0 * (1.0 + 1e-12) + 1e-9,
                        "{objective:?} {torque}"
                    );
                }
            }
        }
    }
}
