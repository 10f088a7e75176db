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
use swarmtrack_solvers::{BackendKind, ConeKind, ConicBackend, SolverSettings};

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

    /// [`TrackingSolver::solve`] into `plan`: the same plan, written into
    /// one whose buffers a solver may reuse, so that planning step after
    /// step allocates nothing (the simulator's tracking path calls this).
    /// The default solves and moves the plan in; on an error `plan` is
    /// left as it was.
    ///
    /// # Errors
    /// As [`TrackingSolver::solve`].
    fn solve_into(&mut self, problem: &LocalProblem, plan: &mut Plan) -> Result<(), TrackError> {
        *plan = self.solve(problem)?;
        Ok(())
    }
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

    /// The cone kinds the formulation emits: its type's own declaration
    /// ([`crate::ConicFormulation::cones`]).
    pub fn cones(&self) -> &'static [ConeKind] {
        match self {
            FormulationKind::Socp => QuadrotorSocp::CONES,
            FormulationKind::Sdp => QuadrotorSdp::CONES,
            FormulationKind::Qp => QuadrotorQp::CONES,
        }
    }

    /// Whether the formulation can run on `backend` (every cone it emits is
    /// one the back-end takes in this build).
    pub fn works_with(&self, backend: BackendKind) -> bool {
        self.cones().iter().all(|c| backend.cones().contains(c))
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
            let backend = kind.create(settings.solver);
            if let Some(c) = settings.scp.subproblem.cones().iter().find(|c| !backend.cones().contains(c)) {
                return Err(TrackError::Invalid(ConfigError::new(
                    "scp.subproblem",
                    format!("back-end `{kind}` cannot take the {} cones of this subproblem", c.as_str()),
                )));
            }
            Ok(Box::new(FixedWingTracker::new(settings.scp, backend)))
        }
        AgentModel::Custom(m) => Err(TrackError::UnsupportedModel {
            formulation: "any built-in",
            model: m.0.name(),
            supported: "a tracking solver of the vehicle's own, given with it to the simulation's builder",
        }),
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
            with_scenario_qp_backend(ConicTracker::new(QuadrotorSocp::default(), backend, prune, m), settings)
        }
        FormulationKind::Sdp => Box::new(ConicTracker::new(QuadrotorSdp::default(), backend, prune, m)),
        FormulationKind::Qp => Box::new(ConicTracker::new(QuadrotorQp::new(settings.qp_facets), backend, prune, m)),
    })
}

impl crate::quadrotor::ConicFormulation for Box<dyn crate::quadrotor::ConicFormulation> {
    fn name(&self) -> &'static str {
        self.as_ref().name()
    }

    fn cones(&self) -> &'static [ConeKind] {
        self.as_ref().cones()
    }

    fn select(&mut self, tp: &crate::quadrotor::QuadrotorTp, prune: bool) {
        self.as_mut().select(tp, prune);
    }

    fn selected(&self) -> usize {
        self.as_ref().selected()
    }

    fn build(
        &mut self,
        tp: &crate::quadrotor::QuadrotorTp,
        soft: bool,
        penalty: f64,
        out: &mut swarmtrack_solvers::ConicProblem,
    ) {
        self.as_mut().build(tp, soft, penalty, out);
    }

    fn inputs(&self, tp: &crate::quadrotor::QuadrotorTp, x: &[f64], out: &mut Vec<f64>) {
        self.as_ref().inputs(tp, x, out);
    }
}

impl FormulationKind {
    /// A fresh instance of this formulation, boxed (`qp_facets` for `qp`).
    pub fn create(&self, settings: &TrackerSettings) -> Box<dyn crate::quadrotor::ConicFormulation> {
        match self {
            FormulationKind::Socp => Box::new(QuadrotorSocp::default()),
            FormulationKind::Sdp => Box::new(QuadrotorSdp::default()),
            FormulationKind::Qp => Box::new(QuadrotorQp::new(settings.qp_facets)),
        }
    }
}

/// Checks that `backend` takes every cone kind in `emitted` (what
/// `formulation` declares it emits), naming the back-end field.
///
/// # Errors
/// [`TrackError::Invalid`] naming `solver.backend` and the missing cones.
pub fn check_pair(formulation: &str, emitted: &[ConeKind], backend: &dyn ConicBackend) -> Result<(), TrackError> {
    let missing: Vec<ConeKind> = emitted.iter().copied().filter(|c| !backend.cones().contains(c)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    Err(TrackError::Invalid(ConfigError::new(
        "solver.backend",
        format!(
            "back-end `{}` cannot take the {} cones `{formulation}` emits (it takes: {})",
            backend.name(),
            ConeKind::list(&missing),
            ConeKind::list(backend.cones())
        ),
    )))
}

/// `tracker` boxed, handing its quadratic programs to `settings.qp_backend`
/// when that names another back-end than `settings.backend`.
fn with_scenario_qp_backend<F: crate::quadrotor::ConicFormulation + 'static>(
    tracker: ConicTracker<F>,
    settings: &TrackerSettings,
) -> Box<dyn TrackingSolver> {
    match settings.qp_backend {
        Some(q) if q != settings.backend => Box::new(tracker.with_qp_backend(q.create(settings.solver))),
        _ => Box::new(tracker),
    }
}

/// [`make_tracker_for`] with either part replaced by the caller's own: a
/// quadrotor formulation (`formulation`; fixed-wings ignore it) and a conic
/// back-end (`backend`, which then solves every program: `qp_backend` is
/// not used). With neither, exactly [`make_tracker_for`]. The pair's cones
/// are checked from their declarations ([`crate::ConicFormulation::cones`],
/// [`ConicBackend::cones`]).
///
/// # Errors
/// [`TrackError::Invalid`] for invalid settings or a back-end that cannot
/// take the cones the formulation (or Algorithm 3's subproblem) emits.
pub fn make_tracker_with(
    model: &AgentModel,
    settings: &TrackerSettings,
    formulation: Option<Box<dyn crate::quadrotor::ConicFormulation>>,
    backend: Option<Box<dyn ConicBackend>>,
) -> Result<Box<dyn TrackingSolver>, TrackError> {
    if formulation.is_none() && backend.is_none() {
        return make_tracker_for(model, settings);
    }
    settings.validate()?;
    let (prune, m) = (settings.prune, settings.soft_penalty);
    match model {
        AgentModel::Quadrotor(_) => {
            let f = formulation.unwrap_or_else(|| settings.formulation.create(settings));
            match backend {
                Some(b) => {
                    check_pair(f.name(), f.cones(), b.as_ref())?;
                    Ok(Box::new(ConicTracker::new(f, b, prune, m)))
                }
                None => {
                    let b = settings.backend.create(settings.solver);
                    check_pair(f.name(), f.cones(), b.as_ref())?;
                    Ok(with_scenario_qp_backend(ConicTracker::new(f, b, prune, m), settings))
                }
            }
        }
        AgentModel::FixedWing(_) => {
            let Some(b) = backend else { return make_tracker_for(model, settings) };
            check_pair("scp.subproblem", settings.scp.subproblem.cones(), b.as_ref())?;
            Ok(Box::new(FixedWingTracker::new(settings.scp, b)))
        }
        AgentModel::Custom(_) => make_tracker_for(model, settings),
    }
}
