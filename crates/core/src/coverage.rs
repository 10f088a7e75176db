//! Full target coverage (2.17) and the worst-case next target positions (7.8).

use crate::geometry::{Vec2, Vec3};

/// The worst case (7.8) of each target's next position as seen from an agent
/// at `agent`: every target moves away from the agent at full speed,
///
/// ```text
/// t*_{k+1} = t_k + W_max dt (t_k - x_k) / ||t_k - x_k||.
/// ```
///
/// Targets are ground vehicles, so "away" is taken in the ground plane
/// (the printed 3-D formula would push `t*` below the ground). A target
/// exactly below the agent has no direction; it is pushed along +E, an
/// arbitrary but deterministic choice. Results are appended to `out` after
/// clearing it.
pub fn worst_case_targets(agent: &Vec3, targets: &[Vec2], w_max: f64, dt: f64, out: &mut Vec<Vec2>) {
    out.clear();
    extend_worst_case_targets(agent, targets, w_max, dt, out);
}

/// [`worst_case_targets`] appending to `out` instead of replacing it.
pub fn extend_worst_case_targets(agent: &Vec3, targets: &[Vec2], w_max: f64, dt: f64, out: &mut Vec<Vec2>) {
    let g = Vec2::new(agent.x, agent.y);
    out.extend(targets.iter().map(|t| worst_case_point(&g, t, w_max * dt)));
}

/// Target `t` moved `step` metres away from the ground point `g` (along +E
/// when it is right below), the one point of (7.8); `step` may include a
/// margin beyond `W_max dt`.
pub fn worst_case_point(g: &Vec2, t: &Vec2, step: f64) -> Vec2 {
    let d = t - g;
    let n = d.norm();
    if step == 0.0 {
        *t
    } else if n > 1e-12 {
        t + d * (step / n)
    } else {
        t + Vec2::new(step, 0.0)
    }
}

/// Whether target `t` is within range `range` of an agent at `agent`
/// (one term of (2.17)).
#[inline]
pub fn in_range(agent: &Vec3, range: f64, t: &Vec2) -> bool {
    let de = agent.x - t.x;
    let dn = agent.y - t.y;
    de * de + dn * dn + agent.z * agent.z <= range * range
}

/// For each target, whether some agent has it within its range (2.17).
/// `agents` pairs each agent's position with its range `R^i`.
pub fn covered_mask(agents: &[(Vec3, f64)], targets: &[Vec2]) -> Vec<bool> {
    targets.iter().map(|t| agents.iter().any(|(x, r)| in_range(x, *r, t))).collect()
}

/// The agents of one instant with their ranges, ready for the coverage
/// test (2.17) of single targets: scanned when there are at most
/// [`crate::cost::SMALL_TEAM`], otherwise in a grid with cells of the
/// largest range. [`CoverIndex::covers`] is [`covered_mask`]'s predicate,
/// exactly.
#[derive(Debug, Clone)]
pub struct CoverIndex<'a> {
    agents: &'a [(Vec3, f64)],
    grid: Option<(crate::PointGrid, f64)>,
}

impl<'a> CoverIndex<'a> {
    /// Indexes `agents` (positions and ranges `R^i`) over `area`.
    pub fn new(agents: &'a [(Vec3, f64)], area: &crate::Area) -> Self {
        let grid = (agents.len() > crate::cost::SMALL_TEAM).then(|| {
            let ground: Vec<Vec2> = agents.iter().map(|(x, _)| Vec2::new(x.x, x.y)).collect();
            let reach = agents.iter().map(|(_, r)| *r).fold(0.0, f64::max);
            (crate::PointGrid::build(area, reach.max(1e-9), &ground), reach)
        });
        CoverIndex { agents, grid }
    }

    /// Whether some agent has `t` within its range. In the grid only the
    /// agents within the largest range on the ground are asked, which
    /// loses none: a 3-D range test that passes has its ground part within
    /// the range.
    #[inline]
    pub fn covers(&self, t: &Vec2) -> bool {
        let agents = self.agents;
        match &self.grid {
            Some((grid, reach)) => grid.any_within(t, *reach, |i| in_range(&agents[i].0, agents[i].1, t)),
            None => agents.iter().any(|(x, r)| in_range(x, *r, t)),
        }
    }
}

/// [`covered_mask`] with the agents in a [`CoverIndex`] (exact).
pub fn covered_mask_indexed(agents: &[(Vec3, f64)], targets: &[Vec2], area: &crate::Area) -> Vec<bool> {
    let index = CoverIndex::new(agents, area);
    targets.iter().map(|t| index.covers(t)).collect()
}

/// Number of targets outside the range of every agent: the violations of
/// (2.17).
pub fn coverage_violations(agents: &[(Vec3, f64)], targets: &[Vec2]) -> usize {
    covered_mask(agents, targets).iter().filter(|c| !**c).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worst_case_moves_away_at_full_speed() {
        let agent = Vec3::new(0.0, 0.0, 10.0);
        let mut out = Vec::new();
        worst_case_targets(&agent, &[Vec2::new(3.0, 4.0), Vec2::new(0.0, 0.0)], 2.0, 0.5, &mut out);
        assert!((out[0] - Vec2::new(3.6, 4.8)).norm() < 1e-12);
        assert!((out[1] - Vec2::new(1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn indexed_coverage_is_plain_coverage() {
        use rand::Rng;
        let mut rng = crate::rng::stream_rng(6, crate::rng::RngStream::Study);
        let area = crate::Area::default();
        let agents: Vec<(Vec3, f64)> = (0..30)
            .map(|_| {
                (
                    Vec3::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0), rng.random_range(10.0..30.0)),
                    rng.random_range(15.0..40.0),
                )
            })
            .collect();
        let targets: Vec<Vec2> =
            (0..800).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        assert_eq!(covered_mask(&agents, &targets), covered_mask_indexed(&agents, &targets, &area));
    }

    #[test]
    fn coverage_counts_uncovered_targets() {
        let agents = [(Vec3::new(0.0, 0.0, 3.0), 5.0), (Vec3::new(10.0, 0.0, 0.0), 1.0)];
        let targets = [Vec2::new(4.0, 0.0), Vec2::new(4.5, 0.0), Vec2::new(10.5, 0.0)];
        assert_eq!(covered_mask(&agents, &targets), vec![true, false, true]);
        assert_eq!(coverage_violations(&agents, &targets), 1);
    }
}
