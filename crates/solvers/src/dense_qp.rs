//! A dense active-set back-end for small strictly convex quadratic programs
//! (always compiled; pure Rust): the dual method of Goldfarb and Idnani.
//!
//! It takes zero and non-negative cones and needs `P` positive definite; a
//! problem with any other cone, or a singular `P`, is refused before any
//! solve. Starting from the unconstrained minimiser, it adds the most
//! violated constraint, moving along the direction that keeps the active
//! constraints satisfied, and drops an active constraint whenever its
//! multiplier would turn negative; every iterate minimises the objective
//! over the current active set, so the method ends at the exact optimum (up
//! to rounding) after a number of steps close to the number of active
//! constraints. A violated constraint that cannot be added (its normal lies
//! in the span of the active ones and no multiplier can give way) proves
//! the problem infeasible.
//!
//! Tiny programs (the quadrotor tracking problem without coverage cones: 9
//! variables, 38 rows) solve in a few microseconds, far below the setup
//! cost of a sparse interior-point method.
//!
//! # References
//! D. Goldfarb, A. Idnani, "A numerically stable dual method for solving
//! strictly convex quadratic programs", Mathematical Programming 27 (1983).

use crate::backend::{ConicBackend, Solution, SolveStatus, SolverError, SolverSettings};
use crate::problem::{Cone, ConeKind, ConicProblem};
use std::time::Instant;

/// The dense active-set back-end, with buffers kept between solves.
#[derive(Debug, Default)]
pub struct DenseQpBackend {
    settings: SolverSettings,
    /// Cholesky factor `L` of `P` (row-major, lower).
    l: Vec<f64>,
    /// Whether `l` factors the `P` kept in `p_colptr`, `p_rowval` and
    /// `p_bits` (its column pointers, rows and the bits of its values): the
    /// last factorisation succeeded, and a program with the same `P` (every
    /// step of a tracking problem) reuses the factor, which is what
    /// factorising again would give.
    factored: bool,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    p_bits: Vec<u64>,
    /// Constraint normals `n_i` (row-major, one row per constraint) and
    /// right-hand sides, as `n_i . x >= c_i` (inequalities) or `= c_i`.
    normals: Vec<f64>,
    rhs: Vec<f64>,
    is_eq: Vec<bool>,
    /// Active constraints with the sign they entered with.
    active: Vec<(usize, f64)>,
    mult: Vec<f64>,
    /// `L^-1 n_j` of the active constraints, column by column.
    y: Vec<f64>,
    m: Vec<f64>,
    work: Vec<f64>,
    /// Each constraint's normal's length.
    row_norm: Vec<f64>,
    /// Work vectors of the active-set steps (`L^-1 n_p`, the step, the
    /// active multipliers' change).
    yp: Vec<f64>,
    z: Vec<f64>,
    r: Vec<f64>,
    /// Rows settled without entering the active set.
    skipped: Vec<bool>,
}

impl DenseQpBackend {
    /// The cone kinds it takes (with `P` positive definite).
    pub const CONES: &'static [ConeKind] = &[ConeKind::Zero, ConeKind::Nonneg];

    /// A back-end with `settings` (its iteration limit bounds the number of
    /// active-set changes, times the number of constraints).
    pub fn new(settings: SolverSettings) -> Self {
        Self { settings, ..Default::default() }
    }
}

/// How a Cholesky factorisation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Factor {
    Done,
    /// A relative pivot below the tolerance: `P` is not positive definite.
    NotPositiveDefinite,
    /// A pivot overflowed (data of a scale whose squares exceed `f64`).
    Overflow,
}

/// In-place Cholesky `A = L L'` of an `n x n` row-major matrix (lower part
/// used).
fn cholesky(a: &mut [f64], n: usize, tol: f64) -> Factor {
    let scale = (0..n).map(|i| a[i * n + i].abs()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    if !scale.is_finite() {
        return Factor::Overflow;
    }
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !d.is_finite() {
            return Factor::Overflow;
        }
        if d <= tol * scale {
            return Factor::NotPositiveDefinite;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in (j + 1)..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
        for k in (j + 1)..n {
            a[j * n + k] = 0.0;
        }
    }
    Factor::Done
}

/// Solves `L y = b` in place (`L` lower, row-major).
fn forward(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves `L' x = b` in place.
fn backward(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in (i + 1)..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl ConicBackend for DenseQpBackend {
    fn name(&self) -> &'static str {
        "dense_qp"
    }

    fn cones(&self) -> &'static [ConeKind] {
        Self::CONES
    }

    fn takes_semidefinite_p(&self) -> bool {
        false
    }

    fn solve(&mut self, problem: &ConicProblem) -> Result<Solution, SolverError> {
        let mut out = Solution::default();
        self.solve_into(problem, &mut out)?;
        Ok(out)
    }

    /// Solves into `out`'s buffers and its own workspace: no allocation
    /// once both have held a problem of this size.
    fn solve_into(&mut self, problem: &ConicProblem, out: &mut Solution) -> Result<(), SolverError> {
        problem.validate()?;
        self.check_cones(problem)?;
        let start = Instant::now();
        let n = problem.num_vars();
        let rows = problem.num_rows();

        // P (dense, symmetric) and its Cholesky factor, unless `l` holds it
        let p = &problem.p;
        // (validate saw P is n x n; equal column pointers give equal sizes)
        let same_p = self.factored
            && self.p_colptr == p.colptr
            && self.p_rowval == p.rowval
            && self.p_bits.len() == p.nzval.len()
            && self.p_bits.iter().zip(&p.nzval).all(|(b, v)| *b == v.to_bits());
        let factor = if same_p {
            Factor::Done
        } else {
            self.factored = false;
            self.l.clear();
            self.l.resize(n * n, 0.0);
            for j in 0..n {
                for k in p.colptr[j]..p.colptr[j + 1] {
                    let i = p.rowval[k];
                    self.l[i * n + j] += p.nzval[k];
                    if i != j {
                        self.l[j * n + i] += p.nzval[k];
                    }
                }
            }
            let factor = if n > 0 { cholesky(&mut self.l, n, 1e-14) } else { Factor::Done };
            if factor == Factor::Done {
                // kept in the buffers of the last one (no allocation for a
                // P no larger than one seen before)
                self.p_colptr.clone_from(&p.colptr);
                self.p_rowval.clone_from(&p.rowval);
                self.p_bits.clear();
                self.p_bits.extend(p.nzval.iter().map(|v| v.to_bits()));
                self.factored = true;
            }
            factor
        };
        match factor {
            Factor::Done => {}
            Factor::NotPositiveDefinite => {
                return Err(SolverError::InvalidProblem(
                    "the dense_qp back-end needs P positive definite (use clarabel or osqp for a semidefinite P)"
                        .into(),
                ));
            }
            Factor::Overflow => {
                *out = Solution::numerical_failure(problem);
                return Ok(());
            }
        }

        // constraints as n_i . x >= c_i (Nonneg: -A_i x >= -b_i) or = b_i
        // room for programs larger than this one, so that the next steps'
        // (whose rows vary with the targets) allocate nothing
        room(&mut self.normals, rows * n);
        room(&mut self.rhs, rows);
        room(&mut self.is_eq, rows);
        // at most n independent constraints are active at once
        room(&mut self.y, n * n);
        room(&mut self.active, n);
        room(&mut self.mult, n);
        room(&mut out.z, rows);
        room(&mut out.s, rows);
        self.normals.clear();
        self.normals.resize(rows * n, 0.0);
        self.rhs.clear();
        self.is_eq.clear();
        let mut row = 0;
        for c in &problem.cones {
            let eq = matches!(c, Cone::Zero(_));
            for i in row..row + c.dim() {
                self.is_eq.push(eq);
                self.rhs.push(if eq { problem.b[i] } else { -problem.b[i] });
            }
            row += c.dim();
        }
        for j in 0..n {
            for k in problem.a.colptr[j]..problem.a.colptr[j + 1] {
                let i = problem.a.rowval[k];
                let v = problem.a.nzval[k];
                self.normals[i * n + j] = if self.is_eq[i] { v } else { -v };
            }
        }
        let mut row_norm = std::mem::take(&mut self.row_norm);
        room(&mut row_norm, rows);
        row_norm.clear();
        row_norm.extend(
            (0..rows).map(|i| dot(&self.normals[i * n..(i + 1) * n], &self.normals[i * n..(i + 1) * n]).sqrt()),
        );

        // unconstrained minimiser x = -P^-1 q
        let mut x = std::mem::take(&mut out.x);
        x.clear();
        x.extend(problem.q.iter().map(|v| -v));
        forward(&self.l, n, &mut x);
        backward(&self.l, n, &mut x);

        self.active.clear();
        self.mult.clear();
        self.y.clear();
        let max_changes = (self.settings.max_iter as usize).max(1) * (rows + n).max(1);
        let mut changes = 0usize;
        let tol = self.settings.tol_feas.max(1e-14);
        let (mut yp, mut z, mut r) =
            (std::mem::take(&mut self.yp), std::mem::take(&mut self.z), std::mem::take(&mut self.r));
        yp.clear();
        yp.resize(n, 0.0);
        z.clear();
        z.resize(n, 0.0);
        r.clear();
        // rows settled without entering the active set (empty or redundant
        // equalities)
        let mut skipped = std::mem::take(&mut self.skipped);
        room(&mut skipped, rows);
        skipped.clear();
        skipped.resize(rows, false);
        let mut status = SolveStatus::Solved;
        'outer: loop {
            // the next constraint to add: any inactive equality, else the
            // most violated inequality (relative to its norm)
            let residual = |i: usize, x: &[f64], me: &Self| dot(&me.normals[i * n..(i + 1) * n], x) - me.rhs[i];
            let scale = |i: usize, me: &Self| row_norm[i].max(1.0) * (1.0 + me.rhs[i].abs());
            let in_active = |i: usize, me: &Self| me.active.iter().any(|(j, _)| *j == i);
            let mut pick = (0..rows).find(|&i| self.is_eq[i] && !skipped[i] && !in_active(i, self));
            if pick.is_none() {
                let mut best = 0.0;
                for i in 0..rows {
                    if self.is_eq[i] || in_active(i, self) {
                        continue;
                    }
                    let s = residual(i, &x, self);
                    if s < -tol * scale(i, self) {
                        let v = s / row_norm[i].max(1e-300);
                        if pick.is_none() || v < best {
                            best = v;
                            pick = Some(i);
                        }
                    }
                }
            }
            let Some(p_idx) = pick else { break };
            // orient the constraint so that the step increases sign * n_p . x
            let res = residual(p_idx, &x, self);
            let sign = if self.is_eq[p_idx] && res > 0.0 { -1.0 } else { 1.0 };
            let mut s_p = sign * res;
            let mut u_p = 0.0;
            loop {
                changes += 1;
                if changes > max_changes {
                    status = SolveStatus::MaxIterations;
                    break 'outer;
                }
                // y_p = L^-1 (sign n_p);  r = M^-1 Y' y_p;  z = L^-T (y_p - Y r)
                for (k, v) in yp.iter_mut().enumerate() {
                    *v = sign * self.normals[p_idx * n + k];
                }
                forward(&self.l, n, &mut yp);
                let k_act = self.active.len();
                r.clear();
                r.resize(k_act, 0.0);
                if k_act > 0 {
                    room(&mut self.m, k_act * k_act);
                    self.m.clear();
                    self.m.resize(k_act * k_act, 0.0);
                    for a in 0..k_act {
                        for b in 0..=a {
                            let v = dot(&self.y[a * n..(a + 1) * n], &self.y[b * n..(b + 1) * n]);
                            self.m[a * k_act + b] = v;
                            self.m[b * k_act + a] = v;
                        }
                        r[a] = dot(&self.y[a * n..(a + 1) * n], &yp);
                    }
                    if cholesky(&mut self.m, k_act, 1e-13) != Factor::Done {
                        status = SolveStatus::NumericalError;
                        break 'outer;
                    }
                    forward(&self.m, k_act, &mut r);
                    backward(&self.m, k_act, &mut r);
                }
                self.work.clear();
                self.work.extend_from_slice(&yp);
                for a in 0..k_act {
                    for k in 0..n {
                        self.work[k] -= self.y[a * n + k] * r[a];
                    }
                }
                let dependent = dot(&self.work, &self.work).sqrt() <= 1e-11 * dot(&yp, &yp).sqrt().max(1e-300);
                z.copy_from_slice(&self.work);
                backward(&self.l, n, &mut z);
                let zn = sign * dot(&z, &self.normals[p_idx * n..(p_idx + 1) * n]);
                // dual step limit: an active inequality whose multiplier
                // would turn negative
                let mut t1 = f64::INFINITY;
                let mut drop_at = None;
                for a in 0..k_act {
                    if !self.is_eq[self.active[a].0] && r[a] > 1e-14 {
                        let t = self.mult[a] / r[a];
                        if t < t1 {
                            t1 = t;
                            drop_at = Some(a);
                        }
                    }
                }
                let t2 = if dependent || zn <= 0.0 { f64::INFINITY } else { -s_p / zn };
                if dependent && s_p.abs() <= tol * scale(p_idx, self) && self.is_eq[p_idx] {
                    // a redundant equality: already satisfied by the others
                    skipped[p_idx] = true;
                    continue 'outer;
                }
                let t = t1.min(t2);
                if !t.is_finite() {
                    status = SolveStatus::PrimalInfeasible;
                    break 'outer;
                }
                for a in 0..k_act {
                    self.mult[a] -= t * r[a];
                }
                u_p += t;
                if t2.is_finite() {
                    for k in 0..n {
                        x[k] += t * z[k];
                    }
                }
                if t2 <= t1 {
                    self.active.push((p_idx, sign));
                    self.mult.push(u_p);
                    self.y.extend_from_slice(&yp);
                    continue 'outer;
                }
                // drop the blocking constraint, then go on with p
                let a = drop_at.expect("t1 is finite");
                self.active.remove(a);
                self.mult.remove(a);
                self.y.drain(a * n..(a + 1) * n);
                s_p = sign * residual(p_idx, &x, self);
                if !self.is_eq[p_idx] && s_p >= -tol * scale(p_idx, self) {
                    continue 'outer;
                }
            }
        }

        // duals in the cone convention P x + q + A' z = 0, z >= 0
        // stationarity: P x + q = sum_a u_a sign_a n_a; n = -A_i' for
        // inequalities (z = u), n = A_i' for equalities (z = -sign u)
        out.z.clear();
        out.z.resize(rows, 0.0);
        for (a, &(i, sign)) in self.active.iter().enumerate() {
            out.z[i] = if self.is_eq[i] { -sign * self.mult[a] } else { self.mult[a] };
        }
        out.status = status;
        out.iterations = changes as u32;
        out.objective = if status.is_solved() { problem.objective(&x) } else { f64::NAN };
        problem.slack_into(&x, &mut out.s);
        out.x = x;
        // the workspace back for the next solve
        (self.row_norm, self.yp, self.z, self.r, self.skipped) = (row_norm, yp, z, r, skipped);
        out.solve_time_s = start.elapsed().as_secs_f64();
        Ok(())
    }
}

/// Room in `v` for twice `need` elements (at least 32) when it has less
/// than `need`: a work buffer then grows only when a program is more than
/// twice the size of the one that last grew it (and the back-ends of a
/// fleet of 10,000 agents hold no more than that in reserve).
fn room<T>(v: &mut Vec<T>, need: usize) {
    if v.capacity() < need {
        v.reserve_exact((2 * need).max(32) - v.len());
    }
}
