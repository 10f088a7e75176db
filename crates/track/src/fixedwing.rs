//! The fixed-wing local tracking problem (Section 7.2): Problem 7 around a
//! heading sequence `theta_0`, solved by sequential convex programming
//! (Algorithm 3) with a trust region (7.24) or a line search (7.23), and a
//! non-convex reference solved directly.
//!
//! **Condensed form.** With the Dubins dynamics (2.11), `x_{k+1}` is fixed
//! by the state and `theta_{k+t} = theta_k + dt sum_{s<t} u_s` is linear in
//! the inputs. Linearising `cos`, `sin` around `theta_0` (7.25)-(7.27)
//! makes every position affine in `u`:
//!
//! ```text
//! x_{k+t+1} = x_{k+t} + V dt [c(theta0_t) + d(theta0_t) (theta_{k+t} - theta0_t)],
//! c = (cos, sin),  d = (-sin, cos)
//! ```
//!
//! so the convex subproblem is a quadratic program in the `N` turn rates
//! (the cost (7.2) is a convex quadratic of affine positions; turn-rate
//! bounds (2.12) and the trust region (7.24) are linear rows) that any
//! back-end taking non-negative cones solves; by default the dense
//! active-set solver, in microseconds.
//!
//! **Coverage without linearisation error.** `x_{k+2}` depends on the one
//! scalar `theta_{k+1} = theta_k + dt u_k`: it lies on the circle of radius
//! `V dt` around `x_{k+1}`. For each worst-case target (7.20) the headings
//! that keep it within the ground reach `sqrt(R^2 - h-bar^2)` form an arc,
//! computed exactly; their intersection with the turn window is a set of
//! intervals, and the one holding the linearisation point (else the
//! nearest) becomes a bound on `u_k`. The constraint is therefore the true
//! one, not its linearisation: a plan of a solved (not softened) problem,
//! re-simulated through the exact dynamics, keeps every worst-case target
//! in range. Where the trust region on `theta_{k+1}` and the coverage
//! interval do not meet, coverage wins (the trust region is relaxed for
//! that one heading). No feasible heading at all: the softened problem
//! fixes `theta_{k+1}` to the heading of least total range violation.
//!
//! **Line search.** The merit function of (7.23) is the cost of the
//! linearised trajectory at `theta_alpha = (1 - alpha) theta_0 + alpha
//! theta*` plus `sum |lambda| |h|`, where `h` is the residual of the true
//! dynamics along that trajectory and `lambda` are the multipliers of the
//! linearised dynamics rows at the subproblem's optimum. The condensed
//! subproblem eliminates those rows, so their multipliers come from the
//! stationarity of the Lagrangian in the eliminated positions, a backward
//! recursion `lambda_{t-1} = lambda_t - grad_{x_t} J`. `alpha` is found by
//! argmin's Brent minimiser on `[0, s]`.
//!
//! Every variant reports the objective of the true problem: the plan's
//! inputs rolled out through the exact dynamics, (7.2) with its constants.

use crate::formulation::TrackingSolver;
use crate::plan::{Plan, PlanStatus};
use crate::problem::{LocalProblem, TrackError};
use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::brent::BrentOpt;
use argmin::solver::neldermead::NelderMead;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};
use std::time::Instant;
use swarmtrack_core::error::{ConfigError, positive};
use swarmtrack_core::{AgentModel, AgentState, FixedWingModel, FixedWingParams, FixedWingState, Vec2, Vec3};
use swarmtrack_solvers::{Cone, ConicBackend, ConicProblem, CscMatrix, SolveStatus, TripletMatrix};

/// How the fixed-wing TP is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ScpMethod {
    /// Algorithm 3: fixed step `alpha`, box trust region `tau` (7.24).
    #[default]
    ScpTrustRegion,
    /// Step from the line search (7.23) on `[0, s]`, no trust region.
    ScpLineSearch,
    /// The non-convex problem solved directly (Nelder-Mead, multi-start).
    Nonlinear,
}

impl ScpMethod {
    /// The name in files and requests.
    pub fn as_str(&self) -> &'static str {
        match self {
            ScpMethod::ScpTrustRegion => "scp-trust-region",
            ScpMethod::ScpLineSearch => "scp-line-search",
            ScpMethod::Nonlinear => "nonlinear",
        }
    }
}

/// How the convex subproblem of Algorithm 3 is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Subproblem {
    /// A quadratic program (any back-end taking non-negative cones).
    #[default]
    Qp,
    /// The cost as a second-order-cone epigraph (Clarabel).
    Socp,
    /// The cost as a linear matrix inequality, Problem 7's epigraph form
    /// (Clarabel with PSD cones).
    Sdp,
}

impl Subproblem {
    /// The cone kinds the subproblem emits, declared once (a test checks
    /// them against what it builds).
    pub fn cones(&self) -> &'static [swarmtrack_solvers::ConeKind] {
        use swarmtrack_solvers::ConeKind;
        match self {
            Subproblem::Qp => &[ConeKind::Nonneg],
            Subproblem::Socp => &[ConeKind::Nonneg, ConeKind::Soc],
            Subproblem::Sdp => &[ConeKind::Nonneg, ConeKind::PsdTriangle],
        }
    }
}

/// Settings of Algorithm 3; defaults are Table 9.1's fixed-wing values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScpSettings {
    /// The method.
    pub method: ScpMethod,
    /// Largest number of convex subproblems `i_max`.
    pub i_max: usize,
    /// Trust region `tau` (rad), trust-region method only.
    pub tau: f64,
    /// Step size `alpha` of (7.21), trust-region method only.
    pub alpha: f64,
    /// Stopping rule `epsilon` of (7.22) (rad).
    pub epsilon: f64,
    /// Bound `s` of the line search's step, in (0, 1].
    pub s_max: f64,
    /// Starting points of the non-convex reference.
    pub starts: usize,
    /// How each convex subproblem is written (the same optimum).
    pub subproblem: Subproblem,
}

impl Default for ScpSettings {
    fn default() -> Self {
        Self {
            method: ScpMethod::ScpTrustRegion,
            i_max: 2,
            tau: 0.7,
            alpha: 0.2,
            epsilon: 0.01,
            s_max: 0.9,
            starts: 8,
            subproblem: Subproblem::Qp,
        }
    }
}

impl ScpSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.i_max == 0 {
            return Err(ConfigError::new("scp.i_max", "must be at least 1"));
        }
        positive("scp.tau", self.tau)?;
        positive("scp.epsilon", self.epsilon)?;
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(ConfigError::new("scp.alpha", format!("must be in (0, 1], got {}", self.alpha)));
        }
        if !(self.s_max > 0.0 && self.s_max <= 1.0) {
            return Err(ConfigError::new("scp.s_max", format!("must be in (0, 1], got {}", self.s_max)));
        }
        if self.starts == 0 {
            return Err(ConfigError::new("scp.starts", "must be at least 1"));
        }
        Ok(())
    }
}

/// One SCP iterate, kept for inspection and tests.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScpIterate {
    /// Linearisation point `theta_0` (headings `theta_{k+1..k+N-1}`).
    pub theta0: Vec<f64>,
    /// Headings of the subproblem's solution `theta*`.
    pub theta_star: Vec<f64>,
    /// Turn rates of the subproblem's solution.
    pub inputs: Vec<f64>,
    /// Step size used to update `theta_0`.
    pub alpha: f64,
    /// Whether the trust region on `theta_{k+1}` was dropped because it
    /// missed the coverage interval.
    pub trust_relaxed: bool,
}

/// What the convex subproblem and the true problem share.
#[derive(Debug, Clone, Default)]
struct Tp {
    n: usize,
    dt: f64,
    r: f64,
    rho: f64,
    u_max: f64,
    theta_k: f64,
    x1: Vec2,
    /// Per position `x_{k+1..k+N}`: its weight in (7.2) times the number
    /// of targets charged to it, and their mean (or the home point):
    /// `sum_q ||x - t_q||^2 = m ||x - mean||^2 + const`.
    w: Vec<f64>,
    means: Vec<Vec2>,
    worst: Vec<Vec2>,
    reach: f64,
    /// Feasible intervals of `theta_{k+1}` (absolute headings).
    intervals: Vec<(f64, f64)>,
}

impl Tp {
    /// `altitude`: the vehicle's (`h-bar` unless a collision manoeuvre
    /// moved it); the coverage reach on the ground shrinks with it.
    fn prepare(&mut self, problem: &LocalProblem, p: &FixedWingParams, s: &FixedWingState, altitude: f64) {
        let tp = &problem.params;
        self.n = tp.horizon;
        self.dt = tp.dt;
        self.r = p.speed * tp.dt;
        self.rho = tp.rho;
        self.u_max = p.u_max;
        self.theta_k = s.heading;
        self.x1 = s.position + Vec2::new(s.heading.cos(), s.heading.sin()) * self.r;
        let (m, mean) = problem.aim();
        self.w = (1..=self.n).map(|t| m * if t == self.n { 1.0 + tp.phi } else { 1.0 }).collect();
        self.means = problem.mean_drifts().map(|d| mean + d).collect();
        let x3 = Vec3::new(s.position.x, s.position.y, altitude);
        problem.worst_cases(&x3, &mut self.worst);
        let reach2 = problem.range * problem.range - altitude * altitude;
        self.reach = if reach2 > 0.0 { reach2.sqrt() } else { f64::NAN };
        let window = (self.theta_k - self.u_max * self.dt, self.theta_k + self.u_max * self.dt);
        self.intervals = coverage_intervals(self.x1, self.r, &self.worst, self.reach, window);
    }

    /// Headings `theta_{k+1..k+N-1}` of turn rates `u`.
    fn headings(&self, u: &[f64]) -> Vec<f64> {
        let mut th = self.theta_k;
        (0..self.n - 1)
            .map(|t| {
                th += self.dt * u[t];
                th
            })
            .collect()
    }

    /// `x_{k+1..k+N}` of the model linearised at `theta0`, as `a_t + G_t u`:
    /// returns `(a, g)` with `g[t][s]` the coefficient of `u_s`.
    fn affine(&self, theta0: &[f64]) -> (Vec<Vec2>, Vec<Vec<Vec2>>) {
        let n = self.n;
        let mut a = vec![self.x1; n];
        let mut g = vec![vec![Vec2::zeros(); n]; n];
        for t in 1..n {
            let th0 = theta0[t - 1];
            let c = Vec2::new(th0.cos(), th0.sin());
            let d = Vec2::new(-th0.sin(), th0.cos());
            a[t] = a[t - 1] + (c + d * (self.theta_k - th0)) * self.r;
            let (prev, cur) = g.split_at_mut(t);
            cur[0].copy_from_slice(&prev[t - 1]);
            for s in 0..t {
                cur[0][s] += d * (self.r * self.dt);
            }
        }
        (a, g)
    }

    /// The cost (7.2) without constants, of positions `x` and inputs `u`.
    fn cost(&self, x: &[Vec2], u: &[f64]) -> f64 {
        let pos: f64 = (0..self.n).map(|t| self.w[t] * (x[t] - self.means[t]).norm_squared()).sum();
        pos + self.rho * u.iter().map(|v| v * v).sum::<f64>()
    }

    /// Exact ground positions `x_{k+1..k+N}` of turn rates `u`.
    fn exact(&self, u: &[f64]) -> Vec<Vec2> {
        let mut x = self.x1;
        let mut th = self.theta_k;
        let mut out = Vec::with_capacity(self.n);
        out.push(x);
        for t in 1..self.n {
            th += self.dt * u[t - 1];
            x += Vec2::new(th.cos(), th.sin()) * self.r;
            out.push(x);
        }
        out
    }
}

/// Headings `theta` in `window` for which `x1 + r (cos, sin)(theta)` is
/// within `reach` of every point of `worst`: sorted disjoint intervals
/// (empty when none; the whole window when `worst` is empty).
pub fn coverage_intervals(x1: Vec2, r: f64, worst: &[Vec2], reach: f64, window: (f64, f64)) -> Vec<(f64, f64)> {
    let mut set = vec![window];
    if !reach.is_finite() {
        return if worst.is_empty() { set } else { Vec::new() };
    }
    for w in worst {
        let d = w - x1;
        let dist = d.norm();
        // ||r c - d||^2 <= reach^2  <=>  cos(theta - phi) >= kappa
        let kappa =
            if dist > 0.0 { (r * r + dist * dist - reach * reach) / (2.0 * r * dist) } else { f64::NEG_INFINITY };
        if kappa <= -1.0 {
            continue;
        }
        if kappa > 1.0 {
            return Vec::new();
        }
        let (phi, half) = (d.y.atan2(d.x), kappa.acos());
        // copies of the arc [phi - half, phi + half] that can meet the window
        let mut allowed = Vec::new();
        let k0 = ((window.0 - phi - half) / TAU).floor() as i64;
        for k in k0..=k0 + 2 {
            let c = phi + k as f64 * TAU;
            allowed.push((c - half, c + half));
        }
        let mut next = Vec::new();
        for &(lo, hi) in &set {
            for &(a, b) in &allowed {
                let (l, h) = (lo.max(a), hi.min(b));
                if l <= h {
                    next.push((l, h));
                }
            }
        }
        next.sort_by(|x, y| x.0.total_cmp(&y.0));
        set = next;
        if set.is_empty() {
            return set;
        }
    }
    set
}

/// Sparse rows `(entries (column, value), right-hand side)`.
pub(crate) type Rows = [(Vec<(usize, f64)>, f64)];

/// Writes `rows` as the constraint matrix `a` (`ncols` columns) and `b`.
pub(crate) fn write_rows(rows: &Rows, ncols: usize, a: &mut CscMatrix, b: &mut Vec<f64>) {
    let mut t = TripletMatrix::new(rows.len(), ncols);
    for (r, (entries, _)) in rows.iter().enumerate() {
        for &(c, v) in entries {
            t.push(r, c, v);
        }
    }
    t.compress_into(a);
    b.clear();
    b.extend(rows.iter().map(|(_, v)| *v));
}

/// Appends `rows` below the rows of `a` and `b`, widening `a` to `ncols`
/// columns (the new columns are zero in the old rows).
pub(crate) fn append_rows(a: &mut CscMatrix, b: &mut Vec<f64>, rows: &Rows, ncols: usize) {
    let old = a.nrows;
    let mut t = TripletMatrix::new(old + rows.len(), ncols);
    for c in 0..a.ncols {
        for k in a.colptr[c]..a.colptr[c + 1] {
            t.push(a.rowval[k], c, a.nzval[k]);
        }
    }
    for (r, (entries, _)) in rows.iter().enumerate() {
        for &(c, v) in entries {
            t.push(old + r, c, v);
        }
    }
    t.compress_into(a);
    b.extend(rows.iter().map(|(_, v)| *v));
}

/// Rewrites the QP `1/2 u'Pu + q'u` in `pr` as its epigraph (minimise `s`
/// over `(u, s)`) for the SOCP and SDP writings, keeping the linear rows:
/// with `P = L L'` and `y = (L'u + L^-1 q) / sqrt 2`, the cost is
/// `||y||^2 - ||L^-1 q||^2 / 2`, and `||y||^2 <= s` is the second-order cone
/// `||(2y, s - 1)|| <= s + 1`, or the LMI `[I y; y' s] >= 0`. Returns false
/// when `P` is not positive definite (it always is: `rho > 0`).
fn epigraph(pr: &mut ConicProblem, kind: Subproblem) -> bool {
    if kind == Subproblem::Qp {
        return true;
    }
    let n = pr.q.len();
    let mut p = nalgebra::DMatrix::<f64>::zeros(n, n);
    for c in 0..n {
        for k in pr.p.colptr[c]..pr.p.colptr[c + 1] {
            let r = pr.p.rowval[k];
            p[(r, c)] = pr.p.nzval[k];
            p[(c, r)] = pr.p.nzval[k];
        }
    }
    let Some(chol) = p.cholesky() else { return false };
    let l = chol.l();
    let Some(linv_q) = l.solve_lower_triangular(&nalgebra::DVector::from_column_slice(&pr.q)) else {
        return false;
    };
    // the new variable s is column n; old rows keep a zero there
    let lt = l.transpose();
    let mut extra: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    match kind {
        Subproblem::Socp => {
            let r2 = std::f64::consts::SQRT_2;
            extra.push((vec![(n, -1.0)], 1.0));
            for i in 0..n {
                extra.push(((0..n).map(|j| (j, -r2 * lt[(i, j)])).collect(), r2 * linv_q[i]));
            }
            extra.push((vec![(n, -1.0)], -1.0));
        }
        Subproblem::Sdp => {
            // svec of [I y; y' s] by columns of the upper triangle; the
            // off-diagonal y entries are scaled by sqrt 2: sqrt 2 y_i =
            // (L'u + L^-1 q)_i
            for c in 0..n {
                for r in 0..=c {
                    extra.push((Vec::new(), if r == c { 1.0 } else { 0.0 }));
                }
            }
            for i in 0..n {
                extra.push(((0..n).map(|j| (j, -lt[(i, j)])).collect(), linv_q[i]));
            }
            extra.push((vec![(n, -1.0)], 0.0));
        }
        Subproblem::Qp => {}
    }
    append_rows(&mut pr.a, &mut pr.b, &extra, n + 1);
    pr.cones.push(match kind {
        Subproblem::Socp => Cone::Soc(n + 2),
        _ => Cone::PsdTriangle(n + 1),
    });
    pr.p.set_zeros(n + 1, n + 1);
    pr.q.clear();
    pr.q.resize(n, 0.0);
    pr.q.push(1.0);
    true
}

/// The interval of `set` holding `target`, else the nearest one.
fn pick_interval(set: &[(f64, f64)], target: f64) -> Option<(f64, f64)> {
    set.iter().copied().min_by(|a, b| dist_to(*a, target).total_cmp(&dist_to(*b, target)))
}

fn dist_to((lo, hi): (f64, f64), x: f64) -> f64 {
    if x < lo {
        lo - x
    } else if x > hi {
        x - hi
    } else {
        0.0
    }
}

/// The heading in `window` with the least total range violation over
/// `worst` (a fine scan, then a local refinement).
fn least_violation(x1: Vec2, r: f64, worst: &[Vec2], reach: f64, window: (f64, f64)) -> f64 {
    let reach = if reach.is_finite() { reach } else { 0.0 };
    let violation = |th: f64| -> f64 {
        let x2 = x1 + Vec2::new(th.cos(), th.sin()) * r;
        worst.iter().map(|w| ((x2 - w).norm() - reach).max(0.0)).sum()
    };
    let samples = 200;
    let step = (window.1 - window.0) / samples as f64;
    let mut best = (window.0, violation(window.0));
    for i in 1..=samples {
        let th = window.0 + i as f64 * step;
        let v = violation(th);
        if v < best.1 {
            best = (th, v);
        }
    }
    let (mut lo, mut hi) = ((best.0 - step).max(window.0), (best.0 + step).min(window.1));
    for _ in 0..60 {
        let (a, b) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if violation(a) <= violation(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    0.5 * (lo + hi)
}

/// The fixed-wing tracker: SCP (trust region or line search) on a conic
/// back-end, or the non-convex reference.
pub struct FixedWingTracker {
    settings: ScpSettings,
    backend: Box<dyn ConicBackend>,
    tp: Tp,
    program: ConicProblem,
    iterates: Vec<ScpIterate>,
}

impl FixedWingTracker {
    /// A tracker with `settings`; the convex subproblems go to `backend`
    /// (any back-end taking non-negative cones).
    pub fn new(settings: ScpSettings, backend: Box<dyn ConicBackend>) -> Self {
        Self { settings, backend, tp: Tp::default(), program: ConicProblem::default(), iterates: Vec::new() }
    }

    /// The SCP iterates of the last solve (empty for the non-convex
    /// reference).
    pub fn iterates(&self) -> &[ScpIterate] {
        &self.iterates
    }

    /// The settings.
    pub fn settings(&self) -> &ScpSettings {
        &self.settings
    }

    /// Builds the convex subproblem around `theta0` with `u_k` in `u0`.
    fn build(&mut self, theta0: &[f64], u0: (f64, f64), trust: bool) {
        let tp = &self.tp;
        let n = tp.n;
        let (a, g) = tp.affine(theta0);
        let pr = &mut self.program;
        // P = 2 sum_t w_t m G_t'G_t + 2 rho I (upper triangle), q = 2 sum_t w_t m G_t'(a_t - mean)
        pr.p.begin_columns(n, n);
        for c in 0..n {
            for r in 0..=c {
                let mut v: f64 = (0..n).map(|t| tp.w[t] * g[t][r].dot(&g[t][c])).sum();
                if r == c {
                    v += tp.rho;
                }
                pr.p.push_entry(r, 2.0 * v);
            }
            pr.p.end_column();
        }
        pr.q.clear();
        pr.q.extend((0..n).map(|s| (0..n).map(|t| 2.0 * tp.w[t] * g[t][s].dot(&(a[t] - tp.means[t]))).sum::<f64>()));
        // rows: u_s <= hi_s, -u_s <= -lo_s, then the trust region on
        // theta_{k+t}, t = 2..N-1 (t = 1 is folded into the bounds of u_k)
        let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        for s in 0..n {
            let (lo, hi) = if s == 0 { u0 } else { (-tp.u_max, tp.u_max) };
            rows.push((vec![(s, 1.0)], hi));
            rows.push((vec![(s, -1.0)], -lo));
        }
        if trust {
            for t in 2..n {
                let entries: Vec<(usize, f64)> = (0..t).map(|s| (s, tp.dt)).collect();
                let neg: Vec<(usize, f64)> = entries.iter().map(|&(s, v)| (s, -v)).collect();
                let base = theta0[t - 1] - tp.theta_k;
                rows.push((entries, self.settings.tau + base));
                rows.push((neg, self.settings.tau - base));
            }
        }
        let m = rows.len();
        write_rows(&rows, n, &mut pr.a, &mut pr.b);
        pr.cones.clear();
        pr.cones.push(Cone::Nonneg(m));
    }

    /// The line-search step (7.23) from `theta0` towards `theta_star`.
    fn line_search(&self, theta0: &[f64], theta_star: &[f64], u_star: &[f64]) -> f64 {
        let tp = &self.tp;
        let (a, g) = tp.affine(theta0);
        let lin = |u: &[f64]| -> Vec<Vec2> {
            (0..tp.n).map(|t| a[t] + (0..tp.n).fold(Vec2::zeros(), |acc, s| acc + g[t][s] * u[s])).collect()
        };
        // multipliers of the linearised dynamics rows at the optimum
        let xs = lin(u_star);
        let n = tp.n;
        let mut lambda = vec![Vec2::zeros(); n];
        // row t (1..N-1) links x_{k+t} and x_{k+t+1}; lambda[t] for row t
        if n >= 2 {
            lambda[n - 1] = -(xs[n - 1] - tp.means[n - 1]) * (2.0 * tp.w[n - 1]);
            for t in (1..n - 1).rev() {
                lambda[t] = lambda[t + 1] - (xs[t] - tp.means[t]) * (2.0 * tp.w[t]);
            }
        }
        let merit = |alpha: f64| -> f64 {
            let th: Vec<f64> = theta0.iter().zip(theta_star).map(|(a, b)| (1.0 - alpha) * a + alpha * b).collect();
            let mut u = vec![0.0; n];
            let mut prev = tp.theta_k;
            for t in 0..n - 1 {
                u[t] = (th[t] - prev) / tp.dt;
                prev = th[t];
            }
            u[n - 1] = u_star[n - 1];
            let x = lin(&u);
            let mut penalty = 0.0;
            for t in 1..n {
                let h = x[t] - x[t - 1] - Vec2::new(th[t - 1].cos(), th[t - 1].sin()) * tp.r;
                penalty += lambda[t].x.abs() * h.x.abs() + lambda[t].y.abs() * h.y.abs();
            }
            tp.cost(&x, &u) + penalty
        };
        struct Merit<'a>(&'a dyn Fn(f64) -> f64);
        impl CostFunction for Merit<'_> {
            type Param = f64;
            type Output = f64;
            fn cost(&self, a: &f64) -> Result<f64, ArgminError> {
                Ok((self.0)(*a))
            }
        }
        let s = self.settings.s_max;
        let found = Executor::new(Merit(&merit), BrentOpt::new(0.0, s))
            .configure(|st| st.max_iters(60))
            .run()
            .ok()
            .and_then(|r| r.state().get_best_param().copied());
        // Brent may stop inside the interval; compare with its ends
        let mut best = (0.0, merit(0.0));
        for a in [found.unwrap_or(s), s] {
            let v = merit(a);
            if v < best.1 {
                best = (a, v);
            }
        }
        best.0
    }

    /// Algorithm 3 with `u_k` in `u0_hard` (the coverage interval) and the
    /// trust region where it applies.
    fn scp(
        &mut self,
        u0_hard: (f64, f64),
        iterations: &mut u32,
        status: &mut SolveStatus,
    ) -> Result<Option<Vec<f64>>, TrackError> {
        let n = self.tp.n;
        let mut theta0 = vec![self.tp.theta_k; n - 1];
        let trust = self.settings.method == ScpMethod::ScpTrustRegion;
        let mut result: Option<(Vec<f64>, f64)> = None;
        self.iterates.clear();
        for _ in 0..self.settings.i_max {
            // the trust region on theta_{k+1} as a bound on u_k, unless it
            // misses the coverage interval
            let mut u0 = u0_hard;
            let mut trust_relaxed = false;
            if trust {
                let lo = (theta0[0] - self.settings.tau - self.tp.theta_k) / self.tp.dt;
                let hi = (theta0[0] + self.settings.tau - self.tp.theta_k) / self.tp.dt;
                if lo.max(u0.0) <= hi.min(u0.1) {
                    u0 = (lo.max(u0.0), hi.min(u0.1));
                } else {
                    trust_relaxed = true;
                }
            }
            self.build(&theta0, u0, trust);
            if !epigraph(&mut self.program, self.settings.subproblem) {
                break;
            }
            let sol = self.backend.solve(&self.program)?;
            *iterations += sol.iterations;
            *status = sol.status;
            if !sol.status.is_solved() || sol.x.iter().any(|v| !v.is_finite()) {
                break;
            }
            let u: Vec<f64> = sol.x[..n].to_vec();
            let theta_star = self.tp.headings(&u);
            let alpha = match self.settings.method {
                ScpMethod::ScpLineSearch => self.line_search(&theta0, &theta_star, &u),
                _ => self.settings.alpha,
            };
            let next: Vec<f64> = theta0.iter().zip(&theta_star).map(|(a, b)| (1.0 - alpha) * a + alpha * b).collect();
            let gap = next.iter().zip(&theta_star).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
            self.iterates.push(ScpIterate {
                theta0: theta0.clone(),
                theta_star,
                inputs: u.clone(),
                alpha,
                trust_relaxed,
            });
            // the plan is the iterate whose exact rollout costs least: each
            // iterate is feasible (coverage is exact), only the cost of
            // later positions carries linearisation error
            let true_cost = self.tp.cost(&self.tp.exact(&u), &u);
            if result.as_ref().is_none_or(|(_, c)| true_cost < *c) {
                result = Some((u, true_cost));
            }
            theta0 = next;
            if gap < self.settings.epsilon {
                break;
            }
        }
        Ok(result.map(|(u, _)| u))
    }

    /// The non-convex problem with `u_k` in `u0`, solved directly: argmin's
    /// Nelder-Mead simplex method from several starts on the bound-free
    /// parametrisation `u_s = mid_s + half_s sin(v_s)` (every `v` maps into
    /// the box, so the method needs no constraint handling and no
    /// gradient), the best end point kept. Derivative-free and bounded in
    /// iterations: the cost of the exact rollout is smooth but the
    /// parametrisation makes it periodic, where a quasi-Newton line search
    /// can stall.
    fn nonlinear(&self, u0: (f64, f64)) -> Option<(Vec<f64>, u32)> {
        let tp = &self.tp;
        let n = tp.n;
        let bounds: Vec<(f64, f64)> = (0..n).map(|s| if s == 0 { u0 } else { (-tp.u_max, tp.u_max) }).collect();
        #[derive(Clone, Copy)]
        struct Reparam<'a> {
            tp: &'a Tp,
            bounds: &'a [(f64, f64)],
        }
        impl Reparam<'_> {
            fn inputs(&self, v: &[f64]) -> Vec<f64> {
                v.iter().zip(self.bounds).map(|(v, (lo, hi))| 0.5 * (lo + hi) + 0.5 * (hi - lo) * v.sin()).collect()
            }
            fn value(&self, v: &[f64]) -> f64 {
                let u = self.inputs(v);
                self.tp.cost(&self.tp.exact(&u), &u)
            }
        }
        impl CostFunction for Reparam<'_> {
            type Param = Vec<f64>;
            type Output = f64;
            fn cost(&self, v: &Vec<f64>) -> Result<f64, ArgminError> {
                Ok(self.value(v))
            }
        }
        let problem = Reparam { tp, bounds: &bounds };
        let mut best: Option<(Vec<f64>, f64)> = None;
        let mut iterations = 0;
        for k in 0..self.settings.starts {
            // starts spread over the box: the centre, then alternating
            // patterns of +-(k / starts) of the half-width
            let f = k as f64 / self.settings.starts as f64;
            let v0: Vec<f64> = (0..n)
                .map(|s| {
                    let sign = if (s + k) % 2 == 0 { 1.0 } else { -1.0 };
                    (sign * f * 2.0 - if k % 3 == 2 { f } else { 0.0 }).clamp(-0.99, 0.99).asin()
                })
                .collect();
            // the initial simplex: the start and one step of 0.3 rad (in
            // the reparametrised coordinates) along each axis
            let mut simplex = vec![v0.clone()];
            for i in 0..n {
                let mut v = v0.clone();
                v[i] += 0.3;
                simplex.push(v);
            }
            let Ok(solver) = NelderMead::new(simplex).with_sd_tolerance(1e-13) else { continue };
            let Ok(run) = Executor::new(problem, solver).configure(|st| st.max_iters(400)).run() else {
                continue;
            };
            iterations += run.state().get_iter() as u32;
            if let Some(v) = run.state().get_best_param() {
                let c = problem.value(v);
                if c.is_finite() && best.as_ref().is_none_or(|(_, b)| c < *b) {
                    best = Some((problem.inputs(v), c));
                }
            }
        }
        best.map(|(u, _)| (u, iterations))
    }
}

impl FixedWingTracker {
    /// One majorisation step of the centralised solver: the turn rates
    /// minimising `sum_t w_t ||x_t - means_t||^2 + rho ||u||^2` for the
    /// model linearised at `theta0` (headings `theta_{k+1..k+N-1}`), within
    /// the turn-rate bound and the trust region `tau`, and, when
    /// `problem.escort` holds targets, keeping their worst cases (7.8) in
    /// range at `x_{k+2}` (exactly, as in the local TP). Returns the
    /// candidate and its cost on the exact rollout; `None` when the
    /// subproblem was not solved or no heading covers.
    pub(crate) fn majorised_step(
        &mut self,
        problem: &LocalProblem,
        w: &[f64],
        means: &[Vec2],
        theta0: &[f64],
    ) -> Result<Option<(Vec<f64>, f64)>, TrackError> {
        let (AgentModel::FixedWing(p), AgentState::FixedWing { state, altitude }) = (&problem.model, &problem.state)
        else {
            return Ok(None);
        };
        self.tp.prepare(problem, p, state, *altitude);
        self.tp.w = w.to_vec();
        self.tp.means = means.to_vec();
        let u_max = self.tp.u_max;
        let mut u0 = (-u_max, u_max);
        if !problem.escort.is_empty() {
            let (theta_k, dt) = (self.tp.theta_k, self.tp.dt);
            let Some((lo, hi)) = pick_interval(&self.tp.intervals, theta0[0]) else { return Ok(None) };
            u0 = (((lo - theta_k) / dt).max(-u_max), ((hi - theta_k) / dt).min(u_max));
        }
        let lo = (theta0[0] - self.settings.tau - self.tp.theta_k) / self.tp.dt;
        let hi = (theta0[0] + self.settings.tau - self.tp.theta_k) / self.tp.dt;
        if lo.max(u0.0) <= hi.min(u0.1) {
            u0 = (lo.max(u0.0), hi.min(u0.1));
        }
        self.build(theta0, u0, true);
        if !epigraph(&mut self.program, self.settings.subproblem) {
            return Ok(None);
        }
        let sol = self.backend.solve(&self.program)?;
        if !sol.status.is_solved() || sol.x.iter().any(|v| !v.is_finite()) {
            return Ok(None);
        }
        let u: Vec<f64> = sol.x[..self.tp.n].iter().map(|v| v.clamp(-u_max, u_max)).collect();
        let cost = self.majorised_cost(&u);
        Ok(Some((u, cost)))
    }

    /// Whether turn rates `u` keep the coverage of the last
    /// [`Self::majorised_step`] (always, when it had none).
    pub(crate) fn majorised_covers(&self, u: &[f64]) -> bool {
        let th = self.tp.theta_k + self.tp.dt * u.first().copied().unwrap_or(0.0);
        self.tp.worst.is_empty() || self.tp.intervals.iter().any(|&(lo, hi)| th >= lo - 1e-12 && th <= hi + 1e-12)
    }

    /// The cost the last [`Self::majorised_step`] minimised, of turn rates
    /// `u` on the exact rollout.
    pub(crate) fn majorised_cost(&self, u: &[f64]) -> f64 {
        self.tp.cost(&self.tp.exact(u), u)
    }

    /// Headings `theta_{k+1..k+N-1}` of turn rates `u` from `problem`'s
    /// state.
    pub(crate) fn headings_of(problem: &LocalProblem, u: &[f64]) -> Vec<f64> {
        let AgentState::FixedWing { state, .. } = problem.state else { return Vec::new() };
        let mut th = state.heading;
        (0..problem.params.horizon - 1)
            .map(|t| {
                th += problem.params.dt * u.get(t).copied().unwrap_or(0.0);
                th
            })
            .collect()
    }
}

impl TrackingSolver for FixedWingTracker {
    fn name(&self) -> &'static str {
        self.settings.method.as_str()
    }

    fn solve(&mut self, problem: &LocalProblem) -> Result<Plan, TrackError> {
        let start = Instant::now();
        problem.validate()?;
        let (params, state, altitude) = match (&problem.model, &problem.state) {
            (AgentModel::FixedWing(p), AgentState::FixedWing { state, altitude }) => (*p, *state, *altitude),
            (model, _) => {
                return Err(TrackError::UnsupportedModel {
                    formulation: self.settings.method.as_str(),
                    model: model.name(),
                    supported: "socp, sdp, qp",
                });
            }
        };
        self.tp.prepare(problem, &params, &state, altitude);
        let tp = &self.tp;
        let u_window = (-tp.u_max, tp.u_max);
        let to_u = |th: f64| (th - tp.theta_k) / tp.dt;
        // the coverage interval nearest the straight-on heading
        let hard =
            pick_interval(&tp.intervals, tp.theta_k).map(|(lo, hi)| (to_u(lo).max(-tp.u_max), to_u(hi).min(tp.u_max)));
        let mut status = PlanStatus::Solved;
        let mut solver_status = SolveStatus::Solved;
        let mut iterations = 0;
        let u0 = match hard {
            Some(b) => b,
            None => {
                status = PlanStatus::Softened;
                let window = (tp.theta_k - tp.u_max * tp.dt, tp.theta_k + tp.u_max * tp.dt);
                let th = least_violation(tp.x1, tp.r, &tp.worst, tp.reach, window);
                let u = to_u(th).clamp(u_window.0, u_window.1);
                (u, u)
            }
        };
        let planned = match self.settings.method {
            ScpMethod::Nonlinear => {
                self.iterates.clear();
                self.nonlinear(u0).map(|(u, it)| {
                    iterations += it;
                    u
                })
            }
            _ => self.scp(u0, &mut iterations, &mut solver_status)?,
        };
        let model = FixedWingModel { params, dt: problem.params.dt };
        let us: Vec<f64> = match planned {
            Some(u) => u.iter().map(|&v| model.clamp_input(v)).collect(),
            None => {
                status = PlanStatus::Failed;
                vec![0.0; self.tp.n]
            }
        };
        let states = model.rollout(&state, &us);
        let positions: Vec<Vec3> = states.iter().map(|s| Vec3::new(s.position.x, s.position.y, altitude)).collect();
        let input_sq_sum: f64 = us.iter().map(|u| u * u).sum();
        let (objective, coverage_ok) = problem.score_rollout(&positions, input_sq_sum, &self.tp.worst);
        Ok(Plan {
            status,
            solver_status,
            inputs: us,
            input_dim: 1,
            positions,
            objective,
            coverage_ok,
            solve_time_s: start.elapsed().as_secs_f64(),
            iterations,
            coverage_constraints: self.tp.worst.len(),
            solved_by: match self.settings.method {
                ScpMethod::Nonlinear => "argmin-nelder-mead",
                _ => self.backend.name(),
            },
            failure: None,
        })
    }
}

/// Wraps a heading into `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w == -PI { PI } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coverage_intervals_match_a_scan() {
        let x1 = Vec2::new(10.0, 5.0);
        let worst = [Vec2::new(40.0, 8.0), Vec2::new(12.0, 40.0), Vec2::new(-15.0, 20.0)];
        let (r, reach) = (2.0, 37.0);
        let window = (0.3, 2.9);
        let set = coverage_intervals(x1, r, &worst, reach, window);
        for i in 0..=2000 {
            let th = window.0 + (window.1 - window.0) * i as f64 / 2000.0;
            let x2 = x1 + Vec2::new(th.cos(), th.sin()) * r;
            let ok = worst.iter().all(|w| (x2 - w).norm() <= reach);
            let inside = set.iter().any(|&(lo, hi)| th >= lo - 1e-9 && th <= hi + 1e-9);
            let near_edge = set.iter().any(|&(lo, hi)| (th - lo).abs() < 2e-3 || (th - hi).abs() < 2e-3);
            assert!(ok == inside || near_edge, "theta {th}: covered {ok}, in set {inside} ({set:?})");
        }
        assert_eq!(wrap_angle(3.0 * PI), PI);
    }
}
