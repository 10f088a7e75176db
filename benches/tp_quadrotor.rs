//! Median solve of the quadrotor tracking problem for m = 10, 100, 1000
//! targets: the default settings (socp, with the dense QP taking programs
//! that pruning leaves without a cone) and Clarabel alone.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swarmtrack::track::fixtures::steady_state_quadrotor;
use swarmtrack::track::{TrackerSettings, make_tracker};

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
}

criterion_group!(benches, tp);
criterion_main!(benches);
