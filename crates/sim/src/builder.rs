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
//! The controller ([`SimulationBuilder::controller`], [`crate::controller`])
//! decides the plans from what the agents know; by default the two-layer
//! team on the scenario's (or the caller's) assignment algorithm, or the
//! centralised baseline when the scenario names it.
//!
//! Precedence, per agent: a whole tracking solver ([`SimulationBuilder::tracker`])
//! replaces everything else; otherwise the formulation (quadrotors) and the
//! back-end are the caller's where given and the scenario's where not, and
//! the pair is checked from the cones each declares. A caller's back-end
//! solves every program of that agent (the scenario's `qp_backend` is not
//! used with it). The scenario itself must still be valid as written.

use crate::baseline::CentralisedBaseline;
use crate::controller::{Controller, TwoLayer};
use crate::member_team::MemberTeam;
use crate::scenario::Scenario;
use crate::simulation::Simulation;
use crate::simulation::{AgentRuntime, TeamStart, take_tracker};
use swarmtrack_assign::{AssignmentAlgorithm, AssignmentKind};
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{AgentModel, CustomModel, RngStream, stream_rng};
use swarmtrack_solvers::ConicBackend;
use swarmtrack_track::{ConicFormulation, TrackError, TrackerSettings, TrackingSolver, make_tracker_with};

/// Makes agent `i`'s whole tracking solver for its vehicle model.
pub type TrackerFactory =
    Box<dyn FnMut(usize, &AgentModel, &TrackerSettings) -> Result<Box<dyn TrackingSolver>, TrackError>>;

/// Makes a quadrotor formulation (one per agent).
pub type FormulationFactory = Box<dyn FnMut(&TrackerSettings) -> Box<dyn ConicFormulation>>;

/// Makes agent `i`'s conic back-end.
pub type BackendFactory = Box<dyn FnMut(usize, &TrackerSettings) -> Box<dyn ConicBackend>>;

/// Makes agent `i`'s tracking solver for a custom vehicle.
pub type VehicleTrackerFactory = Box<dyn FnMut(usize, &TrackerSettings) -> Box<dyn TrackingSolver>>;

/// The parts a builder was given.
#[derive(Default)]
pub(crate) struct Parts {
    assignment: Option<Box<dyn AssignmentAlgorithm>>,
    controller: Option<Box<dyn Controller>>,
    tracker: Option<TrackerFactory>,
    formulation: Option<FormulationFactory>,
    backend: Option<BackendFactory>,
    vehicle: Option<(CustomModel, VehicleTrackerFactory)>,
}

impl Parts {
    /// The controller: the caller's, or the two-layer team on the caller's
    /// assignment algorithm, or what the scenario names: for `sync` and
    /// `gossip` the team of members of `start` ([`MemberTeam`]), for
    /// `lloyd` the two-layer team on it, for `centralised` the baseline.
    /// The team of members takes the trackers of the world's runtimes
    /// `agents` over (each agent has one tracker, its member's).
    pub(crate) fn controller(
        &mut self,
        start: &TeamStart,
        agents: &mut [AgentRuntime],
    ) -> Result<Box<dyn Controller>, ConfigError> {
        let s = &start.scenario;
        match (self.controller.take(), self.assignment.take()) {
            (Some(_), Some(_)) => Err(ConfigError::new(
                "assignment",
                "a caller's controller replaces the two-layer team, and with it the assignment algorithm; \
                 give the algorithm to the controller instead",
            )),
            (Some(c), None) => Ok(c),
            (None, Some(a)) => Ok(Box::new(TwoLayer::new(a))),
            (None, None) => {
                let network =
                    swarmtrack_core::SimulatedNetwork::new(&s.network, stream_rng(s.seed, RngStream::Network));
                if matches!(s.algorithm, AssignmentKind::Sync | AssignmentKind::Gossip) {
                    let team = MemberTeam::new(start, Box::new(network), |i| {
                        agents
                            .get_mut(i)
                            .map(take_tracker)
                            .ok_or_else(|| ConfigError::new("agents.count", format!("no runtime for agent {i}")))
                    })?;
                    return Ok(Box::new(team));
                }
                match s.algorithm.create(s.gossip, Box::new(network), s.network.rounds_per_step) {
                    Some(a) => Ok(Box::new(TwoLayer::new(a))),
                    // no assignment layer named: the centralised baseline
                    None if self.vehicle.is_some() => Err(ConfigError::new(
                        "algorithm",
                        "the centralised baseline plans quadrotors and fixed-wings only; a custom vehicle needs an \
                         assignment algorithm or a controller of its own",
                    )),
                    None => Ok(Box::new(CentralisedBaseline::new(s.centralised, stream_rng(s.seed, RngStream::Study)))),
                }
            }
        }
    }

    /// Agent `i`'s vehicle model: the caller's, or the scenario's.
    pub(crate) fn model(&self, i: usize, s: &Scenario) -> AgentModel {
        match &self.vehicle {
            Some((m, _)) => AgentModel::Custom(*m),
            None => s.model_of(i),
        }
    }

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
        if let (AgentModel::Custom(_), Some((_, make))) = (model, &mut self.vehicle) {
            return Ok(make(i, settings));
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

    /// The two-layer team on this assignment algorithm (instead of
    /// `algorithm`, `centralised` included). It starts from the scenario's
    /// initial partition. Not with [`SimulationBuilder::controller`], which
    /// replaces the team as a whole.
    #[must_use]
    pub fn assignment(mut self, algorithm: Box<dyn AssignmentAlgorithm>) -> Self {
        self.parts.assignment = Some(algorithm);
        self
    }

    /// Every agent flies `model`, a vehicle of the caller's own
    /// ([`swarmtrack_core::VehicleDynamics`]), instead of the scenario's
    /// (`agents.model`, `agents.models`), planned by the tracking solvers
    /// `tracker(i, settings)` makes (unless [`SimulationBuilder::tracker`]
    /// gives whole solvers). The scenario's ranges, placement, targets and
    /// the rest apply as written. Not with `collision.enabled` (Algorithm 6
    /// commands the built-in vehicles' altitude) nor the centralised
    /// baseline, which plans the built-in vehicles only: both are refused
    /// at build, naming the field.
    #[must_use]
    pub fn vehicle(
        mut self,
        model: CustomModel,
        tracker: impl FnMut(usize, &TrackerSettings) -> Box<dyn TrackingSolver> + 'static,
    ) -> Self {
        self.parts.vehicle = Some((model, Box::new(tracker)));
        self
    }

    /// The controller that decides the plans ([`crate::controller`]),
    /// instead of the one the scenario names (the two-layer team on its
    /// `algorithm`, or the centralised baseline). The agents' tracking
    /// solvers are still made (from the scenario or the caller's parts) and
    /// are the controller's to use through [`crate::controller::Team`].
    #[must_use]
    pub fn controller(mut self, controller: Box<dyn Controller>) -> Self {
        self.parts.controller = Some(controller);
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

    /// The team's start as every process computes it
    /// ([`crate::simulation::TeamStart`]), with the builder's vehicle.
    ///
    /// # Errors
    /// A [`ConfigError`] for an invalid scenario, or a start that covers no
    /// target set.
    pub fn start(&self) -> Result<crate::simulation::TeamStart, ConfigError> {
        crate::simulation::TeamStart::draw(&self.scenario, &self.parts)
    }

    /// Agent `id` of the team as its own process runs it
    /// ([`crate::member::Member`]): on `start` (from
    /// [`SimulationBuilder::start`]), with the team `alive`, planned by the
    /// tracking solver the builder's parts make for it.
    ///
    /// # Errors
    /// A [`ConfigError`] naming `id` or `alive` (see
    /// [`crate::member::Member::new`]), or the solver's field.
    pub fn member(
        mut self,
        start: &crate::simulation::TeamStart,
        id: usize,
        alive: Vec<bool>,
    ) -> Result<crate::member::Member, ConfigError> {
        let Some(model) = start.models.get(id) else {
            return Err(ConfigError::new("id", format!("no agent {id} in a team of {}", start.models.len())));
        };
        let tracker = self.parts.tracker(id, model, &start.scenario.solver)?;
        crate::member::Member::new(start, id, alive, tracker)
    }

    /// The simulation.
    ///
    /// # Errors
    /// A [`ConfigError`] for an invalid scenario, a start that covers no
    /// target set, or parts that do not fit (a back-end that cannot take
    /// the formulation's cones names `solver.backend`).
    pub fn build(mut self) -> Result<Simulation, ConfigError> {
        if self.parts.vehicle.is_some() && self.scenario.collision.enabled {
            return Err(ConfigError::new(
                "collision.enabled",
                "collision avoidance (Algorithm 6) commands the built-in vehicles' altitude; a custom vehicle \
                 has none to command: disable it, or avoid collisions in a controller of your own",
            ));
        }
        Simulation::assemble(&self.scenario, &mut self.parts)
    }
}
