//! Central Lloyd: "centring and partitioning" (Section 6.3).

use crate::partition::Partition;
use crate::{AssignContext, AssignmentAlgorithm, ExchangeStats, RegionMessage};

/// Each step: every agent's centroid (6.13) goes to a central unit, which
/// replaces the partition by the (power) Voronoi partition of the centroids
/// and sends every agent its new region. `H` never increases (Proposition 3):
/// re-partitioning by the centres, then re-centring, each lower (6.7).
#[derive(Debug, Clone, Copy, Default)]
pub struct LloydAssignment;

impl AssignmentAlgorithm for LloydAssignment {
    fn name(&self) -> &'static str {
        "lloyd"
    }

    fn step(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        let centroids = ctx.centroids(partition);
        let next = Partition::power(&partition.area, &centroids, ctx.weights);
        let n = partition.len();
        let mut stats = ExchangeStats { exchanges: 0, messages: 2 * n, bytes: 0 };
        for (i, c) in centroids.iter().enumerate() {
            // up: the centroid alone; down: the new region
            stats.bytes += RegionMessage::new(i, usize::MAX, c, &crate::Region::empty()).encoded_len();
            stats.bytes += RegionMessage::new(usize::MAX, i, c, &next.regions[i]).encoded_len();
        }
        // keep the old region where the new one would be empty (centroids
        // nudged apart cannot produce one, but stay a partition regardless)
        if next.regions.iter().all(|r| !r.is_empty()) {
            *partition = next;
        }
        stats
    }
}
