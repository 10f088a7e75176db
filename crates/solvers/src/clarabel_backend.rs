//! The Clarabel back-end (feature `clarabel`): an interior-point method for
//! every cone of [`ConicProblem`]. PSD cones need the `sdp` feature (Clarabel
//! with a BLAS/LAPACK).
//!
//! Structure reuse: when a problem arrives with the same sparsity pattern of
//! `P` and `A` and the same cones as the previous one, the stored solver is
//! updated in place (`update_P/q/A/b`), which keeps the KKT structure and its
//! symbolic factorisation; otherwise it is set up again.
//!
//! Iterative refinement of the KKT solves is off (measured: a third of the
//! time of the quadrotor tracking problem, same solution to 1e-13); a solve
//! that ends neither solved nor with an infeasibility certificate is
//! repeated with it on.

use crate::backend::{ConicBackend, Solution, SolveStatus, SolverError, SolverSettings, UpdateData};
use crate::csc::CscMatrix;
use crate::problem::{Cone, ConeKind, ConicProblem, Pattern};
use clarabel::algebra as ca;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use serde::{Deserialize, Serialize};

/// The sparse LDL factorisation Clarabel uses for its KKT systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ClarabelLinearSolver {
    /// Clarabel's own QDLDL (fastest on the small KKT systems here).
    #[default]
    Qdldl,
    /// faer's sparse LDL (feature `faer-sparse`), for large problems.
    Faer,
}

struct Stored {
    pattern: Pattern,
    cones: Vec<Cone>,
    solver: DefaultSolver<f64>,
}

impl Stored {
    fn matches(&self, problem: &ConicProblem) -> bool {
        self.cones == problem.cones && self.pattern.matches(problem)
    }
}

/// Clarabel behind [`ConicBackend`].
pub struct ClarabelBackend {
    settings: SolverSettings,
    linear_solver: ClarabelLinearSolver,
    native: Option<DefaultSettings<f64>>,
    stored: Option<Stored>,
    reuses: u64,
}

impl ClarabelBackend {
    /// The cone kinds Clarabel takes in this build: PSD cones only with
    /// feature `sdp` (OpenBLAS/LAPACK).
    pub const CONES: &'static [ConeKind] = if cfg!(feature = "sdp") {
        &[ConeKind::Zero, ConeKind::Nonneg, ConeKind::Soc, ConeKind::PsdTriangle]
    } else {
        &[ConeKind::Zero, ConeKind::Nonneg, ConeKind::Soc]
    };

    /// A back-end with the neutral `settings` (QDLDL factorisation).
    pub fn new(settings: SolverSettings) -> Self {
        Self { settings, linear_solver: ClarabelLinearSolver::default(), native: None, stored: None, reuses: 0 }
    }

    /// Chooses the KKT factorisation.
    pub fn with_linear_solver(mut self, linear_solver: ClarabelLinearSolver) -> Self {
        self.linear_solver = linear_solver;
        self.stored = None;
        self
    }

    /// Uses Clarabel's own settings as given (overrides the neutral ones).
    /// Data updates need `presolve_enable = false` and
    /// `input_sparse_dropzeros = false`; when they are on, every solve sets
    /// up from scratch.
    pub fn with_native_settings(mut self, native: DefaultSettings<f64>) -> Self {
        self.native = Some(native);
        self.stored = None;
        self
    }

    fn clarabel_settings(&self, refine: bool) -> DefaultSettings<f64> {
        if let Some(native) = &self.native {
            return native.clone();
        }
        let s = &self.settings;
        let method = match self.linear_solver {
            ClarabelLinearSolver::Qdldl => "qdldl",
            ClarabelLinearSolver::Faer => "faer",
        };
        let mut b = DefaultSettingsBuilder::default();
        b.verbose(s.verbose)
            .max_iter(s.max_iter)
            .time_limit(s.time_limit_s)
            .tol_gap_abs(s.tol_gap_abs)
            .tol_gap_rel(s.tol_gap_rel)
            .tol_feas(s.tol_feas)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .iterative_refinement_enable(refine)
            .direct_solve_method(method.to_string());
        #[cfg(feature = "sdp")]
        b.chordal_decomposition_enable(false);
        b.build().unwrap_or_default()
    }
}

fn to_clarabel_csc(m: &CscMatrix) -> ca::CscMatrix<f64> {
    ca::CscMatrix::new(m.nrows, m.ncols, m.colptr.clone(), m.rowval.clone(), m.nzval.clone())
}

fn to_clarabel_cones(cones: &[Cone]) -> Vec<SupportedConeT<f64>> {
    cones
        .iter()
        .filter(|c| c.dim() > 0)
        .map(|c| match *c {
            Cone::Zero(d) => SupportedConeT::ZeroConeT(d),
            Cone::Nonneg(d) => SupportedConeT::NonnegativeConeT(d),
            Cone::Soc(d) => SupportedConeT::SecondOrderConeT(d),
            #[cfg(feature = "sdp")]
            Cone::PsdTriangle(n) => SupportedConeT::PSDTriangleConeT(n),
            #[cfg(not(feature = "sdp"))]
            Cone::PsdTriangle(_) => unreachable!("refused by supports()"),
        })
        .collect()
}

fn map_status(s: SolverStatus) -> SolveStatus {
    match s {
        SolverStatus::Solved => SolveStatus::Solved,
        SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
        SolverStatus::PrimalInfeasible => SolveStatus::PrimalInfeasible,
        SolverStatus::DualInfeasible => SolveStatus::DualInfeasible,
        SolverStatus::AlmostPrimalInfeasible => SolveStatus::AlmostPrimalInfeasible,
        SolverStatus::AlmostDualInfeasible => SolveStatus::AlmostDualInfeasible,
        SolverStatus::MaxIterations => SolveStatus::MaxIterations,
        SolverStatus::MaxTime => SolveStatus::MaxTime,
        SolverStatus::InsufficientProgress => SolveStatus::InsufficientProgress,
        SolverStatus::NumericalError | SolverStatus::Unsolved | SolverStatus::CallbackTerminated => {
            SolveStatus::NumericalError
        }
    }
}

impl ConicBackend for ClarabelBackend {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn cones(&self) -> &'static [ConeKind] {
        Self::CONES
    }

    fn solve(&mut self, problem: &ConicProblem) -> Result<Solution, SolverError> {
        problem.validate()?;
        self.check_cones(problem)?;
        let reuse = self.stored.as_ref().is_some_and(|s| s.matches(problem));
        if reuse {
            let stored = self.stored.as_mut().expect("checked above");
            let updated = stored
                .solver
                .update_P(&problem.p.nzval)
                .and_then(|_| stored.solver.update_q(&problem.q))
                .and_then(|_| stored.solver.update_A(&problem.a.nzval))
                .and_then(|_| stored.solver.update_b(&problem.b));
            if updated.is_ok() {
                self.reuses += 1;
            } else {
                self.stored = None;
            }
        }
        if (self.stored.is_none() || !reuse) && !self.setup(problem, false)? {
            return Ok(Solution::numerical_failure(problem));
        }
        let mut out = self.run(problem);
        if !out.status.is_solved() && !out.status.is_infeasible() && !out.status.is_unbounded() && self.native.is_none()
        {
            // iterative refinement of the KKT solves is off for speed (it
            // costs a third of the time on these small programs and changes
            // nothing when they are well conditioned); a solve that did not
            // end cleanly is repeated with it on
            let first = out.iterations;
            if self.setup(problem, true)? {
                out = self.run(problem);
                out.iterations += first;
            }
            self.stored = None;
        }
        Ok(out)
    }
}

impl ClarabelBackend {
    /// Sets up a solver for `problem`; `Ok(false)` when Clarabel broke
    /// down numerically doing so (nothing is stored then).
    fn setup(&mut self, problem: &ConicProblem, refine: bool) -> Result<bool, SolverError> {
        let settings = self.clarabel_settings(refine);
        let p = to_clarabel_csc(&problem.p);
        let a = to_clarabel_csc(&problem.a);
        let cones = to_clarabel_cones(&problem.cones);
        // (a panic inside Clarabel is a numerical breakdown: see `run`)
        let Ok(made) =
            std::panic::catch_unwind(|| DefaultSolver::new(&p, &problem.q, &a, &problem.b, &cones, settings))
        else {
            self.stored = None;
            return Ok(false);
        };
        let solver = made.map_err(|e| SolverError::Setup { backend: "clarabel", message: e.to_string() })?;
        self.stored = Some(Stored { pattern: Pattern::of(problem), cones: problem.cones.clone(), solver });
        Ok(true)
    }

    fn run(&mut self, problem: &ConicProblem) -> Solution {
        let stored = self.stored.as_mut().expect("set up before running");
        // Clarabel panics on a few numerical failures inside its cones (a
        // LAPACK eigen-decomposition that fails on data of extreme scale,
        // e.g. weights of 1e300 in the SDP formulation): that is a
        // numerical error of this solve, not a crash of the caller. The
        // solver is dropped, as its state is unknown.
        let solved = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| stored.solver.solve()));
        if solved.is_err() {
            self.stored = None;
            return Solution::numerical_failure(problem);
        }
        let sol = &stored.solver.solution;
        Solution {
            status: map_status(sol.status),
            x: sol.x.clone(),
            s: sol.s.clone(),
            z: sol.z.clone(),
            objective: sol.obj_val,
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
        }
    }
}

impl UpdateData for ClarabelBackend {
    fn structure_reuses(&self) -> u64 {
        self.reuses
    }

    fn reset_structure(&mut self) {
        self.stored = None;
    }
}
