//! Plugging in a new assignment algorithm: implement
//! `AssignmentAlgorithm` and hand it to a `Simulation`.
//!
//! The algorithm here is "one random neighbour pair per step, no network":
//! every step it picks one pair of neighbouring regions uniformly at random
//! (from the scenario's assignment stream, so runs are reproducible) and
//! applies the pairwise update (6.14) with the two agents' centroids (6.13).
//! It is Algorithm 2 with an ideal link, and it sits between the
//! synchronous algorithm (every pair each step) and gossip: the example
//! runs all three on the same scenario and prints their costs and energies.
//!
//! In-tree, a new algorithm is one file in `crates/assign/src/` plus one
//! `AssignmentKind` variant; out of tree, `Simulation::set_assignment` is
//! enough.
//!
//! `cargo run --release --example custom_assignment`

use rand::Rng;
use swarmtrack::assign::{AssignContext, AssignmentAlgorithm, AssignmentKind, ExchangeStats, partition::Partition};
use swarmtrack::sim::{Scenario, Simulation, SummaryAccumulator};

/// One random neighbour pair per step.
struct RandomPair;

impl AssignmentAlgorithm for RandomPair {
    fn name(&self) -> &'static str {
        "random-pair"
    }

    fn step(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        let pairs = partition.neighbours();
        if pairs.is_empty() {
            return ExchangeStats::default();
        }
        let (i, j) = pairs[ctx.rng.random_range(0..pairs.len())];
        let c = ctx.centroids(partition);
        let changed = partition.pairwise_update(i, j, &c[i], ctx.weights[i], &c[j], ctx.weights[j]);
        // an ideal exchange: each side sends its centroid and region once
        ExchangeStats { exchanges: usize::from(changed), messages: 2, bytes: 0 }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut base = Scenario::from_toml(swarmtrack::DEFAULT_SCENARIO)?;
    base.steps = 60;
    println!("{:<22} {:>16} {:>12} {:>12} {:>11}", "algorithm", "stationary cost", "H start", "H end", "violations");
    for label in ["sync", "gossip", "random-pair"] {
        let mut scenario = base.clone();
        scenario.algorithm = if label == "gossip" { AssignmentKind::Gossip } else { AssignmentKind::Sync };
        let mut sim = Simulation::new(&scenario)?;
        if label == "random-pair" {
            sim.set_assignment(Box::new(RandomPair));
        }
        let mut acc = SummaryAccumulator::default();
        while !sim.finished() {
            acc.add(&sim.step());
        }
        let s = acc.finish();
        println!(
            "{:<22} {:>16.4e} {:>12.4e} {:>12.4e} {:>11}",
            sim.assignment_name(),
            s.stationary_cost,
            s.initial_energy,
            s.final_energy,
            s.coverage_violations_total
        );
    }
    Ok(())
}
