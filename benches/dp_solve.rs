//! DP solve time (the backward recursion) for UDDS with the default
//! parameters: at dt 1 s and 0.1 s with 1000 grid points, and how the time
//! grows with the grid size and the number of stages.
//!
//! `cargo bench --bench dp_solve`; `scripts/dp_bench_compare.py` sets it
//! against the numpy reference in the same run.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use phhs::dp::{solve, Problem};
use phhs::model::cycles::SpeedTrace;
use phhs::model::objective::Objective;
use phhs::model::{Cycle, Params};

fn udds(stage_s: f64, grid: usize) -> Problem {
    Problem::for_cycle(
        &Params::default(),
        &SpeedTrace::builtin(Cycle::Udds),
        stage_s,
        grid,
        Objective::Reused,
    )
    .expect("the default problem is valid")
}

fn threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn headline(c: &mut Criterion) {
    let mut group = c.benchmark_group("udds_grid1000");
    group.sample_size(10);
    for (stage_s, name) in [(1.0, "dt1"), (0.1, "dt0.1")] {
        let problem = udds(stage_s, 1000);
        for t in [1, threads()] {
            group.bench_with_input(
                BenchmarkId::new(name, format!("{t}threads")),
                &t,
                |b, &t| b.iter(|| solve(&problem, t)),
            );
        }
    }
    group.finish();
}

fn grid_scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("udds_dt1_grid");
    group.sample_size(10);
    for grid in [250, 500, 1000, 2000, 4000] {
        let problem = udds(1.0, grid);
        group.bench_with_input(BenchmarkId::from_parameter(grid), &problem, |b, p| {
            b.iter(|| solve(p, threads()))
        });
    }
    group.finish();
}

fn stage_scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("udds_grid1000_stages");
    group.sample_size(10);
    for stage_s in [1.0, 0.5, 0.25] {
        let problem = udds(stage_s, 1000);
        let stages = problem.stages.len();
        group.bench_with_input(BenchmarkId::from_parameter(stages), &problem, |b, p| {
            b.iter(|| solve(p, threads()))
        });
    }
    group.finish();
}

criterion_group!(benches, headline, grid_scaling, stage_scaling);
criterion_main!(benches);
