//! # swarmtrack-track
//!
//! The local tracking problem (TP) of each agent, Chapter 7 of the thesis:
//! given the agent's state and the targets it observes in its region, plan
//! the inputs over a horizon of `N` steps minimising the local criterion (7.2)
//!
//! ```text
//! J-bar = sum_{t=k}^{k+N-1} [ sum_q ||x_{t+1} - t^q_k||^2 + rho ||u_t||^2 ]
//!       + phi sum_q ||x_{k+N} - t^q_k||^2
//! ```
//!
//! subject to the vehicle dynamics and limits and the worst-case full
//! coverage constraint `||x_{k+2} - t*_{k+1}|| <= R` for every worst-case
//! target (7.8).
//!
//! A formulation ([`FormulationKind`], trait [`ConicFormulation`]) turns the
//! TP into a solver-neutral [`swarmtrack_solvers::ConicProblem`]; a back-end
//! solves it; [`ConicTracker`] drives both. Formulations:
//! * `socp` ([`QuadrotorSocp`]): Problem 6 as the SOCP it is equivalent to;
//! * `sdp` ([`QuadrotorSdp`]): Problem 6 literally, LMIs as PSD cones;
//! * `qp` ([`QuadrotorQp`]): coverage balls replaced by inscribed polyhedra
//!   (sound, slightly conservative; any QP back-end).
//!
//! Every formulation reports the same objective: its plan's inputs are
//! rolled out through the exact dynamics and (7.2) is evaluated with its
//! constant terms.
//!
//! When the problem is infeasible (or the back-end fails), it is solved again
//! with slacked state and coverage constraints and a large exact penalty; the
//! plan is then marked [`PlanStatus::Softened`]. If even that fails, the plan
//! brakes the agent and is marked [`PlanStatus::Failed`]. Never a panic.
//!
//! Exact pruning ([`pruning`]): only worst-case targets on the convex hull of
//! the worst-case points can bind, and a point whose farthest distance from
//! every reachable `x_{k+2}` is within `R` cannot bind either. Both
//! reductions leave the feasible set unchanged.
//!
//! One tracking problem, solved by the tracker a scenario's settings name
//! (the `socp` formulation on Clarabel, cone-free programs to the dense QP
//! solver):
//!
//! ```
//! use swarmtrack_track::{PlanStatus, TrackerSettings, TrackingSolver, fixtures, make_tracker};
//! // a quadrotor with 10 targets in a 30 m square around it (Table 9.1 limits)
//! let problem = fixtures::steady_state_quadrotor(10, 1);
//! let mut tracker = make_tracker(&TrackerSettings::default()).unwrap();
//! let plan = tracker.solve(&problem).unwrap();
//! assert_eq!(plan.status, PlanStatus::Solved);
//! assert!(plan.coverage_ok);
//! assert_eq!(plan.positions.len(), problem.params.horizon);
//! // the first input is what the agent applies now
//! assert_eq!(plan.first_input().len(), 3);
//! ```
#![deny(missing_docs)]

pub mod centralised;
pub mod fixedwing;
pub mod fixtures;
mod formulation;
mod plan;
mod problem;
pub mod pruning;
pub mod qp;
pub mod quadrotor;
pub mod request;
pub mod sdp;
pub mod socp;

pub use centralised::{CentralisedSettings, CentralisedSolver, JointAgent, JointPlan};
pub use fixedwing::{FixedWingTracker, ScpIterate, ScpMethod, ScpSettings, Subproblem};
pub use formulation::{
    FormulationKind, TrackerSettings, TrackingSolver, check_pair, make_tracker, make_tracker_for, make_tracker_with,
};
pub use plan::{Plan, PlanStatus};
pub use problem::{LocalProblem, TrackError};
pub use qp::QuadrotorQp;
pub use quadrotor::{ConicFormulation, ConicTracker, QuadrotorTp};
pub use sdp::QuadrotorSdp;
pub use socp::QuadrotorSocp;
