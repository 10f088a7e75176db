//! The back-end trait, statuses, settings and errors.

use crate::problem::{Cone, ConeKind, ConicProblem};
use serde::{Deserialize, Serialize};
use std::fmt;

/// How a solve ended. Infeasibility and limits are statuses, not errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SolveStatus {
    /// Solved to the requested accuracy.
    Solved,
    /// Solved to a reduced accuracy.
    AlmostSolved,
    /// The constraints admit no point.
    PrimalInfeasible,
    /// The objective is unbounded below.
    DualInfeasible,
    /// Infeasible, to a reduced accuracy.
    AlmostPrimalInfeasible,
    /// Unbounded, to a reduced accuracy.
    AlmostDualInfeasible,
    /// Iteration limit reached.
    MaxIterations,
    /// Time limit reached.
    MaxTime,
    /// The back-end hit a numerical failure (also the status of a solution
    /// that was never computed).
    #[default]
    NumericalError,
    /// The back-end stopped making progress.
    InsufficientProgress,
}

impl SolveStatus {
    /// Whether the primal solution can be used.
    pub fn is_solved(&self) -> bool {
        matches!(self, SolveStatus::Solved | SolveStatus::AlmostSolved)
    }

    /// Whether the back-end reports (primal) infeasibility.
    pub fn is_infeasible(&self) -> bool {
        matches!(self, SolveStatus::PrimalInfeasible | SolveStatus::AlmostPrimalInfeasible)
    }

    /// Whether the back-end reports an unbounded objective.
    pub fn is_unbounded(&self) -> bool {
        matches!(self, SolveStatus::DualInfeasible | SolveStatus::AlmostDualInfeasible)
    }

    /// snake_case name, as serialised.
    pub fn as_str(&self) -> &'static str {
        match self {
            SolveStatus::Solved => "solved",
            SolveStatus::AlmostSolved => "almost_solved",
            SolveStatus::PrimalInfeasible => "primal_infeasible",
            SolveStatus::DualInfeasible => "dual_infeasible",
            SolveStatus::AlmostPrimalInfeasible => "almost_primal_infeasible",
            SolveStatus::AlmostDualInfeasible => "almost_dual_infeasible",
            SolveStatus::MaxIterations => "max_iterations",
            SolveStatus::MaxTime => "max_time",
            SolveStatus::NumericalError => "numerical_error",
            SolveStatus::InsufficientProgress => "insufficient_progress",
        }
    }
}

impl fmt::Display for SolveStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a back-end returns from a solve that ran.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Solution {
    /// How the solve ended.
    pub status: SolveStatus,
    /// Primal solution `x` (`n`).
    pub x: Vec<f64>,
    /// Slack `s = b - A x` (`m`).
    pub s: Vec<f64>,
    /// Dual variables `z` (`m`), in the dual cone, with the sign convention
    /// `P x + q + A' z = 0` at an optimum.
    pub z: Vec<f64>,
    /// Primal objective `1/2 x'Px + q'x`.
    pub objective: f64,
    /// Interior-point (or ADMM) iterations.
    pub iterations: u32,
    /// Wall time of the solve (s), as the back-end measured it.
    pub solve_time_s: f64,
}

impl Solution {
    /// The outcome of a solve that broke down inside the back-end before it
    /// could end by its own criteria (a KKT factorisation or an
    /// eigen-decomposition that failed on data of extreme scale): status
    /// [`SolveStatus::NumericalError`] and no iterate (NaN, of `problem`'s
    /// sizes). The caller handles it as any failed solve.
    pub fn numerical_failure(problem: &crate::ConicProblem) -> Self {
        let (n, m) = (problem.num_vars(), problem.num_rows());
        Self {
            status: SolveStatus::NumericalError,
            x: vec![f64::NAN; n],
            s: vec![f64::NAN; m],
            z: vec![f64::NAN; m],
            objective: f64::NAN,
            iterations: 0,
            solve_time_s: 0.0,
        }
    }
}

/// Malformed input or a problem the back-end cannot take. Detected before any
/// solve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// Dimensions or structure do not fit.
    #[error("invalid problem: {0}")]
    InvalidProblem(String),
    /// A NaN or infinite number in the data.
    #[error("non-finite value in {0}")]
    NonFinite(String),
    /// A cone the back-end does not handle.
    #[error("the {backend} back-end cannot take {cone} cones (it takes: {supported})")]
    UnsupportedCone {
        /// Back-end name.
        backend: &'static str,
        /// Cone kind.
        cone: &'static str,
        /// What it does take.
        supported: String,
    },
    /// A data update that does not match the stored structure.
    #[error("data update refused: {0}")]
    UpdateRefused(String),
    /// The back-end refused the problem at setup.
    #[error("{backend} setup failed: {message}")]
    Setup {
        /// Back-end name.
        backend: &'static str,
        /// Its message.
        message: String,
    },
}

/// Settings every back-end understands; each maps them onto its own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSettings {
    /// Iteration limit.
    pub max_iter: u32,
    /// Time limit per solve (s); infinite for none.
    pub time_limit_s: f64,
    /// Absolute duality-gap / optimality tolerance.
    pub tol_gap_abs: f64,
    /// Relative duality-gap / optimality tolerance.
    pub tol_gap_rel: f64,
    /// Feasibility tolerance.
    pub tol_feas: f64,
    /// Print the back-end's log.
    pub verbose: bool,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            time_limit_s: f64::INFINITY,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-9,
            tol_feas: 1e-9,
            verbose: false,
        }
    }
}

/// A conic solver. Implementations translate a [`ConicProblem`] into their
/// native form; they may keep state (factorisations, buffers) between
/// solves, which is why `solve` takes `&mut self`.
///
/// A back-end of the caller's own (here one that hands every program to the
/// built-in dense QP solver and counts its solves; `examples/out_of_tree`
/// has a whole ADMM solver):
///
/// ```
/// use swarmtrack_solvers::{
///     BackendKind, Cone, ConeKind, ConicBackend, ConicProblem, Solution, SolverError, SolverSettings, TripletMatrix,
/// };
///
/// struct Counting { inner: Box<dyn ConicBackend>, solves: usize }
///
/// impl ConicBackend for Counting {
///     fn name(&self) -> &'static str {
///         "counting"
///     }
///     fn cones(&self) -> &'static [ConeKind] {
///         &[ConeKind::Zero, ConeKind::Nonneg]
///     }
///     fn takes_semidefinite_p(&self) -> bool {
///         false
///     }
///     fn solve(&mut self, problem: &ConicProblem) -> Result<Solution, SolverError> {
///         problem.validate()?;
///         self.check_cones(problem)?;
///         self.solves += 1;
///         self.inner.solve(problem)
///     }
/// }
///
/// // min 1/2 (x^2 + y^2) - 3x - y  s.t.  x + y <= 1, x >= 0: (1.5, -0.5), -2.75
/// let csc = |n: usize, entries: &[(usize, usize, f64)]| {
///     let mut t = TripletMatrix::new(n, 2);
///     entries.iter().for_each(|&(r, c, v)| t.push(r, c, v));
///     t.to_csc()
/// };
/// let problem = ConicProblem {
///     p: csc(2, &[(0, 0, 1.0), (1, 1, 1.0)]),
///     q: vec![-3.0, -1.0],
///     a: csc(2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, -1.0)]),
///     b: vec![1.0, 0.0],
///     cones: vec![Cone::Nonneg(2)],
/// };
/// let mut b = Counting { inner: BackendKind::DenseQp.create(SolverSettings::default()), solves: 0 };
/// let sol = b.solve(&problem).unwrap();
/// assert!(sol.status.is_solved() && (sol.objective + 2.75).abs() < 1e-9);
/// assert_eq!(b.solves, 1);
/// ```
pub trait ConicBackend: Send {
    /// Short name (`"clarabel"`, ...).
    fn name(&self) -> &'static str;

    /// The cone kinds it takes, declared once: [`ConicBackend::supports`],
    /// the error for a cone it refuses, and which formulations it can run
    /// ([`BackendKind::cones`]) all read this list.
    fn cones(&self) -> &'static [ConeKind];

    /// Whether the back-end takes this cone (its kind is in
    /// [`ConicBackend::cones`]).
    fn supports(&self, cone: &Cone) -> bool {
        self.cones().contains(&cone.cone_kind())
    }

    /// Whether it takes a positive *semi*definite `P` (linear programs and
    /// singular quadratics); a back-end that needs `P` positive definite
    /// refuses the others with [`SolverError::InvalidProblem`].
    fn takes_semidefinite_p(&self) -> bool {
        true
    }

    /// Solves `problem`.
    ///
    /// # Errors
    /// [`SolverError`] for malformed input or an unsupported cone, detected
    /// before the solve. How the solve itself ended is the solution's status.
    fn solve(&mut self, problem: &ConicProblem) -> Result<Solution, SolverError>;

    /// [`ConicBackend::solve`] into `out`: the same answer, written into a
    /// solution whose buffers a back-end may reuse, so that solving the
    /// same shape of problem again allocates nothing. The default solves
    /// and moves the answer in; on an error `out` is left as it was.
    ///
    /// # Errors
    /// As [`ConicBackend::solve`].
    fn solve_into(&mut self, problem: &ConicProblem, out: &mut Solution) -> Result<(), SolverError> {
        *out = self.solve(problem)?;
        Ok(())
    }

    /// Checks that every cone is supported.
    ///
    /// # Errors
    /// [`SolverError::UnsupportedCone`] for the first cone it cannot take.
    fn check_cones(&self, problem: &ConicProblem) -> Result<(), SolverError> {
        match problem.cones.iter().find(|c| !self.supports(c)) {
            Some(c) => Err(SolverError::UnsupportedCone {
                backend: self.name(),
                cone: c.kind(),
                supported: ConeKind::list(self.cones()),
            }),
            None => Ok(()),
        }
    }
}

/// Back-ends that re-solve a problem whose sparsity pattern and cones are
/// unchanged by overwriting values, keeping the factorisation structure.
///
/// [`ConicBackend::solve`] of such a back-end already reuses the structure
/// when it sees the same pattern; this trait states the capability as a bound
/// (`B: ConicBackend + UpdateData`) and counts how often it happened.
pub trait UpdateData: ConicBackend {
    /// Number of solves that reused the stored structure.
    fn structure_reuses(&self) -> u64;

    /// Forgets the stored structure (the next solve sets up from scratch).
    fn reset_structure(&mut self);
}

/// The back-ends compiled into this build, as a scenario or request names
/// them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    /// Clarabel interior-point solver (the default when compiled in).
    #[cfg(feature = "clarabel")]
    #[default]
    Clarabel,
    /// OSQP operator-splitting QP solver.
    #[cfg(feature = "osqp")]
    Osqp,
    /// Dense active-set QP solver (Goldfarb-Idnani); the default of a
    /// build without Clarabel.
    #[cfg_attr(not(feature = "clarabel"), default)]
    DenseQp,
}

impl BackendKind {
    /// Every back-end compiled in.
    pub const ALL: &'static [BackendKind] = &[
        #[cfg(feature = "clarabel")]
        BackendKind::Clarabel,
        #[cfg(feature = "osqp")]
        BackendKind::Osqp,
        BackendKind::DenseQp,
    ];

    /// snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            #[cfg(feature = "clarabel")]
            BackendKind::Clarabel => "clarabel",
            #[cfg(feature = "osqp")]
            BackendKind::Osqp => "osqp",
            BackendKind::DenseQp => "dense_qp",
        }
    }

    /// The cone kinds this back-end takes in this build: its type's own
    /// declaration (the list its [`ConicBackend::cones`] returns).
    pub fn cones(&self) -> &'static [ConeKind] {
        match self {
            #[cfg(feature = "clarabel")]
            BackendKind::Clarabel => crate::ClarabelBackend::CONES,
            #[cfg(feature = "osqp")]
            BackendKind::Osqp => crate::OsqpBackend::CONES,
            BackendKind::DenseQp => crate::DenseQpBackend::CONES,
        }
    }

    /// Whether this back-end takes cones of the kind of `cone`.
    pub fn supports(&self, cone: &Cone) -> bool {
        self.cones().contains(&cone.cone_kind())
    }

    /// A fresh back-end with `settings`.
    pub fn create(&self, settings: SolverSettings) -> Box<dyn ConicBackend> {
        match self {
            #[cfg(feature = "clarabel")]
            BackendKind::Clarabel => Box::new(crate::ClarabelBackend::new(settings)),
            #[cfg(feature = "osqp")]
            BackendKind::Osqp => Box::new(crate::OsqpBackend::new(settings)),
            BackendKind::DenseQp => Box::new(crate::DenseQpBackend::new(settings)),
        }
    }
}

impl fmt::Display for BackendKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}
