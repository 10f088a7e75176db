//! One full closed-loop step (sensing, assignment, every agent's tracking
//! problem, metrics, motion) at (n, m) = (10, 100), (100, 10^4) and
//! (1000, 10^5), synchronous and gossip, on the scaling study's scenarios
//! (`swarmtrack experiment scaling`), after a few steps of settling; and
//! the centralised baseline's step for n = 10, m = 100, both models; and
//! a recorded run's steps (SkillCorner match 2417, players and referee,
//! 4 quadrotors) beside its synthetic twin's (the same targets present at
//! every step, (2.14)'s motion): 100 steps from t = 1300 s, per run.

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use swarmtrack::assign::AssignmentKind;
use swarmtrack::sim::Simulation;
use swarmtrack::sim::scenario::Vehicle;
use swarmtrack::studies::scaling::case_scenario;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("closed_loop_step");
    for (n, m) in [(10usize, 100usize), (100, 10_000), (1000, 100_000)] {
        if n >= 100 {
            group.sample_size(10).measurement_time(Duration::from_secs(if n >= 1000 { 8 } else { 4 }));
        }
        for alg in [AssignmentKind::Gossip, AssignmentKind::Sync] {
            // one thread: the figure the thesis's per-step claim compares to
            let scenario = case_scenario(n, m, alg, 1, 1_000_000);
            let mut sim = Simulation::new(&scenario).expect("scaling scenario");
            for _ in 0..3 {
                sim.step();
            }
            group.bench_function(BenchmarkId::new(format!("{}_t1", alg.as_str()), format!("n{n}_m{m}")), |b| {
                b.iter(|| black_box(sim.step()))
            });
        }
        if n >= 1000 {
            let scenario = case_scenario(n, m, AssignmentKind::Gossip, 0, 1_000_000);
            let mut sim = Simulation::new(&scenario).expect("scaling scenario");
            for _ in 0..3 {
                sim.step();
            }
            group.bench_function(BenchmarkId::new("gossip_all_cores", format!("n{n}_m{m}")), |b| {
                b.iter(|| black_box(sim.step()))
            });
        }
    }
    group.finish();

    // the centralised baseline (Problem 2) for n = 10 quadrotors, m = 100:
    // the whole closed-loop step, its joint solve included
    let mut group = c.benchmark_group("centralised_step");
    for (label, vehicle) in [("quadrotor", Vehicle::Quadrotor), ("fixedwing", Vehicle::FixedWing)] {
        let mut scenario = case_scenario(10, 100, AssignmentKind::Centralised, 1, 1_000_000);
        scenario.agents.model = vehicle;
        let mut sim = Simulation::new(&scenario).expect("centralised scenario");
        for _ in 0..3 {
            sim.step();
        }
        group.bench_function(BenchmarkId::new(label, "n10_m100"), |b| b.iter(|| black_box(sim.step())));
    }
    group.finish();
}

fn recorded(c: &mut Criterion) {
    let mut group = c.benchmark_group("recorded_run");
    let mut base = swarmtrack::sim::library::scenario("recorded-skillcorner-quadrotor-gossip").expect("built in");
    base.steps = 100;
    base.targets.start = Some(1300.0);
    for (label, twin) in [("recorded", false), ("twin", true)] {
        let mut s = base.clone();
        s.targets.synthetic_twin = twin;
        // the setup (reading the file once, cutting the window) is not timed
        group.bench_function(BenchmarkId::new(label, "100_steps"), |b| {
            b.iter_batched(
                || Simulation::new(&s).expect("recorded scenario"),
                |mut sim| {
                    while !sim.finished() {
                        black_box(sim.step());
                    }
                },
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, step, recorded);
criterion_main!(benches);
