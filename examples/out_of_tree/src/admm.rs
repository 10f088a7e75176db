//! A new conic back-end: a small dense ADMM solver for quadratic programs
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
//! and dual residuals. Infeasibility is read off the differences of
//! successive iterates, as OSQP's certificates do: `dy` with `A'dy ~ 0`
//! and `u'max(dy, 0) + l'min(dy, 0) < 0` proves the constraints empty;
//! `dx` with `P dx ~ 0`, `q'dx < 0` and `A dx` pointing into the
//! constraints proves the objective unbounded below. Without OSQP's
//! preconditioning it takes one to two thousand iterations where OSQP
//! takes tens; with a fixed rho it did not converge within 20,000 on the
//! binding m = 100 problem. It refuses second-order and PSD cones before
//! solving, as every back-end must.

use std::time::Instant;
use swarmtrack::core::nalgebra::{DMatrix, DVector};
use swarmtrack::solvers::{Cone, ConeKind, ConicBackend, ConicProblem, CscMatrix, Solution, SolveStatus, SolverError};

/// Dense ADMM for small QPs.
#[derive(Debug, Clone)]
pub struct DenseAdmm {
    rho: f64,
    sigma: f64,
    alpha: f64,
    eps_abs: f64,
    eps_rel: f64,
    max_iter: u32,
    /// Iterations between updates of the step size.
    adapt_every: u32,
    /// Tolerance of the infeasibility certificates.
    eps_inf: f64,
}

impl Default for DenseAdmm {
    fn default() -> Self {
        Self {
            rho: 1.0,
            sigma: 1e-6,
            alpha: 1.6,
            eps_abs: 1e-7,
            eps_rel: 1e-7,
            max_iter: 20_000,
            adapt_every: 50,
            eps_inf: 1e-5,
        }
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

impl DenseAdmm {
    /// An infeasibility certificate in the last differences of the
    /// iterates (module docs), if one holds.
    #[allow(clippy::too_many_arguments)]
    fn certificate(
        &self,
        p: &DMatrix<f64>,
        a: &DMatrix<f64>,
        q: &DVector<f64>,
        lower: &DVector<f64>,
        upper: &DVector<f64>,
        dx: &DVector<f64>,
        dy: &DVector<f64>,
    ) -> Option<SolveStatus> {
        let eps = self.eps_inf;
        let dy_norm = dy.amax();
        if dy_norm > 1e-12 && (a.transpose() * dy).amax() <= eps * dy_norm {
            // u' max(dy, 0) + l' min(dy, 0), where an infinite l needs dy >= 0
            let mut support = 0.0;
            let mut bounded = true;
            for r in 0..dy.len() {
                if dy[r] > 0.0 {
                    support += upper[r] * dy[r];
                } else if lower[r].is_finite() {
                    support += lower[r] * dy[r];
                } else if dy[r] < -eps * dy_norm {
                    bounded = false;
                }
            }
            if bounded && support < -eps * dy_norm {
                return Some(SolveStatus::PrimalInfeasible);
            }
        }
        let dx_norm = dx.amax();
        if dx_norm > 1e-12 && (p * dx).amax() <= eps * dx_norm && q.dot(dx) < -eps * dx_norm {
            let adx = a * dx;
            let inside = (0..adx.len()).all(|r| {
                let up = adx[r] <= eps * dx_norm;
                let down = !lower[r].is_finite() || adx[r] >= -eps * dx_norm;
                up && down
            });
            if inside {
                return Some(SolveStatus::DualInfeasible);
            }
        }
        None
    }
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
            let x = vec![0.0; n];
            return Ok(Solution { status: SolveStatus::NumericalError, x, ..Solution::default() });
        };
        let (mut x, mut z, mut y) = (DVector::zeros(n), DVector::zeros(m), DVector::zeros(m));
        let mut status = SolveStatus::MaxIterations;
        let mut iterations = 0;
        let (mut x_prev, mut y_prev) = (x.clone(), y.clone());
        for it in 1..=self.max_iter {
            iterations = it;
            if it % 10 == 1 {
                x_prev.copy_from(&x);
                y_prev.copy_from(&y);
            }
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
                if let Some(s) = self.certificate(&p, &a, &q, &lower, &b, &(&x - &x_prev), &(&y - &y_prev)) {
                    status = s;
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
