//! Thousands of random FMI call sequences through the C ABI, judged by the
//! oracle in `robust/driver.rs`: no crash, no escaped panic, the status the
//! standard requires, rejected calls leave values unchanged, outputs stay
//! finite and physical.
//!
//! `PROPTEST_CASES` raises the number of sequences (default 2000).

use proptest::prelude::*;
use proptest::test_runner::Config;

use crate::support::driver::{decode, run_program};
use crate::support::host::api;

fn config() -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    Config {
        cases,
        // Failures print the decoded program; no regression files in the tree.
        failure_persistence: None,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_call_sequences_keep_every_invariant(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        if let Err(problem) = run_program(api(), &bytes) {
            prop_assert!(false, "{}\nprogram bytes: {:?}", problem, bytes);
        }
    }
}

/// A sequence the random search found: control.mode = dpSchedule, then a
/// run of 10 s steps with the inputs left at zero. The schedule gives notice
/// once the cycle it was baked for moves off: fmi2Warning in the middle of
/// the run, a step done all the same.
#[test]
fn a_dp_schedule_run_warns_mid_run_when_it_leaves_its_cycle() {
    let bytes = [
        0, 218, 11, 0, 0, 232, 62, 85, 238, 26, 0, 0, 2, 0, 0, 99, 114, 0, 0, 0, 0, 2, 0, 0, 22, 3,
        0, 0, 0, 0, 4, 2, 173,
    ];
    let transcript = run_program(api(), &bytes).unwrap_or_else(|problem| panic!("{problem}"));
    assert!(
        transcript
            .lines()
            .any(|l| l.starts_with("Run(") && l.ends_with("-> fmi2Warning")),
        "{transcript}"
    );
}

fn pseudo_random_programs(count: usize) -> Vec<Vec<u8>> {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    (0..count)
        .map(|_| {
            (0..400)
                .map(|_| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    (seed >> 24) as u8
                })
                .collect()
        })
        .collect()
}

/// The decoder reaches every kind of call, so the sequences above are not
/// stuck in one corner of the interface.
#[test]
fn programs_reach_every_kind_of_call() {
    let mut seen = std::collections::BTreeSet::new();
    for bytes in pseudo_random_programs(300) {
        for op in decode(&bytes) {
            let name = format!("{op:?}");
            seen.insert(name.split('(').next().unwrap_or("").to_string());
        }
    }
    assert_eq!(seen.len(), 27, "{seen:?}");
}

/// The programs get deep into the state machine: most good calls succeed,
/// and steps, restored states and deserialized blobs are common, besides
/// the rejected calls.
#[test]
fn programs_reach_deep_states() {
    let programs = pseudo_random_programs(300);
    let mut transcript = String::new();
    for bytes in &programs {
        transcript += &run_program(api(), bytes).unwrap_or_else(|problem| panic!("{problem}"));
    }
    let count = |prefix: &str, status: &str| {
        transcript
            .lines()
            .filter(|l| l.starts_with(prefix) && l.ends_with(status))
            .count()
    };
    let counts = [
        (
            "good steps",
            count("DoStep", "-> fmi2OK") + count("Run", "-> fmi2OK"),
        ),
        ("refused steps", count("DoStep", "-> fmi2Error")),
        ("restored states", count("SetState(", "-> fmi2OK")),
        ("deserialized blobs", count("Deserialize", "-> fmi2OK")),
        ("refused blobs", count("Deserialize", "-> fmi2Error")),
        ("accepted sets", count("SetReal", "-> fmi2OK")),
        ("refused sets", count("SetReal", "-> fmi2Error")),
        ("terminations", count("Terminate", "-> fmi2OK")),
        ("resets", count("Reset", "-> fmi2OK")),
    ];
    let thin: Vec<_> = counts.iter().filter(|(_, n)| *n < 30).collect();
    assert!(
        thin.is_empty(),
        "too rare in {} programs: {thin:?}; all: {counts:?}",
        programs.len()
    );
}
