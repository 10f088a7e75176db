//! The agents' tracking problems solved on a thread pool give exactly the
//! trace of the sequential run.

use swarmtrack::assign::AssignmentKind;
use swarmtrack::sim::{RecordCollector, Scenario, Simulation, StepRecord, run};

fn trace(s: &Scenario) -> Vec<String> {
    let mut sim = Simulation::new(s).expect("valid scenario");
    let mut c = RecordCollector::default();
    run(&mut sim, &mut [&mut c]);
    c.records
        .into_iter()
        .map(|r| StepRecord {
            step_time_s: 0.0,
            tp_solve_time_s: 0.0,
            tp_solve_time_total_s: 0.0,
            phase_times_s: Default::default(),
            ..r
        })
        .map(|r| serde_json::to_string(&r).expect("serialisable"))
        .collect()
}

#[test]
fn parallel_and_sequential_runs_give_identical_traces() {
    // 30 agents on a jittered grid, moving targets, sensing noise: enough
    // agents that the pool really splits the work
    let base = Scenario::from_toml(
        "steps = 12\nseed = 5\n[area]\ne_max = 173.0\nn_max = 173.0\n[agents]\ncount = 30\nplacement = \"grid\"\n\
         [targets]\ncount = 300\nw_max = 2.0\n[sensing]\nnoise = 0.3\n[actuation]\nnoise = 0.05",
    )
    .expect("valid scenario");
    for algorithm in [AssignmentKind::Sync, AssignmentKind::Gossip] {
        let sequential = trace(&Scenario { algorithm, threads: 1, ..base.clone() });
        assert_eq!(sequential.len(), 12);
        for threads in [2, 3, 0] {
            let parallel = trace(&Scenario { algorithm, threads, ..base.clone() });
            assert_eq!(parallel, sequential, "{} with threads = {threads}", algorithm.as_str());
        }
    }
}

#[test]
fn sensing_and_metrics_on_the_pool_give_identical_traces() {
    use swarmtrack::sim::simulation::{PARALLEL_ASSIGNMENT_FROM, PARALLEL_METRICS_FROM, PARALLEL_SENSING_FROM};
    // enough agents and targets that sensing (noise-free) and the metrics'
    // passes run on the pool, and agents past the small-team scan (grids)
    let (n, m) = (100, 5000);
    assert!(n >= PARALLEL_SENSING_FROM, "sensing on the pool");
    assert!(n > swarmtrack::core::cost::SMALL_TEAM, "grids, not the small team's scan");
    assert!(m >= PARALLEL_METRICS_FROM, "metrics on the pool");
    let base = Scenario::from_toml(&format!(
        "steps = 4\nseed = 7\nrecord = \"full\"\n[area]\ne_max = 316.0\nn_max = 316.0\n\
         [agents]\ncount = {n}\nplacement = \"grid\"\n[targets]\ncount = {m}\nw_max = 1.0"
    ))
    .expect("valid scenario");
    assert_eq!(base.sensing.noise, 0.0);
    // gossip, and sync, whose exchanges run in levels of pairs on the pool
    // from PARALLEL_SYNC_FROM pairs (a grid of 100 has about 260)
    assert!(n >= PARALLEL_ASSIGNMENT_FROM, "the assignment on the pool");
    assert!(n >= swarmtrack::assign::PARALLEL_CENTROIDS_FROM, "the step's centroids on the pool");
    assert!(2 * n >= swarmtrack::assign::sync::PARALLEL_SYNC_FROM, "sync's levels on the pool");
    for algorithm in [AssignmentKind::Gossip, AssignmentKind::Sync] {
        let s = Scenario { algorithm, ..base.clone() };
        let sequential = trace(&Scenario { threads: 1, ..s.clone() });
        assert_eq!(sequential.len(), 4);
        for threads in [2, 0] {
            let parallel = trace(&Scenario { threads, ..s.clone() });
            assert_eq!(parallel, sequential, "{} with threads = {threads}", algorithm.as_str());
        }
    }
}
