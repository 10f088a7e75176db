//! The OSQP back-end (feature `osqp`): ADMM for quadratic programs, so zero
//! and non-negative cones only; a problem with any other cone is refused
//! before any solve.
//!
//! `A x + s = b` with `s` in the zero cone becomes `l = u = b`; with `s` in
//! the non-negative cone `-inf <= A x <= b`. OSQP's dual `y` has the sign
//! convention of [`Solution::z`] (`P x + q + A' y = 0`).
//!
//! Structure reuse: a problem with the same sparsity pattern as the previous
//! one updates the stored workspace (`update_P_A`, `update_lin_cost`,
//! `update_bounds`) and warm-starts from the previous primal-dual point;
//! otherwise OSQP is set up again. Solutions are polished (an active-set
//! step after ADMM) for high accuracy.

use crate::backend::{ConicBackend, Solution, SolveStatus, SolverError, SolverSettings, UpdateData};
use crate::csc::CscMatrix;
use crate::problem::{Cone, ConeKind, ConicProblem, Pattern};
use osqp::{CscMatrix as OsqpCsc, Problem, Settings, Status};
use std::borrow::Cow;

/// What OSQP takes as infinity.
const OSQP_INFINITY: f64 = 1e30;

struct Stored {
    pattern: Pattern,
    problem: Problem,
}

/// OSQP behind [`ConicBackend`].
pub struct OsqpBackend {
    settings: SolverSettings,
    stored: Option<Stored>,
    reuses: u64,
    lower: Vec<f64>,
    upper: Vec<f64>,
    last_x: Vec<f64>,
    last_y: Vec<f64>,
}

// The OSQP workspace is a raw pointer owned by `Problem`; it is used from
// one thread at a time (`&mut self`), which is what `Send` needs.
unsafe impl Send for OsqpBackend {}

fn csc(m: &CscMatrix) -> OsqpCsc<'_> {
    OsqpCsc {
        nrows: m.nrows,
        ncols: m.ncols,
        indptr: Cow::Borrowed(&m.colptr),
        indices: Cow::Borrowed(&m.rowval),
        data: Cow::Borrowed(&m.nzval),
    }
}

impl OsqpBackend {
    /// The cone kinds OSQP takes.
    pub const CONES: &'static [ConeKind] = &[ConeKind::Zero, ConeKind::Nonneg];

    /// ADMM iterations allowed per neutral `max_iter` (interior-point
    /// iteration counts are two orders of magnitude smaller than ADMM's).
    pub const ADMM_ITERATIONS_PER_MAX_ITER: u32 = 100;

    /// ADMM stops at tolerances this many times looser than the neutral
    /// ones; polishing (an exact solve on the detected active set) then
    /// brings the solution to full accuracy. ADMM itself converges only
    /// linearly and takes very long to reach interior-point tolerances.
    pub const ADMM_TOLERANCE_FACTOR: f64 = 1e4;

    /// A back-end with the neutral `settings`.
    pub fn new(settings: SolverSettings) -> Self {
        Self {
            settings,
            stored: None,
            reuses: 0,
            lower: Vec::new(),
            upper: Vec::new(),
            last_x: Vec::new(),
            last_y: Vec::new(),
        }
    }

    fn osqp_settings(&self, scaled: bool) -> Settings {
        let s = &self.settings;
        let mut out = Settings::default()
            .scaling(if scaled { Some(10) } else { None })
            .verbose(s.verbose)
            .max_iter(s.max_iter.saturating_mul(Self::ADMM_ITERATIONS_PER_MAX_ITER))
            .eps_abs(Self::ADMM_TOLERANCE_FACTOR * s.tol_feas)
            .eps_rel(Self::ADMM_TOLERANCE_FACTOR * s.tol_gap_rel)
            .eps_prim_inf(1e-9)
            .eps_dual_inf(1e-9)
            .polish(true)
            .polish_refine_iter(10)
            .warm_start(true);
        if s.time_limit_s.is_finite() {
            out = out.time_limit(Some(std::time::Duration::from_secs_f64(s.time_limit_s.max(1e-6))));
        }
        out
    }

    fn bounds(&mut self, problem: &ConicProblem) {
        self.lower.clear();
        self.upper.clear();
        let mut row = 0;
        for c in &problem.cones {
            for i in row..row + c.dim() {
                let b = problem.b[i].clamp(-OSQP_INFINITY, OSQP_INFINITY);
                self.upper.push(b);
                self.lower.push(if matches!(c, Cone::Zero(_)) { b } else { -OSQP_INFINITY });
            }
            row += c.dim();
        }
    }
}

impl OsqpBackend {
    /// Sets up `problem`; `Ok(false)` when OSQP's KKT factorisation failed
    /// (it reports a matrix that lost positive definiteness to rounding as
    /// `NonConvex`): a numerical breakdown of this solve, as the program
    /// passed validation. Nothing is stored then.
    fn setup(&mut self, problem: &ConicProblem, scaled: bool) -> Result<bool, SolverError> {
        let settings = self.osqp_settings(scaled);
        let p = match Problem::new(csc(&problem.p), &problem.q, csc(&problem.a), &self.lower, &self.upper, &settings) {
            Ok(p) => p,
            Err(osqp::SetupError::NonConvex | osqp::SetupError::LinsysSolverInitFailed) => {
                self.stored = None;
                return Ok(false);
            }
            Err(e) => return Err(SolverError::Setup { backend: "osqp", message: format!("{e:?}") }),
        };
        self.stored = Some(Stored { pattern: Pattern::of(problem), problem: p });
        Ok(true)
    }

    /// Solves the stored problem: (status, x, y, iterations, seconds).
    fn run(&mut self) -> (SolveStatus, Vec<f64>, Vec<f64>, u32, f64) {
        let s = self.stored.as_mut().expect("set up before running");
        let result = s.problem.solve();
        let iterations = result.iter();
        let t = result.run_time().as_secs_f64();
        let (status, x, y) = match &result {
            Status::Solved(sol) => (SolveStatus::Solved, sol.x().to_vec(), sol.y().to_vec()),
            Status::SolvedInaccurate(sol) => (SolveStatus::AlmostSolved, sol.x().to_vec(), sol.y().to_vec()),
            Status::MaxIterationsReached(sol) => (SolveStatus::MaxIterations, sol.x().to_vec(), sol.y().to_vec()),
            Status::TimeLimitReached(sol) => (SolveStatus::MaxTime, sol.x().to_vec(), sol.y().to_vec()),
            Status::PrimalInfeasible(_) => (SolveStatus::PrimalInfeasible, Vec::new(), Vec::new()),
            Status::PrimalInfeasibleInaccurate(_) => (SolveStatus::AlmostPrimalInfeasible, Vec::new(), Vec::new()),
            Status::DualInfeasible(_) => (SolveStatus::DualInfeasible, Vec::new(), Vec::new()),
            Status::DualInfeasibleInaccurate(_) => (SolveStatus::AlmostDualInfeasible, Vec::new(), Vec::new()),
            _ => (SolveStatus::NumericalError, Vec::new(), Vec::new()),
        };
        (status, x, y, iterations, t)
    }
}

impl ConicBackend for OsqpBackend {
    fn name(&self) -> &'static str {
        "osqp"
    }

    fn cones(&self) -> &'static [ConeKind] {
        Self::CONES
    }

    fn solve(&mut self, problem: &ConicProblem) -> Result<Solution, SolverError> {
        problem.validate()?;
        self.check_cones(problem)?;
        self.bounds(problem);
        let same = self.stored.as_ref().is_some_and(|s| s.pattern.matches(problem));
        if same {
            let s = self.stored.as_mut().expect("checked");
            s.problem.update_P_A(csc(&problem.p), csc(&problem.a));
            s.problem.update_lin_cost(&problem.q);
            s.problem.update_bounds(&self.lower, &self.upper);
            if self.last_x.len() == problem.num_vars() && self.last_y.len() == problem.num_rows() {
                s.problem.warm_start(&self.last_x, &self.last_y);
            }
            self.reuses += 1;
        } else if !self.setup(problem, true)? {
            return Ok(Solution::numerical_failure(problem));
        }
        let (mut status, mut x, mut y, mut iterations, mut solve_time_s) = self.run();
        if matches!(status, SolveStatus::MaxIterations | SolveStatus::AlmostSolved | SolveStatus::NumericalError)
            && self.setup(problem, false)?
        {
            // Ruiz scaling can stall ADMM on problems with very large linear
            // costs (the exact penalty of a softened program); one retry
            // without it
            let (s2, x2, y2, it2, t2) = self.run();
            iterations += it2;
            solve_time_s += t2;
            if s2.is_solved() || !status.is_solved() {
                (status, x, y) = (s2, x2, y2);
            }
            // the next problem starts from the scaled set-up again
            self.stored = None;
        }
        let (x, y) = if x.len() == problem.num_vars() {
            (x, y)
        } else {
            (vec![f64::NAN; problem.num_vars()], vec![f64::NAN; problem.num_rows()])
        };
        if status.is_solved() {
            self.last_x.clone_from(&x);
            self.last_y.clone_from(&y);
        }
        let objective = if status.is_solved() { problem.objective(&x) } else { f64::NAN };
        let s_vec = problem.slack(&x);
        Ok(Solution { status, x, s: s_vec, z: y, objective, iterations, solve_time_s })
    }
}

impl UpdateData for OsqpBackend {
    fn structure_reuses(&self) -> u64 {
        self.reuses
    }

    fn reset_structure(&mut self) {
        self.stored = None;
        self.last_x.clear();
        self.last_y.clear();
    }
}
