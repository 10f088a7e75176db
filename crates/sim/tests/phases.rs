//! Every step record carries its phases' wall times, the summary their
//! medians.

use swarmtrack_sim::record::{PhaseTimes, median};
use swarmtrack_sim::{RecordCollector, Simulation, library, run};

#[test]
fn phases_are_disjoint_parts_of_the_step_and_the_summary_has_their_medians() {
    for name in
        ["table-9-1-slow-quadrotor-gossip", "table-9-1-slow-fixedwing-sync", "emergency-collision-fixedwing-gossip"]
    {
        let mut s = library::scenario(name).unwrap();
        s.steps = 50;
        let mut sim = Simulation::new(&s).unwrap();
        let mut c = RecordCollector::default();
        let summary = run(&mut sim, &mut [&mut c]);
        for r in &c.records {
            let p = r.phase_times_s;
            let sum: f64 = p.named().iter().map(|(_, t)| t).sum();
            assert!(p.named().iter().all(|(_, t)| t.is_finite() && *t >= 0.0), "{name}: {p:?}");
            // laps of one clock inside the step's own interval
            assert!(sum <= r.step_time_s, "{name} step {}: phases {sum} > step {}", r.k, r.step_time_s);
            assert!(p.tracking > 0.0 && p.sensing > 0.0 && p.metrics > 0.0 && p.actuation > 0.0, "{name}: {p:?}");
        }
        let phases: Vec<PhaseTimes> = c.records.iter().map(|r| r.phase_times_s).collect();
        assert_eq!(summary.phase_time_medians_s, PhaseTimes::medians(&phases));
        let tracking: Vec<f64> = phases.iter().map(|p| p.tracking).collect();
        assert_eq!(summary.phase_time_medians_s.tracking, median(&tracking));
    }
}
