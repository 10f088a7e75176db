//! Building a simulation from a scenario with parts of the caller's own.
//!
//! A scenario names each part of the closed loop (the assignment algorithm,
//! the formulation and back-end of every tracking problem); the builder
//! takes any of them from the caller instead, so that a new algorithm,
//! formulation, back-end or whole tracking solver, written in another crate,
//! runs in the same world and is scored by the same metrics as the thesis's
//! method. What the scenario names is each part's default:
//! `Simulation::new(s)` is `Simulation::builder(s).build()`.
//!
//! ```
//! use swarmtrack_sim::{Simulation, library};
//! use swarmtrack_solvers::{BackendKind, SolverSettings};
//! let s = library::scenario("table-9-1-slow-quadrotor-gossip").unwrap();
//! // the qp formulation on a back-end the caller makes (here one of ours)
//! let mut sim = Simulation::builder(&s)
//!     .formulation(|settings| swarmtrack_track::FormulationKind::Qp.create(settings))
//!     .backend(|_, settings| BackendKind::DenseQp.create(settings.solver))
//!     .build()
//!     .unwrap();
//! let r = sim.step();
//! assert_eq!(r.failed, 0);
//! ```
//!
//! Precedence, per agent: a whole tracking solver ([`SimulationBuilder::tracker`])
//! replaces everything else; otherwise the formulation (quadrotors) and the
//! back-end are the caller's where given and the scenario's where not, and
//! the pair is checked from the cones each declares. A caller's back-end
//! solves every program of that agent (the scenario's `qp_backend` is not
//! used with it). The scenario itself must still be valid as written.

use crate::scenario::Scenario;
use crate::simulation::Simulation;
use swarmtrack_assign::AssignmentAlgorithm;
use swarmtrack_core::AgentModel;
use swarmtrack_core::error::ConfigError;
use swarmtrack_solvers::ConicBackend;
use swarmtrack_track::{ConicFormulation, TrackError, TrackerSettings, TrackingSolver, make_tracker_with};

/// Makes agent `i`'s whole tracking solver for its vehicle model.
pub type TrackerFactory =
    Box<dyn FnMut(usize, &AgentModel, &TrackerSettings) -> Result<Box<dyn TrackingSolver>, TrackError>>;

/// Makes a quadrotor formulation (one per agent).
pub type FormulationFactory = Box<dyn FnMut(&TrackerSettings) -> Box<dyn ConicFormulation>>;

/// Makes agent `i`'s conic back-end.
pub type BackendFactory = Box<dyn FnMut(usize, &TrackerSettings) -> Box<dyn ConicBackend>>;

/// The parts a builder was given.
#[derive(Default)]
pub(crate) struct Parts {
    pub(crate) assignment: Option<Box<dyn AssignmentAlgorithm>>,
    tracker: Option<TrackerFactory>,
    formulation: Option<FormulationFactory>,
    backend: Option<BackendFactory>,
}

impl Parts {
    /// Agent `i`'s tracking solver, from the caller's parts where given.
    pub(crate) fn tracker(
        &mut self,
        i: usize,
        model: &AgentModel,
        settings: &TrackerSettings,
    ) -> Result<Box<dyn TrackingSolver>, ConfigError> {
        let named = |e: TrackError| match e {
            TrackError::Invalid(c) if c.field.starts_with("solver") => c,
            TrackError::Invalid(c) => ConfigError::new(format!("solver.{}", c.field), c.message),
            other => ConfigError::new("solver", other.to_string()),
        };
        if let Some(make) = &mut self.tracker {
            return make(i, model, settings).map_err(named);
        }
        if self.formulation.is_none() && self.backend.is_none() {
            // the scenario's own parts, as `Simulation::new` always made them
            return make_tracker_with(model, settings, None, None)
                .map_err(|e| ConfigError::new("solver", e.to_string()));
        }
        let formulation = self.formulation.as_mut().map(|f| f(settings));
        let backend = self.backend.as_mut().map(|b| b(i, settings));
        make_tracker_with(model, settings, formulation, backend).map_err(named)
    }
}

/// A simulation under construction (module docs).
pub struct SimulationBuilder {
    scenario: Scenario,
    parts: Parts,
}

impl SimulationBuilder {
    /// A builder whose every part is what `scenario` names.
    pub fn new(scenario: &Scenario) -> Self {
        Self { scenario: scenario.clone(), parts: Parts::default() }
    }

    /// The assignment algorithm (instead of `algorithm`). It starts from the
    /// scenario's initial partition; the centralised baseline, if the
    /// scenario names it, still plans jointly.
    #[must_use]
    pub fn assignment(mut self, algorithm: Box<dyn AssignmentAlgorithm>) -> Self {
        self.parts.assignment = Some(algorithm);
        self
    }

    /// Every agent's whole tracking solver, made by `make(i, model,
    /// settings)` (instead of the scenario's formulation, back-end and SCP
    /// settings).
    #[must_use]
    pub fn tracker(
        mut self,
        make: impl FnMut(usize, &AgentModel, &TrackerSettings) -> Result<Box<dyn TrackingSolver>, TrackError> + 'static,
    ) -> Self {
        self.parts.tracker = Some(Box::new(make));
        self
    }

    /// The quadrotor formulation (instead of `solver.formulation`), one
    /// instance per quadrotor, solved by [`swarmtrack_track::ConicTracker`]
    /// with its softened re-solve.
    #[must_use]
    pub fn formulation(mut self, make: impl FnMut(&TrackerSettings) -> Box<dyn ConicFormulation> + 'static) -> Self {
        self.parts.formulation = Some(Box::new(make));
        self
    }

    /// The conic back-end of every agent's programs (instead of
    /// `solver.backend`), made by `make(i, settings)`.
    #[must_use]
    pub fn backend(mut self, make: impl FnMut(usize, &TrackerSettings) -> Box<dyn ConicBackend> + 'static) -> Self {
        self.parts.backend = Some(Box::new(make));
        self
    }

    /// The simulation.
    ///
    /// # Errors
    /// A [`ConfigError`] for an invalid scenario, a start that covers no
    /// target set, or parts that do not fit (a back-end that cannot take
    /// the formulation's cones names `solver.backend`).
    pub fn build(mut self) -> Result<Simulation, ConfigError> {
        Simulation::assemble(&self.scenario, &mut self.parts)
    }
}
