//! Time as importers keep it: accumulated step sizes, residual steps,
//! start times other than 0, and `fmi2Reset` after an error.

use super::super::master::{fingerprint, run, set_inputs, stage_inputs, started};
use super::super::test_support::*;
use super::*;
use crate::model::{ControlMode, Cycle};

/// Every control mode, with the cycle it runs on.
const MODES: [(ControlMode, Cycle); 5] = [
    (ControlMode::Fixed, Cycle::Udds),
    (ControlMode::DpSchedule, Cycle::Udds),
    (ControlMode::DpSchedule, Cycle::Jp1015),
    (ControlMode::DpPolicy, Cycle::Jp1015),
    (ControlMode::External, Cycle::Udds),
];

fn last_successful_time(inst: &mut Instance) -> f64 {
    let mut time = f64::NAN;
    assert_eq!(
        inst.get_real_status(StatusKind::LastSuccessfulTime, Ok(&mut time)),
        Status::Ok
    );
    time
}

#[test]
fn an_accumulating_master_runs_to_the_stop_time_in_every_mode() {
    for (mode, cycle) in MODES {
        for (h, steps) in [(0.1, 3000), (0.01, 100_000)] {
            let stop_s = f64::from(steps) * h;
            // The 10^5 steps of 0.01 s go past the end of JP 10-15 (660 s).
            let cycle = if stop_s > 660.0 { Cycle::Udds } else { cycle };
            let stages = stage_inputs(cycle, mode);
            let (mut inst, lines) = started(mode, cycle, 0.0, stop_s);
            let statuses = run(&mut inst, &stages, 0.0, h, steps);
            assert_eq!(
                statuses.len(),
                steps as usize + 1,
                "{mode:?}: a residual step"
            );
            assert!(
                statuses.iter().all(|&s| s == Status::Ok),
                "{mode:?} {cycle:?} {h} s: {:?}",
                lines.messages()
            );
            assert_eq!(last_successful_time(&mut inst), stop_s);
            assert_eq!(inst.clock().now_ticks, (stop_s * 1e9) as i64);
        }
    }
}

#[test]
fn the_masters_rounding_does_not_reach_the_physics() {
    // Communication points summed or computed as multiples of the step
    // give the same ticks, so the very same run.
    for (mode, cycle) in MODES {
        let stages = stage_inputs(cycle, mode);
        let (mut summed, _) = started(mode, cycle, 0.0, 300.0);
        run(&mut summed, &stages, 0.0, 0.1, 3000);
        let (mut multiples, _) = started(mode, cycle, 0.0, 300.0);
        for k in 0..3000u32 {
            let inputs = stages[(k / 10) as usize];
            set_inputs(&mut multiples, &inputs);
            let point_s = f64::from(k) * 0.1;
            assert_eq!(multiples.do_step(point_s, 0.1, true), Status::Ok);
        }
        assert!(
            fingerprint(&mut summed) == fingerprint(&mut multiples),
            "{mode:?}"
        );
    }
}

/// Every energy of `a` within `relative` of that of `b`.
fn same_energies(a: &mut Instance, b: &mut Instance, relative: f64) -> bool {
    let energies = crate::variables::VARIABLES
        .iter()
        .filter(|v| v.name.starts_with("energy.") || v.name == "accumulator.energy")
        .map(|v| crate::variables::value_reference(v.name).unwrap())
        .collect::<Vec<u32>>();
    let read = |inst: &mut Instance| {
        let mut values = vec![0.0; energies.len()];
        assert_eq!(inst.get_real(Ok(&energies), Ok(&mut values)), Status::Ok);
        values
    };
    let (a, b) = (read(a), read(b));
    a.iter()
        .zip(&b)
        .all(|(x, y)| (x - y).abs() <= relative * y.abs())
}

#[test]
fn a_masters_drift_across_a_stage_boundary_is_no_stage() {
    // 1 ms steps summed over 200 s drift some 10 ns off the multiples of
    // 1 ms, so steps end a few ns past stage boundaries; from 3600.5 s,
    // 0.1 s steps over the whole of JP 10-15 do too. The slivers are
    // no stages: no decision taken from the inputs of the stage before,
    // no notice, the energies of the run on exact multiples.
    let mode = ControlMode::DpSchedule;
    for (cycle, start_s, h, steps) in [
        (Cycle::Udds, 0.0, 1e-3, 200_000u32),
        (Cycle::Jp1015, 3600.5, 0.1, 6600),
    ] {
        let stages = stage_inputs(cycle, mode);
        let seconds = f64::from(steps) * h;
        let (mut summed, _) = started(mode, cycle, start_s, start_s + seconds);
        let statuses = run(&mut summed, &stages, start_s, h, steps);
        assert!(statuses.iter().all(|&s| s == Status::Ok), "{cycle:?}");
        let (mut exact, _) = started(mode, cycle, 0.0, seconds);
        let per_stage = (1.0 / h).round() as u32;
        for k in 0..steps {
            set_inputs(&mut exact, &stages[(k / per_stage) as usize]);
            assert_eq!(exact.do_step(f64::from(k) * h, h, true), Status::Ok);
        }
        assert!(same_energies(&mut summed, &mut exact, 1e-9), "{cycle:?}");
    }
}

#[test]
fn a_run_from_another_start_time_is_the_same_run() {
    // The stage of dpSchedule counts from the start of the run; the
    // other modes do not depend on time at all. With the inputs shifted
    // by the start time, every output is the same to the bit.
    for (mode, cycle) in MODES {
        let stages = stage_inputs(cycle, mode);
        let (mut from_zero, _) = started(mode, cycle, 0.0, 300.0);
        run(&mut from_zero, &stages, 0.0, 0.1, 3000);
        let expected = fingerprint(&mut from_zero);
        for start_s in [100.0, 0.25, 3600.5] {
            let (mut inst, _) = started(mode, cycle, start_s, start_s + 300.0);
            let statuses = run(&mut inst, &stages, start_s, 0.1, 3000);
            assert!(
                statuses.iter().all(|&s| s == Status::Ok),
                "{mode:?} from {start_s} s"
            );
            assert!(
                fingerprint(&mut inst) == expected,
                "{mode:?} from {start_s} s"
            );
            assert_eq!(last_successful_time(&mut inst), start_s + 300.0);
        }
    }
}

#[test]
fn notices_give_their_time_on_the_importers_axis() {
    let cycle = Cycle::Jp1015;
    let mode = ControlMode::DpSchedule;
    let mut stages = stage_inputs(cycle, mode);
    let end = stages.len();
    // Off the cycle from stage 30, and on past its end.
    for inputs in &mut stages[30..] {
        inputs.speed_mps += 3.0;
    }
    stages.extend_from_within(end - 5..);
    for (start_s, departure, past_end) in [
        (0.0, "at t = 30.000 s the vehicle", "(at t = 660.000 s)"),
        (
            100.0,
            "at t = 130.000 s (30.000 s into the run) the vehicle",
            "(at t = 760.000 s (660.000 s into the run))",
        ),
    ] {
        let (mut inst, lines) = started(mode, cycle, start_s, start_s + 665.0);
        let warnings_only = [Some("logWarning".to_owned())];
        assert_eq!(inst.set_debug_logging(true, Ok(&warnings_only)), Status::Ok);
        let logged = || lines.take();
        let statuses = run(&mut inst, &stages, start_s, 1.0, 665);
        let warnings: Vec<usize> = (0..statuses.len())
            .filter(|&k| statuses[k] == Status::Warning)
            .collect();
        assert_eq!(warnings, [30, 660], "{start_s}");
        let messages: Vec<String> = logged().into_iter().map(|(_, _, m)| m).collect();
        assert_eq!(messages.len(), 2, "{messages:?}");
        assert!(messages[0].contains(departure), "{}", messages[0]);
        assert!(messages[1].contains(past_end), "{}", messages[1]);
    }
}

#[test]
fn reset_after_an_error_starts_over() {
    for (mode, cycle) in MODES {
        let stages = stage_inputs(cycle, mode);
        let (mut fresh, _) = started(mode, cycle, 0.0, 60.0);
        run(&mut fresh, &stages, 0.0, 0.1, 600);
        let expected = fingerprint(&mut fresh);

        let (mut inst, lines) = started(mode, cycle, 0.0, 60.0);
        run(&mut inst, &stages, 0.0, 0.1, 100);
        // Off-time: fmi2Error, and the error state.
        assert_eq!(inst.do_step(3.0, 0.1, true), Status::Error);
        assert_eq!(inst.lifecycle(), Lifecycle::Error);
        assert!(lines.messages()[0].contains("does not match the FMU time 10 s"));
        assert_eq!(inst.do_step(10.0, 0.1, true), Status::Error);
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.lifecycle(), Lifecycle::Instantiated);
        assert_eq!(inst.clock(), &crate::instance::Clock::default());
        // As freshly instantiated: the default parameters, set again.
        assert_eq!(inst.model().params(), &crate::model::Params::default());
        let vrs = [
            crate::variables::value_reference("control.mode").unwrap(),
            crate::variables::value_reference("control.cycle").unwrap(),
        ];
        let values = [mode as i32, cycle as i32];
        assert_eq!(inst.set_integer(Ok(&vrs), Ok(&values)), Status::Ok);
        assert_eq!(inst.setup_experiment(0.0, Some(60.0)), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        let statuses = run(&mut inst, &stages, 0.0, 0.1, 600);
        assert!(statuses.iter().all(|&s| s == Status::Ok), "{mode:?}");
        assert_eq!(fingerprint(&mut inst), expected, "{mode:?}");
    }
    // From the error state of a refused initialization, too.
    let (mut inst, _) = instance();
    let min_pressure = crate::variables::value_reference("accumulator.minPressure").unwrap();
    assert_eq!(inst.set_real(Ok(&[min_pressure]), Ok(&[1.0])), Status::Ok);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    assert_eq!(inst.exit_initialization_mode(), Status::Error);
    assert_eq!(inst.lifecycle(), Lifecycle::Error);
    assert_eq!(inst.reset(), Status::Ok);
    assert_eq!(inst.lifecycle(), Lifecycle::Instantiated);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    assert_eq!(inst.exit_initialization_mode(), Status::Ok);
}
