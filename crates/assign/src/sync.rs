//! Algorithm 1: synchronous distributed coverage.

use crate::partition::Partition;
use crate::{AssignContext, AssignmentAlgorithm, ExchangeStats, RegionMessage};

/// Each step, every pair of neighbours (6.11) of the step's neighbour graph
/// exchanges once and applies (6.14). Pairs are taken in lexicographic
/// order, each with centroids recomputed from the current regions
/// (Gauss-Seidel, DESIGN.md); a pair that an earlier exchange of the same
/// step separated is skipped. Every exchange never increases `H`.
#[derive(Debug, Clone, Copy, Default)]
pub struct SyncAssignment;

impl AssignmentAlgorithm for SyncAssignment {
    fn name(&self) -> &'static str {
        "sync"
    }

    fn step(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        let mut stats = ExchangeStats::default();
        for (i, j) in partition.neighbours() {
            if !partition.are_neighbours(i, j) {
                continue;
            }
            let centre =
                |k: usize| partition.centroid(k, &ctx.observations[k]).unwrap_or_else(|| partition.area.centre());
            let (ci, cj) = (centre(i), centre(j));
            stats.exchanges += 1;
            stats.messages += 2;
            stats.bytes += RegionMessage::new(i, j, &ci, &partition.regions[i]).encoded_len();
            stats.bytes += RegionMessage::new(j, i, &cj, &partition.regions[j]).encoded_len();
            partition.pairwise_update(i, j, &ci, ctx.weights[i], &cj, ctx.weights[j]);
        }
        stats
    }
}
