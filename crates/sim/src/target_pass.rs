//! The metrics' work over the true targets, in one pass: per target its
//! closest agent now (2.7) and at every horizon step of the plans (2.8),
//! whether some agent covers it (2.17), its owner and whether it lies in
//! two regions. Each per-target term is computed by the same arithmetic as
//! the separate sums of `swarmtrack_core::cost` and `coverage`, written
//! into a buffer, and the buffers are summed in target order afterwards;
//! so the numbers are the same to the bit whether the targets are walked
//! on one thread or in chunks on a pool's threads.
//!
//! The targets are walked in the order of their cells, so consecutive
//! targets ask the same few cells of every index.

use rayon::iter::{
    IndexedParallelIterator, IntoParallelRefIterator, IntoParallelRefMutIterator, ParallelExtend, ParallelIterator,
};
use rayon::slice::{ParallelSlice, ParallelSliceMut};
use std::sync::OnceLock;
use swarmtrack_assign::{Partition, RegionIndex};
use swarmtrack_core::cost::{ClosestIndex, FramesClosest, PlannedPath};
use swarmtrack_core::coverage::CoverIndex;
use swarmtrack_core::{Area, GridFrame, Vec2, Vec3};

/// Targets per task on the pool.
const CHUNK: usize = 2048;

/// What the pass found.
#[derive(Debug, Clone)]
pub(crate) struct TargetTerms {
    /// The horizon criterion (2.8).
    pub cost: f64,
    /// `sum_q min_i ||x^i_k - t^q_k||^2`, the first term of (2.7).
    pub single: f64,
    /// Per target, whether some agent has it within range.
    pub covered: Vec<bool>,
    /// Per target, its region.
    pub owners: Vec<Option<usize>>,
    /// Targets in more than one region.
    pub in_overlap: usize,
}

/// The team and the partition the pass measures the targets against.
pub(crate) struct TeamView<'a> {
    /// The team's planned paths (2.8).
    pub paths: &'a [PlannedPath<'a>],
    /// The team's positions now.
    pub positions: &'a [Vec3],
    /// The team's positions now with their ranges.
    pub with_range: &'a [(Vec3, f64)],
    /// `rho`, `phi` of (2.8).
    pub rho: f64,
    pub phi: f64,
    pub area: &'a Area,
    pub partition: &'a Partition,
    pub index: &'a RegionIndex,
}

/// The pass's working buffers, kept from one step to the next so that a
/// steady step does not ask the allocator (and the kernel, for buffers
/// this large) for them again.
#[derive(Debug, Clone, Default)]
pub(crate) struct PassBuffers {
    cells: Vec<u32>,
    start: Vec<u32>,
    order: Vec<u32>,
    /// Per target, its place in `order`.
    place: Vec<u32>,
    sorted: Vec<Vec2>,
    single: Vec<f64>,
    terms: Vec<f64>,
    covered: Vec<bool>,
    owners: Vec<Option<usize>>,
    /// `single` and `terms` back in target order.
    single_by_target: Vec<f64>,
    terms_by_target: Vec<f64>,
}

/// `v` holding `len` copies of `value` (its old contents dropped, its
/// capacity kept).
fn refill<T: Clone>(v: &mut Vec<T>, len: usize, value: T) {
    v.clear();
    v.resize(len, value);
}

/// The pass over `truth` (non-empty, with a non-empty team; the callers
/// keep the separate sums for the empty cases, whose conventions they
/// define). With `pool`, chunks of targets run on its threads.
pub(crate) fn measure(
    team: &TeamView<'_>,
    truth: &[Vec2],
    pool: Option<&rayon::ThreadPool>,
    buffers: &mut PassBuffers,
) -> TargetTerms {
    let m = truth.len();
    let horizon = team.paths.iter().map(|p| p.positions.len()).max().unwrap_or(0);
    // the team at each horizon step, as (2.8) pads it: an empty path is left
    // out, a short one repeats its last position
    let at: Vec<Vec<Vec3>> = (0..horizon)
        .map(|t| team.paths.iter().filter_map(|p| p.positions.get(t).or(p.positions.last()).copied()).collect())
        .collect();
    // Every frame (now, then each horizon step) from one scan of the
    // target's block in `frames` (of the whole team, for a small one)
    // where it decides; each frame's own index (built at its first use)
    // where it does not. Either way the same squared distances.
    let frames = (team.paths.len() == team.positions.len())
        .then(|| {
            FramesClosest::new(
                team.positions,
                horizon + 1,
                |h, i| team.paths[i].positions.get(h - 1).or(team.paths[i].positions.last()).copied(),
                team.area,
            )
        })
        .flatten();
    let now = OnceLock::new();
    let now = || now.get_or_init(|| ClosestIndex::new(team.positions, team.area));
    let ahead: Vec<OnceLock<ClosestIndex<'_>>> = at.iter().map(|_| OnceLock::new()).collect();
    let ahead = |h: usize| ahead[h].get_or_init(|| ClosestIndex::new(&at[h], team.area));
    // Coverage (2.17) from the closest agent now when every agent has the
    // same range `R`: some agent covers the target exactly when the
    // smallest of the squared distances `de^2 + dn^2 + h^2` is at most
    // `R^2`. Where the smallest is within a relative 1e-9 of `R^2` (where
    // the two computations' rounding could disagree) the index asks every
    // agent in reach, as it does for a team of different ranges.
    let same_range = team.with_range.first().map(|(_, r)| *r).filter(|r| team.with_range.iter().all(|(_, s)| s == r));
    let cover = OnceLock::new();
    let cover = || cover.get_or_init(|| CoverIndex::new(team.with_range, team.area));
    let covers = |t: &Vec2, closest: f64| match same_range {
        Some(r) if closest < r * r * (1.0 - 1e-9) => true,
        Some(r) if closest > r * r * (1.0 + 1e-9) => false,
        _ => cover().covers(t),
    };
    let stride = horizon.max(1);

    // The targets are walked in the order of their cells (row by row over
    // the region index's grid, about one cell per piece), so that
    // consecutive targets ask the same few cells of every index, and whole
    // runs of them the same cell of the region index; what a target gets is
    // written at its place in that order and put back at its own index
    // afterwards.
    let PassBuffers {
        cells,
        start,
        order,
        place,
        sorted,
        single: single_o,
        terms: terms_o,
        covered: covered_o,
        owners: owners_o,
        single_by_target,
        terms_by_target,
    } = buffers;
    spatial_order(truth, team.index.frame(), cells, start, order, place);
    // the targets themselves in that order: one gathering pass, whose
    // loads do not wait on each other, instead of a scattered load at the
    // head of every target's chain of queries
    sorted.clear();
    sorted.extend(order.iter().map(|&o| truth[o as usize]));
    // every slot is written by the walk below (a term only where it is
    // read), so the buffers need their lengths, not their contents
    single_o.resize(m, 0.0);
    terms_o.resize(m * stride, 0.0);
    covered_o.resize(m, false);
    owners_o.resize(m, None);
    // one chunk of the order into its slices of the buffers; returns how
    // many of its targets lie in two regions
    let chunk = |order: &[Vec2],
                 single: &mut [f64],
                 terms: &mut [f64],
                 covered: &mut [bool],
                 owners: &mut [Option<usize>]|
     -> usize {
        let mut overlap = 0;
        let mut found = vec![f64::NAN; horizon + 1];
        for (q, t) in order.iter().enumerate() {
            if let Some(f) = &frames {
                f.closest(t, &mut found);
            }
            let d = |index: &ClosestIndex<'_>| index.closest(t).map_or(f64::INFINITY, |(_, d)| d);
            single[q] = if found[0].is_nan() { d(now()) } else { found[0] };
            for h in 0..horizon {
                terms[q * stride + h] = if found[h + 1].is_nan() { d(ahead(h)) } else { found[h + 1] };
            }
            covered[q] = covers(t, single[q]);
        }
        // owners and overlap cell by cell of the region index (the order's
        // cells are its cells)
        team.index.owners_and_counts(team.partition, order, |q, owner, count| {
            owners[q] = owner;
            overlap += usize::from(count > 1);
        });
        overlap
    };
    let in_overlap = match pool {
        Some(pool) => pool.install(|| {
            sorted
                .par_chunks(CHUNK)
                .zip(single_o.par_chunks_mut(CHUNK))
                .zip(terms_o.par_chunks_mut(CHUNK * stride))
                .zip(covered_o.par_chunks_mut(CHUNK))
                .zip(owners_o.par_chunks_mut(CHUNK))
                .map(|((((t, s), h), c), o)| chunk(t, s, h, c, o))
                .sum()
        }),
        None => chunk(sorted, single_o, terms_o, covered_o, owners_o),
    };
    // Back in target order, each target reading its place (random reads,
    // on the pool's threads when there is one) ...
    let mut covered = Vec::with_capacity(m);
    let mut owners = Vec::with_capacity(m);
    single_by_target.resize(m, 0.0);
    terms_by_target.resize(m * stride, 0.0);
    let gather_terms = |(s, t): (&mut f64, &mut [f64]), p: u32| {
        let p = p as usize;
        *s = single_o[p];
        t.copy_from_slice(&terms_o[p * stride..(p + 1) * stride]);
    };
    match pool {
        Some(pool) => pool.install(|| {
            covered.par_extend(place.par_iter().map(|&p| covered_o[p as usize]));
            owners.par_extend(place.par_iter().map(|&p| owners_o[p as usize]));
            single_by_target
                .par_iter_mut()
                .zip(terms_by_target.par_chunks_mut(stride))
                .zip(place.par_iter())
                .for_each(|(st, &p)| gather_terms(st, p));
        }),
        None => {
            covered.extend(place.iter().map(|&p| covered_o[p as usize]));
            owners.extend(place.iter().map(|&p| owners_o[p as usize]));
            single_by_target
                .iter_mut()
                .zip(terms_by_target.chunks_exact_mut(stride))
                .zip(place.iter())
                .for_each(|(st, &p)| gather_terms(st, p));
        }
    }
    // ... then the sums in target order, as the separate passes sum: each
    // one a sequential fold over the targets (the terms are non-negative,
    // so starting at 0 is starting at `Sum`'s -0).
    let mut single = 0.0;
    let mut sums = vec![0.0; horizon];
    for (s1, terms) in single_by_target.iter().zip(terms_by_target.chunks_exact(stride)) {
        single += s1;
        for (s, t) in sums.iter_mut().zip(terms) {
            *s += t;
        }
    }
    let mut cost = team.rho * team.paths.iter().map(|p| p.input_sq_sum).sum::<f64>();
    for (h, s) in sums.into_iter().enumerate() {
        cost += if h + 1 == horizon { (1.0 + team.phi) * s } else { s };
    }
    TargetTerms { cost, single, covered, owners, in_overlap }
}

/// The targets' indices grouped by cell of `frame` (the region index's
/// grid, about one cell per piece of the regions), cells row by row,
/// indices increasing within a cell (a counting sort), into `order`, and
/// each target's place in it into `place`; `cells` and `start` are its
/// working space.
fn spatial_order(
    truth: &[Vec2],
    frame: &GridFrame,
    cells: &mut Vec<u32>,
    start: &mut Vec<u32>,
    order: &mut Vec<u32>,
    place: &mut Vec<u32>,
) {
    refill(start, frame.len() + 1, 0);
    cells.clear();
    cells.extend(truth.iter().map(|t| frame.cell_of(t) as u32));
    for &c in cells.iter() {
        start[c as usize + 1] += 1;
    }
    for c in 0..frame.len() {
        start[c + 1] += start[c];
    }
    order.resize(truth.len(), 0);
    place.resize(truth.len(), 0);
    for (q, &c) in cells.iter().enumerate() {
        let p = start[c as usize];
        order[p as usize] = q as u32;
        place[q] = p;
        start[c as usize] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;
    use swarmtrack_core::cost::{closest_agent_sum_indexed, horizon_cost_indexed};
    use swarmtrack_core::coverage::covered_mask;
    use swarmtrack_core::{RngStream, stream_rng};

    /// The pass gives what the separate sums give: every term, the
    /// coverage of each target (targets at exactly the range, just inside
    /// and just outside, where the closest agent's distance decides or the
    /// index must), owners and overlap; one thread or a pool; one range for
    /// the team or several.
    #[test]
    fn the_pass_is_the_separate_sums() {
        let area = Area { e_min: 0.0, e_max: 400.0, n_min: 0.0, n_max: 400.0 };
        let mut rng = stream_rng(11, RngStream::Study);
        let n = 60;
        let positions: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.random_range(0.0..400.0), rng.random_range(0.0..400.0), rng.random_range(5.0..15.0)))
            .collect();
        let plans: Vec<Vec<Vec3>> = positions
            .iter()
            .map(|x| (1..=3).map(|t| x + Vec3::new(t as f64 * rng.random_range(-2.0..2.0), 1.0, 0.0)).collect())
            .collect();
        let paths: Vec<PlannedPath<'_>> =
            plans.iter().map(|p| PlannedPath { positions: p, input_sq_sum: 2.5 }).collect();
        let ground: Vec<Vec2> = positions.iter().map(|x| Vec2::new(x.x, x.y)).collect();
        let partition = Partition::voronoi(&area, &ground);
        let index = partition.index();
        let r = 30.0;
        let mut truth: Vec<Vec2> =
            (0..6000).map(|_| Vec2::new(rng.random_range(0.0..400.0), rng.random_range(0.0..400.0))).collect();
        // targets at the range of agent 0 (ground distance sqrt(R^2 - h^2)),
        // and a hair inside and outside it
        let x0 = positions[0];
        let ground_r = (r * r - x0.z * x0.z).sqrt();
        for (k, scale) in [1.0, 1.0 - 1e-12, 1.0 + 1e-12, 1.0 - 1e-6, 1.0 + 1e-6].iter().enumerate() {
            let a = k as f64;
            truth.push(Vec2::new(x0.x + ground_r * scale * a.cos(), x0.y + ground_r * scale * a.sin()));
        }
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a pool");
        let ranges: [Vec<f64>; 2] = [vec![r; n], (0..n).map(|i| if i % 2 == 0 { r } else { 0.8 * r }).collect()];
        for ranges in &ranges {
            let with_range: Vec<(Vec3, f64)> = positions.iter().zip(ranges).map(|(x, r)| (*x, *r)).collect();
            let team = TeamView {
                paths: &paths,
                positions: &positions,
                with_range: &with_range,
                rho: 0.01,
                phi: 0.5,
                area: &area,
                partition: &partition,
                index: &index,
            };
            let covered = covered_mask(&with_range, &truth);
            assert!(covered.iter().any(|c| !c) && covered.iter().any(|c| *c));
            for pool in [None, Some(&pool)] {
                let t = measure(&team, &truth, pool, &mut PassBuffers::default());
                assert_eq!(t.covered, covered);
                assert_eq!(t.single.to_bits(), closest_agent_sum_indexed(&positions, &truth, &area).to_bits());
                assert_eq!(t.cost.to_bits(), horizon_cost_indexed(&paths, &truth, 0.01, 0.5, &area).to_bits());
                let owners: Vec<Option<usize>> = truth.iter().map(|p| index.owner_of(&partition, p)).collect();
                assert_eq!(t.owners, owners);
                let overlap = truth.iter().filter(|p| index.containing_count(&partition, p) > 1).count();
                assert_eq!(t.in_overlap, overlap);
            }
        }
    }
}
