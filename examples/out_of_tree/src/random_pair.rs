//! A new assignment algorithm: "one random neighbour pair per step, no
//! network". Every step it picks one pair of neighbouring regions
//! uniformly at random (from the scenario's assignment stream, so runs are
//! reproducible) and applies the pairwise update (6.14) with the two
//! agents' centroids (6.13). It is Algorithm 2 with an ideal link, and it
//! sits between the synchronous algorithm (every pair each step) and
//! gossip.

use swarmtrack::assign::{AssignContext, AssignmentAlgorithm, ExchangeStats, partition::Partition};
use swarmtrack::core::rand::Rng;

/// One random neighbour pair per step.
#[derive(Debug, Clone, Copy, Default)]
pub struct RandomPair;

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
