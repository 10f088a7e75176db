//! Theorem 4 as a property test: with static targets the two-layer closed
//! loop (quadrotors, synchronous and gossip assignment) reaches a steady
//! state in which every agent hovers over the centroid of its region, the
//! centralised steady-state criterion (8.1) equals the energy (8.4), and no
//! small move of the agents lowers (8.1): the steady state is a critical
//! point, a local minimum, of the centralised criterion.

use proptest::prelude::*;
use swarmtrack::core::{Vec2, Vec3};
use swarmtrack::sim::{Scenario, Simulation};

/// (8.1): every target charged to its closest agent.
fn centralised(agents: &[Vec3], targets: &[Vec2]) -> f64 {
    targets
        .iter()
        .map(|t| {
            agents.iter().map(|x| (x.x - t.x).powi(2) + (x.y - t.y).powi(2) + x.z * x.z).fold(f64::INFINITY, f64::min)
        })
        .sum()
}

fn steady_state(
    algorithm: &str,
    n: usize,
    targets: &[(f64, f64)],
    seed: u64,
    steps: usize,
) -> Option<(Vec<Vec3>, Simulation)> {
    let positions: Vec<String> = targets.iter().map(|(x, y)| format!("[{x:?}, {y:?}]")).collect();
    let text = format!(
        "seed = {seed}\nsteps = {steps}\nalgorithm = \"{algorithm}\"\n[gossip]\nvariant = \"pairwise\"\n\
         [agents]\ncount = {n}\n[sensing]\nrange = 400.0\n[targets]\nmotion = \"static\"\npositions = [{}]\n",
        positions.join(", ")
    );
    let scenario = Scenario::from_toml(&text).expect("valid scenario");
    let mut sim = Simulation::new(&scenario).ok()?;
    while !sim.finished() {
        sim.step();
    }
    let agents = sim.agents.iter().map(|a| a.state.position()).collect();
    Some((agents, sim))
}

fn check(algorithm: &str, n: usize, targets: &[(f64, f64)], seed: u64) -> Result<(), TestCaseError> {
    let steps = if algorithm == "gossip" { 700 } else { 250 };
    let Some((agents, sim)) = steady_state(algorithm, n, targets, seed, steps) else { return Ok(()) };
    let t: Vec<Vec2> = targets.iter().map(|&(x, y)| Vec2::new(x, y)).collect();
    let partition = &sim.partition;
    // every agent over its region's centroid (the mean of its targets)
    for (i, x) in agents.iter().enumerate() {
        let c = partition.centroid(i, &t).expect("non-empty region");
        let d = (Vec2::new(x.x, x.y) - c).norm();
        prop_assert!(d <= 1e-3, "{}: agent {} is {:e} m from its centroid", algorithm, i, d);
    }
    // (8.1) = (8.4)
    let owners = partition.owners(&t);
    let energy: f64 = owners
        .iter()
        .zip(&t)
        .map(|(o, q)| {
            let x = agents[o.expect("every target has a region")];
            (x.x - q.x).powi(2) + (x.y - q.y).powi(2) + x.z * x.z
        })
        .sum();
    let j = centralised(&agents, &t);
    prop_assert!((j - energy).abs() <= 1e-6 * j, "{}: (8.1) {} vs (8.4) {}", algorithm, j, energy);
    // a local minimum of (8.1): no small move of one agent, or of all, lowers it
    let moves = [
        Vec2::new(1e-3, 0.0),
        Vec2::new(-1e-3, 0.0),
        Vec2::new(0.0, 1e-3),
        Vec2::new(0.0, -1e-3),
        Vec2::new(7e-4, -7e-4),
    ];
    for i in 0..agents.len() {
        for m in &moves {
            let mut moved = agents.clone();
            moved[i] += Vec3::new(m.x, m.y, 0.0);
            let jm = centralised(&moved, &t);
            prop_assert!(
                jm >= j * (1.0 - 1e-12),
                "{}: moving agent {} by {:?} lowers (8.1): {} < {}",
                algorithm,
                i,
                m,
                jm,
                j
            );
        }
    }
    for m in &moves {
        let moved: Vec<Vec3> = agents.iter().map(|x| x + Vec3::new(m.x, m.y, 0.0)).collect();
        prop_assert!(centralised(&moved, &t) >= j * (1.0 - 1e-12));
    }
    Ok(())
}

fn cloud() -> impl Strategy<Value = Vec<(f64, f64)>> {
    prop::collection::vec((5.0f64..95.0, 5.0f64..95.0), 12..40)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, .. ProptestConfig::default() })]

    #[test]
    fn synchronous_steady_state_is_a_critical_point(targets in cloud(), n in 2usize..5, seed in 0u64..100) {
        check("sync", n, &targets, seed)?;
    }

    #[test]
    fn gossip_steady_state_is_a_critical_point(targets in cloud(), n in 2usize..5, seed in 0u64..100) {
        check("gossip", n, &targets, seed)?;
    }
}
