//! Decode time of each baked DP table: what a model pays, once, when it
//! first needs its tables (at `fmi2ExitInitializationMode` in the DP modes;
//! see `src/model/tables.rs`, the model owns them and nothing is cached in
//! the process).
//!
//! `cargo bench --bench table_decode`

use criterion::{criterion_group, criterion_main, Criterion};
use phhs::model::control::{baked_policy, baked_schedule};
use phhs::model::{ControlMode, Cycle, Model, Params};

fn decode(c: &mut Criterion) {
    let mut group = c.benchmark_group("table_decode");
    group.sample_size(20);
    for cycle in Cycle::ALL {
        group.bench_function(format!("schedule_{}", cycle.name()), |b| {
            b.iter(|| baked_schedule(cycle).expect("the baked schedule decodes"))
        });
    }
    group.bench_function("policy", |b| {
        b.iter(|| baked_policy().expect("the baked policy decodes"))
    });
    group.finish();
}

/// A model's first check in each DP mode, the work `fmi2ExitInitializationMode`
/// adds to the parameter validation.
fn model_check(c: &mut Criterion) {
    let mut group = c.benchmark_group("model_check");
    group.sample_size(20);
    let runs = [
        ("dpSchedule_udds", ControlMode::DpSchedule, Cycle::Udds),
        ("dpSchedule_jp1015", ControlMode::DpSchedule, Cycle::Jp1015),
        ("dpPolicy", ControlMode::DpPolicy, Cycle::Udds),
        ("fixed", ControlMode::Fixed, Cycle::Udds),
    ];
    for (name, mode, cycle) in runs {
        let params = Params {
            control_mode: mode,
            control_cycle: cycle,
            ..Params::default()
        };
        group.bench_function(name, |b| {
            b.iter(|| {
                let model = Model::new(params);
                model.check().expect("the default parameters pass");
                model
            })
        });
    }
    group.finish();
}

criterion_group!(benches, decode, model_check);
criterion_main!(benches);
