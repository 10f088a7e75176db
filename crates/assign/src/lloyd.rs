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
        // the team: agents holding a region (one out of the team, after a
        // departure, holds none and gets none)
        let members: Vec<usize> = (0..partition.len()).filter(|&i| !partition.regions[i].is_empty()).collect();
        let centroids = ctx.centroids(partition);
        let generators: Vec<_> = members.iter().map(|&i| centroids[i]).collect();
        let weights: Vec<f64> = members.iter().map(|&i| ctx.weights[i]).collect();
        let cells = Partition::power(&partition.area, &generators, &weights);
        let mut stats = ExchangeStats { exchanges: 0, messages: 2 * members.len(), bytes: 0 };
        for (&i, cell) in members.iter().zip(&cells.regions) {
            // up: the centroid alone; down: the new region
            let c = &centroids[i];
            stats.bytes += RegionMessage::encoded_len_of(i, usize::MAX, c, &crate::Region::empty());
            stats.bytes += RegionMessage::encoded_len_of(usize::MAX, i, c, cell);
        }
        // keep the old regions where a new one would be empty (centroids
        // nudged apart cannot produce one, but stay a partition regardless)
        if cells.regions.iter().all(|r| !r.is_empty()) {
            for (&i, cell) in members.iter().zip(cells.regions) {
                partition.regions[i] = cell;
            }
        }
        stats
    }
}
