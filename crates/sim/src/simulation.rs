//! The closed loop of Algorithms 4 and 5 (DESIGN.md, "Data flow").
//!
//! One step `k`:
//! 0. events due at `k` (departures, arrivals, swaps; [`crate::events`]);
//! 1. sensing (2.15): each agent observes the targets within its range;
//! 2. assignment: the regions are updated from the agents' centroids (6.13)
//!    by the scenario's algorithm;
//! 3. tracking: each agent solves its own problem for the targets it
//!    observes inside its region (the region's centroid steers an agent with
//!    none);
//!    collision avoidance (Algorithm 6) first sets each agent's vertical
//!    command;
//! 4. metrics and the trace record of step `k`;
//! 5. each agent applies the first input of its plan (and a fixed-wing its
//!    vertical command); targets move.
//!
//! An agent out of the team (departed) keeps its slot: an empty region, no
//! sensing, no plan, no part in the metrics; its position stays where it
//! left.

use crate::events::EventKind;
use crate::manoeuvre::{Manoeuvre, Vertical};
use crate::record::{PhaseTimes, StepRecord};
use crate::scenario::{Placement, RecordDetail, Scenario, StartCoverage};
use crate::trace_event::{TraceEvent, TraceEventCause, TraceEventKind, TraceEventRefusal};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::iter::{IndexedParallelIterator, IntoParallelRefIterator, IntoParallelRefMutIterator, ParallelIterator};
use std::time::Instant;
use swarmtrack_assign::{AssignContext, AssignmentAlgorithm, ExchangeStats, Partition, RegionIndex, membership};
use swarmtrack_core::buffer::keep_room;
use swarmtrack_core::cost::{PlannedPath, closest_agent_sum_indexed, horizon_cost_indexed};
use swarmtrack_core::coverage::covered_mask_indexed;
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{
    AgentModel, AgentState, Area, FixedWingState, Observation, PointGrid, QuadrotorState, RngStream, TargetSet, Vec2,
    Vec3, sense_indexed, stream_rng,
};
use swarmtrack_track::{LocalProblem, Plan, PlanStatus, TrackingSolver};

/// What every process of a team computes alike from its scenario before
/// the first step: the scenario as resolved (a recording's start,
/// `w_max = "auto"`'s value), the targets, the agents' models, ranges,
/// power weights and start states (explicit, or drawn from the seed until
/// the start covers every target), and the initial power-Voronoi partition
/// of their ground positions (Remark 6). [`Simulation`] builds every
/// agent on it; a fleet process builds one ([`crate::member::Member`]).
pub struct TeamStart {
    /// The scenario as resolved.
    pub scenario: Scenario,
    /// The recording the targets replay, if any.
    pub replay: Option<crate::recorded::Replay>,
    /// The targets at `k = 0`.
    pub targets: TargetSet,
    /// Every agent's vehicle model.
    pub models: Vec<AgentModel>,
    /// Every agent's sensing range `R^i`.
    pub ranges: Vec<f64>,
    /// Every agent's power weight (0: Voronoi).
    pub weights: Vec<f64>,
    /// Every agent's start state.
    pub states: Vec<AgentState>,
    /// The initial partition.
    pub partition: Partition,
}

impl TeamStart {
    /// The start of `scenario` with the builder's models.
    pub(crate) fn draw(scenario: &Scenario, parts: &crate::builder::Parts) -> Result<Self, ConfigError> {
        scenario.validate()?;
        let (resolved, replay) = crate::recorded::resolve(scenario)?;
        let s = &resolved;
        let area = s.area;
        let tparams = s.targets.params();
        let targets = match (&replay, &s.targets.positions) {
            (Some(r), _) => r.initial(&area, tparams, s.steps),
            (None, Some(p)) => TargetSet::new(p.iter().map(|t| Vec2::new(t[0], t[1])).collect(), tparams),
            (None, None) => {
                let mut rng = stream_rng(s.seed, RngStream::Targets);
                TargetSet::uniform(s.targets.count(), &area, tparams, &mut rng)
            }
        };
        // the start must cover the targets present at k = 0
        let start_targets = targets.present_positions();
        let n = s.agents.count();
        let range = s.sensing.range;
        let ranges: Vec<f64> = (0..n).map(|i| s.range_of(i)).collect();
        let weights: Vec<f64> = ranges.iter().map(|r| s.power.weight(*r)).collect();
        let models: Vec<AgentModel> = (0..n).map(|i| parts.model(i, s)).collect();
        // a start must keep every target covered at k = 0 and k = 1, which
        // no plan can change: the target may move W_max dt, a fixed-wing
        // flies V_M dt straight on (a quadrotor starts at rest); with the
        // two-step worst case, the target's second step too, so that the
        // first tracking problem starts as feasible as the later ones
        let steps = s.tracking.worst_case.steps();
        let margins: Vec<f64> = models
            .iter()
            .map(|m| {
                let own = match m {
                    AgentModel::Quadrotor(_) => 0.0,
                    AgentModel::FixedWing(p) => p.speed,
                    // it may start moving: its full speed
                    AgentModel::Custom(c) => c.0.max_ground_speed(),
                };
                (steps * tparams.worst_case_speed() + own) * s.tracking.dt
            })
            .collect();
        let fixed_altitude = |i: usize| match models[i] {
            AgentModel::FixedWing(p) => Some(p.altitude),
            AgentModel::Quadrotor(_) => None,
            AgentModel::Custom(c) => c.0.fixed_altitude(),
        };
        let positions: Vec<Vec3> = match &s.agents.positions {
            Some(p) => {
                p.iter().enumerate().map(|(i, x)| Vec3::new(x[0], x[1], fixed_altitude(i).unwrap_or(x[2]))).collect()
            }
            None => {
                let mut rng = stream_rng(s.seed, RngStream::Placement);
                let [lo, hi] = s.start_altitudes();
                let mut found = None;
                for _ in 0..s.agents.placement_attempts {
                    let mut draw = draw_start(n, &area, [lo, hi], s.agents.placement, s.agents.jitter, &mut rng);
                    for (i, p) in draw.iter_mut().enumerate() {
                        if let Some(h) = fixed_altitude(i) {
                            p.z = h;
                        }
                    }
                    if start_covers(&area, &draw, &start_targets, &ranges, &weights, &margins, s.agents.start_coverage)
                    {
                        found = Some(draw);
                        break;
                    }
                }
                found.ok_or_else(|| {
                        ConfigError::new(
                            "agents",
                            format!(
                                "no random start of {n} agents covers all {} targets within range {range} \
                                 (less the margin (W_max + V_M) dt, up to {:.3}) after {} draws; give agents.positions, \
                                 more agents or a larger sensing.range",
                                start_targets.len(),
                                margins.iter().copied().fold(0.0, f64::max),
                                s.agents.placement_attempts
                            ),
                        )
                    })?
            }
        };
        let mut heading_rng = stream_rng(s.seed, RngStream::Headings);
        let headings: Vec<f64> = (0..n)
            .map(|i| match &s.agents.headings {
                Some(h) => h[i],
                None => heading_rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            })
            .collect();
        let ground: Vec<Vec2> = positions.iter().map(|p| Vec2::new(p.x, p.y)).collect();
        let partition = Partition::power(&area, &ground, &weights);
        let states: Vec<AgentState> = positions
            .iter()
            .enumerate()
            .map(|(i, p)| match models[i] {
                AgentModel::Quadrotor(_) => {
                    AgentState::Quadrotor(QuadrotorState { position: *p, velocity: Vec3::zeros() })
                }
                AgentModel::FixedWing(f) => AgentState::FixedWing {
                    state: FixedWingState { position: Vec2::new(p.x, p.y), heading: headings[i] },
                    altitude: f.altitude,
                },
                AgentModel::Custom(c) => AgentState::Custom(c.0.initial(*p, headings[i])),
            })
            .collect();
        Ok(TeamStart { scenario: resolved, replay, targets, models, ranges, weights, states, partition })
    }
}

/// One agent in the simulator: its state, its tracking workspace and what
/// it saw and planned this step.
pub struct AgentRuntime {
    /// Current state.
    pub state: AgentState,
    /// Vehicle model.
    pub model: AgentModel,
    /// Sensing range `R^i`.
    pub range: f64,
    /// Power weight of its region (0: Voronoi).
    pub weight: f64,
    /// The last plan.
    pub plan: Plan,
    /// Its tracking solver; with a team of members it is the member's, and
    /// this one is [`HeldByMember`] until the team hands it back.
    tracker: Box<dyn TrackingSolver>,
    problem: LocalProblem,
    pub(crate) observations: Vec<Observation>,
    /// Per observation, its track's velocity and position deviation (when
    /// filtered and tracked).
    pub(crate) estimates: Vec<Option<(Vec2, f64)>>,
    /// Identities of the targets this agent constrained last step (tracked
    /// or escorted), sorted.
    covered_ids: Vec<usize>,
    /// Where this step's are gathered before they replace `covered_ids`.
    covering: Vec<usize>,
    /// This step's collision-avoidance command.
    vertical: Vertical,
}

/// The tracking solver an agent's runtime holds while its member plans
/// with the real one ([`crate::MemberTeam`] takes the trackers over, so an
/// agent has one, not two). Asked to solve, it says so: the plan fails with
/// that reason in the record, never silently.
pub struct HeldByMember;

impl TrackingSolver for HeldByMember {
    fn name(&self) -> &'static str {
        "held by its member"
    }

    fn solve(&mut self, _: &LocalProblem) -> Result<Plan, swarmtrack_track::TrackError> {
        Err(swarmtrack_track::TrackError::Invalid(ConfigError::new(
            "controller",
            "this agent's tracking solver is held by its member in a team of members; a controller that plans \
             the world's runtimes needs the trackers handed back (Controller::hand_back_trackers)",
        )))
    }
}

/// Takes agent `a`'s tracking solver, leaving [`HeldByMember`] in its place.
pub(crate) fn take_tracker(a: &mut AgentRuntime) -> Box<dyn TrackingSolver> {
    std::mem::replace(&mut a.tracker, Box::new(HeldByMember))
}

impl AgentRuntime {
    /// Targets in this step's tracking problem (observed inside the own
    /// region), not counting escorted ones.
    pub fn tracked(&self) -> usize {
        self.problem.targets.len()
    }

    /// Targets escorted this step (kept in the coverage constraint only).
    pub fn escorted(&self) -> usize {
        self.problem.escort.len()
    }
}

/// From this many agents sensing runs on the simulation's thread pool
/// (when there is one and there is no noise to draw).
pub const PARALLEL_SENSING_FROM: usize = 64;

/// From this many agents the assignment step runs inside the simulation's
/// thread pool (when there is one), where an algorithm that works in
/// parallel finds it; below it moving onto the pool costs more than the
/// step could save.
pub const PARALLEL_ASSIGNMENT_FROM: usize = 64;

/// What sensing (2.15) needs of the world, for one agent at a time.
struct SensingWorld<'a> {
    scenario: &'a Scenario,
    targets: &'a [Vec2],
    grid: &'a PointGrid,
    /// Recorded targets: which are there.
    present: Option<&'a [bool]>,
    /// Whether observations are clipped to the footprint.
    clip: bool,
}

impl SensingWorld<'_> {
    /// Agent `a`'s observations of step `k`, and their positions in `obs`.
    fn sense(
        &self,
        a: &mut AgentRuntime,
        obs: &mut Vec<Vec2>,
        on: bool,
        rng: &mut ChaCha8Rng,
        candidates: &mut Vec<usize>,
    ) {
        obs.clear();
        if !on {
            a.observations.clear();
            return;
        }
        let sensing = swarmtrack_core::SensingParams { range: a.range, ..self.scenario.sensing };
        let x = a.state.position();
        sense_indexed(&x, self.targets, self.grid, &sensing, rng, candidates, &mut a.observations);
        if let Some(present) = self.present {
            a.observations.retain(|o| present[o.target]);
        }
        if self.clip {
            swarmtrack_core::sensing::clip_to_footprint(&x, a.range, &self.scenario.area, &mut a.observations);
        }
        obs.extend(a.observations.iter().map(|o| o.position));
    }
}

/// From this many targets the step's metrics walk the targets in chunks
/// on the simulation's thread pool (`threads` other than 1); below it the
/// pool costs more than it saves.
pub const PARALLEL_METRICS_FROM: usize = 4096;

/// A closed-loop simulation of one scenario.
pub struct Simulation {
    /// The scenario being run.
    pub scenario: Scenario,
    /// Index of the next step.
    pub k: usize,
    /// The agents.
    pub agents: Vec<AgentRuntime>,
    /// The true targets.
    pub targets: TargetSet,
    /// The current partition of `Q`.
    pub partition: Partition,
    controller: Box<dyn crate::controller::Controller>,
    /// Whether the last plans came from one joint solve.
    joint_plans: bool,
    rng_motion: ChaCha8Rng,
    rng_sensing: ChaCha8Rng,
    rng_actuation: ChaCha8Rng,
    rng_assign: ChaCha8Rng,
    observed: Vec<Vec<Vec2>>,
    weights: Vec<f64>,
    target_grid: PointGrid,
    candidates: Vec<usize>,
    pass_buffers: crate::target_pass::PassBuffers,
    /// Per agent, which of its observations lie in its region after the
    /// step's assignment, in blocks of 64
    /// ([`swarmtrack_assign::Region::contains_mask`]): the
    /// centroids (6.13) and the tracking problems read them.
    inside: Vec<Vec<u64>>,
    pool: Option<rayon::ThreadPool>,
    /// Whether each agent is in the team.
    pub active: Vec<bool>,
    /// Each departed agent's state when it left.
    departed: Vec<Option<AgentState>>,
    /// The endurance model's state (`[endurance]`): charges and returns.
    pub endurance: crate::events::Endurance,
    /// Collision-avoidance manoeuvres in progress.
    pub manoeuvres: Vec<Manoeuvre>,
    rng_events: ChaCha8Rng,
    verticals: Vec<Vertical>,
    /// Per-agent tracks and hand-overs (`estimation.mode = "filtered"`).
    pub estimator: Option<crate::estimation::Estimator>,
    /// Recorded targets (`targets.motion = "recorded"`): what places them.
    pub replay: Option<crate::recorded::Replay>,
    /// Targets present now and at the last step that moved more than
    /// `W_max dt` between them (recorded targets).
    targets_over_w_max: usize,
}

impl Simulation {
    /// Sets up the world of `scenario`: targets, agents (explicit, or drawn
    /// at random in `Q` at altitudes in the start band, redrawn from the
    /// same stream until every target is within range of some agent), the
    /// initial Voronoi partition of the agents' ground positions (Remark 6)
    /// and one tracker per agent.
    ///
    /// # Errors
    /// A [`ConfigError`] for an invalid scenario or when no random start
    /// covers every target.
    pub fn new(scenario: &Scenario) -> Result<Self, ConfigError> {
        Self::builder(scenario).build()
    }

    /// A builder for a simulation of `scenario` whose parts the caller may
    /// replace with their own: the assignment algorithm, the tracking
    /// solver, the quadrotor formulation, the conic back-end
    /// ([`crate::builder::SimulationBuilder`]). What the scenario names is
    /// the default of each; `Simulation::new(s)` is `builder(s).build()`.
    pub fn builder(scenario: &Scenario) -> crate::builder::SimulationBuilder {
        crate::builder::SimulationBuilder::new(scenario)
    }

    /// [`Simulation::new`] with the builder's parts.
    pub(crate) fn assemble(scenario: &Scenario, parts: &mut crate::builder::Parts) -> Result<Self, ConfigError> {
        let start = TeamStart::draw(scenario, parts)?;
        let mut agents = (0..start.states.len())
            .map(|i| {
                let (s, model) = (&start.scenario, start.models[i]);
                let tracker = parts.tracker(i, &model, &s.solver)?;
                Ok(AgentRuntime::new(s, start.states[i], model, start.ranges[i], start.weights[i], tracker))
            })
            .collect::<Result<Vec<_>, ConfigError>>()?;
        // a team of members takes the trackers over
        let controller = parts.controller(&start, &mut agents)?;
        let TeamStart { scenario: resolved, replay, targets, partition, .. } = start;
        let s = &resolved;
        let n = agents.len();
        let tparams = s.targets.params();
        Ok(Simulation {
            scenario: resolved.clone(),
            k: 0,
            replay,
            targets_over_w_max: 0,
            weights: agents.iter().map(|a| a.weight).collect(),
            observed: vec![Vec::new(); agents.len()],
            agents,
            targets,
            partition,
            controller,
            joint_plans: false,
            rng_motion: stream_rng(s.seed, RngStream::TargetMotion),
            rng_sensing: stream_rng(s.seed, RngStream::Sensing),
            rng_actuation: stream_rng(s.seed, RngStream::Actuation),
            rng_assign: stream_rng(s.seed, RngStream::Assignment),
            target_grid: PointGrid::default(),
            candidates: Vec::new(),
            pass_buffers: Default::default(),
            inside: Vec::new(),
            pool: match s.threads {
                1 => None,
                t => rayon::ThreadPoolBuilder::new().num_threads(t).build().ok(),
            },
            active: vec![true; n],
            departed: vec![None; n],
            endurance: crate::events::Endurance::new(s.endurance, n),
            manoeuvres: Vec::new(),
            rng_events: stream_rng(s.seed, RngStream::Events),
            verticals: Vec::new(),
            estimator: (s.estimation.mode != crate::estimation::EstimationMode::Raw).then(|| {
                crate::estimation::Estimator::new(
                    s.estimation,
                    n,
                    &tparams,
                    s.tracking.dt,
                    s.sensing.noise,
                    &s.network,
                    stream_rng(s.seed, RngStream::Handover),
                )
                .clip_to((s.sensing.clip && s.sensing.noise > 0.0).then_some(s.area))
            }),
        })
    }

    /// Whether the scenario's steps have all run.
    pub fn finished(&self) -> bool {
        self.k >= self.scenario.steps
    }

    /// Replaces the controller with the two-layer team on an assignment
    /// algorithm of the caller's own (see `examples/out_of_tree`);
    /// everything else, the partition included, stays as set up. Call it
    /// before the first step for a run that is the new algorithm's from
    /// the start ([`Simulation::builder`] does this at construction).
    pub fn set_assignment(&mut self, algorithm: Box<dyn AssignmentAlgorithm>) {
        // the trackers a team of members held plan for the two-layer team
        let trackers = self.controller.hand_back_trackers();
        for (a, tracker) in self.agents.iter_mut().zip(trackers) {
            a.tracker = tracker;
        }
        self.controller = Box::new(crate::controller::TwoLayer::new(algorithm));
    }

    /// Replaces the controller in use with `wrap(controller)`: a
    /// controller of the caller's that keeps the one the scenario (or the
    /// builder) made inside it, for example to log, time or check what it
    /// does at each phase. Call it before the first step for a run that is
    /// the wrapper's from the start.
    pub fn wrap_controller(
        &mut self,
        wrap: impl FnOnce(Box<dyn crate::controller::Controller>) -> Box<dyn crate::controller::Controller>,
    ) {
        // held for the length of the call only, never stepped
        struct Unset;
        impl crate::controller::Controller for Unset {
            fn name(&self) -> &'static str {
                "unset"
            }
            fn plan(&mut self, _: &mut crate::controller::Team<'_>) -> crate::controller::Planned {
                crate::controller::Planned::default()
            }
        }
        let inner = std::mem::replace(&mut self.controller, Box::new(Unset));
        self.controller = wrap(inner);
    }

    /// The name of the controller in use: a two-layer team's is its
    /// assignment algorithm's.
    pub fn assignment_name(&self) -> &'static str {
        self.controller.name()
    }

    /// The controller in use.
    pub fn controller(&self) -> &dyn crate::controller::Controller {
        self.controller.as_ref()
    }

    /// The estimation counts and, when `estimation.metrics`, what the
    /// agents planned on against the truth (`plan`).
    fn estimation_record(&self, mut r: StepRecord, plan: Option<crate::estimation::PlanMetrics>) -> StepRecord {
        if let Some(e) = &self.estimator {
            let st = e.step();
            r.handovers = st.handovers;
            r.handover_bytes = st.handover_bytes;
            r.handovers_lost = st.handovers_lost;
            r.tracks_started = st.started;
            r.tracks_lost = st.lost;
            r.associations = st.associations;
            r.association_errors = st.association_errors;
        }
        if let Some(p) = plan {
            // a slot's index among the targets present (the trace's `targets`)
            let mut index = vec![None; self.targets.len()];
            for (i, q) in self.targets.present_slots().into_iter().enumerate() {
                index[q] = Some(i);
            }
            r.estimates = p
                .planned
                .iter()
                .map(|a| {
                    a.iter()
                        .map(|(q, e)| crate::record::TrackEstimate { target: index[*q], position: [e.x, e.y] })
                        .collect()
                })
                .collect();
            r.estimate_rmse = p.rmse;
            r.ospa = Some(p.ospa);
            r.gospa = Some(p.gospa);
            r.targets_off_plan = Some(p.off_plan);
            r.targets_planned_elsewhere = Some(p.elsewhere);
        }
        r
    }

    /// Number of agents in the team now.
    pub fn team_size(&self) -> usize {
        self.active.iter().filter(|a| **a).count()
    }

    /// Applies the scenario's events due at step `k`, in file order, then
    /// the endurance model's arrivals and departures, and tells the
    /// assignment algorithm which regions changed. Returns what happened,
    /// for the trace.
    fn apply_events(&mut self) -> Vec<TraceEvent> {
        let k = self.k;
        let due: Vec<crate::events::Event> = self.scenario.events.iter().filter(|e| e.step == k).cloned().collect();
        let mut notes = Vec::new();
        let mut changed = Vec::new();
        for e in due {
            let j = e.agent;
            match e.kind {
                EventKind::Depart if self.active[j] => notes.push(self.depart(j, &mut changed)),
                EventKind::Arrive if !self.active[j] => notes.push(self.arrive(j, e.position, &mut changed)),
                EventKind::SwapRegions => {
                    let w = e.with.unwrap_or(j);
                    let swap = TraceEvent::new(TraceEventKind::SwapRegions, j).with(w);
                    if w == j {
                        notes.push(swap.refused(TraceEventRefusal::SameAgent));
                        continue;
                    }
                    if !self.active[j] || !self.active[w] {
                        notes.push(swap.refused(TraceEventRefusal::NotInTeam));
                        continue;
                    }
                    self.partition.regions.swap(j, w);
                    changed.extend([j, w]);
                    notes.push(swap);
                }
                EventKind::Depart => {
                    notes.push(TraceEvent::new(TraceEventKind::Depart, j).refused(TraceEventRefusal::NotInTeam));
                }
                EventKind::Arrive => {
                    notes.push(TraceEvent::new(TraceEventKind::Arrive, j).refused(TraceEventRefusal::InTeam));
                }
            }
        }
        if self.scenario.endurance.enabled {
            self.apply_endurance(&mut notes, &mut changed);
        }
        if !changed.is_empty() {
            changed.sort_unstable();
            changed.dedup();
            self.controller.membership_changed(&self.partition, &changed, &self.active);
        }
        notes
    }

    /// The endurance model at the start of step `k` (module docs of
    /// [`crate::events`]): agents due back arrive with a full charge, then
    /// agents out of charge depart; then every agent in the team uses one
    /// step of charge.
    fn apply_endurance(&mut self, notes: &mut Vec<TraceEvent>, changed: &mut Vec<usize>) {
        let k = self.k;
        for j in self.endurance.returning(k, &self.active) {
            let note = self.arrive(j, None, changed).cause(TraceEventCause::Refuelled);
            if note.took_effect() {
                self.endurance.refuelled(j);
            }
            notes.push(note);
        }
        for j in 0..self.agents.len() {
            if !self.endurance.out_of_charge(j, &self.active) {
                continue;
            }
            if let Err(stay) = self.endurance.may_leave(j, &self.active) {
                notes.push(stay);
                continue;
            }
            let mut note = self.depart(j, changed).cause(TraceEventCause::OutOfCharge);
            if note.took_effect() {
                note.back_at = Some(self.endurance.left(j, k));
            }
            notes.push(note);
        }
        self.endurance.fly(&self.active);
    }

    /// Algorithm 7 for agent `j` (in the team): a random neighbour takes its
    /// region. Adds the changed regions to `changed` and says what happened,
    /// for the trace (refused when no agent can take the region: `j` stays).
    fn depart(&mut self, j: usize, changed: &mut Vec<usize>) -> TraceEvent {
        let event = TraceEvent::new(TraceEventKind::Depart, j);
        let rng = &mut self.rng_events;
        let receiver =
            membership::choose_receiver(&self.partition, j, &self.active, &mut |len| rng.random_range(0..len));
        let Some(i) = receiver else {
            return event.refused(TraceEventRefusal::NoReceiver);
        };
        membership::depart(&mut self.partition, j, i);
        self.active[j] = false;
        self.departed[j] = Some(self.agents[j].state);
        let a = &mut self.agents[j];
        a.plan = Plan::default();
        a.covered_ids.clear();
        a.observations.clear();
        self.observed[j].clear();
        self.manoeuvres.retain(|m| m.climber != j && m.holder != j);
        changed.extend([i, j]);
        event.with(i)
    }

    /// Algorithm 8 for agent `j` (departed): it enters at `position` (default
    /// where it left) and a random member's region is split in two. Adds the
    /// changed regions to `changed` and says what happened, for the trace
    /// (refused when the region is too small to split: `j` stays away).
    fn arrive(&mut self, j: usize, position: Option<[f64; 3]>, changed: &mut Vec<usize>) -> TraceEvent {
        let rng = &mut self.rng_events;
        let Some(i) = membership::choose_host(&self.partition, j, &self.active, &mut |len| rng.random_range(0..len))
        else {
            return TraceEvent::new(TraceEventKind::Arrive, j).refused(TraceEventRefusal::NoHost);
        };
        let before = self.departed[j].unwrap_or(self.agents[j].state);
        let entry = match position {
            Some(p) => Vec3::new(p[0], p[1], p[2]),
            None => before.position(),
        };
        let ground_i = self.agents[i].state.position();
        let ok = membership::arrive(
            &mut self.partition,
            i,
            j,
            &self.observed[i],
            Vec2::new(ground_i.x, ground_i.y),
            Vec2::new(entry.x, entry.y),
        );
        if !ok {
            return TraceEvent::new(TraceEventKind::Arrive, j).with(i).refused(TraceEventRefusal::RegionTooSmall);
        }
        // towards the centre of its new region, for a vehicle with a heading
        let entry_g = Vec2::new(entry.x, entry.y);
        let homeward = self.partition.regions[j].area_centroid().unwrap_or(self.scenario.area.centre()) - entry_g;
        let a = &mut self.agents[j];
        a.state = arrival_state(a.model, before, entry, homeward);
        a.plan = Plan::default();
        a.covered_ids.clear();
        self.active[j] = true;
        self.departed[j] = None;
        changed.extend([i, j]);
        TraceEvent::new(TraceEventKind::Arrive, j).with(i)
    }

    /// Runs step `k` and returns its record: [`Simulation::begin_step`]
    /// with the controller's plans, then [`Simulation::finish_step`].
    pub fn step(&mut self) -> StepRecord {
        let pending = self.begin_step(true);
        self.finish_step(pending)
    }

    /// The first half of step `k`: events, sensing and estimation,
    /// assignment, hand-overs, collision avoidance and, when `plan`, the
    /// controller's plans (otherwise every agent's plan is left empty, for
    /// a caller that sets them with [`Simulation::set_input`]). Between
    /// this and [`Simulation::finish_step`] a caller reads what the agents
    /// observed and planned (an environment's observation) and may replace
    /// plans; nothing of the truth has moved yet.
    pub fn begin_step(&mut self, plan: bool) -> PendingStep {
        let start = Instant::now();
        let mut clock = PhaseClock { last: start };
        let mut times = PhaseTimes::default();
        // 0. events due now
        let events = self.apply_events();
        times.events += clock.lap();
        // 1. sensing (and estimation)
        self.sense();
        times.sensing += clock.lap();
        if let Some(e) = &mut self.estimator {
            e.update(self.k, &mut self.agents, &mut self.observed, &self.active);
        }
        times.estimation += clock.lap();
        let s = &self.scenario;
        let dt = s.tracking.dt;

        // 2. assignment
        // Without an estimator the observations the centroids read are the
        // tracking problems' (an estimator's hand-over, after the
        // assignment, changes them): which lie in each region is found once
        // for both.
        let share_inside = self.estimator.is_none();
        let (stats, centroids) = {
            let mut ctx =
                AssignContext { observations: &self.observed, weights: &self.weights, rng: &mut self.rng_assign };
            // on the pool when there is one: an algorithm that works in
            // parallel (sync's levels of pairs) finds it there, any other
            // runs as it would on this thread
            let (controller, partition, inside) = (&mut self.controller, &mut self.partition, &mut self.inside);
            let on_pool = partition.len() >= PARALLEL_ASSIGNMENT_FROM;
            let mut assign = || {
                let stats = controller.assign(partition, &mut ctx);
                let centroids = if share_inside {
                    ctx.centroids_keeping_inside(partition, inside)
                } else {
                    inside.clear();
                    ctx.centroids(partition)
                };
                (stats, centroids)
            };
            match &self.pool {
                Some(pool) if on_pool => pool.install(assign),
                _ => assign(),
            }
        };
        let index = self.partition.index();
        times.assignment += clock.lap();
        if let Some(e) = &mut self.estimator {
            e.hand_over(&mut self.agents, &mut self.observed, &self.active, &self.partition, &index);
        }
        times.estimation += clock.lap();

        // 3. collision avoidance sets the vertical commands; then tracking:
        // targets observed inside the own region, each agent on its own (in
        // parallel when threads are configured: same results)
        if s.collision.enabled {
            let states: Vec<AgentState> = self.agents.iter().map(|a| a.state).collect();
            let models: Vec<AgentModel> = self.agents.iter().map(|a| a.model).collect();
            crate::manoeuvre::update(
                &s.collision,
                dt,
                &states,
                &models,
                &self.active,
                &mut self.manoeuvres,
                &mut |_, _| self.rng_events.random::<bool>(),
                &mut self.verticals,
            );
            for (a, v) in self.agents.iter_mut().zip(&self.verticals) {
                a.vertical = *v;
            }
        }
        times.collision += clock.lap();
        let positions: Vec<Vec3> = self.agents.iter().map(|a| a.state.position()).collect();
        let reach: Vec<f64> = self.agents.iter().map(|a| a.reach(dt)).collect();
        let inputs = TrackingInputs {
            partition: &self.partition,
            index: &index,
            positions: &positions,
            reach: &reach,
            centroids: &centroids,
            escort: s.escort,
            params: &s.tracking,
            active: &self.active,
            prediction: (s.estimation.mode == crate::estimation::EstimationMode::Predicted)
                .then_some(s.estimation.margin_sigmas),
            velocity_decay: self.estimator.as_ref().map_or(1.0, |e| e.model().decay),
            inside: (!self.inside.is_empty()).then_some(self.inside.as_slice()),
        };
        if plan {
            let truth = self.targets.present_positions();
            let mut team = crate::controller::Team {
                agents: &mut self.agents,
                inputs,
                truth: &truth,
                w_max: s.targets.params().worst_case_speed(),
                pool: self.pool.as_ref(),
            };
            self.joint_plans = self.controller.plan(&mut team).joint;
        } else {
            for a in &mut self.agents {
                a.plan = Plan::default();
            }
            self.joint_plans = false;
        }
        times.tracking += clock.lap();
        PendingStep { start, events, stats, centroids, index, times }
    }

    /// The second half of step `k` ([`Simulation::conclude`] with what
    /// [`Simulation::begin_step`] found): metrics and record against the
    /// truth, then every plan's first input applied and the targets moved.
    pub fn finish_step(&mut self, pending: PendingStep) -> StepRecord {
        let PendingStep { start, events, stats, centroids, index, times } = pending;
        self.conclude_timed(start, events, stats, &centroids, &index, times)
    }

    /// Replaces agent `i`'s plan with the single input `input` (clipped to
    /// its vehicle's limits, as actuation clips it), for a caller that
    /// decides the inputs itself between [`Simulation::begin_step`] and
    /// [`Simulation::finish_step`]. The plan's path is that one step.
    ///
    /// # Errors
    /// A [`ConfigError`] naming `input` when `i` is not an agent, the
    /// input has the wrong length for the vehicle or a non-finite number.
    pub fn set_input(&mut self, i: usize, input: &[f64]) -> Result<(), ConfigError> {
        let dt = self.scenario.tracking.dt;
        let Some(a) = self.agents.get_mut(i) else {
            return Err(ConfigError::new("input", format!("agent {i} is not in a team of {}", self.agents.len())));
        };
        let dim = a.model.input_dim();
        if input.len() != dim {
            return Err(ConfigError::new("input", format!("agent {i} takes {dim} numbers, got {}", input.len())));
        }
        if let Some(x) = input.iter().find(|x| !x.is_finite()) {
            return Err(ConfigError::new("input", format!("agent {i}: {x} is not a finite number")));
        }
        let clipped = a.model.clamp_input(input);
        let Some(next) = a.state.step(&a.model, &clipped, dt) else {
            return Err(ConfigError::new("input", format!("agent {i}: state and vehicle model disagree")));
        };
        a.plan = Plan {
            status: PlanStatus::Solved,
            inputs: clipped,
            input_dim: dim,
            positions: vec![next.position()],
            coverage_ok: true,
            ..Plan::default()
        };
        Ok(())
    }

    /// Step 1, sensing (2.15): every agent in the team observes the targets
    /// within its range (targets bucketed in a grid); measurements moved
    /// into the sensed disc when `sensing.clip`.
    pub fn sense(&mut self) {
        let s = &self.scenario;
        let max_range = self.agents.iter().map(|a| a.range).fold(0.0, f64::max);
        self.target_grid.rebuild(&s.area, 0.5 * max_range, &self.targets.positions);
        let world = SensingWorld {
            scenario: s,
            targets: &self.targets.positions,
            grid: &self.target_grid,
            // an absent recorded target is not there to be seen
            present: self.replay.is_some().then_some(self.targets.present.as_slice()),
            // with tracks, the estimates are moved instead (Estimator::clip_to)
            clip: s.sensing.clip && s.sensing.noise > 0.0 && self.estimator.is_none(),
        };
        match &self.pool {
            // without noise nothing is drawn, so the agents sense
            // independently: at once on the pool's threads, the same
            // observations as one after the other
            Some(pool) if s.sensing.noise <= 0.0 && self.agents.len() >= PARALLEL_SENSING_FROM => {
                let rng = &self.rng_sensing;
                let agents = self.agents.par_iter_mut().zip(self.observed.par_iter_mut()).zip(self.active.par_iter());
                pool.install(|| {
                    agents.for_each_init(
                        || (Vec::new(), rng.clone()),
                        |(candidates, rng), ((a, obs), on)| world.sense(a, obs, *on, rng, candidates),
                    );
                });
            }
            _ => {
                let agents = self.agents.iter_mut().zip(self.observed.iter_mut()).zip(&self.active);
                for ((a, obs), on) in agents {
                    world.sense(a, obs, *on, &mut self.rng_sensing, &mut self.candidates);
                }
            }
        }
    }

    /// Steps 4 and 5 once every agent has its plan and `partition` holds
    /// the regions they used: the metrics and trace record of step `k`
    /// against the true targets, then the first inputs applied (with
    /// actuator noise and vertical commands) and the targets moved. The
    /// multi-process fleet calls it with the plans its agents sent.
    pub fn conclude(
        &mut self,
        start: Instant,
        events: Vec<TraceEvent>,
        stats: ExchangeStats,
        centroids: &[Vec2],
        index: &RegionIndex,
    ) -> StepRecord {
        self.conclude_timed(start, events, stats, centroids, index, PhaseTimes::default())
    }

    /// [`Simulation::conclude`] adding its own phases to `times`, those of
    /// the step's first half.
    fn conclude_timed(
        &mut self,
        start: Instant,
        events: Vec<TraceEvent>,
        stats: ExchangeStats,
        centroids: &[Vec2],
        index: &RegionIndex,
        mut times: PhaseTimes,
    ) -> StepRecord {
        let mut clock = PhaseClock { last: Instant::now() };
        let s = &self.scenario;
        let dt = s.tracking.dt;
        let positions: Vec<Vec3> = self.agents.iter().map(|a| a.state.position()).collect();
        let mut softened = 0;
        let mut failed = 0;
        let mut tp_max: f64 = 0.0;
        let mut tp_total = 0.0;
        for a in &self.agents {
            match a.plan.status {
                PlanStatus::Solved => {}
                PlanStatus::Softened => softened += 1,
                PlanStatus::Failed => failed += 1,
            }
            tp_max = tp_max.max(a.plan.solve_time_s);
            tp_total += a.plan.solve_time_s;
        }
        if self.joint_plans {
            // one joint solve: its time is the step's, not a sum over agents
            tp_total = tp_max;
        }

        // 4. metrics against the true targets at k, over the team
        let members: Vec<&AgentRuntime> =
            self.agents.iter().zip(&self.active).filter(|(_, on)| **on).map(|(a, _)| a).collect();
        let paths: Vec<PlannedPath<'_>> = members
            .iter()
            .map(|a| PlannedPath { positions: &a.plan.positions, input_sq_sum: a.plan.input_sq_sum() })
            .collect();
        // the targets present (every one for synthetic motion)
        let present_truth = self.targets.present_positions();
        let truth: &[Vec2] = &present_truth;
        let all_present = truth.len() == self.targets.len();
        let first_sq: f64 = members.iter().map(|a| a.plan.first_input().iter().map(|u| u * u).sum::<f64>()).sum();
        let member_positions: Vec<Vec3> = members.iter().map(|a| a.state.position()).collect();
        let with_range: Vec<(Vec3, f64)> = members.iter().map(|a| (a.state.position(), a.range)).collect();
        // The work over the targets: (2.8) over the horizon, (2.7),
        // coverage (2.17), owners and overlap. With targets and a team, one
        // pass per target (crate::target_pass), in chunks on the pool's
        // threads when there are many; the numbers are those of the
        // separate sums to the bit (each term the same arithmetic, the sums
        // in target order), which the empty cases keep.
        let (area, partition) = (&s.area, &self.partition);
        let pool = self.pool.as_ref().filter(|_| truth.len() >= PARALLEL_METRICS_FROM);
        let (cost, single, covered, owners, targets_in_overlap) = if truth.is_empty() || members.is_empty() {
            (
                horizon_cost_indexed(&paths, truth, s.tracking.rho, s.tracking.phi, area),
                closest_agent_sum_indexed(&member_positions, truth, area),
                covered_mask_indexed(&with_range, truth, area),
                truth.iter().map(|t| index.owner_of(partition, t)).collect::<Vec<Option<usize>>>(),
                truth.iter().filter(|t| index.containing_count(partition, t) > 1).count(),
            )
        } else {
            let team = crate::target_pass::TeamView {
                paths: &paths,
                positions: &member_positions,
                with_range: &with_range,
                rho: s.tracking.rho,
                phi: s.tracking.phi,
                area,
                partition,
                index,
            };
            let t = crate::target_pass::measure(&team, truth, pool, &mut self.pass_buffers);
            (t.cost, t.single, t.covered, t.owners, t.in_overlap)
        };
        let cost_single_step = single + s.tracking.rho * first_sq;
        let violations = covered.iter().filter(|c| !**c).count();
        let m = truth.len();
        let plan = s.estimation.metrics.then(|| {
            // by slot: an absent target is in no region
            let by_slot;
            let slot_owners = if all_present {
                &owners
            } else {
                let mut o = vec![None; self.targets.len()];
                for (q, owner) in self.targets.present_slots().into_iter().zip(&owners) {
                    o[q] = *owner;
                }
                by_slot = o;
                &by_slot
            };
            crate::estimation::metrics(
                &self.agents,
                &self.active,
                &self.partition,
                &self.targets.positions,
                &self.targets.present,
                truth,
                slot_owners,
                &s.estimation,
            )
        });
        let energy = partition_energy(&owners, truth, self.partition.len());
        let min_separation = crate::manoeuvre::min_separation(&positions, &self.active);
        times.metrics += clock.lap();
        let full = s.record == RecordDetail::Full;
        let record = StepRecord {
            k: self.k,
            cost,
            cost_single_step,
            energy,
            covered_fraction: if m == 0 { 1.0 } else { (m - violations) as f64 / m as f64 },
            coverage_violations: violations,
            softened,
            failed,
            messages: stats.messages,
            bytes: stats.bytes,
            exchanges: stats.exchanges,
            tp_solve_time_s: tp_max,
            tp_solve_time_total_s: tp_total,
            step_time_s: 0.0,
            agents: positions.iter().map(|p| [p.x, p.y, p.z]).collect(),
            targets: if full { truth.iter().map(|t| [t.x, t.y]).collect() } else { Vec::new() },
            target_ids: match &self.replay {
                Some(r) if full => self.targets.present_slots().into_iter().map(|q| r.id(q).to_string()).collect(),
                _ => Vec::new(),
            },
            targets_present: self.replay.is_some().then_some(m),
            cost_per_target: self.replay.is_some().then(|| if m == 0 { 0.0 } else { cost / m as f64 }),
            targets_over_w_max: self.replay.is_some().then_some(self.targets_over_w_max),
            centroids: centroids.iter().map(|c| [c.x, c.y]).collect(),
            targets_unassigned: owners.iter().filter(|o| o.is_none()).count(),
            targets_in_overlap,
            assignment: if full { owners } else { Vec::new() },
            regions: if full { self.partition.regions.iter().map(|r| r.to_rings()).collect() } else { Vec::new() },
            active: if self.active.iter().all(|a| *a) { Vec::new() } else { self.active.clone() },
            events,
            charge: if s.endurance.enabled { self.endurance.charge().to_vec() } else { Vec::new() },
            avoiding: self.manoeuvres.iter().map(|m| [m.climber, m.holder]).collect(),
            min_separation,
            tracking_failures: self
                .agents
                .iter()
                .enumerate()
                .filter(|(i, _)| self.active[*i])
                .filter_map(|(agent, a)| {
                    a.plan
                        .failure
                        .as_ref()
                        .map(|reason| crate::record::TrackingFailure { agent, reason: reason.clone() })
                })
                .collect(),
            ..StepRecord::default()
        };
        let record = self.estimation_record(record, plan);
        times.recording += clock.lap();

        // 5. apply the first inputs (with actuator noise); targets move
        let (mu, bound) = (s.actuation.noise, s.actuation.noise_bound * s.actuation.noise);
        let mut applied = Vec::new();
        for (a, _) in self.agents.iter_mut().zip(&self.active).filter(|(_, on)| **on) {
            applied.clear();
            applied.extend_from_slice(a.plan.first_input());
            if mu > 0.0 {
                for u in applied.iter_mut() {
                    let z: f64 = self.rng_actuation.sample(rand_distr::StandardNormal);
                    *u += (mu * z).clamp(-bound, bound);
                }
            }
            if let Some(next) = a.state.step(&a.model, &applied, dt) {
                a.state = next;
            }
            if let AgentState::FixedWing { altitude, .. } = &mut a.state {
                *altitude += a.vertical.climb;
            }
        }
        match &self.replay {
            Some(r) if s.targets.synthetic_twin => {
                self.targets.step(&s.area, dt, &mut self.rng_motion);
                r.place_twin(&mut self.targets, self.k + 1, &s.area);
            }
            Some(r) => {
                self.targets_over_w_max =
                    r.place(&mut self.targets, self.k + 1, &s.area, s.targets.params().worst_case_speed());
            }
            None => self.targets.step(&s.area, dt, &mut self.rng_motion),
        }
        self.k += 1;
        times.actuation += clock.lap();
        StepRecord { step_time_s: start.elapsed().as_secs_f64(), phase_times_s: times, ..record }
    }
}

/// Step `k` between [`Simulation::begin_step`] and
/// [`Simulation::finish_step`]: what the first half found that the second
/// records.
pub struct PendingStep {
    start: Instant,
    events: Vec<TraceEvent>,
    stats: ExchangeStats,
    centroids: Vec<Vec2>,
    index: RegionIndex,
    times: PhaseTimes,
}

/// Times the phases of a step, one lap after another.
struct PhaseClock {
    last: Instant,
}

impl PhaseClock {
    /// Seconds since the last lap (or the start).
    fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let d = now.duration_since(self.last).as_secs_f64();
        self.last = now;
        d
    }
}

impl PendingStep {
    /// Every region's centroid after this step's assignment (the point an
    /// agent is drawn towards), indexed by agent.
    pub fn centroids(&self) -> &[Vec2] {
        &self.centroids
    }
}

/// What an agent's tracking step reads of the team (in the simulator the
/// whole world; in a fleet process what its agent last heard).
pub struct TrackingInputs<'a> {
    /// The regions, one per agent (empty for an agent out of the team).
    pub partition: &'a Partition,
    /// A point index of `partition`.
    pub index: &'a RegionIndex,
    /// Each agent's position.
    pub positions: &'a [Vec3],
    /// Each agent's reach ([`AgentRuntime::reach`]).
    pub reach: &'a [f64],
    /// Each agent's centroid (6.13): where one without targets heads.
    pub centroids: &'a [Vec2],
    /// The hand-over escort (`Scenario::escort`).
    pub escort: bool,
    /// Horizon and weights.
    pub params: &'a swarmtrack_core::TrackingParams,
    /// Who is in the team.
    pub active: &'a [bool],
    /// Plan on the tracks' predictions, with this many standard deviations
    /// of margin in the worst case (`estimation.mode = "predicted"`).
    pub prediction: Option<f64>,
    /// How the tracks' predicted velocities decay from one horizon step to
    /// the next (their model's `a`; 1 at constant velocity).
    pub velocity_decay: f64,
    /// Per agent, which of its observations (`AgentRuntime::observations`
    /// as sensed this step, in order) lie in its region, in blocks of 64 as
    /// [`swarmtrack_assign::Region::contains_mask`] gives them, when the
    /// caller found them already (the simulator does, for the centroids);
    /// `None`, or an agent whose count of blocks does not match its
    /// observations, has them computed. A controller that changes an
    /// agent's observations before planning it clears this.
    pub inside: Option<&'a [Vec<u64>]>,
}

/// The ground distance within which an agent of sensing range `range` and
/// vehicle `model` keeps a target it sees now in range next step, targets
/// moving at most `w_max`: `R - (W_max + s) dt`, `s` the model's speed bound.
pub fn reach(range: f64, w_max: f64, model: &AgentModel, dt: f64) -> f64 {
    range - (w_max + crate::manoeuvre::ground_speed(model)) * dt
}

impl AgentRuntime {
    /// Agent of scenario `s` (resolved) at `state`, planned by `tracker`.
    pub fn new(
        s: &Scenario,
        state: AgentState,
        model: AgentModel,
        range: f64,
        weight: f64,
        tracker: Box<dyn TrackingSolver>,
    ) -> Self {
        AgentRuntime {
            state,
            model,
            range,
            weight,
            plan: Plan::default(),
            tracker,
            problem: LocalProblem::new(
                s.tracking,
                model,
                state,
                Vec::new(),
                s.targets.params().worst_case_speed(),
                range,
            ),
            observations: Vec::new(),
            estimates: Vec::new(),
            covered_ids: Vec::new(),
            covering: Vec::new(),
            vertical: Vertical::default(),
        }
    }

    /// The ground distance within which this agent keeps a target it sees
    /// now in range next step: `R - (W_max + s) dt`, `s` its speed bound.
    pub fn reach(&self, dt: f64) -> f64 {
        reach(self.range, self.problem.w_max, &self.model, dt)
    }

    /// This step's collision-avoidance command (Algorithm 6).
    pub fn vertical(&self) -> Vertical {
        self.vertical
    }

    /// Sets this step's collision-avoidance command: a fleet's agent decides
    /// it itself, and the world applies what it replied.
    pub fn set_vertical(&mut self, vertical: Vertical) {
        self.vertical = vertical;
    }

    /// The observations of the last sensing step.
    pub fn observations(&self) -> &[Observation] {
        &self.observations
    }

    /// Replaces the observations (a fleet process receives them from the
    /// world).
    pub fn set_observations(&mut self, observations: Vec<Observation>) {
        self.observations = observations;
        self.estimates.clear();
    }

    /// Agent `i`'s tracking step planned by this runtime's tracker (a
    /// member's, [`crate::member_team::MemberTeam`]) on what the world's
    /// runtime `world` of the agent holds: its state and collision command
    /// are copied in, and the world's buffers (observations and their
    /// estimates, the targets covered, the problem, the plan) are lent for
    /// the step and given back with the plan in them. Nothing is copied
    /// and only one set of buffers per agent exists, so a team of members
    /// costs no memory of the size of what its agents sense.
    pub(crate) fn plan_for(&mut self, i: usize, x: &TrackingInputs<'_>, world: &mut AgentRuntime) {
        self.state = world.state;
        self.vertical = world.vertical;
        self.swap_buffers(world);
        self.plan_step(i, x);
        self.swap_buffers(world);
    }

    fn swap_buffers(&mut self, other: &mut AgentRuntime) {
        std::mem::swap(&mut self.plan, &mut other.plan);
        std::mem::swap(&mut self.problem, &mut other.problem);
        std::mem::swap(&mut self.observations, &mut other.observations);
        std::mem::swap(&mut self.estimates, &mut other.estimates);
        std::mem::swap(&mut self.covered_ids, &mut other.covered_ids);
        std::mem::swap(&mut self.covering, &mut other.covering);
    }

    /// Agent `i`'s tracking step (step 3): its problem from the targets it
    /// observes inside its region and those it escorts, solved into
    /// [`AgentRuntime::plan`]. The one code path of the simulator and of a
    /// fleet process.
    pub fn plan_step(&mut self, i: usize, x: &TrackingInputs<'_>) {
        track_one(i, self, x);
    }
}

/// Agent `i`'s tracking problem: the targets it observes in its region, the
/// targets it escorts, its plan.
fn track_one(i: usize, a: &mut AgentRuntime, x: &TrackingInputs<'_>) {
    if !x.active[i] {
        a.plan = Plan::default();
        a.covered_ids.clear();
        return;
    }
    let eps = x.partition.eps();
    let region = &x.partition.regions[i];
    a.problem.state = a.state;
    a.problem.altitude_floor = a.vertical.floor;
    if let AgentState::FixedWing { altitude, .. } = &mut a.problem.state {
        // the highest altitude the vertical command reaches by k + 2
        *altitude += 2.0 * a.vertical.climb.max(0.0);
    }
    a.problem.targets.clear();
    a.problem.escort.clear();
    a.problem.velocities.clear();
    a.problem.velocity_decay = x.velocity_decay;
    a.problem.margins.clear();
    let mut covered = std::mem::take(&mut a.covering);
    covered.clear();
    // whether a target was covered at the last step: `covered_ids` is
    // sorted and the observations come in increasing target order, so a
    // cursor walks it once (and searches again should the order turn back)
    let (mut cursor, mut last) = (0usize, 0usize);
    let mut was_covered = |ids: &[usize], t: usize| {
        if t < last {
            cursor = ids.partition_point(|&c| c < t);
        }
        last = t;
        while cursor < ids.len() && ids[cursor] < t {
            cursor += 1;
        }
        ids.get(cursor) == Some(&t)
    };
    // In blocks of 64 observations: first those in the region, in order,
    // then the others, in order, for the escort. The targets and escorts
    // are gathered in observation order as one walk would; `covered` is
    // sorted below.
    let blocks = a.observations.len().div_ceil(64);
    let known = x.inside.and_then(|m| m.get(i)).filter(|m| m.len() == blocks);
    for (block, chunk) in a.observations.chunks(64).enumerate() {
        let inside = match known.and_then(|m| m.get(block)) {
            Some(mask) => *mask,
            None => region.contains_mask(chunk.len(), |k| chunk[k].position, eps),
        };
        let mut bits = inside;
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let o = &chunk[k];
            a.problem.targets.push(o.position);
            covered.push(o.target);
            if let Some(kappa) = x.prediction {
                let q = 64 * block + k;
                let (v, sigma) = a.estimates.get(q).copied().flatten().unwrap_or((Vec2::zeros(), 0.0));
                a.problem.velocities.push(v);
                // the target was seen, so it is no farther than the sensed
                // disc's edge whatever the estimate's spread
                let at = a.state.position();
                let edge = swarmtrack_core::sensing::footprint_radius(&at, a.range);
                let off = ((o.position.x - at.x).powi(2) + (o.position.y - at.y).powi(2)).sqrt();
                a.problem.margins.push((kappa * sigma).min((edge - off).max(0.0)));
            }
        }
        if !x.escort {
            continue;
        }
        let mut outside = !inside & (u64::MAX >> (64 - chunk.len()));
        while outside != 0 {
            let o = &chunk[outside.trailing_zeros() as usize];
            outside &= outside - 1;
            if !was_covered(&a.covered_ids, o.target) {
                continue;
            }
            // handed over: keep covering it until its new owner can
            let owner = x.index.owner_of(x.partition, &o.position);
            let owner_sees = owner.is_some_and(|j| {
                let p = x.positions[j];
                let d = ((p.x - o.position.x).powi(2) + (p.y - o.position.y).powi(2) + p.z * p.z).sqrt();
                j == i || d <= x.reach[j]
            });
            if !owner_sees {
                a.problem.escort.push(o.position);
                covered.push(o.target);
            }
        }
    }
    // room for more than this step's, so the next steps' fills (whose
    // sizes vary with the targets) do not allocate
    keep_room(&mut a.problem.targets);
    keep_room(&mut a.problem.escort);
    keep_room(&mut covered);
    if x.prediction.is_some() {
        keep_room(&mut a.problem.velocities);
        keep_room(&mut a.problem.margins);
    }
    covered.sort_unstable();
    // the old list's buffer gathers the next step's
    a.covering = std::mem::replace(&mut a.covered_ids, covered);
    a.problem.home = Some(x.centroids[i]);
    if let Err(e) = a.tracker.solve_into(&a.problem, &mut a.plan) {
        a.plan = braking_plan(&a.state, &a.model, x.params, e.to_string());
    }
}

/// H (6.9) from the owner of every target: each charged to the centre of
/// mass of the targets of its region.
fn partition_energy(owners: &[Option<usize>], targets: &[Vec2], n: usize) -> f64 {
    let centres: Vec<Vec2> = swarmtrack_core::cost::target_centroids(owners, targets, n)
        .into_iter()
        .map(|c| c.unwrap_or_else(Vec2::zeros))
        .collect();
    swarmtrack_core::cost::energy(owners, &centres, targets)
}

/// One random start of `n` agents in `area` at altitudes in `alt`.
fn draw_start(
    n: usize,
    area: &Area,
    alt: [f64; 2],
    placement: Placement,
    jitter: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec3> {
    let [lo, hi] = alt;
    let altitude = |rng: &mut ChaCha8Rng| if hi > lo { rng.random_range(lo..=hi) } else { lo };
    match placement {
        Placement::Random => (0..n)
            .map(|_| {
                let e = rng.random_range(area.e_min..=area.e_max);
                let north = rng.random_range(area.n_min..=area.n_max);
                Vec3::new(e, north, altitude(rng))
            })
            .collect(),
        Placement::Grid => {
            let (w, h) = (area.e_max - area.e_min, area.n_max - area.n_min);
            let rows = ((n as f64 * h / w).sqrt().round() as usize).clamp(1, n);
            let dy = h / rows as f64;
            let mut out = Vec::with_capacity(n);
            for r in 0..rows {
                let in_row = (r + 1) * n / rows - r * n / rows;
                let dx = w / in_row.max(1) as f64;
                for c in 0..in_row {
                    let je = if jitter > 0.0 { rng.random_range(-0.5..=0.5) * jitter * dx } else { 0.0 };
                    let jn = if jitter > 0.0 { rng.random_range(-0.5..=0.5) * jitter * dy } else { 0.0 };
                    let e = area.e_min + (c as f64 + 0.5) * dx + je;
                    let north = area.n_min + (r as f64 + 0.5) * dy + jn;
                    out.push(Vec3::new(e, north, altitude(rng)));
                }
            }
            out
        }
    }
}

/// Whether every target is within `R^i - margin` of an agent: its owner
/// (the agent whose initial (power) Voronoi region holds it) or any agent.
fn start_covers(
    area: &Area,
    agents: &[Vec3],
    targets: &[Vec2],
    ranges: &[f64],
    weights: &[f64],
    margins: &[f64],
    rule: StartCoverage,
) -> bool {
    let d2 = |x: &Vec3, t: &Vec2| (x.x - t.x).powi(2) + (x.y - t.y).powi(2) + x.z * x.z;
    let sees = |i: usize, t: &Vec2| {
        let reach = ranges[i] - margins[i];
        reach > 0.0 && d2(&agents[i], t) <= reach * reach
    };
    let ground: Vec<Vec2> = agents.iter().map(|p| Vec2::new(p.x, p.y)).collect();
    let mut cell = (area.width() * area.height() / agents.len().max(1) as f64).sqrt();
    if !(cell.is_finite() && cell > 0.0) {
        cell = area.width().max(area.height());
    }
    let grid = PointGrid::build(area, cell, &ground);
    // the owner minimises the power distance d^2 - w_i; shifted by the
    // largest weight it is never below d^2, as nearest_by needs
    let w_top = weights.iter().copied().fold(0.0, f64::max);
    let mut near = Vec::new();
    targets.iter().all(|t| match rule {
        StartCoverage::Any => {
            let r_top = ranges.iter().copied().fold(0.0, f64::max);
            grid.within(t, r_top, &mut near);
            near.iter().any(|&i| sees(i, t))
        }
        StartCoverage::Owner => grid.nearest_by(t, |i, g2| g2 - weights[i] + w_top).is_some_and(|(i, _)| sees(i, t)),
    })
}

/// The state in which agent `j` enters the team at `entry` (Algorithm 8):
/// a quadrotor at rest (no lower than `h_min`); a fixed-wing at its
/// altitude, heading along `homeward` (the way to its new region's centre;
/// zero keeps the heading it had in `before`); a custom vehicle as its
/// model starts. The simulator's arrivals and a fleet world's alike.
pub fn arrival_state(model: AgentModel, before: AgentState, entry: Vec3, homeward: Vec2) -> AgentState {
    let entry_g = Vec2::new(entry.x, entry.y);
    match (model, before) {
        (AgentModel::Quadrotor(p), _) => AgentState::Quadrotor(QuadrotorState {
            position: Vec3::new(entry.x, entry.y, entry.z.max(p.h_min)),
            velocity: Vec3::zeros(),
        }),
        (AgentModel::FixedWing(p), old) => {
            let heading = match old {
                AgentState::FixedWing { state, .. } if homeward.norm() == 0.0 => state.heading,
                _ => homeward.y.atan2(homeward.x),
            };
            AgentState::FixedWing { state: FixedWingState { position: entry_g, heading }, altitude: p.altitude }
        }
        (AgentModel::Custom(c), _) => {
            let at = Vec3::new(entry.x, entry.y, c.0.fixed_altitude().unwrap_or(entry.z));
            AgentState::Custom(c.0.initial(at, homeward.y.atan2(homeward.x)))
        }
    }
}

/// A plan that brakes the agent (a fixed-wing flies straight on), for a
/// tracker or controller that could not plan: `why`, its error, is kept
/// in the plan for the trace. Public for a caller's own controller.
pub fn braking_plan(
    state: &AgentState,
    model: &AgentModel,
    params: &swarmtrack_core::TrackingParams,
    why: String,
) -> Plan {
    let plan = match (state, model) {
        (AgentState::Quadrotor(s), AgentModel::Quadrotor(p)) => {
            let m = swarmtrack_core::QuadrotorModel { params: *p, dt: params.dt };
            let mut st = *s;
            let us: Vec<Vec3> = (0..params.horizon)
                .map(|_| {
                    let u = m.braking_input(&st);
                    st = m.step(&st, &u);
                    u
                })
                .collect();
            Plan {
                status: PlanStatus::Failed,
                positions: m.rollout(s, &us),
                inputs: us.iter().flat_map(|u| [u.x, u.y, u.z]).collect(),
                input_dim: 3,
                ..Plan::default()
            }
        }
        (AgentState::FixedWing { state: s, .. }, AgentModel::FixedWing(p)) => {
            // a fixed-wing cannot stop: it flies straight on
            let m = swarmtrack_core::FixedWingModel { params: *p, dt: params.dt };
            let us = vec![0.0; params.horizon];
            let h = state.position().z;
            Plan {
                status: PlanStatus::Failed,
                positions: m.rollout(s, &us).iter().map(|x| Vec3::new(x.position.x, x.position.y, h)).collect(),
                inputs: us,
                input_dim: 1,
                ..Plan::default()
            }
        }
        (AgentState::Custom(s), AgentModel::Custom(c)) => {
            // the model's own fallback, held over the horizon
            let mut st = *s;
            let mut inputs = Vec::new();
            let positions = (0..params.horizon)
                .map(|_| {
                    let u = c.0.fallback_input(&st);
                    st = c.0.step(&st, &u, params.dt);
                    inputs.extend_from_slice(&u);
                    st.position
                })
                .collect();
            Plan { status: PlanStatus::Failed, positions, inputs, input_dim: c.0.input_dim(), ..Plan::default() }
        }
        _ => Plan { status: PlanStatus::Failed, ..Plan::default() },
    };
    Plan { failure: Some(why), ..plan }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A tracker that cannot describe any problem.
    struct Refuses;

    impl TrackingSolver for Refuses {
        fn name(&self) -> &'static str {
            "refuses"
        }

        fn solve(&mut self, _: &swarmtrack_track::LocalProblem) -> Result<Plan, swarmtrack_track::TrackError> {
            Err(swarmtrack_track::TrackError::Invalid(ConfigError::new("problem.targets", "refused on purpose")))
        }
    }

    #[test]
    fn a_tracker_error_reaches_the_record_with_its_reason() {
        let s = crate::library::scenario("table-9-1-slow-quadrotor-gossip").expect("scenario");
        // agent 3 refuses, the others plan with the scenario's solver
        let mut sim = Simulation::builder(&s)
            .tracker(|i, model, settings| match i {
                3 => Ok(Box::new(Refuses)),
                _ => swarmtrack_track::make_tracker_for(model, settings),
            })
            .build()
            .expect("set up");
        let r = sim.step();
        assert_eq!(r.failed, 1);
        assert_eq!(r.tracking_failures.len(), 1);
        assert_eq!(r.tracking_failures[0].agent, 3);
        assert!(r.tracking_failures[0].reason.contains("refused on purpose"), "{:?}", r.tracking_failures);
        // the agent brakes: its plan is the braking plan, flagged failed
        assert_eq!(sim.agents[3].plan.status, PlanStatus::Failed);
        let line = serde_json::to_string(&r).expect("json");
        assert!(line.contains(r#""tracking_failures":[{"agent":3,"reason":"#), "{line}");
        // and an agent whose tracker works records nothing
        let ok = sim.step();
        assert!(ok.tracking_failures.iter().all(|f| f.agent == 3));
    }

    #[test]
    fn grid_start_places_every_agent_in_its_own_cell() {
        let area = Area { e_min: -50.0, e_max: 250.0, n_min: 0.0, n_max: 100.0 };
        for n in [1usize, 2, 7, 10, 99, 1000] {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let even = draw_start(n, &area, [10.0, 30.0], Placement::Grid, 0.0, &mut rng);
            assert_eq!(even.len(), n);
            assert!(even.iter().all(|p| area.contains(&Vec2::new(p.x, p.y)) && (10.0..=30.0).contains(&p.z)));
            // without jitter the agents are spread out: no two closer than
            // half the side of a cell of the area shared equally
            let cell = (area.width() * area.height() / n as f64).sqrt();
            for (i, a) in even.iter().enumerate() {
                for b in &even[..i] {
                    let d = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
                    assert!(d >= 0.5 * cell, "n = {n}: {d} < {cell} / 2");
                }
            }
            let jittered = draw_start(n, &area, [10.0, 30.0], Placement::Grid, 1.0, &mut rng);
            assert_eq!(jittered.len(), n);
            assert!(jittered.iter().all(|p| area.contains(&Vec2::new(p.x, p.y))));
            assert_ne!(jittered, even);
        }
    }

    #[test]
    fn plan_metrics_count_targets_moved_between_plans() {
        // two agents split Q at E = 50; four static targets at N = 50
        let s = Scenario::from_toml(
            "[agents]\npositions = [[25.0, 50.0, 10.0], [75.0, 50.0, 10.0]]\n\
             [targets]\nmotion = \"static\"\npositions = [[20.0, 50.0], [40.0, 50.0], [60.0, 50.0], [80.0, 50.0]]\n\
             [estimation]\nmetrics = true",
        )
        .expect("valid");
        let mut sim = Simulation::new(&s).expect("set up");
        let seen = |target: usize, e: f64| Observation { target, position: Vec2::new(e, 50.0) };
        // agent 0 sees target 1 across the border (not planned) and target 2
        // on its side (planned, though the truth is agent 1's); agent 1 sees
        // target 1 on its side and target 2 across the border
        sim.agents[0].observations = vec![seen(0, 20.0), seen(1, 55.0), seen(2, 45.0)];
        sim.agents[1].observations = vec![seen(1, 52.0), seen(2, 48.0), seen(3, 80.0)];
        let truth = sim.targets.positions.clone();
        let index = sim.partition.index();
        let owners: Vec<Option<usize>> = truth.iter().map(|t| index.owner_of(&sim.partition, t)).collect();
        assert_eq!(owners, vec![Some(0), Some(0), Some(1), Some(1)]);
        let metrics = |sim: &Simulation| {
            crate::estimation::metrics(
                &sim.agents,
                &sim.active,
                &sim.partition,
                &truth,
                &sim.targets.present,
                &truth,
                &owners,
                &s.estimation,
            )
        };
        let p = metrics(&sim);
        // targets 1 and 2 are in no plan of their owner; both are in the
        // other agent's plan
        assert_eq!((p.off_plan, p.elsewhere), (2, 2));
        // planned: 0 (exact), 2 at 45 (15 m off), 1 at 52 (12 m), 3 (exact)
        let rmse = p.rmse.expect("some planned");
        assert!((rmse - ((225.0_f64 + 144.0) / 4.0).sqrt()).abs() < 1e-12, "{rmse}");
        // a departed agent plans on nothing: its targets are off plan
        sim.active[1] = false;
        let p = metrics(&sim);
        assert_eq!((p.off_plan, p.elsewhere), (3, 1));
    }
}
