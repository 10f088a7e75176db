//! The formulation trait and the enum that names formulations in scenarios
//! and requests.

use crate::plan::Plan;
use crate::problem::{LocalProblem, TrackError};
use crate::quadrotor_socp::QuadrotorSocp;
use serde::{Deserialize, Serialize};
use std::fmt;
use swarmtrack_core::error::{ConfigError, positive};
use swarmtrack_solvers::{BackendKind, SolverSettings};

/// Solves local tracking problems, one after another, keeping its workspace
/// (buffers, back-end structure) between time steps.
pub trait TrackingSolver: Send {
    /// The formulation's name.
    fn name(&self) -> &'static str;

    /// Plans for `problem`.
    ///
    /// # Errors
    /// [`TrackError`] only when the problem cannot be described (a bad field,
    /// a model the formulation does not handle). Infeasibility and solver
    /// failures end in the plan's status.
    fn solve(&mut self, problem: &LocalProblem) -> Result<Plan, TrackError>;
}

/// The tracking formulations, as named in scenarios and requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FormulationKind {
    /// Problem 6 as the second-order cone program it is equivalent to.
    #[default]
    Socp,
}

impl FormulationKind {
    /// Every formulation.
    pub const ALL: &'static [FormulationKind] = &[FormulationKind::Socp];

    /// The name used in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            FormulationKind::Socp => "socp",
        }
    }

    /// Whether the formulation can run on `backend` (the cones it emits are
    /// ones the back-end takes).
    pub fn works_with(&self, backend: BackendKind) -> bool {
        match (self, backend) {
            (FormulationKind::Socp, BackendKind::Clarabel) => true,
        }
    }

    /// Every (formulation, back-end) pair that works, for messages.
    pub fn working_pairs() -> String {
        let mut pairs = Vec::new();
        for f in Self::ALL {
            for b in BackendKind::ALL {
                if f.works_with(*b) {
                    pairs.push(format!("{f}+{b}"));
                }
            }
        }
        pairs.join(", ")
    }
}

impl fmt::Display for FormulationKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How an agent solves its tracking problem.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerSettings {
    /// The formulation.
    pub formulation: FormulationKind,
    /// The back-end.
    pub backend: BackendKind,
    /// Exact pruning of coverage constraints (convex hull + reachability).
    pub prune: bool,
    /// Penalty per unit of slack in the softened re-solve. It must exceed
    /// the largest constraint multiplier for the penalty to be exact; the
    /// default is far above the multipliers of Table 9.1's problems.
    pub soft_penalty: f64,
    /// Back-end settings.
    pub solver: SolverSettings,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            formulation: FormulationKind::Socp,
            backend: BackendKind::Clarabel,
            prune: true,
            soft_penalty: 1e6,
            solver: SolverSettings::default(),
        }
    }
}

impl TrackerSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field, or the impossible pair.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("soft_penalty", self.soft_penalty)?;
        if self.solver.max_iter == 0 {
            return Err(ConfigError::new("solver.max_iter", "must be at least 1"));
        }
        if self.solver.time_limit_s.is_nan() || self.solver.time_limit_s <= 0.0 {
            return Err(ConfigError::new("solver.time_limit_s", "must be > 0 (inf for none)"));
        }
        for (name, v) in [
            ("solver.tol_gap_abs", self.solver.tol_gap_abs),
            ("solver.tol_gap_rel", self.solver.tol_gap_rel),
            ("solver.tol_feas", self.solver.tol_feas),
        ] {
            positive(name, v)?;
        }
        if !self.formulation.works_with(self.backend) {
            return Err(ConfigError::new(
                "backend",
                format!(
                    "formulation `{}` cannot run on back-end `{}`; pairs that work: {}",
                    self.formulation,
                    self.backend,
                    FormulationKind::working_pairs()
                ),
            ));
        }
        Ok(())
    }
}

/// A tracker for `settings`.
///
/// # Errors
/// [`TrackError::Invalid`] when the settings are invalid or the formulation
/// and back-end do not fit.
pub fn make_tracker(settings: &TrackerSettings) -> Result<Box<dyn TrackingSolver>, TrackError> {
    settings.validate()?;
    let backend = settings.backend.create(settings.solver);
    Ok(match settings.formulation {
        FormulationKind::Socp => Box::new(QuadrotorSocp::new(backend, settings.prune, settings.soft_penalty)),
    })
}
