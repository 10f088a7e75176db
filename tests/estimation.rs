//! Per-agent tracks in the closed loop (`estimation.mode`): a track handed
//! over at a region border continues where it was, and a lost hand-over
//! leaves the receiver with a fresh track of the target, not without one.

use swarmtrack::sim::{Scenario, Simulation};

/// Two quadrotors over the two halves of Q, static targets on either side
/// and one target walked East across the border, 1 m per step.
/// Per step: who holds target 0's track, its estimate, its measurement count.
type Seen = Vec<(usize, Option<[f64; 2]>, usize)>;

fn crossing(network: &str) -> (Simulation, Seen, [usize; 3]) {
    let text = format!(
        "steps = 40\nalgorithm = \"sync\"\nseed = 4\n[sensing]\nrange = 120.0\nnoise = 0.1\n\
         [agents]\npositions = [[25.0, 50.0, 10.0], [75.0, 50.0, 10.0]]\n\
         [targets]\nmotion = \"random_walk\"\nw_max = 1.0\nvelocity_std = 0.001\npositions = [[35.0, 50.0], [20.0, 30.0], [20.0, 70.0], [80.0, 30.0], [80.0, 70.0]]\n\
         [estimation]\nmode = \"filtered\"\nmetrics = true\n{network}"
    );
    let s = Scenario::from_toml(&text).expect("scenario");
    let mut sim = Simulation::new(&s).expect("set up");
    let mut seen = Vec::new();
    let mut counts = [0; 3];
    while !sim.finished() {
        let r = sim.step();
        counts[0] += r.handovers;
        counts[1] += r.handovers_lost;
        counts[2] += r.tracks_started;
        assert_eq!(r.coverage_violations, 0);
        let e = sim.estimator.as_ref().expect("filtered");
        // who holds target 0's track after the step, and where it puts it
        let holder = (0..2).find(|&i| e.tracks[i].contains_key(&0));
        let track = holder.map(|i| &e.tracks[i][&0]);
        seen.push((
            holder.unwrap_or(usize::MAX),
            track.map(|t| [t.position().x, t.position().y]),
            track.map_or(0, |t| t.updates),
        ));
        sim.targets.positions[0].x += 1.0;
    }
    (sim, seen, counts)
}

#[test]
fn a_handed_over_track_continues_without_a_jump() {
    let (_, seen, counts) = crossing("");
    assert!(counts[0] >= 1 && counts[1] == 0, "{counts:?}");
    let first = seen.iter().position(|(h, _, _)| *h == 1).expect("the track reaches agent 1");
    assert!(seen[..first].iter().all(|(h, _, _)| *h == 0), "agent 0 held it before: {seen:?}");
    assert!(first > 5 && first < 38, "handed over at {first}");
    // the same track goes on: its measurement count carries over (a fresh
    // one would start at 1) ...
    assert!(seen[first].2 >= seen[first - 1].2, "{:?} -> {:?}", seen[first - 1], seen[first]);
    // ... and the estimate moves across the hand-over no more than it
    // moved from step to step while agent 0 held it
    let step = |k: usize| {
        let (a, b) = (seen[k - 1].1.expect("tracked"), seen[k].1.expect("tracked"));
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    };
    let before = (1..first).map(step).fold(0.0, f64::max);
    assert!(step(first) <= before, "jump of {} m at the hand-over, at most {before} m before", step(first));
    assert!(seen.last().is_some_and(|l| l.1.is_some()));
}

#[test]
fn a_lost_hand_over_leaves_a_fresh_track_not_a_lost_target() {
    let (sim, seen, counts) = crossing("[network]\nkind = \"lossy\"\np_loss = 0.99\n");
    assert!(counts[1] >= 1, "a hand-over was lost: {counts:?}");
    // agent 1 ends up tracking target 0 all the same
    let first = seen.iter().position(|(h, _, _)| *h == 1).expect("agent 1 tracks it");
    assert!(seen[first..].iter().all(|(h, _, _)| *h == 1), "{seen:?}");
    // started afresh by agent 1: one measurement at its start
    assert!(seen[first].2 <= 2, "{:?}", seen[first]);
    let e = sim.estimator.as_ref().expect("filtered");
    let t = &e.tracks[1][&0];
    // a fresh track: started by agent 1 from its own measurement
    assert!(t.updates < 40, "{} updates", t.updates);
    assert_eq!(e.tracks[0].get(&0), None);
}

#[test]
fn prediction_keeps_full_coverage_on_the_table_9_1_gossip_runs() {
    for name in ["table-9-1-slow-quadrotor-gossip", "table-9-1-fast-quadrotor-gossip"] {
        let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let mut s = Scenario::from_file(std::path::Path::new(&path)).expect("scenario");
        s.estimation.mode = swarmtrack::sim::estimation::EstimationMode::Predicted;
        let mut sim = Simulation::new(&s).expect("set up");
        let summary = swarmtrack::sim::run(&mut sim, &mut []);
        assert_eq!(summary.coverage_violations_total, 0, "{name}");
        assert_eq!(summary.steps, s.steps);
    }
}
