//! Runs over a cycle: the DP forward pass, the schedule and policy as the FMU
//! runs them, and the baselines they are compared with. Every run steps the
//! model's own step function stage by stage and records what a solve reports
//! (docs/model.md, "Dynamic programming"): the decision, pressure and
//! energies per stage, and the totals.

use super::backward::Solution;
use super::problem::Problem;
use crate::model::control::policy::Policy;
use crate::model::control::schedule::{self, Schedule};
use crate::model::{Cycle, Decision, Energies, Inputs, Mode, State};

/// One stage of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageRecord {
    pub stage: usize,
    pub time_s: f64,
    pub duration_s: f64,
    pub speed_mps: f64,
    pub torque_demand_nm: f64,
    /// The option index, when the decision is one of the DP options.
    pub option: Option<usize>,
    /// The commanded displacement and ratio (0 with the clutch open).
    pub displacement_m3_per_rev: f64,
    pub ratio: f64,
    /// The mode and effective displacement at the start of the stage.
    pub mode: Mode,
    pub effective_displacement_m3_per_rev: f64,
    pub start_pressure_pa: f64,
    pub end_pressure_pa: f64,
    pub end_volume_m3: f64,
    /// Energy flows of the stage.
    pub delta: Energies,
    /// Battery energy of the EV in the stage.
    pub battery_j: f64,
}

/// Totals of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Totals {
    pub energy: Energies,
    /// EV battery energy with the PHHS.
    pub battery_j: f64,
    /// EV battery energy of the same cycle without the PHHS (clutch open).
    pub ev_only_battery_j: f64,
    /// Energy left in the accumulator at the end.
    pub stored_at_end_j: f64,
    /// The objective summed over the stages.
    pub objective_j: f64,
}

impl Totals {
    /// `recovered / braking`.
    pub fn recovery_efficiency(&self) -> f64 {
        self.energy.recovery_efficiency()
    }

    /// `reused / braking`: the share of the braking energy that comes back
    /// to the wheels.
    pub fn reuse_efficiency(&self) -> f64 {
        ratio(self.energy.reused_j, self.energy.braking_j)
    }

    /// `reused / recovered`: the accumulator round trip as used.
    pub fn round_trip_efficiency(&self) -> f64 {
        ratio(self.energy.reused_j, self.energy.recovered_j)
    }

    /// Battery energy saved against the EV without the PHHS, as a fraction.
    pub fn battery_saving(&self) -> f64 {
        ratio(
            self.ev_only_battery_j - self.battery_j,
            self.ev_only_battery_j,
        )
    }
}

fn ratio(a: f64, b: f64) -> f64 {
    if b != 0.0 {
        a / b
    } else {
        0.0
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub records: Vec<StageRecord>,
    pub totals: Totals,
}

/// What a decision rule sees at the start of a stage.
pub struct StageStart<'a> {
    pub stage: usize,
    pub time_s: f64,
    pub inputs: &'a Inputs,
    pub state: &'a State,
}

/// Runs `problem`'s cycle from the initial state; `step` advances the
/// state over one stage and returns the decision it took (with its option
/// index when it has one).
pub fn run_with(
    problem: &Problem,
    mut step: impl FnMut(&StageStart, &mut State) -> (Option<usize>, Decision),
) -> Run {
    let dt = &problem.drivetrain;
    let acc = &dt.accumulator;
    let mut state = dt.initial_state();
    let mut records = Vec::with_capacity(problem.stages.len());
    let mut totals = Totals::default();
    let mut time_s = 0.0;
    for (k, stage) in problem.stages.iter().enumerate() {
        let inputs = stage.inputs();
        let before = state;
        let start = StageStart {
            stage: k,
            time_s,
            inputs: &inputs,
            state: &before,
        };
        let (option, decision) = step(&start, &mut state);
        let mut delta = state.energy;
        subtract(&mut delta, &before.energy);
        let point = dt.operating_point(&before, &inputs, &decision);
        let limit = problem
            .ev
            .regen_limit_j(&inputs, stage.duration_s, dt.params.tire_radius_m);
        let battery_j = problem.ev.battery_j(&delta, limit);
        let open = dt.step_energies(&inputs, stage.duration_s, None, 0.0, 0.0);
        totals.ev_only_battery_j += problem.ev.battery_j(&open, limit);
        totals.battery_j += battery_j;
        totals.objective_j += problem.objective.reward(&delta, &problem.ev, limit);
        records.push(StageRecord {
            stage: k,
            time_s,
            duration_s: stage.duration_s,
            speed_mps: stage.speed_mps,
            torque_demand_nm: stage.torque_demand_nm,
            option,
            displacement_m3_per_rev: if decision.engage {
                decision.displacement_m3_per_rev
            } else {
                0.0
            },
            ratio: if decision.engage { decision.ratio } else { 0.0 },
            mode: point.mode,
            effective_displacement_m3_per_rev: point.displacement_m3_per_rev,
            start_pressure_pa: acc.pressure_at(before.gas_volume_m3),
            end_pressure_pa: acc.pressure_at(state.gas_volume_m3),
            end_volume_m3: state.gas_volume_m3,
            delta,
            battery_j,
        });
        time_s += stage.duration_s;
    }
    totals.energy = state.energy;
    totals.stored_at_end_j = acc.energy_at(state.gas_volume_m3);
    Run { records, totals }
}

fn subtract(a: &mut Energies, b: &Energies) {
    a.braking_j -= b.braking_j;
    a.recovered_j -= b.recovered_j;
    a.reused_j -= b.reused_j;
    a.friction_j -= b.friction_j;
    a.traction_j -= b.traction_j;
    a.motor_j -= b.motor_j;
    a.losses_j -= b.losses_j;
    a.discharged_j -= b.discharged_j;
}

/// Runs a decision rule that picks one decision per stage.
pub fn run_decisions(
    problem: &Problem,
    mut decide: impl FnMut(&StageStart) -> (Option<usize>, Decision),
) -> Run {
    run_with(problem, |start, state| {
        let (option, decision) = decide(start);
        let stage = &problem.stages[start.stage];
        problem
            .drivetrain
            .advance(state, start.inputs, &decision, stage.duration_s);
        (option, decision)
    })
}

/// The DP forward pass: from the initial state, at every stage the option
/// that is best at the true state given the cost-to-go of `solution`.
pub fn dp_forward(problem: &Problem, solution: &Solution) -> Run {
    let judge = problem.judge();
    run_decisions(problem, |start| {
        if solution.decision_index[start.stage].is_none() {
            return (Some(0), Decision::CLUTCH_OPEN);
        }
        let duration = problem.stages[start.stage].duration_s;
        let option =
            judge.best_option(&problem.options, start.state, start.inputs, duration, |v| {
                solution.cost_after(start.stage, v)
            });
        (Some(option), problem.options[option])
    })
}

/// One option held over the whole cycle.
pub fn constant_option(problem: &Problem, option: usize) -> Run {
    let decision = problem.options[option];
    run_decisions(problem, |_| (Some(option), decision))
}

/// The paper's "without DP" rule for `cycle`
/// (docs/model.md, "Controller modes"): 0.035 L/rev at
/// ratio 2.5 on UDDS, 0.02 L/rev at 2.5 on 10-15.
pub fn paper_fixed_decision(cycle: Cycle) -> Decision {
    let displacement = match cycle {
        Cycle::Udds => 0.035e-3,
        Cycle::Jp1015 => 0.02e-3,
    };
    Decision {
        engage: true,
        displacement_m3_per_rev: displacement,
        ratio: 2.5,
    }
}

/// A fixed decision held over the whole cycle.
pub fn fixed(problem: &Problem, decision: Decision) -> Run {
    run_decisions(problem, |_| (None, decision))
}

/// The baked schedule run as the FMU runs it: its step function over each
/// stage, split into communication steps of `step_s`.
pub fn schedule_run(problem: &Problem, schedule: &Schedule, step_s: f64) -> Run {
    let dt = &problem.drivetrain;
    run_with(problem, |start, state| {
        let stage = &problem.stages[start.stage];
        let steps = (stage.duration_s / step_s).round().max(1.0) as usize;
        let mut decision = Decision::CLUTCH_OPEN;
        let mut option = None;
        for i in 0..steps {
            let t = start.time_s + i as f64 * stage.duration_s / steps as f64;
            schedule::step(
                schedule,
                dt,
                state,
                start.inputs,
                t,
                stage.duration_s / steps as f64,
                0.0,
            );
            if i == 0 {
                option = state
                    .control
                    .latched_stage
                    .map(|_| usize::from(state.control.latched_option));
                decision = option.map_or(Decision::CLUTCH_OPEN, |o| schedule.options()[o]);
            }
        }
        (option, decision)
    })
}

/// The policy run as the FMU runs it, one decision per stage.
pub fn policy_run(problem: &Problem, policy: &Policy) -> Run {
    let dt = &problem.drivetrain;
    run_decisions(problem, |start| {
        let option = policy.decide(dt, start.state, start.inputs);
        (Some(option), policy.table().header.options[option])
    })
}
