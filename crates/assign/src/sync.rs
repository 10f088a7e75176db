//! Algorithm 1: synchronous distributed coverage.

use crate::partition::{Partition, eps_for, region_centroid, split_pair};
use crate::{AssignContext, AssignmentAlgorithm, ExchangeStats, Region, RegionMessage};
use swarmtrack_core::Area;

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
        let pairs = partition.neighbours();
        // inside a pool of more than one thread (the simulator installs its
        // own when `threads` is not 1) and with enough pairs, the pairs run
        // on its threads as they come free: the same updates from the same
        // inputs
        if pairs.len() >= PARALLEL_SYNC_FROM && crate::on_several_threads() {
            return step_pipelined(partition, ctx, &pairs);
        }
        let mut stats = ExchangeStats::default();
        for (i, j) in pairs {
            let split = exchange(partition, ctx, i, j, &mut stats);
            apply(partition, i, j, split);
        }
        stats
    }
}

/// From this many neighbour pairs a step's exchanges run on the pool's
/// threads (when called inside one); below it the waits cost more than
/// they save.
pub const PARALLEL_SYNC_FROM: usize = 64;

/// What a pair's exchange gives: `None` when the two are no longer
/// neighbours, else the split (6.14) or `None` when it does not apply.
type Split = Option<Option<(crate::Region, crate::Region)>>;

/// Pair `(i, j)`'s exchange on the current regions, when they are still
/// neighbours: its messages counted into `stats`, and the split (6.14) it
/// computes (`None` when it does not apply).
fn exchange(partition: &Partition, ctx: &AssignContext<'_>, i: usize, j: usize, stats: &mut ExchangeStats) -> Split {
    let (vi, vj) = (&partition.regions[i], &partition.regions[j]);
    exchange_of(&partition.area, ctx, (i, vi), (j, vj), stats)
}

/// [`exchange`] given the two regions `vi` of agent `i` and `vj` of `j`
/// of a partition of `area` (the partition's own tests and tolerances).
fn exchange_of(
    area: &Area,
    ctx: &AssignContext<'_>,
    (i, vi): (usize, &Region),
    (j, vj): (usize, &Region),
    stats: &mut ExchangeStats,
) -> Split {
    // Partition::are_neighbours, Partition::centroid, Partition::pairwise_split
    if !vi.touches(vj, Partition::touch_tolerance_for(area)) {
        return None;
    }
    let eps = eps_for(area);
    let centre = |k: usize, v: &Region| region_centroid(v, &ctx.observations[k], eps).unwrap_or_else(|| area.centre());
    let (ci, cj) = (centre(i, vi), centre(j, vj));
    stats.exchanges += 1;
    stats.messages += 2;
    stats.bytes += RegionMessage::encoded_len_of(i, j, &ci, vi);
    stats.bytes += RegionMessage::encoded_len_of(j, i, &cj, vj);
    Some(split_pair(vi, vj, &ci, ctx.weights[i], &cj, ctx.weights[j], area))
}

/// Applies an exchange's split as [`Partition::pairwise_update`] does.
fn apply(partition: &mut Partition, i: usize, j: usize, split: Split) {
    if let Some(Some((a, b))) = split {
        partition.regions[i] = a;
        partition.regions[j] = b;
    }
}

/// The step of [`SyncAssignment`] on the pool's threads. A pair's level is
/// one more than that of the last earlier pair sharing an agent with it,
/// so the pairs of a level share no agent; the threads take the pairs
/// level by level (in order within each), and a pair waits only for the
/// last earlier pair sharing each of its agents, not for its whole level.
/// It then finds the two regions it reads as the lexicographic order
/// leaves them (every earlier pair touching them is done, no later one
/// has begun: a later one waits for this one). Each pair's predecessors
/// come before it in the order the threads take, so the first pair not
/// done is always held by a running thread, and every wait ends. The
/// regions, and the counts (sums of integers), are those of the
/// sequential loop.
fn step_pipelined(partition: &mut Partition, ctx: &AssignContext<'_>, pairs: &[(usize, usize)]) -> ExchangeStats {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::{Mutex, MutexGuard};
    const NONE: usize = usize::MAX;
    // per pair, the last earlier pair sharing each agent, and its level
    let mut last = vec![NONE; partition.len()];
    let mut level_of = vec![0usize; partition.len()];
    let mut before: Vec<[usize; 2]> = Vec::with_capacity(pairs.len());
    let mut order: Vec<(usize, usize)> = Vec::with_capacity(pairs.len());
    for (p, &(i, j)) in pairs.iter().enumerate() {
        before.push([last[i], last[j]]);
        (last[i], last[j]) = (p, p);
        let level = level_of[i].max(level_of[j]);
        (level_of[i], level_of[j]) = (level + 1, level + 1);
        order.push((level, p));
    }
    order.sort_unstable();
    let area = partition.area;
    // each region behind its own lock, which only the pair holding it
    // takes (the waits keep any two pairs sharing a region apart)
    let regions: Vec<Mutex<Region>> = std::mem::take(&mut partition.regions).into_iter().map(Mutex::new).collect();
    let lock = |k: usize| -> MutexGuard<'_, Region> { regions[k].lock().unwrap_or_else(|e| e.into_inner()) };
    let done: Vec<AtomicBool> = pairs.iter().map(|_| AtomicBool::new(false)).collect();
    let next = AtomicUsize::new(0);
    let totals = Mutex::new(ExchangeStats::default());
    let work = || {
        let mut stats = ExchangeStats::default();
        while let Some(&(_, p)) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
            let (i, j) = pairs[p];
            for &q in before[p].iter().filter(|&&q| q != NONE) {
                let mut spins = 0u32;
                while !done[q].load(Ordering::Acquire) {
                    spins += 1;
                    if spins < 1 << 12 {
                        std::hint::spin_loop();
                    } else {
                        std::thread::yield_now();
                    }
                }
            }
            // marks the pair done when it ends, also by a panic (which the
            // scope passes on once every thread has stopped), so that no
            // thread waits for it forever
            struct Done<'a>(&'a AtomicBool);
            impl Drop for Done<'_> {
                fn drop(&mut self) {
                    self.0.store(true, Ordering::Release);
                }
            }
            let _done = Done(&done[p]);
            let (mut vi, mut vj) = (lock(i), lock(j));
            if let Some(Some((a, b))) = exchange_of(&area, ctx, (i, &vi), (j, &vj), &mut stats) {
                (*vi, *vj) = (a, b);
            }
        }
        *totals.lock().unwrap_or_else(|e| e.into_inner()) += stats;
    };
    rayon::scope(|s| {
        for _ in 1..rayon::current_num_threads() {
            s.spawn(|_| work());
        }
        work();
    });
    partition.regions = regions.into_iter().map(|r| r.into_inner().unwrap_or_else(|e| e.into_inner())).collect();
    totals.into_inner().unwrap_or_else(|e| e.into_inner())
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
    use super::{PARALLEL_SYNC_FROM, SyncAssignment, rounds};
    use crate::partition::Partition;
    use crate::{AssignContext, AssignmentAlgorithm};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use swarmtrack_core::{Area, Vec2};

    #[test]
    fn the_pairs_on_a_pool_give_the_sequential_step() {
        // 64 agents at random (more than PARALLEL_SYNC_FROM pairs), targets
        // seen by everyone, five steps each way
        let area = Area::default();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut point = || Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0));
        let generators: Vec<Vec2> = (0..64).map(|_| point()).collect();
        let targets: Vec<Vec2> = (0..600).map(|_| point()).collect();
        let observations = vec![targets; generators.len()];
        let weights = vec![0.0; generators.len()];
        let start = Partition::voronoi(&area, &generators);
        assert!(start.neighbours().len() >= PARALLEL_SYNC_FROM);
        let run = |partition: &mut Partition| {
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            (0..5).map(|_| SyncAssignment.step(partition, &mut ctx)).collect::<Vec<_>>()
        };
        let mut sequential = start.clone();
        let stats = run(&mut sequential);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
        let mut levels = start.clone();
        let stats_levels = pool.install(|| run(&mut levels));
        assert_eq!(stats, stats_levels);
        assert_eq!(sequential.regions, levels.regions);
        assert!(stats.iter().all(|s| s.exchanges > 0) && sequential.regions != start.regions);
    }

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
