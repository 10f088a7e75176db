//! The formulation trait and the enum that names formulations in scenarios
//! and requests.

use crate::fixedwing::{FixedWingTracker, ScpSettings, Subproblem};
use crate::plan::Plan;
use crate::problem::{LocalProblem, TrackError};
use crate::qp::QuadrotorQp;
use crate::quadrotor::ConicTracker;
use crate::sdp::QuadrotorSdp;
use crate::socp::QuadrotorSocp;
use serde::{Deserialize, Serialize};
use std::fmt;
use swarmtrack_core::AgentModel;
use swarmtrack_core::error::{ConfigError, positive};
use swarmtrack_solvers::{BackendKind, Cone, SolverSettings};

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
    /// Problem 6 literally: epigraph and coverage LMIs as PSD cones.
    Sdp,
    /// The QP relaxation: coverage balls replaced by inscribed polyhedra.
    Qp,
}

impl FormulationKind {
    /// Every formulation.
    pub const ALL: &'static [FormulationKind] = &[FormulationKind::Socp, FormulationKind::Sdp, FormulationKind::Qp];

    /// The name used in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            FormulationKind::Socp => "socp",
            FormulationKind::Sdp => "sdp",
            FormulationKind::Qp => "qp",
        }
    }

    /// The cone kinds the formulation emits.
    pub fn cones(&self) -> &'static [Cone] {
        match self {
            FormulationKind::Socp => &[Cone::Nonneg(1), Cone::Soc(4)],
            FormulationKind::Sdp => &[Cone::Zero(1), Cone::Nonneg(1), Cone::PsdTriangle(4)],
            FormulationKind::Qp => &[Cone::Nonneg(1)],
        }
    }

    /// Whether the formulation can run on `backend` (every cone it emits is
    /// one the back-end takes in this build).
    pub fn works_with(&self, backend: BackendKind) -> bool {
        self.cones().iter().all(|c| backend.supports(c))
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
    /// Exact pruning of coverage constraints (convex hull + reachability;
    /// for `qp`, one support row per facet).
    pub prune: bool,
    /// Facets of the polygon inscribed in each coverage ball (`qp`).
    pub qp_facets: usize,
    /// Where a `socp` program goes when pruning left it without coverage
    /// cones, so that it is a quadratic program (`none`: `backend` as
    /// always). The same program: the optimum is the same.
    pub qp_backend: Option<BackendKind>,
    /// Penalty per unit of slack in the softened re-solve. It must exceed
    /// the largest constraint multiplier for the penalty to be exact; the
    /// default is far above the multipliers of Table 9.1's problems.
    pub soft_penalty: f64,
    /// Back-end settings.
    pub solver: SolverSettings,
    /// How fixed-wing agents solve their TP (Algorithm 3); their convex
    /// subproblems go to `qp_backend` (else `backend`).
    pub scp: ScpSettings,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            formulation: FormulationKind::Socp,
            backend: BackendKind::Clarabel,
            prune: true,
            qp_facets: 16,
            qp_backend: Some(BackendKind::DenseQp),
            soft_penalty: 1e6,
            solver: SolverSettings::default(),
            scp: ScpSettings::default(),
        }
    }
}

impl TrackerSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field, or the impossible pair.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("soft_penalty", self.soft_penalty)?;
        self.scp.validate()?;
        if !(3..=4096).contains(&self.qp_facets) {
            return Err(ConfigError::new("qp_facets", format!("must be in 3..=4096, got {}", self.qp_facets)));
        }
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

/// The tracker an agent flying `model` uses under `settings`: the
/// quadrotor formulation for a quadrotor, Algorithm 3 (or the non-convex
/// reference) for a fixed-wing.
///
/// # Errors
/// [`TrackError::Invalid`] when the settings are invalid or the formulation
/// and back-end do not fit.
pub fn make_tracker_for(model: &AgentModel, settings: &TrackerSettings) -> Result<Box<dyn TrackingSolver>, TrackError> {
    match model {
        AgentModel::Quadrotor(_) => make_tracker(settings),
        AgentModel::FixedWing(_) => {
            settings.validate()?;
            let kind = match settings.scp.subproblem {
                Subproblem::Qp => settings.qp_backend.unwrap_or(settings.backend),
                Subproblem::Socp | Subproblem::Sdp => settings.backend,
            };
            let cones: &[Cone] = match settings.scp.subproblem {
                Subproblem::Qp => &[Cone::Nonneg(1)],
                Subproblem::Socp => &[Cone::Soc(3)],
                Subproblem::Sdp => &[Cone::PsdTriangle(2)],
            };
            let backend = kind.create(settings.solver);
            if let Some(c) = cones.iter().find(|c| !backend.supports(c)) {
                return Err(TrackError::Invalid(ConfigError::new(
                    "scp.subproblem",
                    format!("back-end `{kind}` cannot take the {} cones of this subproblem", c.kind()),
                )));
            }
            Ok(Box::new(FixedWingTracker::new(settings.scp, backend)))
        }
    }
}

/// The quadrotor tracker `settings` describe.
///
/// # Errors
/// [`TrackError`] when the settings are invalid or the pair cannot work.
pub fn make_tracker(settings: &TrackerSettings) -> Result<Box<dyn TrackingSolver>, TrackError> {
    settings.validate()?;
    let backend = settings.backend.create(settings.solver);
    let (prune, m) = (settings.prune, settings.soft_penalty);
    Ok(match settings.formulation {
        FormulationKind::Socp => {
            let t = ConicTracker::new(QuadrotorSocp::default(), backend, prune, m);
            match settings.qp_backend {
                Some(q) if q != settings.backend => Box::new(t.with_qp_backend(q.create(settings.solver))),
                _ => Box::new(t),
            }
        }
        FormulationKind::Sdp => Box::new(ConicTracker::new(QuadrotorSdp::default(), backend, prune, m)),
        FormulationKind::Qp => Box::new(ConicTracker::new(QuadrotorQp::new(settings.qp_facets), backend, prune, m)),
    })
}
