//! Cost functions: the single-step criterion `J` (2.7), the horizon criterion
//! `J-bar` (2.8), the local criterion (7.2) and the energy functional `H`
//! (6.9).
//!
//! Targets are ground points `(E, N, 0)`; agent positions are `(E, N, h)`.

use crate::geometry::{Vec2, Vec3};

#[inline]
fn dist2(x: &Vec3, t: &Vec2) -> f64 {
    let de = x.x - t.x;
    let dn = x.y - t.y;
    de * de + dn * dn + x.z * x.z
}

/// Up to this many agents a scan of all of them beats building a grid
/// for the closest-agent queries (measured: docs/performance.md, "Where a
/// step's time goes"); the grid and the scan give bit-identical results
/// (the same squared distances, `de^2 + dn^2 + h^2`, minimised).
pub const SMALL_TEAM: usize = 32;

/// `sum_q min_i ||x^i - t^q||^2`: every target is charged to its closest
/// agent. With no agents the sum is `+inf` unless there are no targets.
pub fn closest_agent_sum(agents: &[Vec3], targets: &[Vec2]) -> f64 {
    targets.iter().map(|t| agents.iter().map(|x| dist2(x, t)).fold(f64::INFINITY, f64::min)).sum()
}

/// The agents of one instant ready for closest-agent queries: scanned
/// when there are at most [`SMALL_TEAM`], otherwise in a
/// [`crate::PointGrid`] over the area with about one agent per cell. Every
/// query gives the minimum of `||x^i - t||^2` (the same squared distances,
/// `de^2 + dn^2 + h^2`, either way) and its agent, ties to the lower index.
#[derive(Debug, Clone)]
pub struct ClosestIndex<'a> {
    agents: &'a [Vec3],
    grid: Option<(crate::PointGrid, crate::spatial::Blocks)>,
}

impl<'a> ClosestIndex<'a> {
    /// Indexes `agents` over `area`.
    pub fn new(agents: &'a [Vec3], area: &crate::Area) -> Self {
        let grid = (agents.len() > SMALL_TEAM).then(|| {
            let ground: Vec<Vec2> = agents.iter().map(|x| Vec2::new(x.x, x.y)).collect();
            let cell = (area.measure() / agents.len() as f64).sqrt();
            let grid = crate::PointGrid::build(area, cell, &ground);
            let blocks = grid.blocks(|i| agents[i].z * agents[i].z);
            (grid, blocks)
        });
        ClosestIndex { agents, grid }
    }

    /// The agent closest to `t` and the squared distance (`None` with no
    /// agents).
    #[inline]
    pub fn closest(&self, t: &Vec2) -> Option<(usize, f64)> {
        let agents = self.agents;
        match &self.grid {
            Some((grid, blocks)) => grid.nearest_plus(blocks, t, |i| agents[i].z * agents[i].z),
            // ties to the lower index, as the grid's search
            None => agents.iter().enumerate().fold(None, |best: Option<(usize, f64)>, (i, x)| {
                let d = dist2(x, t);
                if best.is_none_or(|(_, b)| d < b) { Some((i, d)) } else { best }
            }),
        }
    }
}

/// Closest-agent queries of one team at several instants (frames) whose
/// positions stay near those of the first, from one grid of the first:
/// frame 0 the positions now, frame `h` the plans' `h`-th positions, as
/// (2.7) and (2.8) ask them for each target. Per cell, the agents of the
/// 3 x 3 block around it are packed with their positions in every frame
/// ([`crate::PointGrid::block_runs`]), so one scan of that run gives every
/// frame's best among them. An agent outside the block is at least a cell
/// from the target now, and at most `D_h` (the team's largest ground
/// displacement from frame 0 to `h`) from where it is now, so when a
/// frame's best is below `(cell - D_h)^2` that best is the minimum over
/// the whole team; otherwise the frame is left undecided for the caller
/// to ask its own [`ClosestIndex`]. A decided frame gets the same squared
/// distance, `de^2 + dn^2 + h^2` by the same arithmetic as
/// [`PointGrid::nearest_plus`](crate::PointGrid::nearest_plus), as the
/// index would: the minimum of the same numbers.
///
/// A team of at most [`SMALL_TEAM`] agents has no grid: its one run holds
/// every agent, and a frame is decided whenever its best is finite (the
/// scan then is over the whole team); only a target whose distances are
/// all NaN or infinite is left to the index.
#[derive(Debug, Clone)]
pub struct FramesClosest {
    /// `None` for a small team (one run of every agent).
    grid: Option<crate::PointGrid>,
    frames: usize,
    /// Per cell, its block's run of `entries`, in units of agents.
    start: Vec<usize>,
    /// Per block agent, per frame, `(e, n, h^2)`; an agent absent from a
    /// frame has `h^2 = +inf` there.
    entries: Vec<[f64; 3]>,
    /// Per frame, the bound below which a best decides it (0: never).
    decides_below: Vec<f64>,
}

impl FramesClosest {
    /// The queries for `agents.len()` agents in `frames` frames, agent
    /// `i`'s position in frame `h` being `at(h, i)` (`None`: not in that
    /// frame; frame 0 takes every agent, from `agents`). `None` when there
    /// are no agents, no frames, or a coordinate that is not finite (the
    /// indices' own answers are then the rule).
    pub fn new(
        agents: &[Vec3],
        frames: usize,
        at: impl Fn(usize, usize) -> Option<Vec3>,
        area: &crate::Area,
    ) -> Option<Self> {
        let n = agents.len();
        if n == 0 || frames == 0 {
            return None;
        }
        let finite = |x: &Vec3| x.iter().all(|v| v.is_finite());
        let mut positions: Vec<[f64; 3]> = Vec::with_capacity(n * frames);
        let mut reach = vec![0.0_f64; frames];
        for (i, x) in agents.iter().enumerate() {
            if !finite(x) {
                return None;
            }
            positions.push([x.x, x.y, x.z * x.z]);
            for (h, r) in reach.iter_mut().enumerate().skip(1) {
                match at(h, i) {
                    Some(p) if !finite(&p) => return None,
                    Some(p) => {
                        *r = r.max((Vec2::new(p.x, p.y) - Vec2::new(x.x, x.y)).norm());
                        positions.push([p.x, p.y, p.z * p.z]);
                    }
                    None => positions.push([0.0, 0.0, f64::INFINITY]),
                }
            }
        }
        if n <= SMALL_TEAM {
            // one run, in agent order; the whole team is always scanned
            let decides_below = vec![f64::INFINITY; frames];
            return Some(FramesClosest { grid: None, frames, start: vec![0, n], entries: positions, decides_below });
        }
        let ground: Vec<Vec2> = agents.iter().map(|x| Vec2::new(x.x, x.y)).collect();
        let grid = crate::PointGrid::build(area, (area.measure() / n as f64).sqrt(), &ground);
        let cell = grid.frame().cell;
        let mut entries = Vec::new();
        let start = grid.block_runs(|i, _| entries.extend_from_slice(&positions[i * frames..(i + 1) * frames]));
        // room for rounding in the distances compared
        let decides_below = reach
            .iter()
            .map(|d| {
                let gap = (cell - d) * (1.0 - 1e-9);
                if gap > 0.0 { gap * gap } else { 0.0 }
            })
            .collect();
        let grid = Some(grid);
        Some(FramesClosest { grid, frames, start, entries, decides_below })
    }

    /// Per frame `h`, `out[h]` the squared distance from `t` to the
    /// closest agent in frame `h`, or NaN where the block does not decide
    /// it. `out` holds at least as many numbers as there are frames.
    #[inline]
    pub fn closest(&self, t: &Vec2, out: &mut [f64]) {
        let f = self.frames;
        let out = &mut out[..f];
        out.fill(f64::INFINITY);
        let c = self.grid.as_ref().map_or(0, |g| g.frame().cell_of(t));
        for agent in self.entries[self.start[c] * f..self.start[c + 1] * f].chunks_exact(f) {
            for (best, &[e, n, h2]) in out.iter_mut().zip(agent) {
                // the smaller, by a comparison the processor's `min`
                // instruction makes without a branch; as `f64::min` here,
                // where `best` is never NaN (a NaN `d`, from a NaN target,
                // keeps `best` either way), without its steps for NaN
                let d = (Vec2::new(e, n) - t).norm_squared() + h2;
                *best = if d < *best { d } else { *best };
            }
        }
        for (best, &bound) in out.iter_mut().zip(&self.decides_below) {
            if *best >= bound {
                *best = f64::NAN;
            }
        }
    }
}

/// [`closest_agent_sum`] with the agents in a [`ClosestIndex`]: the same
/// minimum for every target (exact, not approximate) and the same
/// summation order, in `O(m)` grid queries instead of `O(m n)`.
pub fn closest_agent_sum_indexed(agents: &[Vec3], targets: &[Vec2], area: &crate::Area) -> f64 {
    if agents.is_empty() {
        return if targets.is_empty() { 0.0 } else { f64::INFINITY };
    }
    if agents.len() <= SMALL_TEAM {
        // the same minimum from the same arithmetic, without building a grid
        return closest_agent_sum(agents, targets);
    }
    let index = ClosestIndex::new(agents, area);
    targets.iter().map(|t| index.closest(t).map_or(f64::INFINITY, |(_, d)| d)).sum()
}

/// Per target, its closest agent and the squared distance
/// `min_i ||x^i - t^q||^2` of [`closest_agent_sum_indexed`] (`None` with no
/// agents), written into `out`: who carries each term of (2.7).
pub fn closest_agents_indexed(
    agents: &[Vec3],
    targets: &[Vec2],
    area: &crate::Area,
    out: &mut Vec<Option<(usize, f64)>>,
) {
    out.clear();
    let index = ClosestIndex::new(agents, area);
    out.extend(targets.iter().map(|t| index.closest(t)));
}

/// The single-step criterion (2.7):
///
/// ```text
/// J_k = sum_q min_i ||x^i_k - t^q_k||^2 + rho sum_i ||u^i_k||^2
/// ```
///
/// `input_sq_norms[i]` is `||u^i_k||^2`.
pub fn single_step_cost(agents: &[Vec3], input_sq_norms: &[f64], targets: &[Vec2], rho: f64) -> f64 {
    closest_agent_sum(agents, targets) + rho * input_sq_norms.iter().sum::<f64>()
}

/// One agent's planned trajectory over the horizon, as (2.8) needs it.
#[derive(Debug, Clone, Copy)]
pub struct PlannedPath<'a> {
    /// Predicted positions `x_{k+1}, ..., x_{k+N}`.
    pub positions: &'a [Vec3],
    /// `sum_t ||u_{k+t}||^2` over the horizon.
    pub input_sq_sum: f64,
}

/// The horizon criterion (2.8) of all agents' planned trajectories against
/// the targets at time `k`:
///
/// ```text
/// J-bar_k = sum_{t=0}^{N-1} [ sum_q min_i ||x^i_{k+t+1} - t^q_k||^2 + rho sum_i ||u^i_{k+t}||^2 ]
///         + phi sum_q min_i ||x^i_{k+N} - t^q_k||^2
/// ```
///
/// All paths must have the same length `N`; shorter paths are padded with
/// their last position (an agent without a plan stays where it is).
pub fn horizon_cost(paths: &[PlannedPath<'_>], targets: &[Vec2], rho: f64, phi: f64) -> f64 {
    horizon_cost_by(paths, rho, phi, |at_t| closest_agent_sum(at_t, targets))
}

/// (2.8) with `closest(positions)` the sum over the targets of the squared
/// distance to the closest of `positions` (one per agent, horizon step `t`).
fn horizon_cost_by(paths: &[PlannedPath<'_>], rho: f64, phi: f64, closest: impl Fn(&[Vec3]) -> f64) -> f64 {
    let horizon = paths.iter().map(|p| p.positions.len()).max().unwrap_or(0);
    let mut total = rho * paths.iter().map(|p| p.input_sq_sum).sum::<f64>();
    let mut at_t = Vec::with_capacity(paths.len());
    for t in 0..horizon {
        at_t.clear();
        at_t.extend(paths.iter().filter_map(|p| p.positions.get(t).or(p.positions.last()).copied()));
        let s = closest(&at_t);
        total += if t + 1 == horizon { (1.0 + phi) * s } else { s };
    }
    total
}

/// [`horizon_cost`] with a grid index per horizon step (exact, same
/// summation order).
pub fn horizon_cost_indexed(
    paths: &[PlannedPath<'_>],
    targets: &[Vec2],
    rho: f64,
    phi: f64,
    area: &crate::Area,
) -> f64 {
    horizon_cost_by(paths, rho, phi, |at_t| closest_agent_sum_indexed(at_t, targets, area))
}

/// The local criterion (7.2) of one agent with its constant terms:
///
/// ```text
/// J-bar = sum_{t=k}^{k+N-1} [ sum_q ||x_{t+1} - t^q_k||^2 + rho ||u_t||^2 ]
///       + phi sum_q ||x_{k+N} - t^q_k||^2
/// ```
pub fn local_objective(positions: &[Vec3], input_sq_sum: f64, targets: &[Vec2], rho: f64, phi: f64) -> f64 {
    let n = positions.len();
    let mut total = rho * input_sq_sum;
    for (t, x) in positions.iter().enumerate() {
        let s: f64 = targets.iter().map(|q| dist2(x, q)).sum();
        total += if t + 1 == n { (1.0 + phi) * s } else { s };
    }
    total
}

/// The energy functional (6.9) with the target density (6.8):
///
/// ```text
/// H(v, y) = sum_i sum_{t^q in v^i} ||y^i - t^q||^2
/// ```
///
/// `owner[q]` is the index of the region holding target `q` (or `None` for
/// a target in no region, which is charged nothing) and `centres[i]` is
/// `y^i`.
pub fn energy(owner: &[Option<usize>], centres: &[Vec2], targets: &[Vec2]) -> f64 {
    owner.iter().zip(targets).filter_map(|(o, t)| o.map(|i| (centres[i] - t).norm_squared())).sum()
}

/// The centre of mass (6.13) of the targets owned by each of `n` regions;
/// `None` for a region that holds no target.
pub fn target_centroids(owner: &[Option<usize>], targets: &[Vec2], n: usize) -> Vec<Option<Vec2>> {
    let mut sum = vec![Vec2::zeros(); n];
    let mut count = vec![0usize; n];
    for (o, t) in owner.iter().zip(targets) {
        if let Some(i) = *o {
            sum[i] += t;
            count[i] += 1;
        }
    }
    sum.into_iter().zip(count).map(|(s, c)| (c > 0).then(|| s / c as f64)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizon_cost_reduces_to_local_objective_for_one_agent() {
        let positions = [Vec3::new(1.0, 2.0, 10.0), Vec3::new(2.0, 2.0, 10.0), Vec3::new(3.0, 1.0, 10.0)];
        let targets = [Vec2::new(0.0, 0.0), Vec2::new(5.0, 5.0)];
        let a = horizon_cost(&[PlannedPath { positions: &positions, input_sq_sum: 3.0 }], &targets, 0.1, 0.5);
        let b = local_objective(&positions, 3.0, &targets, 0.1, 0.5);
        assert!((a - b).abs() < 1e-12);
    }

    #[test]
    fn indexed_sums_are_the_plain_sums() {
        use rand::Rng;
        let mut rng = crate::rng::stream_rng(5, crate::rng::RngStream::Study);
        let area = crate::Area::default();
        let agents: Vec<Vec3> = (0..40)
            .map(|_| {
                Vec3::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0), rng.random_range(10.0..30.0))
            })
            .collect();
        let targets: Vec<Vec2> =
            (0..500).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        assert_eq!(closest_agent_sum(&agents, &targets), closest_agent_sum_indexed(&agents, &targets, &area));
    }

    #[test]
    fn every_decided_frame_is_the_frame_s_own_minimum() {
        use rand::Rng;
        let mut rng = crate::rng::stream_rng(8, crate::rng::RngStream::Study);
        let area = crate::Area::default();
        // small moves (most frames decided), moves near a cell (some
        // not), and moves beyond a cell (none but frame 0); small teams
        // (every frame decided, whatever the moves)
        for (n, step) in
            [(SMALL_TEAM + 1, 0.5), (200, 2.0), (200, 5.0), (400, 40.0), (1, 3.0), (10, 40.0), (SMALL_TEAM, 5.0)]
        {
            let now: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(rng.random_range(-5.0..105.0), rng.random_range(0.0..100.0), rng.random_range(1.0..9.0))
                })
                .collect();
            // three frames ahead; every fifth agent has no plan in frame 2
            let frames: Vec<Vec<Option<Vec3>>> = (1..4)
                .map(|h| {
                    now.iter()
                        .enumerate()
                        .map(|(i, x)| {
                            let d = Vec3::new(rng.random_range(-step..step), rng.random_range(-step..step), 0.0);
                            (h != 2 || i % 5 != 0).then(|| x + d * h as f64)
                        })
                        .collect()
                })
                .collect();
            let f = FramesClosest::new(&now, 4, |h, i| frames[h - 1][i], &area).expect("a team");
            let sets: Vec<Vec<Vec3>> = std::iter::once(now.clone())
                .chain(frames.iter().map(|fr| fr.iter().flatten().copied().collect()))
                .collect();
            let indices: Vec<ClosestIndex<'_>> = sets.iter().map(|x| ClosestIndex::new(x, &area)).collect();
            let mut out = [0.0; 4];
            let mut decided = [0usize; 4];
            for _ in 0..2000 {
                let t = Vec2::new(rng.random_range(-10.0..110.0), rng.random_range(-10.0..110.0));
                f.closest(&t, &mut out);
                for h in 0..4 {
                    if !out[h].is_nan() {
                        decided[h] += 1;
                        assert_eq!(out[h], indices[h].closest(&t).unwrap().1, "n = {n}, frame {h}");
                    }
                }
            }
            assert!(decided[0] > 500, "{decided:?}");
            if n <= SMALL_TEAM {
                // (a frame without agents has no closest one)
                let all: Vec<usize> = sets.iter().map(|x| if x.is_empty() { 0 } else { 2000 }).collect();
                assert_eq!(decided[..], all[..], "n = {n}");
            }
            if step < 1.0 {
                assert!(decided.iter().all(|d| *d > 1000), "{decided:?}");
            }
            if step > 30.0 && n > SMALL_TEAM {
                assert_eq!(decided[1..], [0, 0, 0]);
            }
        }
        // a target whose distances are not finite is left to the index
        let few = vec![Vec3::new(1.0, 1.0, 1.0); SMALL_TEAM];
        let f = FramesClosest::new(&few, 2, |_, i| Some(few[i]), &area).expect("a small team");
        let mut out = [0.0; 2];
        f.closest(&Vec2::new(f64::NAN, 3.0), &mut out);
        assert!(out.iter().all(|d| d.is_nan()));
        f.closest(&Vec2::new(1e300, 3.0), &mut out);
        assert!(out.iter().all(|d| d.is_nan()));
        // none with no agents, nor with a coordinate that is not finite
        assert!(FramesClosest::new(&[], 2, |_, _| None, &area).is_none());
        assert!(FramesClosest::new(&few, 2, |_, _| Some(Vec3::new(0.0, f64::NAN, 1.0)), &area).is_none());
        let mut many = vec![Vec3::new(1.0, 1.0, 1.0); 50];
        assert!(FramesClosest::new(&many, 2, |_, i| Some(many[i]), &area).is_some());
        assert!(FramesClosest::new(&many, 2, |_, _| Some(Vec3::new(f64::NAN, 0.0, 1.0)), &area).is_none());
        many[3].x = f64::INFINITY;
        assert!(FramesClosest::new(&many, 1, |_, i| Some(many[i]), &area).is_none());
    }

    #[test]
    fn closest_agents_on_both_paths_are_the_scan() {
        use rand::Rng;
        let mut rng = crate::rng::stream_rng(6, crate::rng::RngStream::Study);
        let area = crate::Area::default();
        // both sides of SMALL_TEAM: the scan and the grid
        for n in [1, 10, SMALL_TEAM, SMALL_TEAM + 1, 120] {
            let agents: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0), rng.random_range(10.0..30.0))
                })
                .collect();
            let targets: Vec<Vec2> =
                (0..300).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
            let mut out = Vec::new();
            closest_agents_indexed(&agents, &targets, &area, &mut out);
            for (t, got) in targets.iter().zip(&out) {
                let d: Vec<f64> = agents.iter().map(|x| dist2(x, t)).collect();
                let best = d.iter().copied().fold(f64::INFINITY, f64::min);
                let i = d.iter().position(|x| *x == best).unwrap();
                assert_eq!(*got, Some((i, best)), "n = {n}");
            }
            let sum: f64 = out.iter().map(|c| c.unwrap().1).sum();
            assert_eq!(sum, closest_agent_sum_indexed(&agents, &targets, &area));
            assert_eq!(sum, closest_agent_sum(&agents, &targets));
            let ranged: Vec<(Vec3, f64)> = agents.iter().map(|x| (*x, 25.0)).collect();
            assert_eq!(
                crate::coverage::covered_mask_indexed(&ranged, &targets, &area),
                crate::coverage::covered_mask(&ranged, &targets)
            );
        }
    }

    #[test]
    fn closest_agent_takes_the_minimum() {
        let agents = [Vec3::new(0.0, 0.0, 1.0), Vec3::new(10.0, 0.0, 1.0)];
        let targets = [Vec2::new(1.0, 0.0), Vec2::new(9.0, 0.0)];
        assert!((closest_agent_sum(&agents, &targets) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn energy_uses_owner_centres() {
        let targets = [Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(10.0, 0.0)];
        let owner = [Some(0), Some(0), Some(1)];
        let c = target_centroids(&owner, &targets, 2);
        let centres: Vec<Vec2> = c.into_iter().map(|c| c.unwrap()).collect();
        assert!((energy(&owner, &centres, &targets) - 2.0).abs() < 1e-12);
    }
}
