//! The closed loop as a multi-agent environment: each agent's control input
//! is an action, each agent observes what it senses, and its reward is
//! minus its share of the single-step criterion J (2.7).
//!
//! An [`Environment`] steps the same world as [`Simulation::step`], split
//! where a policy acts: [`Simulation::begin_step`] runs events, sensing,
//! estimation, the assignment layer and (with [`EnvOptions::baseline`]) the
//! thesis's tracking problems; the policy's inputs then replace the plans
//! ([`Simulation::set_input`]); [`Simulation::finish_step`] records the
//! step and moves the world. The baseline policy is the first input of
//! each agent's own plan ([`Environment::baseline_actions`]), so an
//! episode driven by it is, step for step, the run of `swarmtrack run` on
//! the same scenario and seed (the test `environment_baseline_is_the_run`).
//!
//! Per agent `i` (in agent order, `d_i` numbers of input each):
//!
//! - **action**: its input `u^i_k`, each component within its vehicle's
//!   bound (`f_max` of a quadrotor, 3 numbers; `u_max` of a fixed-wing, 1);
//!   a larger one is clipped as the actuators clip it;
//! - **observation**: its state `(E, N, h, v_E, v_N, v_h)` (a fixed-wing's
//!   velocity is its speed along its heading), the centroid of its region
//!   after this step's assignment, the positions it measures (at most
//!   [`EnvOptions::max_targets`], the nearest when it senses more; a mask
//!   marks the filled rows) and whether it is in the team;
//! - **reward**: `-(sum over the targets whose closest agent it is of
//!   ||x^i_k - t^q_k||^2 + rho ||u^i_k||^2) - penalty * (targets out of
//!   everyone's range whose closest agent it is)`. Without the penalty the
//!   rewards sum to `-J_k`, the record's `cost_single_step`.
//!
//! An agent out of the team (departed) observes zeros, its action is
//! ignored and its reward is 0.

use crate::record::StepRecord;
use crate::scenario::Scenario;
use crate::simulation::{PendingStep, Simulation};
use swarmtrack_core::cost::closest_agents_indexed;
use swarmtrack_core::coverage::covered_mask_indexed;
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{AgentState, Vec2, Vec3};

/// Numbers in an agent's state observation.
pub const STATE_DIM: usize = 6;

/// How an [`Environment`] is set up.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvOptions {
    /// Steps in an episode; `None`: the scenario's `steps`.
    pub horizon: Option<usize>,
    /// Rows of sensed targets in an observation; `None`: the scenario's
    /// number of targets (every target fits).
    pub max_targets: Option<usize>,
    /// Reward taken per target out of everyone's sensing range, from its
    /// closest agent.
    pub uncovered_penalty: f64,
    /// Solve the thesis's tracking problems in each step, so that
    /// [`Environment::baseline_actions`] has them (a learned policy that
    /// never reads them saves their time with `false`).
    pub baseline: bool,
}

impl Default for EnvOptions {
    fn default() -> Self {
        Self { horizon: None, max_targets: None, uncovered_penalty: 1000.0, baseline: true }
    }
}

/// Every agent's observation, in flat row-major arrays (agent-major).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observations {
    /// `n x STATE_DIM`: position and velocity.
    pub state: Vec<f64>,
    /// `n x 2`: the centroid of the agent's region.
    pub centroid: Vec<f64>,
    /// `n x max_targets x 2`: measured target positions (zeros past the
    /// mask).
    pub targets: Vec<f64>,
    /// `n x max_targets`: 1 where a row of `targets` holds a measurement.
    pub mask: Vec<u8>,
    /// `n`: 1 when the agent is in the team.
    pub active: Vec<u8>,
}

/// What one step of the environment gave.
#[derive(Debug, Clone)]
pub struct Transition {
    /// The world's record of the step (`cost_single_step` is J (2.7)).
    pub record: StepRecord,
    /// Per agent, its reward (module docs).
    pub rewards: Vec<f64>,
    /// Per agent, its share of J (2.7); they sum to the record's
    /// `cost_single_step` up to rounding.
    pub shares: Vec<f64>,
    /// Per agent, the targets out of everyone's range charged to it.
    pub uncovered: Vec<usize>,
    /// The episode has reached its horizon.
    pub done: bool,
}

/// Makes the world of an episode from its scenario.
pub type WorldFactory = Box<dyn FnMut(&Scenario) -> Result<Simulation, ConfigError> + Send>;

/// The closed loop as a multi-agent environment (module docs).
pub struct Environment {
    scenario: Scenario,
    options: EnvOptions,
    make: WorldFactory,
    sim: Simulation,
    pending: Option<PendingStep>,
    max_targets: usize,
    obs: Observations,
    closest: Vec<Option<(usize, f64)>>,
}

impl Environment {
    /// The environment of `scenario`, its world built as the scenario names.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the field of an invalid scenario or option.
    pub fn new(scenario: &Scenario, options: EnvOptions) -> Result<Self, ConfigError> {
        Self::with_world(scenario, options, Box::new(|s: &Scenario| Simulation::new(s)))
    }

    /// The environment with each episode's world made by `make` (a
    /// [`crate::SimulationBuilder`] with the caller's own parts).
    ///
    /// # Errors
    /// As [`Environment::new`], and whatever `make` returns.
    pub fn with_world(scenario: &Scenario, options: EnvOptions, mut make: WorldFactory) -> Result<Self, ConfigError> {
        if !(options.uncovered_penalty.is_finite() && options.uncovered_penalty >= 0.0) {
            return Err(ConfigError::new("uncovered_penalty", "must be a finite number >= 0"));
        }
        let mut scenario = scenario.clone();
        if let Some(h) = options.horizon {
            if h == 0 {
                return Err(ConfigError::new("horizon", "an episode needs at least one step"));
            }
            scenario.steps = h;
            scenario.validate()?;
        }
        let max_targets = match options.max_targets {
            Some(0) => return Err(ConfigError::new("max_targets", "must be at least 1")),
            Some(k) => k,
            None => scenario.targets.count().max(1),
        };
        let sim = make(&scenario)?;
        let mut env = Self {
            scenario,
            options,
            make,
            sim,
            pending: None,
            max_targets,
            obs: Observations::default(),
            closest: Vec::new(),
        };
        env.begin();
        Ok(env)
    }

    /// Starts a new episode, on `seed` when given (else the seed it had).
    ///
    /// # Errors
    /// What making the world returns.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(), ConfigError> {
        if let Some(seed) = seed {
            self.scenario.seed = seed;
        }
        self.sim = (self.make)(&self.scenario)?;
        self.begin();
        Ok(())
    }

    /// The scenario of the episodes (its `steps` the horizon).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The world, as of the current step's first half.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.sim.agents.len()
    }

    /// Rows of sensed targets in an observation.
    pub fn max_targets(&self) -> usize {
        self.max_targets
    }

    /// Per agent, the numbers in its action.
    pub fn action_dims(&self) -> Vec<usize> {
        self.sim.agents.iter().map(|a| a.model.input_dim()).collect()
    }

    /// Per agent, the bound on each component of its action.
    pub fn action_bounds(&self) -> Vec<f64> {
        self.sim.agents.iter().map(|a| a.model.input_bound()).collect()
    }

    /// The step the next action acts at.
    pub fn step_index(&self) -> usize {
        self.sim.k
    }

    /// Whether the episode has reached its horizon.
    pub fn done(&self) -> bool {
        self.pending.is_none()
    }

    /// Every agent's observation of the current step.
    pub fn observations(&self) -> &Observations {
        &self.obs
    }

    /// The thesis's two-layer controller as a policy: every agent's first
    /// planned input of this step, flattened in agent order (zeros for an
    /// agent out of the team).
    ///
    /// # Errors
    /// A [`ConfigError`] naming `baseline` when the environment does not
    /// plan ([`EnvOptions::baseline`] false).
    pub fn baseline_actions(&self) -> Result<Vec<f64>, ConfigError> {
        if !self.options.baseline {
            return Err(ConfigError::new("baseline", "this environment was made without the baseline's plans"));
        }
        let mut out = Vec::new();
        for (a, &on) in self.sim.agents.iter().zip(&self.sim.active) {
            let d = a.model.input_dim();
            let u = a.plan.first_input();
            if on && u.len() == d {
                out.extend_from_slice(u);
            } else {
                out.extend(std::iter::repeat_n(0.0, d));
            }
        }
        Ok(out)
    }

    /// Acts: `actions` holds every agent's input, flattened in agent order
    /// ([`Environment::action_dims`]); the world moves one step.
    ///
    /// # Errors
    /// A [`ConfigError`] naming `actions` (wrong length, non-finite) or
    /// `step` (the episode is over); the world is then unchanged.
    pub fn step(&mut self, actions: &[f64]) -> Result<Transition, ConfigError> {
        let dims = self.action_dims();
        let want: usize = dims.iter().sum();
        if actions.len() != want {
            return Err(ConfigError::new(
                "actions",
                format!("expected {want} numbers (per agent {dims:?}), got {}", actions.len()),
            ));
        }
        if let Some(q) = actions.iter().position(|x| !x.is_finite()) {
            return Err(ConfigError::new("actions", format!("number {q} is {}, not finite", actions[q])));
        }
        let Some(pending) = self.pending.take() else {
            return Err(ConfigError::new("step", "the episode is over: reset it"));
        };
        let mut at = 0;
        for (i, &d) in dims.iter().enumerate() {
            if self.sim.active[i] {
                // lengths and values were checked above
                let _ = self.sim.set_input(i, &actions[at..at + d]);
            } else {
                self.sim.agents[i].plan = Default::default();
            }
            at += d;
        }
        let (mut shares, uncovered) = self.shares();
        let rho = self.scenario.tracking.rho;
        for (i, share) in shares.iter_mut().enumerate() {
            if self.sim.active[i] {
                *share += rho * self.sim.agents[i].plan.first_input().iter().map(|u| u * u).sum::<f64>();
            }
        }
        let penalty = self.options.uncovered_penalty;
        let rewards = shares.iter().zip(&uncovered).map(|(s, &c)| -s - penalty * c as f64).collect();
        let record = self.sim.finish_step(pending);
        self.begin();
        Ok(Transition { record, rewards, shares, uncovered, done: self.pending.is_none() })
    }

    /// Per agent, the distance terms of J (2.7) it carries and the targets
    /// out of everyone's range closest to it, at step `k` before anything
    /// moves.
    fn shares(&mut self) -> (Vec<f64>, Vec<usize>) {
        let n = self.sim.agents.len();
        let members: Vec<usize> = (0..n).filter(|&i| self.sim.active[i]).collect();
        let positions: Vec<Vec3> = members.iter().map(|&i| self.sim.agents[i].state.position()).collect();
        let with_range: Vec<(Vec3, f64)> =
            members.iter().zip(&positions).map(|(&i, p)| (*p, self.sim.agents[i].range)).collect();
        let truth = self.sim.targets.present_positions();
        let area = &self.scenario.area;
        closest_agents_indexed(&positions, &truth, area, &mut self.closest);
        let covered = covered_mask_indexed(&with_range, &truth, area);
        let mut shares = vec![0.0; n];
        let mut uncovered = vec![0; n];
        for (c, ok) in self.closest.iter().zip(&covered) {
            if let Some((j, d2)) = *c {
                shares[members[j]] += d2;
                if !ok {
                    uncovered[members[j]] += 1;
                }
            }
        }
        (shares, uncovered)
    }

    /// The first half of the current step and its observations; nothing
    /// once the horizon is reached.
    fn begin(&mut self) {
        if self.sim.finished() {
            self.pending = None;
            return;
        }
        let pending = self.sim.begin_step(self.options.baseline);
        self.observe(pending.centroids());
        self.pending = Some(pending);
    }

    fn observe(&mut self, centroids: &[Vec2]) {
        let n = self.sim.agents.len();
        let k = self.max_targets;
        let o = &mut self.obs;
        o.state.clear();
        o.state.resize(n * STATE_DIM, 0.0);
        o.centroid.clear();
        o.centroid.resize(n * 2, 0.0);
        o.targets.clear();
        o.targets.resize(n * k * 2, 0.0);
        o.mask.clear();
        o.mask.resize(n * k, 0);
        o.active.clear();
        o.active.extend(self.sim.active.iter().map(|&a| u8::from(a)));
        let mut order: Vec<(f64, Vec2)> = Vec::new();
        for (i, a) in self.sim.agents.iter().enumerate() {
            if !self.sim.active[i] {
                continue;
            }
            let p = a.state.position();
            let v = match &a.state {
                AgentState::Quadrotor(s) => s.velocity,
                AgentState::FixedWing { state, .. } => match a.model {
                    swarmtrack_core::AgentModel::FixedWing(m) => {
                        Vec3::new(m.speed * state.heading.cos(), m.speed * state.heading.sin(), 0.0)
                    }
                    _ => Vec3::zeros(),
                },
                AgentState::Custom(_) => Vec3::zeros(),
            };
            o.state[i * STATE_DIM..(i + 1) * STATE_DIM].copy_from_slice(&[p.x, p.y, p.z, v.x, v.y, v.z]);
            if let Some(c) = centroids.get(i) {
                o.centroid[2 * i] = c.x;
                o.centroid[2 * i + 1] = c.y;
            }
            order.clear();
            order.extend(a.observations().iter().map(|ob| {
                let d = (ob.position.x - p.x).powi(2) + (ob.position.y - p.y).powi(2);
                (d, ob.position)
            }));
            if order.len() > k {
                order.sort_by(|x, y| x.0.total_cmp(&y.0));
                order.truncate(k);
            }
            for (r, (_, t)) in order.iter().enumerate() {
                let at = (i * k + r) * 2;
                o.targets[at] = t.x;
                o.targets[at + 1] = t.y;
                o.mask[i * k + r] = 1;
            }
        }
    }
}
