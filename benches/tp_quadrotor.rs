//! Median solve of the quadrotor tracking problem for m = 10, 100, 1000
//! targets, and one full closed-loop step for n = 10, m = 100.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swarmtrack::sim::{Scenario, Simulation};
use swarmtrack::track::fixtures::steady_state_quadrotor;
use swarmtrack::track::{TrackerSettings, make_tracker};

fn tp(c: &mut Criterion) {
    let mut group = c.benchmark_group("tp_quadrotor");
    for m in [10usize, 100, 1000] {
        let problem = steady_state_quadrotor(m, 7);
        let mut tracker = make_tracker(&TrackerSettings::default()).expect("default settings");
        group.bench_with_input(BenchmarkId::new("socp_clarabel", m), &problem, |b, p| {
            b.iter(|| black_box(tracker.solve(black_box(p)).expect("valid problem")))
        });
    }
    group.finish();
}

fn step(c: &mut Criterion) {
    let scenario = Scenario::from_toml(swarmtrack::DEFAULT_SCENARIO).expect("default scenario");
    let mut sim = Simulation::new(&scenario).expect("world");
    // settle into the steady state first
    for _ in 0..30 {
        sim.step();
    }
    c.bench_function("closed_loop_step/sync/n10_m100", |b| b.iter(|| black_box(sim.step())));
}

criterion_group!(benches, tp, step);
criterion_main!(benches);
