//! Target estimation beyond the thesis (which plans on raw measurements):
//! a linear Kalman filter with a constant-velocity model per target
//! ([`Track`]), and the OSPA distance between an estimated and a true set
//! of targets ([`ospa`]).
//!
//! Model, per axis, state `(p, v)` and time step `dt`:
//!
//! ```text
//! x' = F x + w,   F = [1 a dt; 0 a],   w ~ N(0, Q),
//! Q  = sigma_a^2 G G^T + sigma_v^2 H H^T + diag(sigma_p^2, 0),
//! G  = [dt^2 / 2; dt],   H = [dt; 1]
//! z  = p + e,     e ~ N(0, r)
//! ```
//!
//! `v` is the velocity of the last step, `a` its decay (1: constant
//! velocity). For the persistent targets of [`crate::TargetMotion`]
//! (`w_k = a w_{k-1} + sqrt(1 - a^2) s e_k`, then `p_k = p_{k-1} + w_k dt`)
//! the model is exact with `a` their persistence, `sigma_v = s sqrt(1 - a^2)`
//! and `sigma_p = 0` (up to the clip at `W_max` and the bounces).
//!
//! Two sources of process noise. `sigma_p` is the random walk's own
//! step: (2.14) redraws the velocity every step (per-axis standard
//! deviation `s`, `W_max / 2` unless the scenario sets it), so the position
//! moves by `s dt` per axis from one step to the next with no memory;
//! `sigma_p = s dt`. `sigma_a` is the white acceleration of a persistent
//! velocity (a target that keeps its heading); (2.14)'s targets have none,
//! so the default is 0 and the velocity state then learns the drift the
//! measurements show (none, for (2.14)) instead of chasing each step's
//! draw. The measurement variance is (2.15)'s: `r = (xi d)^2` at distance
//! `d`.

use crate::geometry::Vec2;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use serde::{Deserialize, Serialize};

/// The constant-velocity model of every track.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CvModel {
    /// Time step (s).
    pub dt: f64,
    /// Standard deviation of the acceleration `sigma_a` (m/s^2).
    pub sigma_a: f64,
    /// Standard deviation of the memoryless position step `sigma_p` (m).
    pub sigma_p: f64,
    /// Decay `a` of the velocity from one step to the next (1: constant
    /// velocity).
    pub decay: f64,
    /// Standard deviation of the velocity's fresh part each step,
    /// `sigma_v` (m/s).
    pub sigma_v: f64,
}

impl CvModel {
    /// The model of the random walk (2.14) whose velocity has per-axis
    /// standard deviation `velocity_std`, with a persistent velocity of
    /// white acceleration `sigma_a` on top (module docs).
    pub fn for_random_walk(velocity_std: f64, dt: f64, sigma_a: f64) -> Self {
        Self { dt, sigma_a, sigma_p: velocity_std * dt, decay: 1.0, sigma_v: 0.0 }
    }

    /// The model of targets moving as `targets` says (static, or a speed
    /// bound of 0: no process noise; random walk:
    /// [`CvModel::for_random_walk`]; persistent: the exact Gauss-Markov
    /// model of the module docs, also for recorded targets), with white
    /// acceleration `sigma_a` on top.
    pub fn for_motion(targets: &crate::TargetParams, dt: f64, sigma_a: f64) -> Self {
        let moving = targets.worst_case_speed() > 0.0;
        match targets.motion {
            crate::TargetMotion::RandomWalk if moving => Self::for_random_walk(targets.std(), dt, sigma_a),
            // recorded motion: the Gauss-Markov model of the persistent walk
            // (real targets keep their heading for a while)
            crate::TargetMotion::Persistent | crate::TargetMotion::Recorded if moving => {
                let a = targets.persistence;
                Self { dt, sigma_a, sigma_p: 0.0, decay: a, sigma_v: targets.std() * targets.fresh_share() }
            }
            // static, or a speed bound of 0: nothing moves
            _ => Self::for_random_walk(0.0, dt, sigma_a),
        }
    }

    /// `1 + a + ... + a^(steps - 1)` for the model's decay `a`: how many
    /// steps' worth of the next step's mean velocity a target's mean moves
    /// in `steps` steps.
    pub fn drift_steps(&self, steps: usize) -> f64 {
        decayed_steps(self.decay, steps)
    }

    /// The mean velocity of the next step from the current one, `a v`.
    pub fn next_velocity(&self, v: Vec2) -> Vec2 {
        v * self.decay
    }

    fn f(&self) -> Matrix4<f64> {
        let (dt, a) = (self.dt, self.decay);
        Matrix4::new(1.0, 0.0, a * dt, 0.0, 0.0, 1.0, 0.0, a * dt, 0.0, 0.0, a, 0.0, 0.0, 0.0, 0.0, a)
    }

    fn q(&self) -> Matrix4<f64> {
        let (dt, s2, v2) = (self.dt, self.sigma_a * self.sigma_a, self.sigma_v * self.sigma_v);
        let a = dt.powi(4) / 4.0 * s2 + dt * dt * v2 + self.sigma_p * self.sigma_p;
        let b = dt.powi(3) / 2.0 * s2 + dt * v2;
        let c = dt * dt * s2 + v2;
        Matrix4::new(a, 0.0, b, 0.0, 0.0, a, 0.0, b, b, 0.0, c, 0.0, 0.0, b, 0.0, c)
    }
}

/// One target's estimate: position and velocity with their covariance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// The target it follows (its identity).
    pub target: usize,
    /// `(p_E, p_N, v_E, v_N)`.
    pub state: [f64; 4],
    /// Covariance, row-major.
    pub covariance: [f64; 16],
    /// Step of the last measurement taken in.
    pub last_update: usize,
    /// Measurements taken in.
    pub updates: usize,
}

impl Track {
    /// A track started from one measurement `z` of variance `r` per axis,
    /// at rest with velocity variance `v_var`.
    pub fn start(target: usize, z: Vec2, r: f64, v_var: f64, k: usize) -> Self {
        let p = Matrix4::from_diagonal(&Vector4::new(r, r, v_var, v_var));
        Self { target, state: [z.x, z.y, 0.0, 0.0], covariance: to_array(&p), last_update: k, updates: 1 }
    }

    fn x(&self) -> Vector4<f64> {
        Vector4::from_column_slice(&self.state)
    }

    fn p(&self) -> Matrix4<f64> {
        Matrix4::from_row_slice(&self.covariance)
    }

    /// The estimated position.
    pub fn position(&self) -> Vec2 {
        Vec2::new(self.state[0], self.state[1])
    }

    /// The estimated velocity.
    pub fn velocity(&self) -> Vec2 {
        Vec2::new(self.state[2], self.state[3])
    }

    /// The mean position `steps` steps of `model` ahead:
    /// `p + dt v (a + a^2 + ... + a^steps)`, `a` the model's decay
    /// (`p + steps dt v` at constant velocity). The position part of
    /// `steps` calls of [`Track::predict`], without their covariance.
    pub fn predicted(&self, model: &CvModel, steps: usize) -> Vec2 {
        self.position() + model.next_velocity(self.velocity()) * (model.drift_steps(steps) * model.dt)
    }

    /// Standard deviation of the position along its worst axis (m).
    pub fn position_sigma(&self) -> f64 {
        let p = self.p();
        let c = Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]);
        c.symmetric_eigenvalues().max().max(0.0).sqrt()
    }

    /// Sum of the two position variances (the trace of the position
    /// block of the covariance).
    pub fn position_variance(&self) -> f64 {
        self.covariance[0] + self.covariance[5]
    }

    /// The position block of the covariance.
    fn position_covariance(&self) -> Matrix2<f64> {
        let c = &self.covariance;
        Matrix2::new(c[0], c[1], c[4], c[5])
    }

    /// Squared Mahalanobis distance of a measurement `z` of variance `r`
    /// per axis from the track's position: `nu' S^-1 nu` with the
    /// innovation `nu` and its covariance `S = P_pos + r I` (chi-squared
    /// with 2 degrees of freedom when `z` is of this track's target).
    /// Infinite when `S` is singular.
    pub fn innovation_distance(&self, z: Vec2, r: f64) -> f64 {
        let s = self.position_covariance() + Matrix2::from_diagonal_element(r.max(1e-12));
        Self::mahalanobis(z - self.position(), &s)
    }

    /// Squared Mahalanobis distance between the positions of two tracks,
    /// under the sum of their position covariances (track-to-track
    /// association of a handed-over track).
    pub fn track_distance(&self, other: &Track) -> f64 {
        let s = self.position_covariance() + other.position_covariance();
        Self::mahalanobis(other.position() - self.position(), &s)
    }

    fn mahalanobis(nu: Vec2, s: &Matrix2<f64>) -> f64 {
        match s.try_inverse() {
            Some(inv) => {
                let v = Vector2::new(nu.x, nu.y);
                let d = (v.transpose() * inv * v)[(0, 0)];
                if d.is_finite() { d.max(0.0) } else { f64::INFINITY }
            }
            None => f64::INFINITY,
        }
    }

    /// One step of the model.
    pub fn predict(&mut self, m: &CvModel) {
        let f = m.f();
        let x = f * self.x();
        let p = f * self.p() * f.transpose() + m.q();
        self.state = [x[0], x[1], x[2], x[3]];
        self.covariance = to_array(&(0.5 * (p + p.transpose())));
    }

    /// Takes in a position measurement `z` of variance `r` per axis at step
    /// `k` (Joseph form, so the covariance stays symmetric positive).
    pub fn update(&mut self, z: Vec2, r: f64, k: usize) {
        let r = r.max(1e-12);
        let p = self.p();
        let x = self.x();
        let s = Matrix2::new(p[(0, 0)] + r, p[(0, 1)], p[(1, 0)], p[(1, 1)] + r);
        let Some(s_inv) = s.try_inverse() else { return };
        // K = P H^T S^-1, H = [I 0]
        let pht = p.fixed_view::<4, 2>(0, 0).into_owned();
        let gain = pht * s_inv;
        let innovation = Vector2::new(z.x - x[0], z.y - x[1]);
        let x = x + gain * innovation;
        let mut h = nalgebra::Matrix2x4::zeros();
        h[(0, 0)] = 1.0;
        h[(1, 1)] = 1.0;
        let ikh = Matrix4::identity() - gain * h;
        let p = ikh * p * ikh.transpose() + gain * Matrix2::from_diagonal_element(r) * gain.transpose();
        if x.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite()) {
            self.state = [x[0], x[1], x[2], x[3]];
            self.covariance = to_array(&(0.5 * (p + p.transpose())));
            self.last_update = k;
            self.updates += 1;
        }
    }
}

/// `1 + a + ... + a^(steps - 1)` (`steps` at `a = 1`): the mean of a
/// velocity that decays by `a` per step, summed over `steps` steps, in units
/// of its first step.
pub fn decayed_steps(a: f64, steps: usize) -> f64 {
    (0..steps).map(|j| a.powi(j as i32)).sum()
}

fn to_array(m: &Matrix4<f64>) -> [f64; 16] {
    let mut a = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            a[4 * r + c] = m[(r, c)];
        }
    }
    a
}

/// The OSPA distance of order `p` with cut-off `c` between an estimated
/// set `x` and a true set `y` (Schuhmacher, Vo and Vo, 2008):
/// `(min_pi sum_i min(c, d(x_i, y_pi(i)))^p + c^p |n - m|) / max(n, m))^(1/p)`,
/// the minimum over assignments found exactly (Hungarian method). 0 for
/// two empty sets.
pub fn ospa(x: &[Vec2], y: &[Vec2], c: f64, p: f64) -> f64 {
    ospa_and_gospa(x, y, c, p).0
}

/// GOSPA (generalised OSPA, alpha = 2) between two finite point sets,
/// cut-off `c`, order `p`: `(min over assignments of sum of min(d, c)^p +
/// c^p / 2 * (|X| + |Y| - 2 |assigned|))^(1/p)`. Unlike OSPA it is not
/// normalised by the larger set: it grows with the number of missed and
/// false targets, and splits into localisation, missed and false parts.
/// 0 for two empty sets.
pub fn gospa(x: &[Vec2], y: &[Vec2], c: f64, p: f64) -> f64 {
    ospa_and_gospa(x, y, c, p).1
}

/// [`ospa`] and [`gospa`] of the same two sets from one optimal matching:
/// both minimise the sum of `min(d, c)^p` over the assignments of the
/// smaller set into the larger (with alpha = 2 a pair at `c` or beyond
/// costs GOSPA what leaving both unassigned costs, `c^p`, so every point
/// of the smaller set is assigned) and differ only in what they add for
/// the unmatched points and whether they normalise.
pub fn ospa_and_gospa(x: &[Vec2], y: &[Vec2], c: f64, p: f64) -> (f64, f64) {
    let (small, large) = if x.len() <= y.len() { (x, y) } else { (y, x) };
    let (n, m) = (small.len(), large.len());
    if m == 0 {
        return (0.0, 0.0);
    }
    let cost: Vec<Vec<f64>> =
        small.iter().map(|a| large.iter().map(|b| (a - b).norm().min(c).powf(p)).collect()).collect();
    let matched = min_cost_assignment(&cost);
    let unmatched = c.powf(p) * (m - n) as f64;
    (((matched + unmatched) / m as f64).powf(1.0 / p), (matched + 0.5 * unmatched).powf(1.0 / p))
}

/// The least total cost of assigning every row of `cost` (n rows, m >= n
/// columns) to a distinct column: the Hungarian method with potentials,
/// `O(n^2 m)`.
pub fn min_cost_assignment(cost: &[Vec<f64>]) -> f64 {
    let columns = assignment(cost);
    columns.iter().enumerate().map(|(r, c)| cost[r][*c]).sum()
}

/// The assignment [`min_cost_assignment`] finds: the column of each row.
/// Meant for finite costs; NaN or infinite ones end the search with some
/// one-to-one assignment instead of hanging it.
pub fn assignment(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    if n == 0 {
        return Vec::new();
    }
    let m = cost[0].len();
    // 1-based arrays, column 0 the virtual start
    let (mut u, mut v) = (vec![0.0; n + 1], vec![0.0; m + 1]);
    let (mut owner, mut way) = (vec![0usize; m + 1], vec![0usize; m + 1]);
    for i in 1..=n {
        owner[0] = i;
        let mut j0 = 0;
        let mut min_to = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = owner[j0];
            let (mut delta, mut j1) = (f64::INFINITY, 0);
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                    if cur < min_to[j] {
                        min_to[j] = cur;
                        way[j] = j0;
                    }
                    if min_to[j] < delta {
                        delta = min_to[j];
                        j1 = j;
                    }
                }
            }
            if j1 == 0 {
                // every reduced cost is NaN or infinite (non-finite costs):
                // take the first free column, or stop when none is left
                // (m < n), rather than search forever
                match (1..=m).find(|&j| !used[j]) {
                    Some(j) => (delta, j1) = (0.0, j),
                    None => break,
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[owner[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_to[j] -= delta;
                }
            }
            j0 = j1;
            if owner[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            owner[j0] = owner[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut columns = vec![0; n];
    for j in (1..=m).filter(|&j| owner[j] != 0) {
        columns[owner[j] - 1] = j - 1;
    }
    columns
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RngStream, stream_rng};
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn the_filter_converges_on_a_straight_line_and_knows_its_error() {
        // a target at 1 m/s East, measured with sigma = 2 m per axis, 400
        // runs: after 20 steps the position error is the least-squares
        // line fit's (about sigma sqrt(4 / 20) = 0.45 sigma per axis; no
        // estimator does better from 20 measurements), and the filter's
        // own covariance says so (consistent within 20 %); the velocity
        // error is under 5 % of sigma (per second), and the position
        // estimate is unbiased: its mean error over the runs is under 5 %
        // of sigma
        let m = CvModel::for_random_walk(0.0, 1.0, 1e-3);
        let sigma = 2.0;
        let mut rng = stream_rng(3, RngStream::Study);
        let truth = |k: usize| Vec2::new(10.0 + k as f64, 50.0);
        let (mut sq, mut predicted, mut vel, mut bias) = (0.0, 0.0, 0.0, Vec2::zeros());
        let runs = 400;
        for _ in 0..runs {
            let mut noisy = |k: usize| {
                let (a, b): (f64, f64) = (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                truth(k) + Vec2::new(a, b) * sigma
            };
            let mut t = Track::start(0, noisy(0), sigma * sigma, 4.0, 0);
            for k in 1..=20 {
                t.predict(&m);
                t.update(noisy(k), sigma * sigma, k);
            }
            sq += (t.position() - truth(20)).norm_squared() / 2.0;
            bias += (t.position() - truth(20)) / runs as f64;
            predicted += t.covariance[0];
            vel += (t.velocity() - Vec2::new(1.0, 0.0)).norm_squared() / 2.0;
        }
        let rmse = (sq / runs as f64).sqrt();
        let own = (predicted / runs as f64).sqrt();
        assert!(rmse < 0.5 * sigma, "position error {rmse} per axis against sigma = {sigma}");
        assert!((rmse / own - 1.0).abs() < 0.2, "error {rmse}, the filter's own {own}");
        let vel = (vel / runs as f64).sqrt();
        assert!(vel < 0.05 * sigma, "velocity error {vel} against sigma = {sigma}");
        assert!(bias.abs().max() < 0.05 * sigma, "mean error {bias:?} against sigma = {sigma}");
        assert!(rmse > 0.4 * sigma, "{rmse}: no estimator beats the least-squares bound by this much");
        // without noise it locks on
        let mut t = Track::start(0, truth(0), 1e-6, 4.0, 0);
        for k in 1..=20 {
            t.predict(&m);
            t.update(truth(k), 1e-6, k);
        }
        assert!((t.position() - truth(20)).norm() < 1e-3);
    }

    #[test]
    fn on_the_random_walk_the_filter_averages_the_noise_out() {
        // (2.14) with per-axis velocity deviation 0.5 m/s, measured with
        // sigma = 10 m per axis, 400 runs of 60 steps: the random-walk
        // model's steady state is about sqrt(sigma_p sigma) = 2.2 m per axis
        // (2.8 m here, with the velocity state still learning that it is
        // zero), under a third of the noise, and the filter says so; a model
        // that puts the walk into a persistent velocity (sigma_a from the
        // step, no sigma_p) is half again as bad (5.1 m)
        let s = 0.5;
        let sigma = 10.0;
        let walk = CvModel::for_random_walk(s, 1.0, 0.0);
        let chasing = CvModel::for_random_walk(0.0, 1.0, std::f64::consts::SQRT_2 * s);
        let mut rng = stream_rng(5, RngStream::Study);
        let runs = 400;
        let (mut sq, mut own, mut sq_chasing) = (0.0, 0.0, 0.0);
        for _ in 0..runs {
            let mut truth = Vec2::new(50.0, 50.0);
            let noisy = |t: &Vec2, rng: &mut rand_chacha::ChaCha8Rng| {
                let (a, b): (f64, f64) = (StandardNormal.sample(&mut *rng), StandardNormal.sample(&mut *rng));
                t + Vec2::new(a, b) * sigma
            };
            let z = noisy(&truth, &mut rng);
            let mut t = Track::start(0, z, sigma * sigma, 0.5, 0);
            let mut c = t.clone();
            for k in 1..=60 {
                let (a, b): (f64, f64) = (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                truth += Vec2::new(a, b) * s;
                let z = noisy(&truth, &mut rng);
                t.predict(&walk);
                t.update(z, sigma * sigma, k);
                c.predict(&chasing);
                c.update(z, sigma * sigma, k);
            }
            sq += (t.position() - truth).norm_squared() / 2.0;
            own += t.covariance[0];
            sq_chasing += (c.position() - truth).norm_squared() / 2.0;
        }
        let rmse = (sq / runs as f64).sqrt();
        let own = (own / runs as f64).sqrt();
        let chasing = (sq_chasing / runs as f64).sqrt();
        assert!(rmse < 0.3 * sigma, "position error {rmse} per axis against sigma = {sigma}");
        assert!((rmse / own - 1.0).abs() < 0.2, "error {rmse}, the filter's own {own}");
        assert!(chasing > 1.5 * rmse, "a persistent-velocity model: {chasing} against {rmse}");
    }

    #[test]
    fn on_persistent_targets_the_gauss_markov_model_predicts() {
        // persistent targets (a = 0.9, per-axis 1.5 m/s, no clip, no
        // border within reach) measured with sigma = 2 m per axis, 400
        // targets, 40 steps: the exact model of `for_motion` predicts the
        // next position (p + a v dt) better than the random walk's model
        // predicts it (p: the walk has no memory) and its own covariance
        // says how well (within 20 %)
        let params = crate::TargetParams {
            motion: crate::TargetMotion::Persistent,
            w_max: 100.0,
            velocity_std: Some(1.5),
            persistence: 0.9,
        };
        let area = crate::Area { e_min: -1e6, e_max: 1e6, n_min: -1e6, n_max: 1e6 };
        let markov = CvModel::for_motion(&params, 1.0, 0.0);
        let walk =
            CvModel::for_motion(&crate::TargetParams { motion: crate::TargetMotion::RandomWalk, ..params }, 1.0, 0.0);
        let sigma = 2.0;
        let mut rng = stream_rng(7, RngStream::Study);
        let mut targets = crate::TargetSet::new(vec![Vec2::zeros(); 400], params);
        targets.step(&area, 1.0, &mut rng);
        let noisy = |t: &Vec2, rng: &mut rand_chacha::ChaCha8Rng| {
            let (a, b): (f64, f64) = (StandardNormal.sample(&mut *rng), StandardNormal.sample(&mut *rng));
            t + Vec2::new(a, b) * sigma
        };
        let mut tracks: Vec<(Track, Track)> = targets
            .positions
            .iter()
            .map(|p| {
                let t = Track::start(0, noisy(p, &mut rng), sigma * sigma, 4.5, 0);
                (t.clone(), t)
            })
            .collect();
        let (mut sq_markov, mut sq_walk, mut own) = (0.0, 0.0, 0.0);
        let mut count = 0.0;
        for k in 1..=40 {
            targets.step(&area, 1.0, &mut rng);
            for ((m, w), p) in tracks.iter_mut().zip(&targets.positions) {
                m.predict(&markov);
                w.predict(&walk);
                if k > 20 {
                    sq_markov += (m.position() - p).norm_squared() / 2.0;
                    sq_walk += (w.position() - p).norm_squared() / 2.0;
                    own += m.covariance[0];
                    count += 1.0;
                }
                let z = noisy(p, &mut rng);
                m.update(z, sigma * sigma, k);
                w.update(z, sigma * sigma, k);
            }
        }
        let (markov, walk, own) = ((sq_markov / count).sqrt(), (sq_walk / count).sqrt(), (own / count).sqrt());
        assert!(markov < 0.8 * walk, "one-step prediction error {markov} m against {walk} m per axis");
        assert!((markov / own - 1.0).abs() < 0.2, "error {markov}, the filter's own {own}");
    }

    #[test]
    fn predicted_is_the_position_of_repeated_predict_steps() {
        let mut t = Track::start(0, Vec2::new(3.0, -2.0), 4.0, 1.0, 0);
        t.state[2] = 1.2;
        t.state[3] = -0.4;
        for model in [
            CvModel::for_random_walk(0.5, 0.5, 0.1),
            CvModel { dt: 1.0, sigma_a: 0.0, sigma_p: 0.0, decay: 0.8, sigma_v: 0.3 },
        ] {
            let mut stepped = t.clone();
            for steps in 1..=4 {
                stepped.predict(&model);
                let d = (t.predicted(&model, steps) - stepped.position()).norm();
                assert!(d < 1e-12, "decay {}: {d} m apart after {steps} steps", model.decay);
            }
        }
    }

    #[test]
    fn the_gate_distances_are_chi_squared() {
        // a track at the origin with covariance diag(3, 1) on the position:
        // a measurement of variance 1 at (2, 0) is 2^2 / (3 + 1) = 1 away,
        // at (0, 2) it is 2^2 / (1 + 1) = 2; over many draws of its own
        // target the mean distance is 2 (chi-squared, 2 degrees of freedom)
        let mut t = Track::start(0, Vec2::zeros(), 1.0, 1.0, 0);
        t.covariance[0] = 3.0;
        assert!((t.innovation_distance(Vec2::new(2.0, 0.0), 1.0) - 1.0).abs() < 1e-12);
        assert!((t.innovation_distance(Vec2::new(0.0, 2.0), 1.0) - 2.0).abs() < 1e-12);
        let mut rng = stream_rng(9, RngStream::Study);
        let n = 20_000;
        let total: f64 = (0..n)
            .map(|_| {
                let draw = |rng: &mut rand_chacha::ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
                let truth = Vec2::new(draw(&mut rng) * 3f64.sqrt(), draw(&mut rng));
                let z = truth + Vec2::new(draw(&mut rng), draw(&mut rng));
                t.innovation_distance(z, 1.0)
            })
            .sum();
        assert!((total / n as f64 - 2.0).abs() < 0.05, "mean {}", total / n as f64);
        // two tracks: the sum of their covariances
        let other = Track::start(1, Vec2::new(0.0, 3.0), 2.0, 1.0, 0);
        assert!((t.track_distance(&other) - 9.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn ospa_matches_its_definition() {
        let a = [Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0)];
        let b = [Vec2::new(10.0, 1.0), Vec2::new(0.0, 1.0)];
        // the optimal matching pairs each with the point 1 m away
        assert!((ospa(&a, &b, 10.0, 2.0) - 1.0).abs() < 1e-12);
        // one missing target costs the cut-off
        let c = [Vec2::new(0.0, 0.0)];
        let expected = ((0.0 + 100.0) / 2.0f64).sqrt();
        assert!((ospa(&c, &a, 10.0, 2.0) - expected).abs() < 1e-12);
        assert_eq!(ospa(&[], &[], 10.0, 2.0), 0.0);
        assert!((ospa(&[], &a, 10.0, 2.0) - 10.0).abs() < 1e-12);
    }

    #[test]
    fn gospa_matches_its_definition() {
        let a = [Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0)];
        let b = [Vec2::new(10.0, 1.0), Vec2::new(0.0, 1.0)];
        // two 1 m errors, no missed or false target: sqrt(1 + 1)
        assert!((gospa(&a, &b, 10.0, 2.0) - 2.0f64.sqrt()).abs() < 1e-12);
        // one missed target costs c^p / 2, not normalised
        let c = [Vec2::new(0.0, 0.0)];
        assert!((gospa(&c, &a, 10.0, 2.0) - 50.0f64.sqrt()).abs() < 1e-12);
        assert!((gospa(&[], &a, 10.0, 1.0) - 10.0).abs() < 1e-12);
        // a pair farther than c counts as one missed and one false target
        let far = [Vec2::new(0.0, 30.0)];
        assert!((gospa(&c, &far, 10.0, 2.0) - 100.0f64.sqrt()).abs() < 1e-12);
        assert_eq!(gospa(&[], &[], 10.0, 2.0), 0.0);
    }

    #[test]
    fn hungarian_finds_the_optimum() {
        let cost = vec![vec![4.0, 1.0, 3.0], vec![2.0, 0.0, 5.0], vec![3.0, 2.0, 2.0]];
        assert_eq!(min_cost_assignment(&cost), 5.0);
        let wide = vec![vec![9.0, 1.0, 8.0, 7.0], vec![1.0, 9.0, 8.0, 7.0]];
        assert_eq!(min_cost_assignment(&wide), 2.0);
        assert_eq!(assignment(&wide), vec![1, 0]);
        assert_eq!(assignment(&cost), vec![1, 0, 2]);
        // where nearest-first would take the shared best pair and lose
        let greedy_trap = vec![vec![1.0, 2.0], vec![1.5, 10.0]];
        assert_eq!(assignment(&greedy_trap), vec![1, 0]);
        // non-finite costs (the search used to loop forever on them): it
        // ends, with distinct columns
        for bad in [f64::NAN, f64::INFINITY] {
            let odd = vec![vec![bad, bad, 1.0], vec![bad, bad, bad], vec![2.0, bad, bad]];
            let mut cols = assignment(&odd);
            assert_eq!(cols.len(), 3);
            cols.sort_unstable();
            cols.dedup();
            assert_eq!(cols.len(), 3, "{bad}: {:?}", assignment(&odd));
        }
    }
}
