//! What decides the plans: the controller, apart from the world.
//!
//! The world ([`crate::Simulation`]) holds the truth: targets, agent
//! states, sensing, noise, dynamics, metrics and records. A
//! [`Controller`] decides, each step, what every agent in the team plans,
//! in two phases the world calls in order:
//!
//! 1. [`Controller::assign`]: the assignment layer, if the controller has
//!    one, updates the partition from the agents' observations (a
//!    controller without one leaves the partition as it is; the world
//!    still records it);
//! 2. then the world hands tracks over between regions (estimation),
//!    sets the collision-avoidance commands, and calls
//!    [`Controller::plan`], which writes every agent's
//!    [`AgentRuntime::plan`].
//!
//! Three controllers come with swarmtrack, two of them the thesis's
//! method: [`crate::MemberTeam`], one [`crate::Member`] per agent (the
//! type a fleet process runs), each exchanging its region with its
//! neighbours and solving its own tracking problem; [`TwoLayer`], an
//! [`AssignmentAlgorithm`] computed for the team as a whole and each
//! agent's own tracking problem; and
//! [`crate::baseline::CentralisedBaseline`], the joint planner of Chapter
//! 4. A scenario names one of them (`algorithm = "sync"` or `"gossip"` the
//! first, `"lloyd"` the second, `"centralised"` the third); the builder's
//! [`crate::SimulationBuilder::assignment`] puts a caller's algorithm in a
//! `TwoLayer`, and [`crate::SimulationBuilder::controller`] takes a
//! caller's own controller instead.

use crate::simulation::{AgentRuntime, TrackingInputs};
use rayon::prelude::*;
use swarmtrack_assign::{AssignContext, AssignmentAlgorithm, ExchangeStats, Partition};
use swarmtrack_core::Vec2;

/// What a controller's planning phase sees and writes.
pub struct Team<'a> {
    /// Every agent (those out of the team too: see `inputs.active`); the
    /// controller writes each one's [`AgentRuntime::plan`].
    pub agents: &'a mut [AgentRuntime],
    /// What an agent's own tracking step reads of the team: the regions
    /// after this step's assignment, positions, centroids, settings.
    pub inputs: TrackingInputs<'a>,
    /// The true target positions at `k`. The thesis's controllers plan on
    /// what the agents observe; the centralised baseline of Chapter 4
    /// assumes every target known.
    pub truth: &'a [Vec2],
    /// `W_max` of the scenario's targets (the worst case (7.8) assumes it).
    pub w_max: f64,
    /// The scenario's thread pool (`threads`), for planning agents in
    /// parallel; `None` plans them in turn. Either gives the same plans.
    pub pool: Option<&'a rayon::ThreadPool>,
}

impl Team<'_> {
    /// Every agent's own tracking step ([`AgentRuntime::plan_step`]), in
    /// parallel on the pool when there is one.
    pub fn plan_each(&mut self) {
        let inputs = &self.inputs;
        match self.pool {
            Some(pool) => pool.install(|| {
                self.agents.par_iter_mut().enumerate().for_each(|(i, a)| a.plan_step(i, inputs));
            }),
            None => self.agents.iter_mut().enumerate().for_each(|(i, a)| a.plan_step(i, inputs)),
        }
    }
}

/// How a planning phase went, for the record.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Planned {
    /// The plans came from one joint solve, whose time is the step's:
    /// the record's `tp_solve_time_total_s` is then that time, not the sum
    /// over agents.
    pub joint: bool,
}

/// Decides the plans of the team (module docs).
pub trait Controller: Send {
    /// The controller's name (for a two-layer team, its assignment
    /// algorithm's).
    fn name(&self) -> &'static str;

    /// Phase 1: the assignment layer. The default has none: the partition
    /// stays as it is and nothing is exchanged.
    fn assign(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        let _ = (partition, ctx);
        ExchangeStats::default()
    }

    /// The partition was edited between steps (departure, arrival, swap):
    /// see [`AssignmentAlgorithm::membership_changed`]. Default: nothing.
    fn membership_changed(&mut self, partition: &Partition, changed: &[usize], active: &[bool]) {
        let _ = (partition, changed, active);
    }

    /// Phase 2: every agent's plan for this step.
    fn plan(&mut self, team: &mut Team<'_>) -> Planned;

    /// Whether the plans follow the partition: a figure then draws the
    /// regions, otherwise each target in the colour of its closest agent.
    fn follows_partition(&self) -> bool {
        true
    }

    /// The agents' tracking solvers, in agent order, when this controller
    /// took them over from the world's runtimes ([`crate::MemberTeam`]
    /// does); called when the simulation replaces it
    /// ([`crate::Simulation::set_assignment`]). A controller that wraps
    /// another passes the call on. Default: none.
    fn hand_back_trackers(&mut self) -> Vec<Box<dyn swarmtrack_track::TrackingSolver>> {
        Vec::new()
    }
}

/// The thesis's two-layer method: an assignment algorithm updates the
/// regions, then every agent solves its own tracking problem for the
/// targets it observes inside its region (Algorithms 4 and 5).
pub struct TwoLayer {
    assignment: Box<dyn AssignmentAlgorithm>,
}

impl TwoLayer {
    /// The two-layer team on `assignment`.
    pub fn new(assignment: Box<dyn AssignmentAlgorithm>) -> Self {
        Self { assignment }
    }
}

impl Controller for TwoLayer {
    fn name(&self) -> &'static str {
        self.assignment.name()
    }

    fn assign(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        self.assignment.step(partition, ctx)
    }

    fn membership_changed(&mut self, partition: &Partition, changed: &[usize], active: &[bool]) {
        self.assignment.membership_changed(partition, changed, active);
    }

    fn plan(&mut self, team: &mut Team<'_>) -> Planned {
        team.plan_each();
        Planned::default()
    }
}
