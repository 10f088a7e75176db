//! Problem 6 (the quadrotor TP) as a second-order cone program.
//!
//! # The program
//!
//! The equality constraints (7.4)-(7.5) express the states as affine
//! functions of the inputs `U = (u_k, ..., u_{k+N-1})`, so they are
//! eliminated: with `a_t = p_k + t dt v_k`,
//!
//! ```text
//! p_{k+t} = a_t + dt^2 sum_{r=0}^{t-2} (t-1-r) u_{k+r}        t = 1..N
//! v_{k+t} = v_k + dt  sum_{r=0}^{t-1} u_{k+r}
//! ```
//!
//! (note `p_{k+1}` is fixed and `p_{k+2} = a_2 + dt^2 u_k`). With `m`
//! targets of mean `t-bar` and scatter `S = sum_q ||t_q - t-bar||^2`, the
//! criterion (7.2) is
//!
//! ```text
//! J-bar(U) = sum_t w_t ( m ||p_{k+t} - t-bar||^2 + S ) + rho ||U||^2,
//! w_t = 1 (t < N),  w_N = 1 + phi,
//! ```
//!
//! a convex quadratic in `U` that goes straight into `P` and `q` (the epigraph
//! LMIs of 7.1.5 are the Schur-complement form of the same quadratic). The
//! inequality constraints (7.6)-(7.7) are rows of the non-negative cone, and
//! each coverage LMI (2.20) `[I3, d; d', R^2] >= 0` with
//! `d = p_{k+2} - t*_q` is, by the Schur complement, `||d|| <= R`: a
//! second-order cone `(R, d) in K_soc(4)`.
//!
//! ```text
//! minimise   1/2 U' P U + q' U
//! subject to |u_{k+t}|_inf <= f_max                   (6N rows)
//!            |v_{k+t}|_inf <= v_max,  t = 1..N        (6N rows)
//!            h_{k+t} >= h_min,        t = 2..N        (N-1 rows; h_{k+1} is fixed)
//!            ||p_{k+2} - (t*_q, 0)|| <= R             (one SOC(4) per kept q)
//! ```
//!
//! # Softened re-solve
//!
//! When the hard program is infeasible (or the back-end fails), every
//! coverage cone gets its own slack `sigma_q >= 0` (`||d_q|| <= R + sigma_q`)
//! and every velocity and altitude row the shared slack `sigma_x >= 0`, with
//! the linear penalty `M (sum sigma_q + sigma_x)`. Input bounds stay hard
//! (the vehicle cannot exceed them); `U = 0` is then always feasible.
//!
//! # References
//! Thesis, Problem 6 (7.10), (7.3)-(7.8), (2.20).

use crate::formulation::TrackingSolver;
use crate::plan::{Plan, PlanStatus};
use crate::problem::{LocalProblem, TrackError};
use crate::pruning::{convex_hull_indices, never_binds};
use std::time::Instant;
use swarmtrack_core::cost::local_objective;
use swarmtrack_core::coverage::extend_worst_case_targets;
use swarmtrack_core::{AgentModel, AgentState, QuadrotorModel, Vec2, Vec3, worst_case_targets};
use swarmtrack_solvers::{Cone, ConicBackend, ConicProblem, SolveStatus};

/// The quadrotor TP as an SOCP, with its per-agent workspace.
pub struct QuadrotorSocp {
    backend: Box<dyn ConicBackend>,
    prune: bool,
    soft_penalty: f64,
    worst: Vec<Vec2>,
    order: Vec<usize>,
    hull: Vec<usize>,
    kept: Vec<Vec2>,
    hessian: Vec<f64>,
    linear: Vec<Vec3>,
    problem: ConicProblem,
}

/// Everything the program needs, computed once per time step.
struct Data {
    n: usize,
    dt: f64,
    p0: Vec3,
    v0: Vec3,
    h_min: f64,
    v_max: f64,
    f_max: f64,
    range: f64,
}

impl Data {
    /// `a_t = p_k + t dt v_k`.
    fn free(&self, t: usize) -> Vec3 {
        self.p0 + self.v0 * (t as f64 * self.dt)
    }

    /// Coefficient of `u_{k+r}` in `p_{k+t}`.
    fn g(&self, t: usize, r: usize) -> f64 {
        if r + 2 <= t { self.dt * self.dt * (t - 1 - r) as f64 } else { 0.0 }
    }
}

impl QuadrotorSocp {
    /// A formulation solving on `backend`; `prune` turns exact pruning on,
    /// `soft_penalty` is `M` of the softened re-solve.
    pub fn new(backend: Box<dyn ConicBackend>, prune: bool, soft_penalty: f64) -> Self {
        Self {
            backend,
            prune,
            soft_penalty,
            worst: Vec::new(),
            order: Vec::new(),
            hull: Vec::new(),
            kept: Vec::new(),
            hessian: Vec::new(),
            linear: Vec::new(),
            problem: ConicProblem::default(),
        }
    }

    /// Number of coverage cones of the last program built.
    pub fn kept_constraints(&self) -> usize {
        self.kept.len()
    }

    /// The last program built (for inspection and tests).
    pub fn last_program(&self) -> &ConicProblem {
        &self.problem
    }

    fn select_constraints(&mut self, d: &Data) {
        self.kept.clear();
        if !self.prune {
            self.kept.extend_from_slice(&self.worst);
            return;
        }
        convex_hull_indices(&self.worst, &mut self.order, &mut self.hull);
        // box of reachable p_{k+2} = a_2 + dt^2 u_k under the input bounds
        // and the velocity bounds at k+1
        let a2 = d.free(2);
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        let mut empty = false;
        for ax in 0..3 {
            let ulo = (-d.f_max).max((-d.v_max - d.v0[ax]) / d.dt);
            let uhi = d.f_max.min((d.v_max - d.v0[ax]) / d.dt);
            empty |= ulo > uhi;
            lo[ax] = a2[ax] + d.dt * d.dt * ulo;
            hi[ax] = a2[ax] + d.dt * d.dt * uhi;
        }
        lo[2] = lo[2].max(d.h_min);
        empty |= lo[2] > hi[2];
        for &i in &self.hull {
            let w = self.worst[i];
            if empty || !never_binds(&w, &lo, &hi, d.range) {
                self.kept.push(w);
            }
        }
    }

    fn build(&mut self, d: &Data, soft: bool) {
        let n = d.n;
        let k = self.kept.len();
        let nu = 3 * n;
        let nvar = nu + if soft { k + 1 } else { 0 };
        let (ni, nv, nh, ns, nc) = (6 * n, 6 * n, n - 1, if soft { k + 1 } else { 0 }, 4 * k);
        let base_v = ni;
        let base_h = base_v + nv;
        let base_s = base_h + nh;
        let base_c = base_s + ns;
        let rows = base_c + nc;
        let dt2 = d.dt * d.dt;
        let pr = &mut self.problem;

        // P (upper triangle, block kron(Ps, I3))
        pr.p.nrows = nvar;
        pr.p.ncols = nvar;
        pr.p.colptr.clear();
        pr.p.rowval.clear();
        pr.p.nzval.clear();
        pr.p.colptr.push(0);
        for s in 0..n {
            for ax in 0..3 {
                for r in 0..=s {
                    pr.p.rowval.push(3 * r + ax);
                    pr.p.nzval.push(self.hessian[r * n + s]);
                }
                pr.p.colptr.push(pr.p.rowval.len());
            }
        }
        for _ in nu..nvar {
            pr.p.colptr.push(pr.p.rowval.len());
        }

        // q
        pr.q.clear();
        for r in 0..n {
            pr.q.extend_from_slice(self.linear[r].as_slice());
        }
        pr.q.resize(nvar, self.soft_penalty);

        // b
        pr.b.clear();
        pr.b.resize(rows, 0.0);
        pr.b[..ni].fill(d.f_max);
        for t in 1..=n {
            for ax in 0..3 {
                let row = base_v + 2 * (3 * (t - 1) + ax);
                pr.b[row] = d.v_max - d.v0[ax];
                pr.b[row + 1] = d.v_max + d.v0[ax];
            }
        }
        for t in 2..=n {
            pr.b[base_h + t - 2] = d.free(t).z - d.h_min;
        }
        let a2 = d.free(2);
        for (c, w) in self.kept.iter().enumerate() {
            let row = base_c + 4 * c;
            pr.b[row] = d.range;
            pr.b[row + 1] = a2.x - w.x;
            pr.b[row + 2] = a2.y - w.y;
            pr.b[row + 3] = a2.z;
        }

        // A, column by column, rows increasing
        let a = &mut pr.a;
        a.nrows = rows;
        a.ncols = nvar;
        a.colptr.clear();
        a.rowval.clear();
        a.nzval.clear();
        a.colptr.push(0);
        for r in 0..n {
            for ax in 0..3 {
                let j = 3 * r + ax;
                a.rowval.extend_from_slice(&[2 * j, 2 * j + 1]);
                a.nzval.extend_from_slice(&[1.0, -1.0]);
                for t in (r + 1)..=n {
                    let row = base_v + 2 * (3 * (t - 1) + ax);
                    a.rowval.extend_from_slice(&[row, row + 1]);
                    a.nzval.extend_from_slice(&[d.dt, -d.dt]);
                }
                if ax == 2 {
                    for t in (r + 2)..=n {
                        a.rowval.push(base_h + t - 2);
                        a.nzval.push(-d.g(t, r));
                    }
                }
                if r == 0 {
                    for c in 0..k {
                        a.rowval.push(base_c + 4 * c + 1 + ax);
                        a.nzval.push(-dt2);
                    }
                }
                a.colptr.push(a.rowval.len());
            }
        }
        if soft {
            for c in 0..k {
                a.rowval.extend_from_slice(&[base_s + c, base_c + 4 * c]);
                a.nzval.extend_from_slice(&[-1.0, -1.0]);
                a.colptr.push(a.rowval.len());
            }
            for row in base_v..base_s {
                a.rowval.push(row);
                a.nzval.push(-1.0);
            }
            a.rowval.push(base_s + k);
            a.nzval.push(-1.0);
            a.colptr.push(a.rowval.len());
        }

        pr.cones.clear();
        pr.cones.push(Cone::Nonneg(ni + nv + nh + ns));
        pr.cones.extend(std::iter::repeat_n(Cone::Soc(4), k));
    }
}

impl TrackingSolver for QuadrotorSocp {
    fn name(&self) -> &'static str {
        "socp"
    }

    fn solve(&mut self, problem: &LocalProblem) -> Result<Plan, TrackError> {
        let start = Instant::now();
        problem.validate()?;
        let (params, state) = match (&problem.model, &problem.state) {
            (AgentModel::Quadrotor(p), AgentState::Quadrotor(s)) => (*p, *s),
        };
        let tp = &problem.params;
        let n = tp.horizon;
        let d = Data {
            n,
            dt: tp.dt,
            p0: state.position,
            v0: state.velocity,
            h_min: params.h_min,
            v_max: params.v_max,
            f_max: params.f_max,
            range: problem.range,
        };

        // the quadratic: targets enter only through m and their mean
        let (m, mean) = if problem.targets.is_empty() {
            match problem.home {
                Some(h) => (1.0, h),
                None => (0.0, Vec2::zeros()),
            }
        } else {
            let sum: Vec2 = problem.targets.iter().sum();
            (problem.targets.len() as f64, sum / problem.targets.len() as f64)
        };
        let mean3 = Vec3::new(mean.x, mean.y, 0.0);
        let weight = |t: usize| if t == n { 1.0 + tp.phi } else { 1.0 };
        self.hessian.clear();
        self.hessian.resize(n * n, 0.0);
        self.linear.clear();
        self.linear.resize(n, Vec3::zeros());
        for r in 0..n {
            for s in r..n {
                let mut v: f64 = (1..=n).map(|t| weight(t) * m * d.g(t, r) * d.g(t, s)).sum();
                if r == s {
                    v += tp.rho;
                }
                self.hessian[r * n + s] = 2.0 * v;
                self.hessian[s * n + r] = 2.0 * v;
            }
            self.linear[r] = (1..=n).map(|t| (d.free(t) - mean3) * (2.0 * weight(t) * m * d.g(t, r))).sum();
        }

        worst_case_targets(&state.position, &problem.targets, problem.w_max, tp.dt, &mut self.worst);
        extend_worst_case_targets(&state.position, &problem.escort, problem.w_max, tp.dt, &mut self.worst);
        self.select_constraints(&d);

        let mut iterations = 0;
        let mut status = PlanStatus::Solved;
        let mut solver_status = SolveStatus::NumericalError;
        let mut inputs: Option<Vec<f64>> = None;
        // h_{k+1} is fixed by the current state; if it is below h_min only
        // the softened program can be solved.
        let fixed_ok = d.free(1).z >= d.h_min - 1e-9 * d.h_min.abs().max(1.0);
        if fixed_ok {
            self.build(&d, false);
            let sol = self.backend.solve(&self.problem)?;
            iterations += sol.iterations;
            solver_status = sol.status;
            if sol.status.is_solved() {
                inputs = Some(sol.x[..3 * n].to_vec());
            }
        }
        if inputs.is_none() {
            status = PlanStatus::Softened;
            self.build(&d, true);
            let sol = self.backend.solve(&self.problem)?;
            iterations += sol.iterations;
            solver_status = sol.status;
            if sol.status.is_solved() {
                inputs = Some(sol.x[..3 * n].to_vec());
            }
        }

        let model = QuadrotorModel { params, dt: tp.dt };
        let mut us: Vec<Vec3> = match &inputs {
            Some(x) => x.chunks(3).map(|c| model.clamp_input(&Vec3::new(c[0], c[1], c[2]))).collect(),
            None => {
                status = PlanStatus::Failed;
                let mut s = state;
                (0..n)
                    .map(|_| {
                        let u = model.braking_input(&s);
                        s = model.step(&s, &u);
                        u
                    })
                    .collect()
            }
        };
        us.truncate(n);
        let positions = model.rollout(&state, &us);
        let input_sq_sum: f64 = us.iter().map(|u| u.norm_squared()).sum();
        let objective = local_objective(&positions, input_sq_sum, &problem.targets, tp.rho, tp.phi);
        let p2 = positions[1];
        let r_tol = problem.range * (1.0 + 1e-6);
        let coverage_ok =
            self.worst.iter().all(|w| ((p2.x - w.x).powi(2) + (p2.y - w.y).powi(2) + p2.z * p2.z).sqrt() <= r_tol);
        Ok(Plan {
            status,
            solver_status,
            inputs: us.iter().flat_map(|u| [u.x, u.y, u.z]).collect(),
            input_dim: 3,
            positions,
            objective,
            coverage_ok,
            solve_time_s: start.elapsed().as_secs_f64(),
            iterations,
            coverage_constraints: self.kept.len(),
        })
    }
}
