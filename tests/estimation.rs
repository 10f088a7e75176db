//! Per-agent tracks in the closed loop (`estimation.mode`): a track handed
//! over at a region border continues where it was, and a lost hand-over
//! leaves the receiver with a track of its own, not without one.

use swarmtrack::sim::{Scenario, Simulation};

/// Two quadrotors over the two halves of Q (ground reach 28 m each, so
/// agent 1 first sees target 0 a few steps before it crosses), static
/// targets on either side and target 0 walked East across the border, 1 m
/// per step. Per step: the agent that owns target 0, that agent's estimate
/// and its measurement count.
type Seen = Vec<(usize, Option<[f64; 2]>, usize)>;

fn crossing(network: &str) -> (Simulation, Seen, [usize; 3]) {
    let text = format!(
        "steps = 40\nalgorithm = \"sync\"\nseed = 4\n[sensing]\nrange = 30.0\nnoise = 0.1\n\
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
        // who owns target 0 after the step, and where its track puts it
        let owner = (0..2).find(|&i| e.agents[i].owned.contains(&0));
        let track = owner.and_then(|i| e.agents[i].tracks.get(&0));
        seen.push((
            owner.unwrap_or(usize::MAX),
            track.map(|t| [t.position().x, t.position().y]),
            track.map_or(0, |t| t.updates),
        ));
        sim.targets.positions[0].x += 1.0;
    }
    (sim, seen, counts)
}

#[test]
fn a_handed_over_track_continues_without_a_jump() {
    let (sim, seen, counts) = crossing("");
    assert!(counts[0] >= 1 && counts[1] == 0, "{counts:?} {seen:?}");
    let first = seen.iter().position(|(h, _, _)| *h == 1).expect("the target passes to agent 1");
    assert!(seen[..first].iter().all(|(h, _, _)| *h == 0), "agent 0 owned it before: {seen:?}");
    assert!(first > 5 && first < 38, "handed over at {first}");
    // the same track goes on: agent 0's measurement count carries over
    // (agent 1's own track, started when the target came into its range,
    // has fewer) ...
    assert!(seen[first].2 >= seen[first - 1].2, "{:?} -> {:?}", seen[first - 1], seen[first]);
    // ... and the estimate moves across the hand-over no more than it
    // moved from step to step while agent 0 owned it
    let step = |k: usize| {
        let (a, b) = (seen[k - 1].1.expect("tracked"), seen[k].1.expect("tracked"));
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    };
    let before = (1..first).map(step).fold(0.0, f64::max);
    assert!(step(first) <= before, "jump of {} m at the hand-over, at most {before} m before", step(first));
    assert!(seen[first..].iter().all(|(h, e, _)| *h == 1 && e.is_some()), "{seen:?}");
    // agent 0, out of range, has let its copy go
    assert_eq!(sim.estimator.as_ref().expect("filtered").agents[0].tracks.get(&0), None);
}

#[test]
fn a_lost_hand_over_leaves_a_fresh_track_not_a_lost_target() {
    let (sim, seen, counts) = crossing("[network]\nkind = \"lossy\"\np_loss = 0.99\n");
    assert!(counts[1] >= 1, "a hand-over was lost: {counts:?}");
    // agent 1 owns target 0 from the crossing on, and always has a track
    let first = seen.iter().position(|(h, _, _)| *h == 1).expect("agent 1 owns it");
    assert!(seen[first..].iter().all(|(h, e, _)| *h == 1 && e.is_some()), "{seen:?}");
    // its own track, started from its own measurements when the target came
    // into its range: fewer measurements than agent 0's had
    assert!(seen[first].2 < seen[first - 1].2, "{:?} -> {:?}", seen[first - 1], seen[first]);
    let e = sim.estimator.as_ref().expect("filtered");
    // (agent 0's track, had it arrived, would have gone on from its count)
    let adopted = seen[first - 1].2 + (seen.len() - first);
    assert!(
        e.agents[1].tracks[&0].updates < adopted,
        "{} updates, {adopted} for agent 0's",
        e.agents[1].tracks[&0].updates
    );
    assert_eq!(e.agents[0].tracks.get(&0), None);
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

#[test]
fn tracks_average_the_sensing_noise_out_in_the_closed_loop() {
    // Table 9.3 at xi = 1 (measurement noise about 16 m per axis): the
    // positions the agents plan on, over the second half, against the truth
    let path = format!("{}/scenarios/table-9-1-slow-quadrotor-gossip.toml", env!("CARGO_MANIFEST_DIR"));
    let rmse = |mode| {
        let mut s = Scenario::from_file(std::path::Path::new(&path)).expect("scenario");
        s.sensing.noise = 1.0;
        s.estimation.mode = mode;
        s.estimation.metrics = true;
        let mut sim = Simulation::new(&s).expect("set up");
        let mut errors = Vec::new();
        while !sim.finished() {
            let r = sim.step();
            if r.k >= s.steps / 2 {
                errors.extend(r.estimate_rmse);
            }
        }
        errors.iter().sum::<f64>() / errors.len().max(1) as f64
    };
    use swarmtrack::sim::estimation::EstimationMode;
    let (raw, filtered) = (rmse(EstimationMode::Raw), rmse(EstimationMode::Filtered));
    assert!(raw > 15.0, "raw measurements: {raw} m");
    assert!(filtered < 0.5 * raw, "tracks: {filtered} m against {raw} m raw");
}

#[test]
fn gated_nearest_neighbour_tracks_well_separated_targets_without_identities() {
    // the border crossing with identities withheld from the association,
    // nearest pairs first and globally: targets 20 m and more apart, noise
    // 0.1 (1-3 m): no identity switch, and the estimates stay on the targets
    for association in ["nearest", "global"] {
        well_separated(association);
    }
}

fn well_separated(association: &str) {
    let text = &format!(
        "steps = 40\nalgorithm = \"sync\"\nseed = 4\n[sensing]\nrange = 30.0\nnoise = 0.1\n\
         [agents]\npositions = [[25.0, 50.0, 10.0], [75.0, 50.0, 10.0]]\n\
         [targets]\nmotion = \"random_walk\"\nw_max = 1.0\nvelocity_std = 0.001\npositions = [[35.0, 50.0], [20.0, 30.0], [20.0, 70.0], [80.0, 30.0], [80.0, 70.0]]\n\
         [estimation]\nmode = \"filtered\"\nmetrics = true\nassociation = \"{association}\"\n"
    );
    let s = Scenario::from_toml(text).expect("scenario");
    let mut sim = Simulation::new(&s).expect("set up");
    let (mut associations, mut switches, mut handovers) = (0, 0, 0);
    let mut worst: f64 = 0.0;
    while !sim.finished() {
        let r = sim.step();
        associations += r.associations;
        switches += r.association_errors;
        handovers += r.handovers;
        assert_eq!(r.coverage_violations, 0);
        if r.k >= 5 {
            worst = worst.max(r.estimate_rmse.expect("metrics"));
        }
        sim.targets.positions[0].x += 1.0;
    }
    assert!(associations > 100, "{association}: {associations} associations");
    assert_eq!(switches, 0, "{association}: identity switches");
    assert!(handovers >= 1, "{association}: target 0 was handed over");
    assert!(worst < 3.0, "{association}: estimates within {worst} m of the targets");
}
