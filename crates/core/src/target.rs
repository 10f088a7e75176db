//! Ground targets: static (2.13) or bounded random walk (2.14).
//!
//! Random walk: each step every target draws a velocity
//! `w ~ N(0, sigma^2 I_2)` (per-axis `sigma = W_max / 2` unless set), clipped
//! to `||w|| <= W_max`, moves by `w dt`, and is reflected at the borders of
//! `Q` so it stays inside.

use crate::geometry::{Area, Vec2};
use crate::params::{TargetMotion, TargetParams};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Positions of all targets (ground plane, `h = 0`).
#[derive(Debug, Clone, PartialEq)]
pub struct TargetSet {
    /// Current positions.
    pub positions: Vec<Vec2>,
    /// Velocities used in the last step (zero for static targets).
    pub velocities: Vec<Vec2>,
    /// Motion parameters.
    pub params: TargetParams,
}

impl TargetSet {
    /// Targets at the given positions.
    pub fn new(positions: Vec<Vec2>, params: TargetParams) -> Self {
        let velocities = vec![Vec2::zeros(); positions.len()];
        Self { positions, velocities, params }
    }

    /// `m` targets drawn uniformly in `area`.
    pub fn uniform<R: Rng + ?Sized>(m: usize, area: &Area, params: TargetParams, rng: &mut R) -> Self {
        let positions = (0..m)
            .map(|_| Vec2::new(rng.random_range(area.e_min..=area.e_max), rng.random_range(area.n_min..=area.n_max)))
            .collect();
        Self::new(positions, params)
    }

    /// Number of targets `m`.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no targets.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Advances every target by one step of length `dt`.
    pub fn step<R: Rng + ?Sized>(&mut self, area: &Area, dt: f64, rng: &mut R) {
        match self.params.motion {
            TargetMotion::Static => {}
            TargetMotion::RandomWalk => {
                let sigma = self.params.std();
                let w_max = self.params.w_max;
                for (p, v) in self.positions.iter_mut().zip(self.velocities.iter_mut()) {
                    let ze: f64 = StandardNormal.sample(rng);
                    let zn: f64 = StandardNormal.sample(rng);
                    let mut w = Vec2::new(ze, zn) * sigma;
                    let norm = w.norm();
                    if norm > w_max {
                        w *= w_max / norm;
                    }
                    *v = w;
                    *p = area.reflect(*p + w * dt);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RngStream, stream_rng};

    #[test]
    fn random_walk_is_bounded_and_stays_in_q() {
        let area = Area::default();
        let params = TargetParams { motion: TargetMotion::RandomWalk, w_max: 3.0, velocity_std: Some(10.0) };
        let mut rng = stream_rng(3, RngStream::Targets);
        let mut t = TargetSet::uniform(200, &area, params, &mut rng);
        for _ in 0..50 {
            let before = t.positions.clone();
            t.step(&area, 1.0, &mut rng);
            for ((a, b), v) in before.iter().zip(&t.positions).zip(&t.velocities) {
                assert!(v.norm() <= 3.0 + 1e-12);
                assert!(area.contains(b));
                assert!((a - b).norm() <= 3.0 + 1e-9);
            }
        }
    }

    #[test]
    fn static_targets_do_not_move() {
        let area = Area::default();
        let params = TargetParams { motion: TargetMotion::Static, ..Default::default() };
        let mut rng = stream_rng(3, RngStream::Targets);
        let mut t = TargetSet::uniform(10, &area, params, &mut rng);
        let before = t.positions.clone();
        t.step(&area, 1.0, &mut rng);
        assert_eq!(before, t.positions);
    }
}
