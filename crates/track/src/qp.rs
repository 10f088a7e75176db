//! The QP relaxation of Problem 6 (formulation `qp`): every coverage ball
//! replaced by an inscribed polyhedron, so the program is a quadratic
//! program any QP back-end (OSQP) takes, and every plan it returns also
//! satisfies the true coverage constraint (sound, slightly conservative).
//!
//! The polyhedron for the worst-case point `w` is the prism
//!
//! ```text
//! n_k . (g - w) <= r_g cos(pi / K),  k = 1..K,     h <= h_cap,
//! n_k = (cos 2 pi k / K, sin 2 pi k / K),   r_g = sqrt(R^2 - h_cap^2)
//! ```
//!
//! over a regular `K`-gon (the configurable number of facets) whose corners
//! lie on the circle of radius `r_g`: its corners `(g, +-h_cap)` lie on the
//! sphere of radius `R` about `(w, 0)`, so the prism is inscribed in the
//! ball. `h_cap` is the highest reachable `h_{k+2}` (capped at `0.95 R`), so
//! the cap only cuts what the input and velocity bounds already exclude
//! unless the agent could climb out of range.
//!
//! With pruning, facet `k` of every point reduces to the one row
//! `n_k . g <= r_g cos(pi/K) + min_w n_k . w` (a minimum of linear functions
//! over the points is attained at a hull vertex, so this is exact): `K`
//! coverage rows whatever the number of targets. Without pruning: `K` rows
//! per point. The rest is the condensed program of [`crate::socp`].

use crate::quadrotor::{ConicFormulation, QuadrotorTp};
use crate::socp::{StateRows, condensed_cost, state_rows_b, state_rows_column};
use swarmtrack_core::Vec2;
use swarmtrack_solvers::{Cone, ConeKind, ConicProblem};

/// Curvature of the slack penalty in the softened program.
const SLACK_CURVATURE: f64 = 1.0;

/// Largest altitude cap, as a fraction of the range.
const MAX_CAP: f64 = 0.95;

/// The QP relaxation with `K` facets per coverage ball.
#[derive(Debug)]
pub struct QuadrotorQp {
    normals: Vec<Vec2>,
    /// `(facet, offset)`: the row `n_facet . g <= offset`.
    rows: Vec<(usize, f64)>,
    h_cap: f64,
}

impl QuadrotorQp {
    /// The cones it emits: linear rows only.
    pub const CONES: &'static [ConeKind] = &[ConeKind::Nonneg];

    /// The relaxation with `facets >= 3` facets per ball.
    ///
    /// # Panics
    /// If `facets < 3` (validated by the settings first).
    pub fn new(facets: usize) -> Self {
        assert!(facets >= 3, "a polygon needs at least 3 facets");
        let normals = (0..facets)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / facets as f64;
                Vec2::new(a.cos(), a.sin())
            })
            .collect();
        Self { normals, rows: Vec::new(), h_cap: 0.0 }
    }
}

impl ConicFormulation for QuadrotorQp {
    fn name(&self) -> &'static str {
        "qp"
    }

    fn cones(&self) -> &'static [ConeKind] {
        Self::CONES
    }

    fn select(&mut self, tp: &QuadrotorTp, prune: bool) {
        self.rows.clear();
        if tp.worst.is_empty() {
            return;
        }
        let k = self.normals.len();
        self.h_cap = tp.reach_hi[2].min(MAX_CAP * tp.range).max(0.0);
        let r_g = (tp.range * tp.range - self.h_cap * self.h_cap).max(0.0).sqrt();
        let inner = r_g * (std::f64::consts::PI / k as f64).cos();
        if prune {
            for (f, n) in self.normals.iter().enumerate() {
                let support = tp.worst.iter().map(|w| n.dot(w)).fold(f64::INFINITY, f64::min);
                self.rows.push((f, inner + support));
            }
        } else {
            for w in &tp.worst {
                for (f, n) in self.normals.iter().enumerate() {
                    self.rows.push((f, inner + n.dot(w)));
                }
            }
        }
    }

    fn selected(&self) -> usize {
        self.rows.len()
    }

    fn build(&mut self, tp: &QuadrotorTp, soft: bool, penalty: f64, pr: &mut ConicProblem) {
        let n = tp.n;
        let nr = self.rows.len();
        let cap = usize::from(nr > 0);
        let nu = 3 * n;
        // soft: one slack per coverage row, one shared state slack
        let nvar = nu + if soft { nr + 1 } else { 0 };
        let rows = StateRows::new(n);
        let base_c = rows.end; // coverage rows, then the altitude cap
        let base_s = base_c + nr + cap; // soft: slack >= 0 rows
        let m_rows = base_s + if soft { nr + 1 } else { 0 };
        let dt2 = tp.dt * tp.dt;
        let a2 = tp.free(2);

        // a little curvature on the slacks: ADMM back-ends converge poorly
        // on a purely linear penalty; it only adds to the penalty
        condensed_cost(tp, nvar, penalty, Some(SLACK_CURVATURE), pr);
        if soft {
            pr.q[nvar - 1] = penalty * tp.state_slack_weight(nr);
        }

        pr.b.clear();
        pr.b.resize(m_rows, 0.0);
        state_rows_b(tp, &rows, &mut pr.b);
        for (i, (f, offset)) in self.rows.iter().enumerate() {
            let nk = self.normals[*f];
            pr.b[base_c + i] = offset - nk.x * a2.x - nk.y * a2.y;
        }
        if cap == 1 {
            pr.b[base_c + nr] = self.h_cap - a2.z;
        }

        let a = &mut pr.a;
        a.begin_columns(m_rows, nvar);
        for r in 0..n {
            for ax in 0..3 {
                state_rows_column(tp, &rows, r, ax, a);
                if r == 0 {
                    if ax < 2 {
                        for (i, (f, _)) in self.rows.iter().enumerate() {
                            a.push_entry(base_c + i, dt2 * self.normals[*f][ax]);
                        }
                    } else if cap == 1 {
                        a.push_entry(base_c + nr, dt2);
                    }
                }
                a.end_column();
            }
        }
        if soft {
            for i in 0..nr {
                a.push_entry(base_c + i, -1.0);
                a.push_entry(base_s + i, -1.0);
                a.end_column();
            }
            for row in rows.base_v..rows.end {
                a.push_entry(row, -1.0);
            }
            if cap == 1 {
                a.push_entry(base_c + nr, -1.0);
            }
            a.push_entry(base_s + nr, -1.0);
            a.end_column();
        }
        pr.cones.clear();
        pr.cones.push(Cone::Nonneg(m_rows));
    }
}
