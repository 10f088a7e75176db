//! # swarmtrack-solvers
//!
//! A solver-neutral conic problem and the back-ends that solve it.
//!
//! Every tracking formulation of `swarmtrack-track` builds a [`ConicProblem`]
//!
//! ```text
//! minimise    1/2 x' P x + q' x
//! subject to  A x + s = b,   s in K = K_1 x ... x K_p
//! ```
//!
//! with `P` symmetric positive semidefinite given by its upper triangle (CSC),
//! and each `K_j` a [`Cone`]: zero (equalities), non-negative orthant
//! (inequalities), second-order cone `{(t, y) : ||y|| <= t}`, or the PSD cone
//! in upper-triangular `svec` form (columns of the upper triangle stacked,
//! off-diagonal entries scaled by `sqrt 2`).
//!
//! A back-end ([`ConicBackend`]) translates the problem into its native form
//! and reports how the solve ended as a [`SolveStatus`]: an infeasible problem
//! is a status, not an error; only malformed input (dimension mismatch,
//! non-finite data, a cone the back-end cannot take) is an `Err`
//! ([`SolverError`]), and it is detected before any solve. A back-end whose
//! numerics break down on valid data of extreme scale (a factorisation or
//! eigen-decomposition that fails, a panic inside the solver library) ends
//! with [`SolveStatus::NumericalError`] ([`Solution::numerical_failure`]).
//!
//! Back-ends, one file each behind a cargo feature:
//! * `ClarabelBackend` (feature `clarabel`): interior point, every cone
//!   (PSD cones with feature `sdp`, which links OpenBLAS/LAPACK);
//! * `OsqpBackend` (feature `osqp`): ADMM with polishing, zero and
//!   non-negative cones (quadratic programs);
//! * [`DenseQpBackend`] (always): the dual active-set method of Goldfarb and
//!   Idnani for small strictly convex QPs (zero and non-negative cones, `P`
//!   positive definite), exact and a few microseconds on the tracking
//!   problems.
//!
//! Capabilities only some back-ends have are separate traits:
//! [`UpdateData`] (re-solve a problem of unchanged sparsity by overwriting its
//! values, keeping the factorisation structure).
#![deny(missing_docs)]

mod backend;
#[cfg(feature = "clarabel")]
mod clarabel_backend;
mod csc;
mod dense_qp;
#[cfg(feature = "osqp")]
mod osqp_backend;
mod problem;
#[cfg(feature = "testing")]
pub mod testing;

pub use backend::{BackendKind, ConicBackend, Solution, SolveStatus, SolverError, SolverSettings, UpdateData};
#[cfg(feature = "clarabel")]
pub use clarabel_backend::{ClarabelBackend, ClarabelLinearSolver};
pub use csc::{CscMatrix, TripletMatrix};
pub use dense_qp::DenseQpBackend;
#[cfg(feature = "osqp")]
pub use osqp_backend::OsqpBackend;
pub use problem::{Cone, ConeKind, ConicProblem, Pattern};
