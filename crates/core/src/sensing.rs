//! The sensing model (2.15).
//!
//! Agent `i` at `x` observes target `q` at `t` (on the ground, `h = 0`) when
//! `||x - t|| <= R^i` (3-D distance) and measures
//! `z = t + zeta ||x - t||`, where both ground components of `zeta` are
//! zero-mean Gaussians of standard deviation `xi`, clipped to
//! `noise_bound * xi` (a *bounded* Gaussian, as the thesis states).

use crate::geometry::{Vec2, Vec3};
use crate::params::SensingParams;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// One measurement of one target by one agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Index of the target (the identity; association by identity).
    pub target: usize,
    /// Measured ground position `z`.
    pub position: Vec2,
}

/// 3-D distance between an agent at `x` and a ground point `t`.
#[inline]
pub fn distance_to_ground_point(x: &Vec3, t: &Vec2) -> f64 {
    let de = x.x - t.x;
    let dn = x.y - t.y;
    (de * de + dn * dn + x.z * x.z).sqrt()
}

/// `z = t + zeta d` for a target at `t` seen from squared distance `d2`:
/// the noise pair is drawn only when `xi > 0`, each component clipped to
/// `bound`.
#[inline]
fn measure<R: Rng + ?Sized>(t: &Vec2, d2: f64, xi: f64, bound: f64, rng: &mut R) -> Vec2 {
    if xi <= 0.0 {
        return *t;
    }
    let ze: f64 = StandardNormal.sample(rng);
    let zn: f64 = StandardNormal.sample(rng);
    t + Vec2::new((ze * xi).clamp(-bound, bound), (zn * xi).clamp(-bound, bound)) * d2.sqrt()
}

/// Moves each measurement onto the set every observed target is known to
/// lie in: the ground disc an agent at `agent` with range `range` sees
/// (a target is observed only within `range`), intersected with `area`
/// (targets stay in `Q`). Both sets are convex and hold the true
/// position, so each move brings a measurement no farther from the truth
/// (projection onto a convex set is non-expansive). The disc's projection
/// comes first, then the clamp into `area`, which can only shorten the
/// distance to the disc's centre when the centre lies in `area`.
pub fn clip_to_footprint(agent: &Vec3, range: f64, area: &crate::Area, out: &mut [Observation]) {
    for o in out.iter_mut() {
        o.position = project_to_footprint(agent, range, area, o.position);
    }
}

/// Radius of the ground disc an agent at `agent` with range `range` sees
/// (`sqrt(R^2 - h^2)`; 0 when it flies above its range).
pub fn footprint_radius(agent: &Vec3, range: f64) -> f64 {
    (range * range - agent.z * agent.z).max(0.0).sqrt()
}

/// The point of the sensed ground disc of an agent at `agent` with range
/// `range`, intersected with `area`, that [`clip_to_footprint`] moves `p`
/// to (`p` itself when the disc is empty).
pub fn project_to_footprint(agent: &Vec3, range: f64, area: &crate::Area, p: Vec2) -> Vec2 {
    let radius = footprint_radius(agent, range);
    if radius <= 0.0 {
        return p;
    }
    let centre = Vec2::new(agent.x, agent.y);
    let d = p - centre;
    let n = d.norm();
    let p = if n > radius { centre + d * (radius / n) } else { p };
    Vec2::new(p.x.clamp(area.e_min, area.e_max), p.y.clamp(area.n_min, area.n_max))
}

/// The observations of an agent at `agent` with range `params.range`,
/// appended to `out` (which is cleared first). Noise is drawn from `rng`
/// only when `params.noise > 0`, one pair per observed target, in target
/// order.
pub fn sense<R: Rng + ?Sized>(
    agent: &Vec3,
    targets: &[Vec2],
    params: &SensingParams,
    rng: &mut R,
    out: &mut Vec<Observation>,
) {
    out.clear();
    observe(agent, targets, 0..targets.len(), params, rng, out);
}

/// Appends the observations of `targets[q]`, `q` from `indices` in order,
/// that are within range of `agent`, drawing the noise of each.
fn observe<R: Rng + ?Sized>(
    agent: &Vec3,
    targets: &[Vec2],
    indices: impl Iterator<Item = usize>,
    params: &SensingParams,
    rng: &mut R,
    out: &mut Vec<Observation>,
) {
    let r2 = params.range * params.range;
    let bound = params.noise_bound * params.noise;
    for q in indices {
        let t = &targets[q];
        let de = agent.x - t.x;
        let dn = agent.y - t.y;
        let d2 = de * de + dn * dn + agent.z * agent.z;
        if d2 > r2 {
            continue;
        }
        out.push(Observation { target: q, position: measure(t, d2, params.noise, bound, rng) });
    }
}

/// [`sense`] with the targets in a [`crate::PointGrid`]: only targets
/// within the ground radius `sqrt(R^2 - h^2)` are examined, in index order,
/// so the observations (and the noise drawn) are those of [`sense`].
/// `candidates` is a work buffer.
pub fn sense_indexed<R: Rng + ?Sized>(
    agent: &Vec3,
    targets: &[Vec2],
    grid: &crate::PointGrid,
    params: &SensingParams,
    rng: &mut R,
    candidates: &mut Vec<usize>,
    out: &mut Vec<Observation>,
) {
    out.clear();
    let ground = params.range * params.range - agent.z * agent.z;
    if ground < 0.0 {
        candidates.clear();
        return;
    }
    grid.within(&Vec2::new(agent.x, agent.y), ground.sqrt() * (1.0 + 1e-12), candidates);
    observe(agent, targets, candidates.iter().copied(), params, rng, out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RngStream, stream_rng};

    #[test]
    fn range_is_three_dimensional() {
        let params = SensingParams { range: 5.0, ..Default::default() };
        let agent = Vec3::new(0.0, 0.0, 3.0);
        let targets = [Vec2::new(4.0, 0.0), Vec2::new(4.1, 0.0)];
        let mut out = Vec::new();
        sense(&agent, &targets, &params, &mut stream_rng(1, RngStream::Sensing), &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].target, 0);
        assert_eq!(out[0].position, targets[0]);
    }

    #[test]
    fn indexed_sensing_is_plain_sensing() {
        use rand::Rng;
        let area = crate::Area::default();
        let mut rng = stream_rng(2, RngStream::Targets);
        let targets: Vec<Vec2> =
            (0..3000).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        let grid = crate::PointGrid::build(&area, 10.0, &targets);
        let params = SensingParams { range: 30.0, noise: 0.3, noise_bound: 3.0, clip: false };
        let (mut a, mut b, mut buf) = (Vec::new(), Vec::new(), Vec::new());
        for agent in [Vec3::new(50.0, 50.0, 10.0), Vec3::new(2.0, 97.0, 29.0), Vec3::new(50.0, 50.0, 31.0)] {
            sense(&agent, &targets, &params, &mut stream_rng(9, RngStream::Sensing), &mut a);
            sense_indexed(&agent, &targets, &grid, &params, &mut stream_rng(9, RngStream::Sensing), &mut buf, &mut b);
            assert_eq!(a, b);
        }
    }

    #[test]
    fn noise_is_bounded_and_scaled_by_distance() {
        let params = SensingParams { range: 100.0, noise: 0.5, noise_bound: 2.0, clip: false };
        let agent = Vec3::new(0.0, 0.0, 10.0);
        let targets: Vec<Vec2> = (0..500).map(|i| Vec2::new(i as f64 * 0.1, 0.0)).collect();
        let mut out = Vec::new();
        sense(&agent, &targets, &params, &mut stream_rng(1, RngStream::Sensing), &mut out);
        for o in &out {
            let d = distance_to_ground_point(&agent, &targets[o.target]);
            let err = o.position - targets[o.target];
            assert!(err.x.abs() <= 1.0 * d + 1e-9 && err.y.abs() <= 1.0 * d + 1e-9);
        }
        assert!(out.iter().any(|o| o.position != targets[o.target]));
    }

    #[test]
    fn clipping_moves_measurements_into_the_footprint_and_never_away_from_the_truth() {
        use rand::Rng;
        let area = crate::Area::default();
        let agent = Vec3::new(90.0, 50.0, 10.0);
        let params = SensingParams { range: 40.0, noise: 1.0, noise_bound: 3.0, clip: true };
        let mut rng = stream_rng(5, RngStream::Targets);
        let targets: Vec<Vec2> =
            (0..2000).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        let mut raw = Vec::new();
        sense(&agent, &targets, &params, &mut stream_rng(3, RngStream::Sensing), &mut raw);
        let mut clipped = raw.clone();
        clip_to_footprint(&agent, params.range, &area, &mut clipped);
        let radius = (40.0f64 * 40.0 - 100.0).sqrt();
        let mut moved = 0;
        for (r, c) in raw.iter().zip(&clipped) {
            let t = targets[r.target];
            assert!((c.position - t).norm() <= (r.position - t).norm() + 1e-9);
            assert!((c.position - Vec2::new(agent.x, agent.y)).norm() <= radius + 1e-9);
            assert!(area.contains(&c.position));
            moved += usize::from(c.position != r.position);
        }
        assert!(moved > 100, "{moved} of {} moved", raw.len());
    }
}
