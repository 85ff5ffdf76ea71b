//! The backward vehicle model (eq. 8) that turns a speed trace into the
//! FMU's inputs: mean speed and wheel torque demand per stage. The FMU itself
//! takes the torque demand as an input; this model serves the optimiser, the
//! demo and the tests.

use super::cycles::SpeedTrace;
use super::params::Inputs;

pub const GRAVITY_MPS2: f64 = 9.81;

/// Road-load parameters (docs/model.md, "Road load").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadLoad {
    pub mass_kg: f64,
    pub rolling_resistance: f64,
    pub drag_coefficient: f64,
    pub frontal_area_m2: f64,
    /// Rotating-mass factor `delta`.
    pub rotating_mass_factor: f64,
    pub tire_radius_m: f64,
    pub grade_rad: f64,
}

impl Default for RoadLoad {
    fn default() -> Self {
        RoadLoad {
            mass_kg: 3600.0,
            rolling_resistance: 0.010,
            drag_coefficient: 0.40,
            frontal_area_m2: 3.5,
            rotating_mass_factor: 1.05,
            tire_radius_m: 0.36,
            grade_rad: 0.0,
        }
    }
}

/// One stage of a backward simulation: constant inputs over `duration_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stage {
    pub duration_s: f64,
    pub speed_mps: f64,
    pub torque_demand_nm: f64,
}

impl Stage {
    pub fn inputs(&self) -> Inputs {
        Inputs {
            speed_mps: self.speed_mps,
            torque_demand_nm: self.torque_demand_nm,
            ..Inputs::default()
        }
    }
}

impl RoadLoad {
    /// Tractive force (eq. 8) at speed `speed_mps` and acceleration
    /// `accel_mps2`; the drag term takes the speed in km/h as the paper does.
    pub fn force_n(&self, speed_mps: f64, accel_mps2: f64) -> f64 {
        let weight = self.mass_kg * GRAVITY_MPS2;
        let rolling = if speed_mps > 0.0 {
            weight * self.rolling_resistance
        } else {
            0.0
        };
        let speed_kmh = speed_mps * 3.6;
        let drag = self.drag_coefficient * self.frontal_area_m2 * speed_kmh * speed_kmh / 21.15;
        rolling
            + drag
            + weight * self.grade_rad.sin()
            + self.rotating_mass_factor * self.mass_kg * accel_mps2
    }

    /// The stages of a trace: stage k runs from sample k to k+1 at the mean
    /// speed with the mean acceleration.
    pub fn stages(&self, trace: &SpeedTrace) -> Vec<Stage> {
        let dt = trace.sample_interval_s;
        trace
            .speed_mps
            .windows(2)
            .map(|w| {
                let speed = 0.5 * (w[0] + w[1]);
                let accel = (w[1] - w[0]) / dt;
                let torque = if speed > 0.0 {
                    self.force_n(speed, accel) * self.tire_radius_m
                } else {
                    0.0
                };
                Stage {
                    duration_s: dt,
                    speed_mps: speed,
                    torque_demand_nm: torque,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Cycle;

    #[test]
    fn road_load_terms() {
        let road = RoadLoad::default();
        let f = road.force_n(10.0, 0.0);
        let expected = 3600.0 * 9.81 * 0.01 + 0.4 * 3.5 * 36.0 * 36.0 / 21.15;
        assert!((f - expected).abs() < 1e-9);
        assert_eq!(road.force_n(0.0, 0.0), 0.0);
    }

    #[test]
    fn braking_stages_have_negative_demand() {
        let stages = RoadLoad::default().stages(&SpeedTrace::builtin(Cycle::Jp1015));
        assert_eq!(stages.len(), 660);
        assert!(stages.iter().any(|s| s.torque_demand_nm < 0.0));
        assert!(stages
            .iter()
            .all(|s| s.speed_mps > 0.0 || s.torque_demand_nm == 0.0));
    }
}
