//! Every (formulation, back-end) pair on the quadrotor tracking problem for
//! m = 10, 100, 1000 targets (the steady-state fixture, re-solved by one
//! tracker so structure reuse and warm starts act as in the simulator).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;
use swarmtrack::solvers::BackendKind;
use swarmtrack::track::fixtures::steady_state_quadrotor;
use swarmtrack::track::{FormulationKind, TrackerSettings, make_tracker};

fn comparison(c: &mut Criterion) {
    let mut group = c.benchmark_group("solver_comparison");
    group.measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    for f in FormulationKind::ALL {
        for b in BackendKind::ALL {
            if !f.works_with(*b) {
                continue;
            }
            for m in [10usize, 100, 1000] {
                let problem = steady_state_quadrotor(m, 7);
                // the pair alone: no hand-off of QP-shaped programs to dense_qp
                let settings =
                    TrackerSettings { formulation: *f, backend: *b, qp_backend: None, ..TrackerSettings::default() };
                let mut tracker = make_tracker(&settings).expect("working pair");
                group.bench_with_input(BenchmarkId::new(format!("{f}_{b}"), m), &problem, |bench, p| {
                    bench.iter(|| black_box(tracker.solve(black_box(p)).expect("valid problem")))
                });
            }
        }
    }
    // the default tracker: socp on clarabel, QP-shaped programs on dense_qp
    for m in [10usize, 100, 1000] {
        let problem = steady_state_quadrotor(m, 7);
        let mut tracker = make_tracker(&TrackerSettings::default()).expect("default settings");
        group.bench_with_input(BenchmarkId::new("socp_clarabel+dense_qp", m), &problem, |bench, p| {
            bench.iter(|| black_box(tracker.solve(black_box(p)).expect("valid problem")))
        });
    }
    group.finish();
}

criterion_group!(benches, comparison);
criterion_main!(benches);
