//! Problem 6 literally, as a semidefinite program (formulation `sdp`).
//!
//! Variables `o = [u_t; x_{t+1,pos}; x_{t+1,vel}]`, `t = k..k+N-1` (9N),
//! and the epigraph variables `beta_X`, `beta_U`:
//!
//! ```text
//! minimise   c' X_pos + beta_X + beta_U                        (7.9)
//! subject to A_eq o = b_eq                                     (7.4)-(7.5)
//!            A_ineq o <= b_ineq                                (7.6)-(7.7)
//!            [Q_X^-1, X_pos; X_pos', beta_X] >= 0,  beta_X >= 0
//!            [Q_U^-1, U; U', beta_U] >= 0,          beta_U >= 0   (7.1.5)
//!            [I3, d_q; d_q', R^2] >= 0,  d_q = x_{k+2,pos} - t*_q   (2.20)
//! ```
//!
//! with `Q_X = m Q1 + m phi Q2`, `Q_U = rho Q1`, `c = c1 + phi c2` of (7.3).
//! Each LMI is a PSD-triangle cone. When `m = 0` (no target and no home) or
//! `rho = 0` the corresponding quadratic is absent and so is its LMI.
//!
//! The position epigraph is written in completed-square form,
//! `[Q_X^-1, X_pos - t-bar; (X_pos - t-bar)', beta_X] >= 0` with `t-bar`
//! the targets' mean at every step: `(X - t-bar)' Q_X (X - t-bar)` equals
//! `X' Q_X X + c' X` up to a constant, so the optimum is the same, but the
//! objective no longer cancels two numbers of order `m ||t-bar||^2`, which
//! cost the interior-point solver several digits (measured: 1e-5 relative
//! disagreement with the SOCP in the printed form).
//!
//! Every LMI is also scaled by a congruence, which changes no feasible set:
//! `[Q^-1, y; y', beta] >= 0` becomes `[I, Q^(1/2) y / sqrt c; .., beta']`
//! with `beta = c beta'` and `c` the cost of the zero-input trajectory (so
//! both diagonal blocks are of order one), and the coverage LMI is divided
//! by `R`: `[I3, d / R; d' / R, 1] >= 0`.
//!
//! Softened: the state rows (altitude, velocity) share one slack `sigma_x`
//! and each coverage LMI becomes
//! `[(R + sigma_q) I3, d_q; d_q', R + sigma_q] >= 0`
//! (that is `||d_q|| <= R + sigma_q`, as in the SOCP), penalty `M` per unit
//! of coverage slack and `M w` per unit of `sigma_x`
//! ([`crate::quadrotor::QuadrotorTp::state_slack_weight`]).
//!
//! # References
//! Thesis, Problem 6 (7.9)-(7.10), (7.3)-(7.7), Section 7.1.5, (2.20).

use crate::quadrotor::{BallConstraints, ConicFormulation, QuadrotorTp};
use swarmtrack_solvers::{Cone, ConeKind, ConicProblem, TripletMatrix};

const SQRT2: f64 = std::f64::consts::SQRT_2;

/// The SDP formulation and its buffers.
#[derive(Debug, Default)]
pub struct QuadrotorSdp {
    balls: BallConstraints,
    a: TripletMatrix,
}

/// Index of entry `(i, j)`, `i <= j`, in the `svec` of an `n x n` matrix.
fn svec(i: usize, j: usize) -> usize {
    j * (j + 1) / 2 + i
}

impl QuadrotorSdp {
    /// The cones it emits: the dynamics as equalities, the linear rows, the
    /// epigraph and coverage LMIs as PSD cones.
    pub const CONES: &'static [ConeKind] = &[ConeKind::Zero, ConeKind::Nonneg, ConeKind::PsdTriangle];

    fn u(t: usize, a: usize) -> usize {
        9 * t + a
    }
    fn p(t: usize, a: usize) -> usize {
        9 * t + 3 + a
    }
    fn v(t: usize, a: usize) -> usize {
        9 * t + 6 + a
    }
}

impl QuadrotorSdp {
    /// Scale `c` of the position epigraph: the criterion of the zero-input
    /// trajectory (so `beta_X / c` is of order one).
    fn position_scale(tp: &QuadrotorTp) -> f64 {
        let s: f64 = (1..=tp.n).map(|t| tp.weight(t) * tp.m * (tp.free(t) - tp.means[t - 1]).norm_squared()).sum();
        s.max(1.0)
    }

    /// Scale of the input epigraph: the largest input cost the bounds allow.
    fn input_scale(tp: &QuadrotorTp) -> f64 {
        (tp.rho * 3.0 * tp.n as f64 * tp.limits.f_max * tp.limits.f_max).max(1e-12)
    }
}

impl ConicFormulation for QuadrotorSdp {
    fn name(&self) -> &'static str {
        "sdp"
    }

    fn cones(&self) -> &'static [ConeKind] {
        Self::CONES
    }

    fn select(&mut self, tp: &QuadrotorTp, prune: bool) {
        self.balls.select(tp, prune);
    }

    fn selected(&self) -> usize {
        self.balls.kept().len()
    }

    fn build(&mut self, tp: &QuadrotorTp, soft: bool, penalty: f64, pr: &mut ConicProblem) {
        let n = tp.n;
        let k = self.balls.kept().len();
        let l = &tp.limits;
        let with_x = tp.m > 0.0;
        let with_u = tp.rho > 0.0;
        let bx = 9 * n;
        let bu = bx + 1;
        let sig = bu + 1; // soft: sigma_q (k), then sigma_x
        let nvar = sig + if soft { k + 1 } else { 0 };
        let sx = sig + k;

        // row blocks
        let r_eq = 0;
        let r_in = r_eq + 6 * n;
        let r_beta = r_in + 13 * n;
        let r_sig = r_beta + 2;
        let r_psd = r_sig + if soft { k + 1 } else { 0 };
        let dx = 3 * n + 1;
        let len_x = if with_x { dx * (dx + 1) / 2 } else { 0 };
        let len_u = if with_u { dx * (dx + 1) / 2 } else { 0 };
        let r_px = r_psd;
        let r_pu = r_px + len_x;
        let r_cov = r_pu + len_u;
        let rows = r_cov + 10 * k;

        let cx = Self::position_scale(tp);
        let cu = Self::input_scale(tp);
        pr.b.clear();
        pr.b.resize(rows, 0.0);
        let a = &mut self.a;
        a.reset(rows, nvar);

        // (7.4)-(7.5): x_{t+1} = A x_t + B u_t
        for t in 0..n {
            for ax in 0..3 {
                let rp = r_eq + 6 * t + ax;
                let rv = r_eq + 6 * t + 3 + ax;
                a.push(rp, Self::p(t, ax), 1.0);
                a.push(rv, Self::v(t, ax), 1.0);
                a.push(rv, Self::u(t, ax), -tp.dt);
                if t == 0 {
                    pr.b[rp] = tp.p0[ax] + tp.dt * tp.v0[ax];
                    pr.b[rv] = tp.v0[ax];
                } else {
                    a.push(rp, Self::p(t - 1, ax), -1.0);
                    a.push(rp, Self::v(t - 1, ax), -tp.dt);
                    a.push(rv, Self::v(t - 1, ax), -1.0);
                }
            }
        }
        // (7.6)-(7.7), 13 rows per step
        for t in 0..n {
            let base = r_in + 13 * t;
            for ax in 0..3 {
                a.push(base + ax, Self::u(t, ax), 1.0);
                pr.b[base + ax] = l.f_max;
                a.push(base + 3 + ax, Self::u(t, ax), -1.0);
                pr.b[base + 3 + ax] = l.f_max;
                a.push(base + 7 + ax, Self::v(t, ax), 1.0);
                pr.b[base + 7 + ax] = l.v_max;
                a.push(base + 10 + ax, Self::v(t, ax), -1.0);
                pr.b[base + 10 + ax] = l.v_max;
                if soft {
                    a.push(base + 7 + ax, sx, -1.0);
                    a.push(base + 10 + ax, sx, -1.0);
                }
            }
            a.push(base + 6, Self::p(t, 2), -1.0);
            pr.b[base + 6] = -tp.h_floor;
            if soft {
                a.push(base + 6, sx, -1.0);
            }
        }
        a.push(r_beta, bx, -1.0);
        a.push(r_beta + 1, bu, -1.0);
        if soft {
            for c in 0..=k {
                a.push(r_sig + c, sig + c, -1.0);
            }
        }
        // epigraph LMIs [Q^-1, y; y', beta] >= 0 in scaled form (see the
        // module doc): [I, Q^(1/2) y / sqrt(c); .., beta'] with beta = c beta'
        if with_x {
            for i in 0..3 * n {
                let t = i / 3 + 1;
                let f = (tp.m * tp.weight(t) / cx).sqrt();
                pr.b[r_px + svec(i, i)] = 1.0;
                // completed square: the off-diagonal block is X - t-bar
                a.push(r_px + svec(i, 3 * n), Self::p(i / 3, i % 3), -SQRT2 * f);
                pr.b[r_px + svec(i, 3 * n)] = -SQRT2 * f * tp.means[t - 1][i % 3];
            }
            a.push(r_px + svec(3 * n, 3 * n), bx, -1.0);
        }
        if with_u {
            let f = (tp.rho / cu).sqrt();
            for i in 0..3 * n {
                pr.b[r_pu + svec(i, i)] = 1.0;
                a.push(r_pu + svec(i, 3 * n), Self::u(i / 3, i % 3), -SQRT2 * f);
            }
            a.push(r_pu + svec(3 * n, 3 * n), bu, -1.0);
        }
        // coverage LMIs (2.20) on x_{k+2} (block t = 1), divided by R:
        // [I3, d / R; d' / R, 1] >= 0; softened [(1 + s) I3, d / R; .., 1 + s]
        // with s = sigma / R
        let inv_r = 1.0 / tp.range;
        for (c, w) in self.balls.kept().iter().enumerate() {
            let base = r_cov + 10 * c;
            let wv = [w.x, w.y, 0.0];
            for ax in 0..3 {
                pr.b[base + svec(ax, ax)] = 1.0;
                a.push(base + svec(ax, 3), Self::p(1, ax), -SQRT2 * inv_r);
                pr.b[base + svec(ax, 3)] = -SQRT2 * inv_r * wv[ax];
                if soft {
                    a.push(base + svec(ax, ax), sig + c, -1.0);
                }
            }
            pr.b[base + svec(3, 3)] = 1.0;
            if soft {
                a.push(base + svec(3, 3), sig + c, -1.0);
            }
        }
        a.compress_into(&mut pr.a);

        // objective: beta_X + beta_U (+ M sigma); c' X is inside beta_X
        pr.p = swarmtrack_solvers::CscMatrix::zeros(nvar, nvar);
        pr.q.clear();
        pr.q.resize(nvar, 0.0);
        pr.q[bx] = cx;
        pr.q[bu] = cu;
        if soft {
            // sigma_q is measured in units of R (s = sigma / R), sigma_x in m/s
            pr.q[sig..sx].fill(penalty * tp.range);
            pr.q[sx] = penalty * tp.state_slack_weight(k);
        }

        pr.cones.clear();
        pr.cones.push(Cone::Zero(6 * n));
        pr.cones.push(Cone::Nonneg(r_psd - r_in));
        if with_x {
            pr.cones.push(Cone::PsdTriangle(dx));
        }
        if with_u {
            pr.cones.push(Cone::PsdTriangle(dx));
        }
        pr.cones.extend(std::iter::repeat_n(Cone::PsdTriangle(4), k));
    }

    fn inputs(&self, tp: &QuadrotorTp, x: &[f64], out: &mut Vec<f64>) {
        out.clear();
        for t in 0..tp.n {
            out.extend_from_slice(&x[Self::u(t, 0)..Self::u(t, 0) + 3]);
        }
    }
}
