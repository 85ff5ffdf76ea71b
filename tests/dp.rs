//! The optimiser against its definition, its baselines and the FMU model.

use std::path::Path;
use std::sync::OnceLock;

use phhs::dp::bake::{self, policy_problems, train_policy, PREDICTIONS_FILE_NAME, TABLE_DIR};
use phhs::dp::forward::{constant_option, dp_forward, fixed, paper_fixed_decision, policy_run};
use phhs::dp::{solve, solve_reference, Problem, Solution};
use phhs::model::control::policy::Policy;
use phhs::model::cycles::SpeedTrace;
use phhs::model::objective::Objective;
use phhs::model::tables::{self, schedule_file_name, POLICY_FILE_NAME};
use phhs::model::{ControlMode, Cycle, Inputs, Model, Notices, Params};
use phhs::variables::names;

/// The policy's training problems for both cycles (each at the policy's
/// speed scales), solved once for all tests; the unscaled ones are the
/// baked cycles.
fn training() -> &'static Vec<(Problem, Solution)> {
    static SOLVED: OnceLock<Vec<(Problem, Solution)>> = OnceLock::new();
    SOLVED.get_or_init(|| {
        let traces: Vec<SpeedTrace> = Cycle::ALL.iter().map(|&c| SpeedTrace::builtin(c)).collect();
        policy_problems(&Params::default(), &traces)
            .unwrap()
            .into_iter()
            .map(|p| {
                let s = solve(&p, 2);
                (p, s)
            })
            .collect()
    })
}

/// The solved baked problem of `cycle`.
fn baked(cycle: Cycle) -> &'static (Problem, Solution) {
    let stages = phhs::dp::road_load(&Params::default()).stages(&SpeedTrace::builtin(cycle));
    training()
        .iter()
        .find(|(p, _)| p.stages == stages)
        .expect("the unscaled cycle is among the training problems")
}

fn cycle_problem(cycle: Cycle, grid: usize, objective: Objective) -> Problem {
    Problem::for_cycle(
        &Params::default(),
        &SpeedTrace::builtin(cycle),
        1.0,
        grid,
        objective,
    )
    .unwrap()
}

#[test]
fn fast_solver_equals_the_reference_bit_for_bit_on_any_thread_count() {
    for objective in Objective::ALL {
        let full = cycle_problem(Cycle::Udds, 60, objective);
        let problem = Problem {
            stages: full.stages[160..400].to_vec(),
            ..full
        };
        let reference = solve_reference(&problem);
        assert_eq!(solve(&problem, 1), reference, "{objective:?}, 1 thread");
        assert_eq!(solve(&problem, 3), reference, "{objective:?}, 3 threads");
    }
}

#[test]
fn fast_solver_equals_the_reference_over_a_whole_cycle() {
    // Every stage of UDDS: the shifted bounds, the window ends, the known
    // ends shared between options and the level cells all occur.
    for objective in Objective::ALL {
        let problem = cycle_problem(Cycle::Udds, 150, objective);
        assert_eq!(
            solve(&problem, 2),
            solve_reference(&problem),
            "{objective:?}"
        );
    }
}

/// Every sequence of `options` over the stages of `problem`, by the model's
/// step function: the best objective.
fn exhaustive_best(problem: &Problem) -> f64 {
    fn search(problem: &Problem, k: usize, gas: (f64, f64)) -> f64 {
        if k == problem.stages.len() {
            return 0.0;
        }
        let judge = problem.judge();
        let stage = &problem.stages[k];
        let inputs = stage.inputs();
        problem
            .options
            .iter()
            .map(|d| {
                let (reward, end) = judge.reward(gas.0, gas.1, &inputs, d, stage.duration_s);
                reward + search(problem, k + 1, end)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    }
    let start = problem.drivetrain.initial_state();
    search(problem, 0, (start.gas_volume_m3, start.stored_energy_j))
}

#[test]
fn dp_equals_exhaustive_search_on_a_small_problem() {
    // Seven UDDS stages of braking then traction, starting half charged,
    // with the battery objective: hydraulic against electric regeneration,
    // the regeneration limit and the accumulator capacity all matter.
    let params = Params {
        initial_pressure_pa: 20e6,
        ..Params::default()
    };
    let full = Problem::for_cycle(
        &params,
        &SpeedTrace::builtin(Cycle::Udds),
        1.0,
        4000,
        Objective::Battery,
    )
    .unwrap();
    let problem = Problem {
        stages: full.stages[181..188].to_vec(),
        ..full
    }
    .with_options(&[0, 1, 14, 20, 27, 40]);
    let best = exhaustive_best(&problem);
    let solution = solve(&problem, 1);
    let forward = dp_forward(&problem, &solution).totals.objective_j;
    let start = problem.drivetrain.initial_state().gas_volume_m3;
    // The forward pass is one of the sequences searched: it cannot beat the
    // best, and it finds it.
    assert!(forward <= best + 1e-9 * best.abs(), "{forward} > {best}");
    assert!(
        (forward - best).abs() <= 1e-9 * best.abs(),
        "{forward} vs {best}"
    );
    // The DP's own value differs by the interpolation error of the grid.
    let value = solution.value_from(start);
    assert!((value - best).abs() < 1.0, "DP value {value} vs {best}");
}

#[test]
fn dp_beats_every_constant_option_and_the_fixed_rule() {
    for cycle in Cycle::ALL {
        let (problem, solution) = baked(cycle);
        let dp = dp_forward(problem, solution);
        // The interpolation error: what the forward pass finds beyond the
        // DP's own estimate of the optimum.
        let start = problem.drivetrain.initial_state().gas_volume_m3;
        let tolerance = (dp.totals.objective_j - solution.value_from(start)).abs();
        assert!(
            tolerance < 5e3,
            "{cycle:?}: interpolation error {tolerance} J"
        );
        let reused = dp.totals.energy.reused_j;
        for option in 1..problem.options.len() {
            let constant = constant_option(problem, option).totals.energy.reused_j;
            assert!(
                reused >= constant - tolerance,
                "{cycle:?} option {option}: {reused} < {constant}"
            );
        }
        let paper = fixed(problem, paper_fixed_decision(cycle))
            .totals
            .energy
            .reused_j;
        assert!(reused > paper, "{cycle:?}: {reused} <= {paper}");
        let defaults = Params::default();
        let rule = phhs::model::Decision {
            engage: true,
            displacement_m3_per_rev: defaults.fixed_displacement_m3_per_rev,
            ratio: defaults.fixed_ratio,
        };
        assert!(reused > fixed(problem, rule).totals.energy.reused_j);
    }
}

#[test]
fn grid_refinement_converges() {
    let coarse = cycle_problem(Cycle::Jp1015, 1000, Objective::Reused);
    let fine = cycle_problem(Cycle::Jp1015, 4000, Objective::Reused);
    let a = dp_forward(&coarse, &solve(&coarse, 2))
        .totals
        .energy
        .reused_j;
    let b = dp_forward(&fine, &solve(&fine, 2)).totals.energy.reused_j;
    let change = (b - a) / b;
    assert!(
        change.abs() < 1e-3,
        "1000 -> 4000 points changes reused energy by {change}"
    );
}

#[test]
fn baked_tables_are_what_the_optimiser_produces() {
    let baked = bake::bake_with(&Params::default(), |problem| {
        training()
            .iter()
            .find(|(p, _)| p.stages == problem.stages && p.objective == problem.objective)
            .map(|(_, s)| s.clone())
            .unwrap_or_else(|| solve(problem, 2))
    })
    .unwrap();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(TABLE_DIR);
    let stale = bake::stale_files(&dir, &baked);
    assert!(
        stale.is_empty(),
        "stale DP tables {stale:?}: run `cargo xtask dp --bake`"
    );
    for cycle in Cycle::ALL {
        let file = baked
            .files
            .iter()
            .find(|(n, _)| *n == schedule_file_name(cycle))
            .unwrap();
        assert_eq!(
            tables::baked_schedule_bytes(cycle),
            file.1.as_slice(),
            "embedded {cycle:?}"
        );
    }
    let policy = baked
        .files
        .iter()
        .find(|(n, _)| n == POLICY_FILE_NAME)
        .unwrap();
    assert_eq!(tables::baked_policy_bytes(), policy.1.as_slice());
}

/// The energies the optimiser predicts for a dpSchedule run of `cycle`.
fn predicted(cycle: Cycle) -> (f64, f64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(TABLE_DIR)
        .join(PREDICTIONS_FILE_NAME);
    let text = std::fs::read_to_string(path).unwrap();
    let section = &text[text.find(&format!("\"{}\"", cycle.name())).unwrap()..];
    let schedule = &section[section.find("\"schedule\"").unwrap()..];
    let number = |key: &str| -> f64 {
        let at = schedule.find(&format!("\"{key}\": ")).unwrap() + key.len() + 4;
        let end = schedule[at..].find([',', '}']).unwrap();
        schedule[at..at + end].parse().unwrap()
    };
    (number("reused_j"), number("recovered_j"))
}

/// Steps a dpSchedule model through the stages of `cycle` in communication
/// steps of `step_s`, inputs held per stage; returns the model and the
/// notices raised.
fn run_schedule(
    params: Params,
    cycle: Cycle,
    step_s: f64,
    speed_offset_mps: f64,
) -> (Model, Notices) {
    let mut model = Model::new(params);
    model.check().unwrap();
    let stages = phhs::dp::road_load(&params).stages(&SpeedTrace::builtin(cycle));
    let per_stage = (1.0 / step_s).round() as usize;
    let mut raised = Notices::NONE;
    let mut ticks = 0u64;
    for stage in &stages {
        model.inputs = Inputs {
            speed_mps: stage.speed_mps + speed_offset_mps,
            ..stage.inputs()
        };
        for _ in 0..per_stage {
            let notices = model.step(ticks as f64 * step_s, step_s);
            for n in notices.iter() {
                assert!(!raised.contains(n), "{n:?} raised twice");
                raised.insert(n);
            }
            ticks += 1;
        }
    }
    (model, raised)
}

fn schedule_params(cycle: Cycle) -> Params {
    Params {
        control_mode: ControlMode::DpSchedule,
        control_cycle: cycle,
        ..Params::default()
    }
}

#[test]
fn model_in_dp_schedule_reproduces_the_predicted_energies() {
    for cycle in Cycle::ALL {
        let (reused, recovered) = predicted(cycle);
        for step_s in [1.0, 0.1] {
            let (model, raised) = run_schedule(schedule_params(cycle), cycle, step_s, 0.0);
            assert!(raised.is_empty(), "{cycle:?} at {step_s} s: {raised:?}");
            let e = model.state.energy;
            let within = |a: f64, b: f64| (a - b).abs() <= 5e-3 * b;
            assert!(
                within(e.reused_j, reused),
                "{cycle:?} {step_s} s: reused {} vs {reused}",
                e.reused_j
            );
            assert!(
                within(e.recovered_j, recovered),
                "{cycle:?} {step_s} s: recovered {} vs {recovered}",
                e.recovered_j
            );
        }
    }
}

#[test]
fn dp_schedule_notices_departures_once() {
    let params = schedule_params(Cycle::Jp1015);
    let (model, raised) = run_schedule(params, Cycle::Jp1015, 1.0, 2.0);
    assert_eq!(raised, Notices::DEPARTED_FROM_CYCLE);
    let message = names::notice(&model.notice(Notices::DEPARTED_FROM_CYCLE), 0.0);
    assert!(
        message.contains("jp1015") && message.contains("departs"),
        "{message}"
    );

    let changed = Params {
        pump_efficiency: 0.9,
        ..params
    };
    let (model, raised) = run_schedule(changed, Cycle::Jp1015, 1.0, 0.0);
    assert_eq!(raised, Notices::PARAMETERS_DIFFER);
    let message = names::notice(&model.notice(Notices::PARAMETERS_DIFFER), 0.0);
    assert!(
        message.contains("pump.efficiency") && message.contains("0.95"),
        "{message}"
    );

    let mut model = Model::new(params);
    let end = 661.0;
    assert!(model.step(end, 1.0).contains(Notices::PAST_END_OF_CYCLE));
    assert!(model.step(end + 1.0, 1.0).is_empty(), "raised once");
}

#[test]
fn dp_modes_pass_the_model_check() {
    for mode in [ControlMode::DpSchedule, ControlMode::DpPolicy] {
        for cycle in Cycle::ALL {
            let params = Params {
                control_mode: mode,
                control_cycle: cycle,
                ..Params::default()
            };
            Model::new(params).check().unwrap();
        }
    }
}

#[test]
fn policy_left_out_cycle_beats_the_fixed_rule_and_reaches_90_percent_of_dp() {
    for (train, test) in [(Cycle::Udds, Cycle::Jp1015), (Cycle::Jp1015, Cycle::Udds)] {
        let stages = |c: Cycle, p: &Problem| p.cycle_name.starts_with(c.name());
        let solved: Vec<(&Problem, &Solution)> = training()
            .iter()
            .filter(|(p, _)| stages(train, p))
            .map(|(p, s)| (p, s))
            .collect();
        assert_eq!(solved.len(), 3);
        let policy = Policy::new(train_policy(train.name(), &solved)).unwrap();
        let (problem, solution) = baked(test);
        let reused = policy_run(problem, &policy).totals.energy.reused_j;
        let optimum = dp_forward(problem, solution).totals.energy.reused_j;
        let paper = fixed(problem, paper_fixed_decision(test))
            .totals
            .energy
            .reused_j;
        assert!(
            reused > paper,
            "{train:?} -> {test:?}: {reused} <= fixed {paper}"
        );
        assert!(
            reused >= 0.9 * optimum,
            "{train:?} -> {test:?}: {reused} < 90 % of {optimum}"
        );
    }
}

#[test]
fn model_in_dp_policy_runs_without_a_known_cycle() {
    let params = Params {
        control_mode: ControlMode::DpPolicy,
        ..Params::default()
    };
    let mut model = Model::new(params);
    model.check().unwrap();
    // A made-up drive: accelerate, cruise, brake, twice.
    let mut t = 0.0;
    for (torque, seconds) in [
        (1500.0, 8),
        (300.0, 20),
        (-1500.0, 8),
        (1200.0, 8),
        (-1200.0, 8),
    ] {
        for _ in 0..seconds {
            model.inputs = Inputs {
                speed_mps: 8.0,
                torque_demand_nm: torque,
                ..Inputs::default()
            };
            assert!(model.step(t, 1.0).is_empty());
            t += 1.0;
        }
    }
    let e = model.state.energy;
    assert!(e.recovered_j > 0.0 && e.reused_j > 0.0, "{e:?}");
}
