//! A changing team (Section 8.4.2): departure (Algorithm 7) and arrival
//! (Algorithm 8) of an agent, as edits of the partition.
//!
//! The partition keeps one slot per agent of the scenario; an agent out of
//! the team holds an empty region, which has no neighbours, so no
//! assignment algorithm exchanges with it.
//!
//! Arrival splits the chosen agent's region `v_i` by the bisector of two
//! centres, `v_i ∩ B(c_i, c_j)` and `v_i ∩ B(c_j, c_i)`. The thesis writes
//! the centres as `C(x^i)`, `C(x^j)` without defining them for an agent
//! that has no region yet; here they are the two means of a 2-means
//! clustering of the targets `i` observes in `v_i` (so each half holds a
//! cluster of targets and the split is the Lloyd step a two-agent region
//! would take), the halves going to the two agents so that the sum of
//! their squared ground distances to their half's centre is the smaller
//! (the newcomer is guided to the half it reaches sooner, and the two do
//! not cross each other's path when they need not). With fewer than two
//! distinct targets the region is cut through its area centroid, across
//! the line from `i` to the newcomer.

use crate::partition::{Partition, eps_for, split_pair};
use crate::region::Region;
use swarmtrack_core::Vec2;

/// Algorithm 7: the region of departing agent `j` is merged into that of
/// `receiver` (the caller's random pick among [`Partition::neighbours_of`]);
/// `j` is left with an empty region. Any part of `v_j` that `receiver`
/// already held (an overlap of an unfinished gossip exchange) is not
/// duplicated.
///
/// # Panics
/// If `j` or `receiver` is out of range or they are equal (a caller bug).
pub fn depart(partition: &mut Partition, j: usize, receiver: usize) {
    assert!(j != receiver && j < partition.len() && receiver < partition.len(), "depart({j} into {receiver})");
    let eps = partition.eps();
    let leaving = std::mem::take(&mut partition.regions[j]);
    partition.regions[receiver] = merged(&partition.regions[receiver], &leaving, eps);
}

/// `receiver ∪ leaving`, without duplicating what they share (Algorithm 7's
/// `v^i ∪ v^j`).
pub fn merged(receiver: &Region, leaving: &Region, eps: f64) -> Region {
    let extra = leaving.difference(receiver, eps);
    let mut out = receiver.union_disjoint(&extra);
    out.merge_pieces(eps);
    out
}

/// The agent a departing `j` hands its region to when it has no neighbour
/// (only possible when it is the sole member with area, or its region is
/// empty): the member with the largest region other than `j`.
pub fn fallback_receiver(partition: &Partition, j: usize) -> Option<usize> {
    (0..partition.len())
        .filter(|&i| i != j && !partition.regions[i].is_empty())
        .max_by(|&a, &b| partition.regions[a].area().total_cmp(&partition.regions[b].area()))
}

/// Algorithm 7's choice of who takes departing agent `j`'s region, the one
/// rule the simulator and a fleet share: a neighbour of `j` in `partition`
/// that is in the team (`in_team`), the `pick(len)`-th of them in index
/// order (`pick` is the caller's draw in `0..len`: the simulator's event
/// stream, or in a fleet [`swarmtrack_core::rng::shared_hash`] that every
/// process computes alike); without such a neighbour, [`fallback_receiver`].
/// `None` when no agent in the team can take the region. `pick` is called
/// only when there is a neighbour to pick from.
pub fn choose_receiver(
    partition: &Partition,
    j: usize,
    in_team: &[bool],
    pick: &mut dyn FnMut(usize) -> usize,
) -> Option<usize> {
    let neighbours: Vec<usize> = partition.neighbours_of(j).into_iter().filter(|&i| member(in_team, i)).collect();
    pick_one(&neighbours, pick).or_else(|| fallback_receiver(partition, j).filter(|&i| member(in_team, i)))
}

/// Algorithm 8's choice of whose region arriving agent `j` splits, the one
/// rule the simulator and a fleet share: the `pick(len)`-th member of the
/// team other than `j`, in index order (`pick` as in [`choose_receiver`];
/// a member whose region is too small to split refuses in [`arrive`]).
/// `None` when there is no other member.
pub fn choose_host(
    partition: &Partition,
    j: usize,
    in_team: &[bool],
    pick: &mut dyn FnMut(usize) -> usize,
) -> Option<usize> {
    let members: Vec<usize> = (0..partition.len()).filter(|&i| i != j && member(in_team, i)).collect();
    pick_one(&members, pick)
}

/// Whether agent `i` is in the team (`false` beyond the list).
fn member(in_team: &[bool], i: usize) -> bool {
    in_team.get(i).copied().unwrap_or(false)
}

/// The `pick(len)`-th of `candidates` (clamped to the last), `None` without
/// calling `pick` when there are none.
fn pick_one(candidates: &[usize], pick: &mut dyn FnMut(usize) -> usize) -> Option<usize> {
    let last = candidates.len().checked_sub(1)?;
    Some(candidates[pick(candidates.len()).min(last)])
}

/// Algorithm 8: newcomer `j` (empty region) takes one half of `v_i`.
/// `observed_i`: the targets `i` measures (those in `v_i` are clustered);
/// `ground_i`, `ground_j`: the two agents' ground positions. Returns
/// whether the region was split (it is not when `v_i` is empty or too thin
/// to halve, and then `j` stays out of the team).
///
/// # Panics
/// If `i` or `j` is out of range or they are equal (a caller bug).
pub fn arrive(
    partition: &mut Partition,
    i: usize,
    j: usize,
    observed_i: &[Vec2],
    ground_i: Vec2,
    ground_j: Vec2,
) -> bool {
    assert!(i != j && i < partition.len() && j < partition.len(), "arrive({j} into {i})");
    let Some((ci, cj)) = split_centres(&partition.regions[i], observed_i, ground_i, ground_j, eps_for(&partition.area))
    else {
        return false;
    };
    let mut halves = split_pair(&partition.regions[i], &Region::empty(), &ci, 0.0, &cj, 0.0, &partition.area);
    if halves.is_none() {
        // a non-convex region whose cluster line misses it: cut through
        // its area centroid instead
        halves = area_cut(&partition.regions[i], ground_i, ground_j)
            .and_then(|(a, b)| split_pair(&partition.regions[i], &Region::empty(), &a, 0.0, &b, 0.0, &partition.area));
    }
    match halves {
        Some((keep, give)) => {
            partition.regions[i] = keep;
            partition.regions[j] = give;
            true
        }
        None => false,
    }
}

/// The centres `(c_i, c_j)` whose bisector splits `region` on arrival.
fn split_centres(region: &Region, observed: &[Vec2], gi: Vec2, gj: Vec2, eps: f64) -> Option<(Vec2, Vec2)> {
    if region.is_empty() {
        return None;
    }
    let inside: Vec<Vec2> = observed.iter().copied().filter(|p| region.contains(p, eps)).collect();
    let Some((a, b)) = two_means(&inside, 1e3 * eps) else { return area_cut(region, gi, gj) };
    // the matching of agents to halves with the shorter flights
    let keep = (a - gi).norm_squared() + (b - gj).norm_squared();
    let swap = (b - gi).norm_squared() + (a - gj).norm_squared();
    Some(if keep <= swap { (a, b) } else { (b, a) })
}

/// Two centres a small step either side of the area centroid, along the
/// line from `gi` to `gj` (East when they coincide).
fn area_cut(region: &Region, gi: Vec2, gj: Vec2) -> Option<(Vec2, Vec2)> {
    let c = region.area_centroid()?;
    let d = gj - gi;
    let dir = if d.norm() > 0.0 { d / d.norm() } else { Vec2::new(1.0, 0.0) };
    let step = 1e-3 * region.area().sqrt().max(f64::MIN_POSITIVE);
    Some((c - dir * step, c + dir * step))
}

/// Lloyd's 2-means of `points` (deterministic start: the point farthest
/// from the mean, then the point farthest from it); `None` with fewer than
/// two points farther apart than `tol`.
fn two_means(points: &[Vec2], tol: f64) -> Option<(Vec2, Vec2)> {
    if points.len() < 2 {
        return None;
    }
    let mean: Vec2 = points.iter().sum::<Vec2>() / points.len() as f64;
    let far = |from: Vec2| {
        points.iter().copied().max_by(|p, q| (p - from).norm_squared().total_cmp(&(q - from).norm_squared()))
    };
    let mut a = far(mean)?;
    let mut b = far(a)?;
    if (a - b).norm() <= tol {
        return None;
    }
    for _ in 0..50 {
        let (mut sa, mut na, mut sb, mut nb) = (Vec2::zeros(), 0usize, Vec2::zeros(), 0usize);
        for p in points {
            if (p - a).norm_squared() <= (p - b).norm_squared() {
                sa += p;
                na += 1;
            } else {
                sb += p;
                nb += 1;
            }
        }
        if na == 0 || nb == 0 {
            break;
        }
        let (a2, b2) = (sa / na as f64, sb / nb as f64);
        let moved = (a2 - a).norm() + (b2 - b).norm();
        (a, b) = (a2, b2);
        if moved <= tol {
            break;
        }
    }
    Some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmtrack_core::Area;

    fn grid3() -> Partition {
        let area = Area::default();
        Partition::voronoi(&area, &[Vec2::new(20.0, 50.0), Vec2::new(50.0, 50.0), Vec2::new(80.0, 50.0)])
    }

    #[test]
    fn departure_hands_the_whole_region_over() {
        let mut p = grid3();
        let before = p.regions[0].area() + p.regions[1].area();
        depart(&mut p, 0, 1);
        assert!(p.regions[0].is_empty());
        assert!((p.regions[1].area() - before).abs() < 1e-9);
        let c = p.check();
        assert!(c.area_error < 1e-12 && c.max_overlap < 1e-12, "{c:?}");
        assert!(p.neighbours_of(0).is_empty());
        assert_eq!(p.neighbours(), vec![(1, 2)]);
    }

    #[test]
    fn arrival_splits_between_the_target_clusters() {
        let mut p = grid3();
        depart(&mut p, 0, 1);
        // two clusters inside the merged region [0, 65] x [0, 100]
        let targets: Vec<Vec2> = (0..10)
            .map(|q| Vec2::new(10.0 + q as f64 * 0.1, 20.0))
            .chain((0..10).map(|q| Vec2::new(50.0, 80.0 + q as f64 * 0.1)))
            .collect();
        let gi = Vec2::new(50.0, 75.0);
        assert!(arrive(&mut p, 1, 0, &targets, gi, Vec2::new(0.0, 0.0)));
        let c = p.check();
        assert!(c.area_error < 1e-12 && c.max_overlap < 1e-12 && c.empty_regions == 0, "{c:?}");
        // i keeps the cluster near itself, the newcomer the other
        assert!(p.regions[1].contains(&Vec2::new(50.0, 80.5), 1e-9));
        assert!(p.regions[0].contains(&Vec2::new(10.5, 20.0), 1e-9));
        // a newcomer entering beside i's cluster takes that one instead
        let mut q = grid3();
        depart(&mut q, 0, 1);
        assert!(arrive(&mut q, 1, 0, &targets, Vec2::new(40.0, 50.0), Vec2::new(50.0, 90.0)));
        assert!(q.regions[0].contains(&Vec2::new(50.0, 80.5), 1e-9));
    }

    #[test]
    fn arrival_without_targets_cuts_through_the_area_centroid() {
        let mut p = grid3();
        depart(&mut p, 2, 1);
        assert!(arrive(&mut p, 1, 2, &[], Vec2::new(50.0, 50.0), Vec2::new(100.0, 50.0)));
        // the merged region spans [35, 100] x [0, 100]: the cut is at its middle
        let half = 0.5 * (100.0 - 35.0) * 100.0;
        assert!((p.regions[2].area() - half).abs() < 1e-3, "{}", p.regions[2].area());
        assert!(p.regions[2].contains(&Vec2::new(95.0, 50.0), 1e-9));
        assert!(p.check().is_valid(1e-9));
    }

    #[test]
    fn arrival_into_an_empty_region_is_refused() {
        let mut p = grid3();
        depart(&mut p, 2, 1);
        assert!(!arrive(&mut p, 2, 0, &[], Vec2::zeros(), Vec2::zeros()));
        assert!(p.regions[2].is_empty());
    }
}
