//! The DP's decision rule at the actual state: the option that maximises the
//! reward of the rest of the stage plus the cost-to-go where it ends. The
//! optimiser's forward pass and the FMU's `dpSchedule` both decide with this
//! one function, so they take the same decisions from the same state.

use crate::model::drivetrain::{Decision, Drivetrain, State};
use crate::model::objective::{ElectricVehicle, Objective};
use crate::model::params::Inputs;

/// The DP options: clutch open (index 0), then `displacements` with the low
/// ratio, then with the high ratio.
pub fn options_for(displacements_m3_per_rev: &[f64], ratios: [f64; 2]) -> Vec<Decision> {
    let mut options = vec![Decision::CLUTCH_OPEN];
    for ratio in ratios {
        options.extend(displacements_m3_per_rev.iter().map(|&q| Decision {
            engage: true,
            displacement_m3_per_rev: q,
            ratio,
        }));
    }
    options
}

/// The paper's 20 displacements, evenly spaced over 0.02..0.05 L/rev.
pub fn paper_displacements() -> Vec<f64> {
    (0..20)
        .map(|j| (0.02 + j as f64 * 0.03 / 19.0) * 1e-3)
        .collect()
}

/// What a decision is judged by.
#[derive(Clone, Copy, Debug)]
pub struct Judge<'a> {
    pub drivetrain: &'a Drivetrain,
    pub objective: Objective,
    pub ev: &'a ElectricVehicle,
}

impl Judge<'_> {
    /// The reward of `decision` from gas volume `volume_m3` holding
    /// `energy_j` over `duration_s`, and the gas volume and energy it ends at.
    pub fn reward(
        &self,
        volume_m3: f64,
        energy_j: f64,
        inputs: &Inputs,
        decision: &Decision,
        duration_s: f64,
    ) -> (f64, (f64, f64)) {
        let end = self
            .drivetrain
            .step_from(volume_m3, energy_j, inputs, decision, duration_s);
        let limit = self
            .ev
            .regen_limit_j(inputs, duration_s, self.drivetrain.params.tire_radius_m);
        let reward = self.objective.reward(&end.flows, self.ev, limit);
        (reward, (end.volume_m3, end.energy_j))
    }

    /// The index of the best of `options` from `state` for the next
    /// `duration_s` (the first of equals), given the cost-to-go at the end.
    pub fn best_option(
        &self,
        options: &[Decision],
        state: &State,
        inputs: &Inputs,
        duration_s: f64,
        cost_to_go: impl Fn(f64) -> f64,
    ) -> usize {
        let (volume, energy) = (state.gas_volume_m3, state.stored_energy_j);
        let mut best = (0, f64::NEG_INFINITY);
        for (index, decision) in options.iter().enumerate() {
            let (reward, (end, _)) = self.reward(volume, energy, inputs, decision, duration_s);
            let value = reward + cost_to_go(end);
            if value > best.1 {
                best = (index, value);
            }
        }
        best.0
    }
}
