//! Median solve of the quadrotor tracking problem for m = 10, 100, 1000
//! targets: the default settings (socp, with the dense QP taking programs
//! that pruning leaves without a cone) and Clarabel alone; and of the
//! fixed-wing TP by SCP (Table 9.1's i_max = 2, tau = 0.7, alpha = 0.2) with
//! the trust region and the line search, for the same target counts.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swarmtrack::track::fixtures::{fixed_wing, steady_state_quadrotor};
use swarmtrack::track::{ScpMethod, ScpSettings, TrackerSettings, make_tracker, make_tracker_for};

fn tp(c: &mut Criterion) {
    let mut group = c.benchmark_group("tp_quadrotor");
    let settings = [
        ("socp_default", TrackerSettings::default()),
        ("socp_clarabel_only", TrackerSettings { qp_backend: None, ..TrackerSettings::default() }),
    ];
    for (name, settings) in settings {
        for m in [10usize, 100, 1000] {
            let problem = steady_state_quadrotor(m, 7);
            let mut tracker = make_tracker(&settings).expect("valid settings");
            group.bench_with_input(BenchmarkId::new(name, m), &problem, |b, p| {
                b.iter(|| black_box(tracker.solve(black_box(p)).expect("valid problem")))
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("tp_fixedwing");
    for method in [ScpMethod::ScpTrustRegion, ScpMethod::ScpLineSearch] {
        let settings =
            TrackerSettings { scp: ScpSettings { method, ..ScpSettings::default() }, ..TrackerSettings::default() };
        for m in [10usize, 100, 1000] {
            let problem = fixed_wing(m, 7, 0.4);
            let mut tracker = make_tracker_for(&problem.model, &settings).expect("valid settings");
            group.bench_with_input(BenchmarkId::new(method.as_str(), m), &problem, |b, p| {
                b.iter(|| black_box(tracker.solve(black_box(p)).expect("valid problem")))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, tp);
criterion_main!(benches);
