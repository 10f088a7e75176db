//! A new quadrotor tracking formulation: Problem 6 with each coverage ball
//! replaced by the upright cylinder inscribed in it.
//!
//! The coverage constraint (2.20) on `p_{k+2}` against a worst-case point
//! `w` (7.8) is the ball `||p_{k+2} - (w, 0)|| <= R`. Here it becomes
//!
//! ```text
//! ||g_{k+2} - w|| <= r_g,   h_{k+2} <= h_cap,   r_g = sqrt(R^2 - h_cap^2)
//! ```
//!
//! (`g` the ground position, `h` the altitude): a second-order cone of
//! dimension 3 per point and one shared altitude row. Every point of the
//! cylinder lies in the ball (its rim, at ground distance `r_g` and height
//! `h_cap`, lies on the sphere), so a plan that keeps the cylinder keeps
//! the thesis's constraint: sound, and conservative by as much as the
//! cylinder is thinner than the ball. `h_cap` is the highest `h_{k+2}` the
//! quadrotor can reach this step, capped at `0.9 R`: below that cap the
//! altitude row never binds, and the ground radius is the largest such a
//! cylinder allows. The ground-only cone separates the two questions a
//! researcher may want apart: how far over the ground, and how high.
//!
//! Pruning is the thesis's (the [`BallConstraints`] selection: only points
//! a reachable `p_{k+2}` could lose, reduced to their convex hull), which
//! stays exact for the cylinder: the farthest point of a set from a ground
//! position is a hull vertex. The cost and the limits (2.10) are the
//! condensed ones every built-in formulation shares
//! ([`swarmtrack::track::socp`]). Softened, as the built-in `socp`: one
//! slack per cone, one shared slack on the velocity, altitude-floor and
//! altitude-cap rows.

use swarmtrack::solvers::{Cone, ConeKind, ConicProblem};
use swarmtrack::track::quadrotor::BallConstraints;
use swarmtrack::track::socp::{StateRows, condensed_cost, state_rows_b, state_rows_column};
use swarmtrack::track::{ConicFormulation, QuadrotorTp};

/// Largest altitude cap, as a fraction of the range.
const MAX_CAP: f64 = 0.9;

/// The inscribed-cylinder formulation and its buffers.
#[derive(Debug, Default)]
pub struct QuadrotorCylinder {
    balls: BallConstraints,
}

impl QuadrotorCylinder {
    /// The cones it emits: linear rows and one 3-dimensional cone per point.
    pub const CONES: &'static [ConeKind] = &[ConeKind::Nonneg, ConeKind::Soc];

    /// The altitude cap `h_cap` and ground radius `r_g` of `tp`'s
    /// cylinders.
    pub fn cylinder(tp: &QuadrotorTp) -> (f64, f64) {
        let top = MAX_CAP * tp.range;
        let reachable = if tp.reach_empty { top } else { tp.reach_hi[2] };
        let h_cap = reachable.clamp(0.0, top);
        (h_cap, (tp.range * tp.range - h_cap * h_cap).sqrt())
    }

    /// The worst-case points the last `select` kept.
    pub fn kept(&self) -> &[swarmtrack::core::Vec2] {
        self.balls.kept()
    }
}

impl ConicFormulation for QuadrotorCylinder {
    fn name(&self) -> &'static str {
        "cylinder"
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
        // the altitude cap, only with points to cover
        let cap_rows = usize::from(k > 0);
        let cap = base_s + ns;
        let base_c = cap + cap_rows;
        let m_rows = base_c + 3 * k;
        let dt2 = tp.dt * tp.dt;
        let (h_cap, r_g) = Self::cylinder(tp);

        condensed_cost(tp, nvar, penalty, None, pr);
        if soft {
            pr.q[nvar - 1] = penalty * tp.state_slack_weight(k);
        }

        // p_{k+2} = a_2 + dt^2 u_k
        let a2 = tp.free(2);
        pr.b.clear();
        pr.b.resize(m_rows, 0.0);
        state_rows_b(tp, &rows, &mut pr.b);
        if k > 0 {
            pr.b[cap] = h_cap - a2.z;
        }
        for (c, w) in self.balls.kept().iter().enumerate() {
            let row = base_c + 3 * c;
            pr.b[row] = r_g;
            pr.b[row + 1] = a2.x - w.x;
            pr.b[row + 2] = a2.y - w.y;
        }

        let a = &mut pr.a;
        a.begin_columns(m_rows, nvar);
        for r in 0..n {
            for ax in 0..3 {
                state_rows_column(tp, &rows, r, ax, a);
                if r == 0 {
                    if ax == 2 && k > 0 {
                        a.push_entry(cap, dt2);
                    }
                    if ax < 2 {
                        for c in 0..k {
                            a.push_entry(base_c + 3 * c + 1 + ax, -dt2);
                        }
                    }
                }
                a.end_column();
            }
        }
        if soft {
            for c in 0..k {
                a.push_entry(base_s + c, -1.0);
                a.push_entry(base_c + 3 * c, -1.0);
                a.end_column();
            }
            for row in rows.base_v..rows.end {
                a.push_entry(row, -1.0);
            }
            a.push_entry(base_s + k, -1.0);
            if k > 0 {
                a.push_entry(cap, -1.0);
            }
            a.end_column();
        }

        pr.cones.clear();
        pr.cones.push(Cone::Nonneg(base_c));
        pr.cones.extend(std::iter::repeat_n(Cone::Soc(3), k));
    }
}
