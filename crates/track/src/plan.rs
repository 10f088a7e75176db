//! The output of one local tracking problem.

use serde::{Deserialize, Serialize};
use swarmtrack_core::Vec3;
use swarmtrack_solvers::SolveStatus;

/// How a tracking problem ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// Solved with every constraint hard.
    Solved,
    /// The hard problem was infeasible or failed; the plan comes from the
    /// re-solve with slacked constraints (DESIGN.md).
    Softened,
    /// No plan could be computed; the agent brakes.
    #[default]
    Failed,
}

impl PlanStatus {
    /// snake_case name, as serialised.
    pub fn as_str(&self) -> &'static str {
        match self {
            PlanStatus::Solved => "solved",
            PlanStatus::Softened => "softened",
            PlanStatus::Failed => "failed",
        }
    }
}

/// A plan over the horizon.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plan {
    /// How the problem ended.
    pub status: PlanStatus,
    /// What the back-end reported on the last solve.
    pub solver_status: SolveStatus,
    /// Inputs `u_k, ..., u_{k+N-1}`, `input_dim` numbers each, flattened.
    pub inputs: Vec<f64>,
    /// Numbers per input (3 for a quadrotor).
    pub input_dim: usize,
    /// Positions `x_{k+1}, ..., x_{k+N}` of the inputs rolled out through the
    /// exact dynamics.
    pub positions: Vec<Vec3>,
    /// The local criterion (7.2), with its constant terms, of that rollout
    /// against the problem's targets.
    pub objective: f64,
    /// Whether `x_{k+2}` of the rollout is within range of every worst-case
    /// target (7.8) (relative tolerance 1e-6).
    pub coverage_ok: bool,
    /// Wall time of the whole problem: pruning, building, every solve (s).
    pub solve_time_s: f64,
    /// Back-end iterations, summed over the solves.
    pub iterations: u32,
    /// Coverage constraints passed to the back-end after pruning.
    pub coverage_constraints: usize,
    /// The back-end that solved the last program.
    pub solved_by: &'static str,
    /// Why there is no solved plan, when the tracker returned an error
    /// (status `Failed`; the plan then only brakes the agent). The record of
    /// the step carries it, so a failure is never silent.
    pub failure: Option<String>,
}

impl Plan {
    /// Input `t` of the plan.
    pub fn input(&self, t: usize) -> &[f64] {
        &self.inputs[t * self.input_dim..(t + 1) * self.input_dim]
    }

    /// The first input `u_k`, the one applied.
    pub fn first_input(&self) -> &[f64] {
        self.input(0)
    }

    /// `sum_t ||u_t||^2`.
    pub fn input_sq_sum(&self) -> f64 {
        self.inputs.iter().map(|u| u * u).sum()
    }
}
