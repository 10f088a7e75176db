//! Plugging in a new solver back-end: implement `ConicBackend` and give it
//! to a `ConicTracker`.
//!
//! The back-end here is a small dense ADMM solver for quadratic programs
//! (zero and non-negative cones), written from the operator-splitting
//! iteration OSQP is built on:
//!
//! ```text
//! minimise 1/2 x'Px + q'x  subject to  l <= Ax <= u
//! (l = u = b for zero-cone rows, l = -inf, u = b for non-negative rows)
//!
//! x~ = (P + sigma I + rho A'A)^-1 (sigma x - q + A'(rho z - y))
//! z+ = clip(alpha A x~ + (1 - alpha) z + y / rho, l, u)
//! y+ = y + rho (alpha A x~ + (1 - alpha) z - z+)
//! x+ = alpha x~ + (1 - alpha) x
//! ```
//!
//! with a step size rho scaled to the problem and then adapted as OSQP
//! does (every 50 iterations rho is moved towards balancing the relative
//! primal and dual residuals, and the dense Cholesky factor is redone when
//! it changes by more than 5 times), and the stopping rule on the primal
//! and dual residuals. Without OSQP's preconditioning it takes one to two
//! thousand iterations where OSQP takes tens; with a fixed rho it did not
//! converge within 20,000 on the binding m = 100 problem. It refuses second-order and PSD cones before
//! solving, as every back-end must. The example runs the quadrotor `qp`
//! formulation through it and through the built-in back-ends on the same
//! problems and prints the objectives side by side.
//!
//! In-tree, a back-end is one file in `crates/solvers/src/` plus one
//! `BackendKind` variant; out of tree, `ConicTracker::new` takes any
//! `Box<dyn ConicBackend>`.
//!
//! `cargo run --release --example custom_backend`

use nalgebra::{DMatrix, DVector};
use std::time::Instant;
use swarmtrack::solvers::{
    BackendKind, Cone, ConeKind, ConicBackend, ConicProblem, CscMatrix, Solution, SolveStatus, SolverError,
    SolverSettings,
};
use swarmtrack::track::{ConicTracker, QuadrotorQp, TrackingSolver, fixtures};

/// Dense ADMM for small QPs.
struct DenseAdmm {
    rho: f64,
    sigma: f64,
    alpha: f64,
    eps_abs: f64,
    eps_rel: f64,
    max_iter: u32,
    /// Iterations between updates of the step size.
    adapt_every: u32,
}

impl Default for DenseAdmm {
    fn default() -> Self {
        Self { rho: 1.0, sigma: 1e-6, alpha: 1.6, eps_abs: 1e-7, eps_rel: 1e-7, max_iter: 20_000, adapt_every: 50 }
    }
}

fn dense(m: &CscMatrix, symmetric_upper: bool) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(m.nrows, m.ncols);
    for c in 0..m.ncols {
        for k in m.colptr[c]..m.colptr[c + 1] {
            let r = m.rowval[k];
            d[(r, c)] += m.nzval[k];
            if symmetric_upper && r != c {
                d[(c, r)] += m.nzval[k];
            }
        }
    }
    d
}

impl ConicBackend for DenseAdmm {
    fn name(&self) -> &'static str {
        "dense-admm"
    }

    fn cones(&self) -> &'static [ConeKind] {
        &[ConeKind::Zero, ConeKind::Nonneg]
    }

    fn solve(&mut self, problem: &ConicProblem) -> Result<Solution, SolverError> {
        problem.validate()?;
        self.check_cones(problem)?;
        let start = Instant::now();
        let (n, m) = (problem.num_vars(), problem.b.len());
        let p = dense(&problem.p, true);
        let a = dense(&problem.a, false);
        let q = DVector::from_column_slice(&problem.q);
        let b = DVector::from_column_slice(&problem.b);
        let mut lower = DVector::from_element(m, f64::NEG_INFINITY);
        let mut row = 0;
        for cone in &problem.cones {
            let d = cone.dim();
            if let Cone::Zero(_) = cone {
                for r in row..row + d {
                    lower[r] = b[r];
                }
            }
            row += d;
        }
        // a step size on the scale of the problem: the curvature of the
        // cost against that of the constraints
        let ata = a.transpose() * &a;
        let (p_scale, a_scale) = (p.diagonal().amax(), ata.diagonal().amax());
        let rho0 =
            if p_scale > 0.0 && a_scale > 0.0 { (self.rho * p_scale / a_scale).clamp(1e-6, 1e6) } else { self.rho };
        let mut rho = rho0;
        let factor = |rho: f64| (&p + DMatrix::identity(n, n) * self.sigma + &ata * rho).cholesky();
        let Some(mut chol) = factor(rho) else {
            return Ok(Solution { status: SolveStatus::NumericalError, ..Solution::default() });
        };
        let (mut x, mut z, mut y) = (DVector::zeros(n), DVector::zeros(m), DVector::zeros(m));
        let mut status = SolveStatus::MaxIterations;
        let mut iterations = 0;
        for it in 1..=self.max_iter {
            iterations = it;
            let rhs = &x * self.sigma - &q + a.transpose() * (&z * rho - &y);
            let x_tilde = chol.solve(&rhs);
            let z_tilde = &a * &x_tilde;
            let z_relaxed = &z_tilde * self.alpha + &z * (1.0 - self.alpha);
            let mut z_next = &z_relaxed + &y / rho;
            for r in 0..m {
                z_next[r] = z_next[r].clamp(lower[r], b[r]);
            }
            y += (&z_relaxed - &z_next) * rho;
            x = &x_tilde * self.alpha + &x * (1.0 - self.alpha);
            z = z_next;
            if it % 10 == 0 {
                let ax = &a * &x;
                let primal = (&ax - &z).amax();
                let dual = (&p * &x + &q + a.transpose() * &y).amax();
                let scale_p = ax.amax().max(z.amax());
                let scale_d = (&p * &x).amax().max((a.transpose() * &y).amax()).max(q.amax());
                if primal <= self.eps_abs + self.eps_rel * scale_p && dual <= self.eps_abs + self.eps_rel * scale_d {
                    status = SolveStatus::Solved;
                    break;
                }
                // adaptive step (OSQP's rule): balance the relative primal
                // and dual residuals; refactor only on a large change
                if it % self.adapt_every == 0 {
                    let ratio = (primal / scale_p.max(1e-30)) / (dual / scale_d.max(1e-30)).max(1e-30);
                    let proposed = (rho * ratio.sqrt()).clamp(1e-6, 1e6);
                    if (proposed > 5.0 * rho || proposed < rho / 5.0)
                        && let Some(c) = factor(proposed)
                    {
                        // (y is unscaled here, so it needs no rescaling)
                        rho = proposed;
                        chol = c;
                    }
                }
            }
        }
        let objective = 0.5 * x.dot(&(&p * &x)) + q.dot(&x);
        let s = &b - &a * &x;
        Ok(Solution {
            status,
            x: x.as_slice().to_vec(),
            s: s.as_slice().iter().map(|v| v.max(0.0)).collect(),
            z: y.as_slice().to_vec(),
            objective,
            iterations,
            solve_time_s: start.elapsed().as_secs_f64(),
        })
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let settings = SolverSettings::default();
    let mut mine = ConicTracker::new(QuadrotorQp::new(16), Box::new(DenseAdmm::default()), true, 1e6);
    let mut osqp = ConicTracker::new(QuadrotorQp::new(16), BackendKind::Osqp.create(settings), true, 1e6);
    let mut clarabel = ConicTracker::new(QuadrotorQp::new(16), BackendKind::Clarabel.create(settings), true, 1e6);
    println!("quadrotor TP, qp formulation (16 facets), objective (7.2) of each back-end's plan");
    println!(
        "{:<18} {:>16} {:>16} {:>16} {:>10} {:>8}",
        "problem", "dense-admm", "osqp", "clarabel", "rel. diff", "ADMM it."
    );
    let mut worst: f64 = 0.0;
    for (name, problem) in [
        ("steady, m = 10", fixtures::steady_state_quadrotor(10, 1)),
        ("steady, m = 100", fixtures::steady_state_quadrotor(100, 2)),
        ("binding, m = 10", fixtures::binding_coverage_quadrotor(10, 3)),
        ("binding, m = 100", fixtures::binding_coverage_quadrotor(100, 4)),
    ] {
        let a = mine.solve(&problem)?;
        let o = osqp.solve(&problem)?;
        let c = clarabel.solve(&problem)?;
        let diff = (a.objective - c.objective).abs() / c.objective.abs().max(1.0);
        worst = worst.max(diff);
        println!(
            "{name:<18} {:>16.6} {:>16.6} {:>16.6} {:>10.2e} {:>8}",
            a.objective, o.objective, c.objective, diff, a.iterations
        );
    }
    println!("largest relative difference from Clarabel: {worst:.2e}");
    if worst > 1e-6 {
        return Err(format!("dense-admm disagrees with Clarabel by {worst:.2e} (relative)").into());
    }
    // a cone it cannot take is refused before any solve
    let mut socp_problem = ConicProblem::default();
    socp_problem.cones.push(Cone::Soc(3));
    match DenseAdmm::default().check_cones(&socp_problem) {
        Err(e) => println!("second-order cone refused: {e}"),
        Ok(()) => println!("unexpected: a second-order cone was accepted"),
    }
    Ok(())
}
