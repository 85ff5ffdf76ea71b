//! One decision stage's inputs and rewards: what every grid point of the
//! stage shares.

use crate::dp::problem::Problem;
use crate::model::drivetrain::ExactStep;
use crate::model::objective::Objective;
use crate::model::Inputs;

/// One stage's inputs and rewards.
pub(in crate::dp) struct StagePlan {
    pub(super) inputs: Inputs,
    pub(super) duration_s: f64,
    pub(super) regen_limit_j: f64,
    pub(super) open_reward: f64,
    /// The options that engage, with their option index.
    pub(super) steps: Vec<(u8, ExactStep)>,
    /// Bound of the reward's sensitivity to the end energy.
    pub(super) sensitivity: f64,
    /// The reward as a closed-form function of the end energy, for bounds.
    pub(super) curve: RewardCurve,
    /// The reward of every engaged option, when it depends on neither the
    /// start nor the end energy (sensitivity 0).
    pub(super) constant_reward: Option<f64>,
}

impl StagePlan {
    pub(in crate::dp) fn new(problem: &Problem, k: usize, precompute_switch: bool) -> StagePlan {
        let stage = &problem.stages[k];
        let inputs = stage.inputs();
        let dt = &problem.drivetrain;
        let regen_limit_j =
            problem
                .ev
                .regen_limit_j(&inputs, stage.duration_s, dt.params.tire_radius_m);
        let open = dt.step_energies(&inputs, stage.duration_s, None, 0.0, 0.0);
        let steps: Vec<(u8, ExactStep)> = problem
            .options
            .iter()
            .enumerate()
            .filter_map(|(index, decision)| {
                let step = dt.exact_step(&inputs, decision, stage.duration_s).ok()?;
                let step = if precompute_switch {
                    step.with_switch(dt)
                } else {
                    step
                };
                Some((index as u8, step))
            })
            .collect();
        let pumping = steps.first().is_some_and(|(_, s)| s.is_pumping());
        let curve = RewardCurve::new(problem, &inputs, stage.duration_s, pumping, regen_limit_j);
        let sensitivity = problem.objective.end_energy_sensitivity(
            pumping,
            dt.params.pump_efficiency,
            &problem.ev,
        );
        let constant_reward = (sensitivity == 0.0).then(|| {
            steps.first().map_or(0.0, |(_, step)| {
                let delta = dt.step_energies(&inputs, stage.duration_s, Some(step), 0.0, 0.0);
                problem.objective.reward(&delta, &problem.ev, regen_limit_j)
            })
        });
        StagePlan {
            curve,
            constant_reward,
            inputs,
            duration_s: stage.duration_s,
            regen_limit_j,
            open_reward: problem.objective.reward(&open, &problem.ev, regen_limit_j),
            sensitivity,
            steps,
        }
    }

    /// The reward of the open clutch.
    pub(in crate::dp) fn open_reward(&self) -> f64 {
        self.open_reward
    }

    /// Whether any option engages: otherwise the stage has no decision.
    pub(in crate::dp) fn has_decision(&self) -> bool {
        !self.steps.is_empty()
    }

    pub(super) fn reward(
        &self,
        problem: &Problem,
        step: &ExactStep,
        start_j: f64,
        end_j: f64,
    ) -> f64 {
        let delta = problem.drivetrain.step_energies(
            &self.inputs,
            self.duration_s,
            Some(step),
            start_j,
            end_j,
        );
        problem
            .objective
            .reward(&delta, &problem.ev, self.regen_limit_j)
    }
}

/// The reward of a step as a function of its start and end stored energy,
/// in closed form: the same arithmetic as [`Objective::reward`] of
/// [`crate::model::Drivetrain::step_energies`] for one stage and direction,
/// without the bookkeeping of every energy flow. Used for bounds only, with
/// a margin for rounding; exact values always come from the model.
#[derive(Clone, Copy, Debug)]
pub(super) enum RewardCurve {
    /// `slope * (end - start)`.
    Linear(f64),
    /// Battery objective while pumping: the motor regenerates what the
    /// PHHS leaves of the braking, up to its limit.
    BatteryPumping {
        demanded_j: f64,
        pump_efficiency: f64,
        motor_efficiency: f64,
        regen_limit_j: f64,
    },
    /// Battery objective while motoring: the motor supplies what the PHHS
    /// leaves of the traction.
    BatteryMotoring {
        demanded_j: f64,
        pump_efficiency: f64,
        motor_efficiency: f64,
    },
}

impl RewardCurve {
    pub(super) fn new(
        problem: &Problem,
        inputs: &Inputs,
        duration_s: f64,
        pumping: bool,
        regen_limit_j: f64,
    ) -> Self {
        let params = problem.params();
        let eta = params.pump_efficiency;
        let demanded_j =
            (inputs.torque_demand_nm * inputs.speed_mps / params.tire_radius_m).abs() * duration_s;
        let motor_efficiency = problem.ev.motor_efficiency;
        match (problem.objective, pumping) {
            (Objective::Recovered, true) => RewardCurve::Linear(1.0),
            (Objective::Recovered, false) | (Objective::Reused, true) => RewardCurve::Linear(0.0),
            (Objective::Reused, false) => RewardCurve::Linear(-eta),
            (Objective::Battery, true) => RewardCurve::BatteryPumping {
                demanded_j,
                pump_efficiency: eta,
                motor_efficiency,
                regen_limit_j,
            },
            (Objective::Battery, false) => RewardCurve::BatteryMotoring {
                demanded_j,
                pump_efficiency: eta,
                motor_efficiency,
            },
        }
    }

    pub(super) fn at(&self, start_j: f64, end_j: f64) -> f64 {
        match *self {
            RewardCurve::Linear(slope) => slope * (end_j - start_j),
            RewardCurve::BatteryPumping {
                demanded_j,
                pump_efficiency,
                motor_efficiency,
                regen_limit_j,
            } => {
                let friction = (demanded_j - (end_j - start_j) / pump_efficiency).max(0.0);
                motor_efficiency * friction.min(regen_limit_j)
            }
            RewardCurve::BatteryMotoring {
                demanded_j,
                pump_efficiency,
                motor_efficiency,
            } => -(demanded_j - (start_j - end_j) * pump_efficiency).max(0.0) / motor_efficiency,
        }
    }
}
