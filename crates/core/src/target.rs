//! Ground targets: static (2.13) or bounded random walk (2.14), and,
//! beyond the thesis, a random walk whose velocity persists.
//!
//! Random walk: each step every target draws a velocity
//! `w ~ N(0, sigma^2 I_2)` (per-axis `sigma = W_max / 2` unless set), clipped
//! to `||w|| <= W_max`, moves by `w dt`, and is reflected at the borders of
//! `Q` so it stays inside.
//!
//! Persistent: the velocity is a first-order Gauss-Markov process,
//! `w_k = a w_{k-1} + sqrt(1 - a^2) sigma e_k` with `e_k ~ N(0, I_2)`, so
//! its stationary per-axis deviation is `sigma` as in (2.14) but it keeps
//! its direction for about `1 / (1 - a)` steps; the first step draws it
//! from that stationary law. Clipped to `W_max` as above; a component that
//! carries the target across a border of `Q` is mirrored with the
//! position, so the target bounces off the border instead of pressing
//! against it. The same two normal draws per target and step as the random
//! walk.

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
    /// Whether a step has been taken (a persistent velocity is drawn from
    /// its stationary law on the first step).
    pub started: bool,
    /// Whether each target exists at this step (always for the synthetic
    /// motions; a recorded target only while its recording has it inside
    /// `Q`). An absent target keeps its slot, identity and last position
    /// but is not sensed, assigned, tracked or scored.
    pub present: Vec<bool>,
}

impl TargetSet {
    /// Targets at the given positions.
    pub fn new(positions: Vec<Vec2>, params: TargetParams) -> Self {
        let velocities = vec![Vec2::zeros(); positions.len()];
        let present = vec![true; positions.len()];
        Self { positions, velocities, params, started: false, present }
    }

    /// Whether every target is present (always so for synthetic motion).
    pub fn all_present(&self) -> bool {
        self.present.iter().all(|p| *p)
    }

    /// The positions of the targets present, in slot order: the positions
    /// themselves, borrowed, when every target is present.
    pub fn present_positions(&self) -> std::borrow::Cow<'_, [Vec2]> {
        if self.all_present() {
            std::borrow::Cow::Borrowed(&self.positions)
        } else {
            self.positions.iter().zip(&self.present).filter(|(_, p)| **p).map(|(t, _)| *t).collect()
        }
    }

    /// The slots of the targets present, in order.
    pub fn present_slots(&self) -> Vec<usize> {
        self.present.iter().enumerate().filter(|(_, p)| **p).map(|(q, _)| q).collect()
    }

    /// `m` targets drawn uniformly in `area`.
    pub fn uniform<R: Rng + ?Sized>(m: usize, area: &Area, params: TargetParams, rng: &mut R) -> Self {
        let positions = (0..m)
            .map(|_| Vec2::new(rng.random_range(area.e_min..=area.e_max), rng.random_range(area.n_min..=area.n_max)))
            .collect();
        Self::new(positions, params)
    }

    /// Number of target slots `m` (present or not).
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
            // static targets stay; recorded ones are placed by their recording
            TargetMotion::Static | TargetMotion::Recorded => {}
            motion @ (TargetMotion::RandomWalk | TargetMotion::Persistent) => {
                let sigma = self.params.std();
                let w_max = self.params.w_max;
                // the share of the last velocity kept, and of a fresh draw:
                // (0, 1) for the random walk and a persistent first step
                let persistent = motion == TargetMotion::Persistent;
                let a = self.params.persistence;
                let (keep, fresh) =
                    if persistent && self.started { (a, self.params.fresh_share()) } else { (0.0, 1.0) };
                for (p, v) in self.positions.iter_mut().zip(self.velocities.iter_mut()) {
                    let ze: f64 = StandardNormal.sample(rng);
                    let zn: f64 = StandardNormal.sample(rng);
                    let mut w = *v * keep + Vec2::new(ze, zn) * (sigma * fresh);
                    let norm = w.norm();
                    if norm > w_max {
                        w *= w_max / norm;
                    }
                    let to = *p + w * dt;
                    if persistent {
                        // the velocity bounces with the position
                        if to.x < area.e_min || to.x > area.e_max {
                            w.x = -w.x;
                        }
                        if to.y < area.n_min || to.y > area.n_max {
                            w.y = -w.y;
                        }
                    }
                    *v = w;
                    *p = area.reflect(to);
                }
            }
        }
        self.started = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RngStream, stream_rng};

    #[test]
    fn random_walk_is_bounded_and_stays_in_q() {
        let area = Area::default();
        let params = TargetParams {
            motion: TargetMotion::RandomWalk,
            w_max: 3.0,
            velocity_std: Some(10.0),
            ..Default::default()
        };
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

    /// The persistent velocity's lag-one correlation is `a` (0 for the
    /// random walk) and its spread that of (2.14), away from the clip and
    /// the borders; in `Q` with the clip at `W_max` the targets stay in `Q`
    /// within `W_max dt` a step, and the bounces and the clip lower the
    /// correlation a little.
    #[test]
    fn persistent_velocity_keeps_its_heading() {
        let lag_one = |motion: TargetMotion, area: &Area, w_max: f64| {
            let params = TargetParams { motion, w_max, velocity_std: Some(1.5), persistence: 0.9 };
            let mut rng = stream_rng(5, RngStream::Targets);
            let mut t = TargetSet::uniform(400, area, params, &mut rng);
            t.step(area, 1.0, &mut rng);
            let (mut cross, mut square) = (0.0, 0.0);
            for _ in 0..40 {
                let before = t.velocities.clone();
                let from = t.positions.clone();
                t.step(area, 1.0, &mut rng);
                for ((w0, w1), (a, b)) in before.iter().zip(&t.velocities).zip(from.iter().zip(&t.positions)) {
                    assert!(w1.norm() <= w_max + 1e-12);
                    assert!(area.contains(b));
                    assert!((a - b).norm() <= w_max + 1e-9);
                    cross += w0.dot(w1);
                    square += w0.norm_squared();
                }
            }
            (cross / square, square / (40.0 * 400.0 * 2.0))
        };
        let open = Area { e_min: -1e6, e_max: 1e6, n_min: -1e6, n_max: 1e6 };
        let (walk, walk_var) = lag_one(TargetMotion::RandomWalk, &open, 1e3);
        let (kept, kept_var) = lag_one(TargetMotion::Persistent, &open, 1e3);
        assert!(walk.abs() < 0.03, "random walk lag-one correlation {walk}");
        assert!((kept - 0.9).abs() < 0.02, "persistent lag-one correlation {kept}");
        assert!((kept_var / 1.5f64.powi(2) - 1.0).abs() < 0.05, "persistent variance {kept_var}");
        assert!((walk_var / 1.5f64.powi(2) - 1.0).abs() < 0.05, "random walk variance {walk_var}");
        let (in_q, _) = lag_one(TargetMotion::Persistent, &Area::default(), 3.0);
        assert!(in_q > 0.75 && in_q < kept, "persistent lag-one correlation in Q {in_q}");
    }

    #[test]
    fn persistence_outside_the_unit_interval_is_refused() {
        for a in [-0.1, 1.5, f64::NAN] {
            let params = TargetParams { motion: TargetMotion::Persistent, persistence: a, ..Default::default() };
            assert_eq!(params.validate().unwrap_err().field, "persistence");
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
