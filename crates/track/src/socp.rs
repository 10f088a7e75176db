//! Problem 6 as the second-order cone program it is equivalent to
//! (formulation `socp`).
//!
//! The states are eliminated (see [`crate::quadrotor`]), the quadratic cost
//! goes straight into `P` (the epigraph LMIs of 7.1.5 are the
//! Schur-complement form of the same quadratic), and each coverage LMI
//! (2.20) `[I3, d; d', R^2] >= 0`, `d = p_{k+2} - (t*_q, 0)`, is by the
//! Schur complement `||d|| <= R`: a second-order cone `(R, d)`.
//!
//! ```text
//! minimise   1/2 U' P U + q' U
//! subject to |u_{k+t}|_inf <= f_max                   (6N rows)
//!            |v_{k+t}|_inf <= v_max,  t = 1..N        (6N rows)
//!            h_{k+t} >= h_min,        t = 2..N        (N-1 rows; h_{k+1} is fixed)
//!            ||p_{k+2} - (t*_q, 0)|| <= R             (one SOC(4) per kept q)
//! ```
//!
//! Softened: `||d_q|| <= R + sigma_q` per cone, one shared slack `sigma_x`
//! on every velocity and altitude row, penalty `M (sum sigma_q + w sigma_x)`
//! (`w` from [`QuadrotorTp::state_slack_weight`]: vehicle limits before
//! coverage);
//! input bounds stay hard, so `U = 0` is always feasible.
//!
//! # References
//! Thesis, Problem 6 (7.10), (7.3)-(7.8), (2.20).

use crate::quadrotor::{BallConstraints, ConicFormulation, QuadrotorTp};
use swarmtrack_solvers::{Cone, ConeKind, ConicProblem};

/// The SOCP formulation and its buffers.
#[derive(Debug, Default)]
pub struct QuadrotorSocp {
    balls: BallConstraints,
}

/// Writes the condensed `P` (upper triangle of `kron(hessian, I3)`) and `q`
/// for `nvar` variables, the first `3N` being `U`; the rest get linear cost
/// `extra_cost` and, with `extra_curvature`, that diagonal entry of `P`.
///
/// This and [`StateRows`], [`state_rows_b`], [`state_rows_column`] are the
/// parts every condensed quadrotor formulation shares (the cost (7.2) and
/// the limits (2.10)), public so that a new formulation written outside
/// the crate builds on them and only adds its own coverage rows.
pub fn condensed_cost(
    tp: &QuadrotorTp,
    nvar: usize,
    extra_cost: f64,
    extra_curvature: Option<f64>,
    pr: &mut ConicProblem,
) {
    let n = tp.n;
    pr.p.begin_columns(nvar, nvar);
    for s in 0..n {
        for ax in 0..3 {
            for r in 0..=s {
                pr.p.push_entry(3 * r + ax, tp.hessian[r * n + s]);
            }
            pr.p.end_column();
        }
    }
    for j in 3 * n..nvar {
        if let Some(c) = extra_curvature {
            pr.p.push_entry(j, c);
        }
        pr.p.end_column();
    }

    pr.q.clear();
    for r in 0..n {
        pr.q.extend_from_slice(tp.linear[r].as_slice());
    }
    pr.q.resize(nvar, extra_cost);
}

/// Row layout of the condensed state constraints: input box (`6N`),
/// velocity (`6N`), altitude (`N - 1`).
pub struct StateRows {
    /// First velocity row.
    pub base_v: usize,
    /// First altitude row.
    pub base_h: usize,
    /// One past the last altitude row: where a formulation's own rows begin.
    pub end: usize,
}

impl StateRows {
    /// The layout for horizon `n`.
    pub fn new(n: usize) -> Self {
        Self { base_v: 6 * n, base_h: 12 * n, end: 13 * n - 1 }
    }
}

/// Fills `b` for the condensed state rows.
pub fn state_rows_b(tp: &QuadrotorTp, rows: &StateRows, b: &mut [f64]) {
    let l = &tp.limits;
    b[..rows.base_v].fill(l.f_max);
    for t in 1..=tp.n {
        for ax in 0..3 {
            let row = rows.base_v + 2 * (3 * (t - 1) + ax);
            b[row] = l.v_max - tp.v0[ax];
            b[row + 1] = l.v_max + tp.v0[ax];
        }
    }
    for t in 2..=tp.n {
        b[rows.base_h + t - 2] = tp.free(t).z - tp.h_floor;
    }
}

/// Pushes the entries of the condensed state rows in column `(r, ax)` of
/// `U` (rows increasing).
pub fn state_rows_column(
    tp: &QuadrotorTp,
    rows: &StateRows,
    r: usize,
    ax: usize,
    a: &mut swarmtrack_solvers::CscMatrix,
) {
    let j = 3 * r + ax;
    a.push_entry(2 * j, 1.0);
    a.push_entry(2 * j + 1, -1.0);
    for t in (r + 1)..=tp.n {
        let row = rows.base_v + 2 * (3 * (t - 1) + ax);
        a.push_entry(row, tp.dt);
        a.push_entry(row + 1, -tp.dt);
    }
    if ax == 2 {
        for t in (r + 2)..=tp.n {
            a.push_entry(rows.base_h + t - 2, -tp.g(t, r));
        }
    }
}

impl QuadrotorSocp {
    /// The cones it emits: the linear rows, one SOC per coverage ball.
    pub const CONES: &'static [ConeKind] = &[ConeKind::Nonneg, ConeKind::Soc];
}

impl ConicFormulation for QuadrotorSocp {
    fn name(&self) -> &'static str {
        "socp"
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
        let nu = 3 * n;
        let nvar = nu + if soft { k + 1 } else { 0 };
        let rows = StateRows::new(n);
        let ns = if soft { k + 1 } else { 0 };
        let base_s = rows.end;
        let base_c = base_s + ns;
        let m_rows = base_c + 4 * k;
        let dt2 = tp.dt * tp.dt;

        condensed_cost(tp, nvar, penalty, None, pr);
        if soft {
            pr.q[nvar - 1] = penalty * tp.state_slack_weight(k);
        }

        pr.b.clear();
        pr.b.resize(m_rows, 0.0);
        state_rows_b(tp, &rows, &mut pr.b);
        let a2 = tp.free(2);
        for (c, w) in self.balls.kept().iter().enumerate() {
            let row = base_c + 4 * c;
            pr.b[row] = tp.range;
            pr.b[row + 1] = a2.x - w.x;
            pr.b[row + 2] = a2.y - w.y;
            pr.b[row + 3] = a2.z;
        }

        let a = &mut pr.a;
        a.begin_columns(m_rows, nvar);
        for r in 0..n {
            for ax in 0..3 {
                state_rows_column(tp, &rows, r, ax, a);
                if r == 0 {
                    for c in 0..k {
                        a.push_entry(base_c + 4 * c + 1 + ax, -dt2);
                    }
                }
                a.end_column();
            }
        }
        if soft {
            for c in 0..k {
                a.push_entry(base_s + c, -1.0);
                a.push_entry(base_c + 4 * c, -1.0);
                a.end_column();
            }
            for row in rows.base_v..rows.end {
                a.push_entry(row, -1.0);
            }
            a.push_entry(base_s + k, -1.0);
            a.end_column();
        }

        pr.cones.clear();
        pr.cones.push(Cone::Nonneg(base_c));
        pr.cones.extend(std::iter::repeat_n(Cone::Soc(4), k));
    }
}
