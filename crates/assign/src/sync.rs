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

/// The network rounds in which a fleet runs Algorithm 1 for one step,
/// where each agent takes part in one exchange at a time: the neighbour
/// pairs (lexicographic, as [`Partition::neighbours`] lists them) are taken
/// in order, and each goes into the first round in which neither of its
/// agents is already busy (a greedy edge colouring; at most `2 d - 1`
/// rounds for a graph of largest degree `d`). Every pair appears once.
/// Every process computes the same rounds from the same neighbour graph,
/// and an agent runs its pairs in round order, so no agent waits on an
/// exchange that waits on it.
pub fn rounds(pairs: &[(usize, usize)]) -> Vec<Vec<(usize, usize)>> {
    let mut out: Vec<Vec<(usize, usize)>> = Vec::new();
    // per agent, the first round it is free in
    let mut busy: Vec<Vec<usize>> = Vec::new();
    for &(i, j) in pairs {
        let n = i.max(j) + 1;
        if busy.len() < n {
            busy.resize(n, Vec::new());
        }
        let r = (0..).find(|r| !busy[i].contains(r) && !busy[j].contains(r)).unwrap_or(0);
        if out.len() <= r {
            out.resize(r + 1, Vec::new());
        }
        out[r].push((i, j));
        busy[i].push(r);
        busy[j].push(r);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::rounds;

    #[test]
    fn rounds_hold_every_pair_once_and_each_agent_once_a_round() {
        // a wheel: hub 0 with five spokes and a rim 1-2-3-4-5-1
        let mut pairs: Vec<(usize, usize)> = (1..=5).map(|i| (0, i)).collect();
        pairs.extend([(1, 2), (2, 3), (3, 4), (4, 5), (1, 5)]);
        pairs.sort_unstable();
        let r = rounds(&pairs);
        let mut seen: Vec<(usize, usize)> = r.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(seen, pairs);
        for round in &r {
            let mut agents: Vec<usize> = round.iter().flat_map(|&(i, j)| [i, j]).collect();
            let len = agents.len();
            agents.sort_unstable();
            agents.dedup();
            assert_eq!(agents.len(), len, "{round:?}");
        }
        // the hub has degree 5: five rounds at least, 2 d - 1 at most
        assert!((5..=9).contains(&r.len()), "{r:?}");
        assert!(rounds(&[]).is_empty());
    }
}
