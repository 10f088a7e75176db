//! Scenarios: a TOML file describing one closed-loop run. Every field is
//! optional over the defaults (Table 9.1, slow targets, quadrotors,
//! synchronous assignment); unknown fields are refused.
//!
//! ```toml
//! name = "table-9-1-slow-quadrotor-sync"
//! seed = 1
//! steps = 60
//! algorithm = "sync"            # lloyd | sync
//!
//! [area]                        # Q, metres
//! e_min = 0.0
//! e_max = 100.0
//! n_min = 0.0
//! n_max = 100.0
//!
//! [tracking]                    # horizon N, dt, rho, phi, worst_case
//! horizon = 3
//! dt = 1.0
//! rho = 0.01
//! phi = 0.01
//!
//! [quadrotor]                   # (2.10)
//! h_min = 10.0
//! v_max = 2.0
//! f_max = 2.0
//!
//! [sensing]                     # (2.15)
//! range = 40.0
//! noise = 0.0
//!
//! [agents]
//! count = 10
//! # positions = [[10.0, 20.0, 15.0], ...]   # explicit start, else random
//! # altitude = [10.0, 30.0]                 # random start altitudes
//! # placement = "grid"                      # random | grid (jittered rows)
//!
//! [targets]
//! count = 100
//! motion = "random_walk"        # static | random_walk | persistent | recorded
//! w_max = 1.0                   # or "auto" with recorded motion
//! # positions = [[50.0, 50.0], ...]
//! # recorded motion (crate::recorded): trajectories from a file
//! # file = "../data/skillcorner-2417.csv.gz"   # relative to this file
//! # kinds = ["player", "referee"]            # default all
//! # start = 1000.0                           # file time at k = 0
//! # offset = [52.5, 34.0]                    # added to every position
//! # max_gap = 1.0                            # longest gap bridged (s)
//! # synthetic_twin = true   # the file's presence, (2.14)'s motion
//!
//! [solver]
//! formulation = "socp"
//! backend = "clarabel"
//! prune = true
//! ```

use serde::{Deserialize, Serialize};
use std::path::Path;
use swarmtrack_assign::{AssignmentKind, GossipSettings};
use swarmtrack_core::error::{ConfigError, finite, finite_lazy, positive};
use swarmtrack_core::{
    Area, NetworkSettings, QuadrotorParams, SensingParams, TargetMotion, TargetParams, TrackingParams,
};
use swarmtrack_track::TrackerSettings;

/// Which agent must cover each target at the start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StartCoverage {
    /// The agent whose initial region holds the target (its closest agent on
    /// the ground): the one whose tracking problem will constrain it.
    #[default]
    Owner,
    /// Any agent (the thesis's footnote in 2.1.4, literally).
    Any,
}

/// How a random start places the agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// Uniform in `Q` (the thesis's random starts). A large fleet rarely
    /// draws a start in which every target lies within range of its owner.
    #[default]
    Random,
    /// Rows of evenly spaced agents, as many rows as keep the cells near
    /// square, each agent moved by a uniform jitter of `agents.jitter` times
    /// its cell size: a start that covers `Q` for fleets of any size.
    Grid,
}

/// Actuator noise (Section 9, "Noise simulations"): the applied input is
/// `u + sigma`, each component of `sigma` a zero-mean Gaussian of standard
/// deviation `noise`, clipped to `noise_bound * noise`, drawn per step and
/// agent from the scenario's actuation stream. The actuator's own limit
/// (`f_max`, `u_max`) still clips the sum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuationParams {
    /// Standard deviation `mu` (input units: m/s^2 or rad/s).
    pub noise: f64,
    /// Clip of each component, in standard deviations.
    pub noise_bound: f64,
}

impl Default for ActuationParams {
    fn default() -> Self {
        Self { noise: 0.0, noise_bound: 3.0 }
    }
}

/// The vehicle an agent flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Vehicle {
    /// Quadrotor (2.9)-(2.10), limits from `[quadrotor]`.
    #[default]
    Quadrotor,
    /// Fixed-wing (2.11)-(2.12), specifications from `[fixed_wing]`.
    FixedWing,
}

/// The agents of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentsSpec {
    /// Number of agents `n` (taken from `positions` when absent there).
    pub count: Option<usize>,
    /// Explicit start positions `[E, N, h]`; otherwise random in `Q`.
    pub positions: Option<Vec<[f64; 3]>>,
    /// Range `[lo, hi]` of random start altitudes; default
    /// `[h_min, 3 h_min]`.
    pub altitude: Option<[f64; 2]>,
    /// Sensing range `R^i` of each agent; default `sensing.range` for all.
    pub ranges: Option<Vec<f64>>,
    /// The vehicle of every agent (unless `models` is given).
    pub model: Vehicle,
    /// The vehicle of each agent (a mixed team, Section 8.3).
    pub models: Option<Vec<Vehicle>>,
    /// Start headings of the fixed-wings (rad, one per agent, ignored for
    /// quadrotors); random when absent.
    pub headings: Option<Vec<f64>>,
    /// Draws of the random start before giving up on covering every target.
    pub placement_attempts: usize,
    /// Random start rule when `positions` is absent.
    pub placement: Placement,
    /// Jitter of a grid start, as a fraction of the cell size, in `[0, 1]`.
    pub jitter: f64,
    /// A random start is redrawn until every target is within
    /// `R - W_max dt` of this agent: the start velocity is zero, so
    /// `x_1 = x_0` is fixed and a target at the edge of the range could
    /// leave it before any plan can act; the margin keeps it covered at
    /// `k = 0` and `k = 1`.
    pub start_coverage: StartCoverage,
}

impl Default for AgentsSpec {
    fn default() -> Self {
        Self {
            count: None,
            positions: None,
            altitude: None,
            ranges: None,
            model: Vehicle::Quadrotor,
            models: None,
            headings: None,
            placement_attempts: 100_000,
            placement: Placement::Random,
            jitter: 0.25,
            start_coverage: StartCoverage::Owner,
        }
    }
}

impl AgentsSpec {
    /// Number of agents.
    pub fn count(&self) -> usize {
        self.count.or_else(|| self.positions.as_ref().map(Vec::len)).unwrap_or(10)
    }
}

/// The speed bound `W_max` of `[targets]`: a number (m/s), or `"auto"`
/// with recorded targets (derived from the recording when the simulation
/// is built: [`crate::recorded`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedBound {
    /// This many m/s.
    Value(f64),
    /// From the recorded motion (`"auto"`).
    Auto,
}

impl Serialize for SpeedBound {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        match self {
            SpeedBound::Value(v) => ser.serialize_f64(*v),
            SpeedBound::Auto => ser.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for SpeedBound {
    fn deserialize<D: serde::Deserializer<'de>>(de: D) -> Result<Self, D::Error> {
        struct Visit;
        impl serde::de::Visitor<'_> for Visit {
            type Value = SpeedBound;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a speed in m/s or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<SpeedBound, E> {
                Ok(SpeedBound::Value(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<SpeedBound, E> {
                Ok(SpeedBound::Value(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<SpeedBound, E> {
                Ok(SpeedBound::Value(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SpeedBound, E> {
                if v == "auto" {
                    Ok(SpeedBound::Auto)
                } else {
                    Err(E::custom(format!("expected a speed in m/s or \"auto\", got \"{v}\"")))
                }
            }
        }
        de.deserialize_any(Visit)
    }
}

impl SpeedBound {
    /// The bound in m/s; `"auto"` not yet resolved reads as 0 (a
    /// simulation resolves it before anything uses it).
    pub fn value(&self) -> f64 {
        match self {
            SpeedBound::Value(v) => *v,
            SpeedBound::Auto => 0.0,
        }
    }
}

/// The targets of a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetsSpec {
    /// Number of targets `m` (taken from `positions` when absent there).
    pub count: Option<usize>,
    /// Explicit start positions `[E, N]`; otherwise uniform in `Q`.
    pub positions: Option<Vec<[f64; 2]>>,
    /// Static, random walk (2.14), persistent, or recorded (beyond the
    /// thesis).
    pub motion: TargetMotion,
    /// Speed bound `W_max` (m/s), or `"auto"` with recorded motion.
    pub w_max: SpeedBound,
    /// Per-axis standard deviation of the random-walk velocity (default
    /// `W_max / 2`).
    pub velocity_std: Option<f64>,
    /// Step-to-step correlation of a `persistent` target's velocity, in
    /// `[0, 1]` (default 0.9).
    pub persistence: f64,
    /// Recorded motion: the CSV file (`.csv` or `.csv.gz`), relative to the
    /// scenario file ([`crate::recorded`] describes the format).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Recorded motion: which kinds become targets (default all).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kinds: Option<Vec<String>>,
    /// Recorded motion: the file's time `t` (s) at step 0 (default its
    /// first time).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    /// Recorded motion: `[dE, dN]` added to every recorded position (m).
    pub offset: [f64; 2],
    /// Recorded motion: the longest gap between two samples of a target
    /// bridged by interpolation (s); a longer one and the target is absent.
    pub max_gap: f64,
    /// Recorded motion: the recording's synthetic twin. The file still says
    /// which targets exist at each step and where each one appears, but
    /// while present a target moves by (2.14)'s random walk at `W_max`
    /// (drawn from the seed's target-motion stream), so the run has the
    /// same area, team and per-step target count as the recorded one with
    /// motion of the thesis's model.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub synthetic_twin: bool,
}

impl Default for TargetsSpec {
    fn default() -> Self {
        let p = TargetParams::default();
        Self {
            count: None,
            positions: None,
            motion: p.motion,
            w_max: SpeedBound::Value(p.w_max),
            velocity_std: p.velocity_std,
            persistence: p.persistence,
            file: None,
            kinds: None,
            start: None,
            offset: [0.0, 0.0],
            max_gap: 1.0,
            synthetic_twin: false,
        }
    }
}

impl TargetsSpec {
    /// The motion parameters (a synthetic twin's targets move as (2.14)'s
    /// random walk).
    pub fn params(&self) -> TargetParams {
        TargetParams {
            motion: if self.recorded() && self.synthetic_twin { TargetMotion::RandomWalk } else { self.motion },
            w_max: self.w_max.value(),
            velocity_std: self.velocity_std,
            persistence: self.persistence,
        }
    }

    /// Number of targets (for recorded motion: the slots, known once the
    /// simulation is built).
    pub fn count(&self) -> usize {
        self.count.or_else(|| self.positions.as_ref().map(Vec::len)).unwrap_or(100)
    }

    /// Whether the targets are replayed from a file.
    pub fn recorded(&self) -> bool {
        self.motion == TargetMotion::Recorded
    }

    fn validate_recorded(&self) -> Result<(), ConfigError> {
        if !self.recorded() {
            for (set, field) in [
                (self.file.is_some(), "targets.file"),
                (self.kinds.is_some(), "targets.kinds"),
                (self.start.is_some(), "targets.start"),
                (self.w_max == SpeedBound::Auto, "targets.w_max"),
                (self.synthetic_twin, "targets.synthetic_twin"),
            ] {
                if set {
                    return Err(ConfigError::new(field, "only with targets.motion = \"recorded\""));
                }
            }
            return Ok(());
        }
        if self.file.is_none() {
            return Err(ConfigError::new("targets.file", "motion = \"recorded\" needs the file of trajectories"));
        }
        if self.count.is_some() || self.positions.is_some() {
            let field = if self.count.is_some() { "targets.count" } else { "targets.positions" };
            return Err(ConfigError::new(field, "set by the recording with motion = \"recorded\""));
        }
        if let Some(start) = self.start {
            finite("targets.start", start)?;
        }
        finite("targets.offset[0]", self.offset[0])?;
        finite("targets.offset[1]", self.offset[1])?;
        if !self.max_gap.is_finite() || self.max_gap < 0.0 {
            return Err(ConfigError::new("targets.max_gap", format!("must be finite and >= 0, got {}", self.max_gap)));
        }
        if self.kinds.as_ref().is_some_and(Vec::is_empty) {
            return Err(ConfigError::new("targets.kinds", "is empty: no kind would become a target"));
        }
        Ok(())
    }
}

/// A closed-loop run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name used in reports.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The one seed every random draw comes from.
    pub seed: u64,
    /// Number of closed-loop steps.
    pub steps: usize,
    /// Assignment algorithm.
    pub algorithm: AssignmentKind,
    /// The ground rectangle `Q`.
    pub area: Area,
    /// Horizon and weights.
    pub tracking: TrackingParams,
    /// Quadrotor limits.
    pub quadrotor: QuadrotorParams,
    /// Fixed-wing specifications (2.11)-(2.12).
    pub fixed_wing: swarmtrack_core::FixedWingParams,
    /// The centralised baseline (`algorithm = "centralised"`).
    pub centralised: swarmtrack_track::CentralisedSettings,
    /// Sensing range and noise.
    pub sensing: SensingParams,
    /// Actuator noise.
    pub actuation: ActuationParams,
    /// Agents.
    pub agents: AgentsSpec,
    /// Targets.
    pub targets: TargetsSpec,
    /// How each agent solves its tracking problem.
    pub solver: TrackerSettings,
    /// Hand-over escort: an agent keeps a target it covered at the last step
    /// in its coverage constraint (not its cost) while the target lies in a
    /// neighbour's region beyond that neighbour's reach
    /// (`R_j - (W_max + v_max) dt`). The thesis has no such rule (its regions
    /// only move targets between agents that see them); without it a target
    /// handed to an agent that cannot see it yet is covered by nobody.
    pub escort: bool,
    /// The network gossip talks over.
    pub network: NetworkSettings,
    /// Gossip rule and exchange-protocol retries (`algorithm = "gossip"`).
    pub gossip: GossipSettings,
    /// Power weights of the regions (Definition 12).
    pub power: PowerSettings,
    /// What each step record holds.
    pub record: RecordDetail,
    /// Threads the agents' tracking problems are solved on: 1 (default)
    /// solves them one after another, 0 uses one thread per core. The
    /// results do not depend on it.
    pub threads: usize,
    /// Collision avoidance (Algorithm 6).
    pub collision: crate::events::CollisionSettings,
    /// Departures, arrivals and region swaps ([`crate::events`]).
    pub events: Vec<crate::events::Event>,
    /// Departures and arrivals triggered by flight time instead of scripted
    /// ([`crate::events`], "Endurance").
    pub endurance: crate::events::EnduranceSettings,
    /// Target estimation ([`crate::estimation`]).
    pub estimation: crate::estimation::EstimationSettings,
    /// How `swarmtrack fleet launch` runs the scenario as processes; the
    /// simulator does not read it.
    pub fleet: FleetOptions,
}

/// The `[fleet]` section: how the scenario runs as a fleet of processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FleetOptions {
    /// Zenoh over TLS with mutual authentication and the router's access
    /// control (default on): `fleet launch` makes the run's certificates
    /// and every process loads its own; off, the processes talk plain TCP
    /// and anyone who reaches the port may join.
    pub tls: bool,
}

impl Default for FleetOptions {
    fn default() -> Self {
        Self { tls: true }
    }
}

/// How much of the state each [`crate::StepRecord`] carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RecordDetail {
    /// Metrics plus agents, centroids, targets, the assignment and the
    /// regions (what the figures and replays need).
    #[default]
    Full,
    /// Metrics, agents and centroids only: the per-target and per-region
    /// vectors stay empty, for large studies where they would dominate
    /// the step's time and the trace's size.
    Metrics,
}

/// How region weights follow sensing ranges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PowerRule {
    /// No weights: the Voronoi partition.
    #[default]
    None,
    /// `w_i = scale * R_i^2`: the power diagram of the sensing discs, so an
    /// agent that sees farther gets more ground.
    RangeSquared,
}

/// The `[power]` table of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PowerSettings {
    /// The rule.
    pub rule: PowerRule,
    /// Its scale.
    pub scale: f64,
}

impl Default for PowerSettings {
    fn default() -> Self {
        Self { rule: PowerRule::None, scale: 1.0 }
    }
}

impl PowerSettings {
    /// The weight of an agent with sensing range `range`.
    pub fn weight(&self, range: f64) -> f64 {
        match self.rule {
            PowerRule::None => 0.0,
            PowerRule::RangeSquared => self.scale * range * range,
        }
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "default".into(),
            description: String::new(),
            seed: 1,
            steps: 60,
            algorithm: AssignmentKind::Sync,
            area: Area::default(),
            tracking: TrackingParams::default(),
            quadrotor: QuadrotorParams::default(),
            fixed_wing: swarmtrack_core::FixedWingParams::default(),
            centralised: swarmtrack_track::CentralisedSettings::default(),
            sensing: SensingParams::default(),
            actuation: ActuationParams::default(),
            agents: AgentsSpec::default(),
            targets: TargetsSpec::default(),
            solver: TrackerSettings::default(),
            escort: true,
            network: NetworkSettings::default(),
            gossip: GossipSettings::default(),
            power: PowerSettings::default(),
            record: RecordDetail::Full,
            threads: 1,
            collision: crate::events::CollisionSettings::default(),
            events: Vec::new(),
            endurance: crate::events::EnduranceSettings::default(),
            estimation: crate::estimation::EstimationSettings::default(),
            fleet: FleetOptions::default(),
        }
    }
}

/// Largest fleet and target set accepted (a typo guard, not a limit of the
/// method).
pub const MAX_AGENTS: usize = 100_000;
/// See [`MAX_AGENTS`].
pub const MAX_TARGETS: usize = 10_000_000;
/// See [`MAX_AGENTS`].
pub const MAX_STEPS: usize = 10_000_000;

impl Scenario {
    /// Parses TOML text.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the offending field (unknown field, wrong
    /// type, invalid value).
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let de = toml::Deserializer::parse(text).map_err(|e| ConfigError::new("scenario", one_line(&e.to_string())))?;
        Self::deserialize_valid(de)
    }

    /// A scenario from a TOML value shaped like its file (what a binding
    /// hands over: a dict, or a scenario serialised with
    /// `toml::Value::try_from` and edited).
    ///
    /// # Errors
    /// A [`ConfigError`] naming the offending field, as [`Scenario::from_toml`].
    pub fn from_toml_value(value: toml::Value) -> Result<Self, ConfigError> {
        Self::deserialize_valid(value)
    }

    /// A scenario from any deserializer of its TOML shape, validated; an
    /// error names the path of the field it arose at.
    fn deserialize_valid<'de, D>(de: D) -> Result<Self, ConfigError>
    where
        D: serde::Deserializer<'de>,
        D::Error: std::fmt::Display,
    {
        let scenario: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let field = if path.is_empty() || path == "." || path == "?" { "scenario".to_string() } else { path };
            ConfigError::new(field, one_line(&e.into_inner().to_string()))
        })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Reads and parses a TOML file; the name defaults to the file stem.
    ///
    /// # Errors
    /// A [`ConfigError`] for an unreadable file or an invalid scenario.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new("scenario", format!("cannot read {}: {e}", path.display())))?;
        let mut s = Self::from_toml(&text)?;
        // a recording's path is relative to the scenario file
        if let Some(file) = &mut s.targets.file
            && Path::new(file.as_str()).is_relative()
            && let Some(dir) = path.parent()
        {
            *file = dir.join(file.as_str()).to_string_lossy().into_owned();
        }
        Ok(match path.file_stem() {
            Some(stem) => s.named_after(&stem.to_string_lossy()),
            None => s,
        })
    }

    /// The scenario with its name set to `stem` (its file's stem) unless
    /// the file names it: how [`Scenario::from_file`] and the built-in
    /// [`crate::library`] name a scenario.
    pub(crate) fn named_after(mut self, stem: &str) -> Self {
        if self.name == "default" || self.name.is_empty() {
            self.name = stem.to_string();
        }
        self
    }

    /// Checks every field.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.steps == 0 || self.steps > MAX_STEPS {
            return Err(ConfigError::new("steps", format!("must be in 1..={MAX_STEPS}, got {}", self.steps)));
        }
        self.area.validate().map_err(|e| e.within("area"))?;
        self.tracking.validate().map_err(|e| e.within("tracking"))?;
        self.quadrotor.validate().map_err(|e| e.within("quadrotor"))?;
        self.fixed_wing.validate().map_err(|e| e.within("fixed_wing"))?;
        self.centralised.validate()?;
        swarmtrack_core::error::non_negative("actuation.noise", self.actuation.noise)?;
        swarmtrack_core::error::non_negative("actuation.noise_bound", self.actuation.noise_bound)?;
        self.sensing.validate().map_err(|e| e.within("sensing"))?;
        self.solver.validate().map_err(|e| e.within("solver"))?;
        self.targets.validate_recorded()?;
        self.targets.params().validate().map_err(|e| e.within("targets"))?;

        let n = self.agents.count();
        if n == 0 || n > MAX_AGENTS {
            return Err(ConfigError::new("agents.count", format!("must be in 1..={MAX_AGENTS}, got {n}")));
        }
        if let Some(pos) = &self.agents.positions {
            if pos.len() != n {
                return Err(ConfigError::new(
                    "agents.positions",
                    format!("has {} positions but agents.count is {n}", pos.len()),
                ));
            }
            for (i, p) in pos.iter().enumerate() {
                for (a, v) in p.iter().enumerate() {
                    finite_lazy(|| format!("agents.positions[{i}][{a}]"), *v)?;
                }
                if !self.area.contains(&swarmtrack_core::Vec2::new(p[0], p[1])) {
                    return Err(ConfigError::new(format!("agents.positions[{i}]"), "lies outside the area Q"));
                }
                if self.vehicle_of(i) == Vehicle::Quadrotor && p[2] < self.quadrotor.h_min {
                    return Err(ConfigError::new(
                        format!("agents.positions[{i}][2]"),
                        format!("altitude {} is below quadrotor.h_min = {}", p[2], self.quadrotor.h_min),
                    ));
                }
            }
        }
        if let Some([lo, hi]) = self.agents.altitude {
            finite("agents.altitude[0]", lo)?;
            finite("agents.altitude[1]", hi)?;
            if lo < self.quadrotor.h_min || hi < lo {
                return Err(ConfigError::new(
                    "agents.altitude",
                    format!("must satisfy h_min = {} <= lo <= hi, got [{lo}, {hi}]", self.quadrotor.h_min),
                ));
            }
        }
        if let Some(r) = &self.agents.ranges {
            if r.len() != n {
                return Err(ConfigError::new(
                    "agents.ranges",
                    format!("has {} ranges but agents.count is {n}", r.len()),
                ));
            }
            for (i, v) in r.iter().enumerate() {
                positive(&format!("agents.ranges[{i}]"), *v)?;
            }
        }
        if let Some(models) = &self.agents.models
            && models.len() != n
        {
            return Err(ConfigError::new(
                "agents.models",
                format!("has {} models but agents.count is {n}", models.len()),
            ));
        }
        if let Some(h) = &self.agents.headings {
            if h.len() != n {
                return Err(ConfigError::new(
                    "agents.headings",
                    format!("has {} headings but agents.count is {n}", h.len()),
                ));
            }
            for (i, v) in h.iter().enumerate() {
                finite_lazy(|| format!("agents.headings[{i}]"), *v)?;
            }
        }
        for i in 0..n {
            if self.vehicle_of(i) == Vehicle::FixedWing && self.range_of(i) <= self.fixed_wing.altitude {
                return Err(ConfigError::new(
                    if self.agents.ranges.is_some() { format!("agents.ranges[{i}]") } else { "sensing.range".into() },
                    format!(
                        "{} does not reach the ground from fixed_wing.altitude = {}",
                        self.range_of(i),
                        self.fixed_wing.altitude
                    ),
                ));
            }
        }
        self.network.validate().map_err(|e| e.within("network"))?;
        self.gossip.validate().map_err(|e| e.within("gossip"))?;
        crate::scenario::finite_scale(self.power.scale)?;
        if self.threads > 1024 {
            return Err(ConfigError::new("threads", format!("must be at most 1024, got {}", self.threads)));
        }
        if !(0.0..=1.0).contains(&self.agents.jitter) {
            return Err(ConfigError::new("agents.jitter", format!("must be in [0, 1], got {}", self.agents.jitter)));
        }
        if self.agents.placement_attempts == 0 {
            return Err(ConfigError::new("agents.placement_attempts", "must be at least 1"));
        }

        let m = self.targets.count();
        if m > MAX_TARGETS {
            return Err(ConfigError::new("targets.count", format!("must be at most {MAX_TARGETS}, got {m}")));
        }
        if let Some(pos) = &self.targets.positions {
            if pos.len() != m {
                return Err(ConfigError::new(
                    "targets.positions",
                    format!("has {} positions but targets.count is {m}", pos.len()),
                ));
            }
            for (q, p) in pos.iter().enumerate() {
                finite_lazy(|| format!("targets.positions[{q}][0]"), p[0])?;
                finite_lazy(|| format!("targets.positions[{q}][1]"), p[1])?;
                if !self.area.contains(&swarmtrack_core::Vec2::new(p[0], p[1])) {
                    return Err(ConfigError::new(
                        format!("targets.positions[{q}]"),
                        format!("[{}, {}] lies outside the area Q", p[0], p[1]),
                    ));
                }
            }
        }
        positive("sensing.range", self.sensing.range)?;
        self.collision.validate().map_err(|e| e.within("collision"))?;
        self.estimation.validate().map_err(|e| e.within("estimation"))?;
        crate::events::validate_events(&self.events, n, self.steps, &self.area)?;
        self.endurance.validate().map_err(|e| e.within("endurance"))?;
        if self.endurance.enabled {
            use crate::events::EventKind;
            if let Some(i) = self.events.iter().position(|e| matches!(e.kind, EventKind::Depart | EventKind::Arrive)) {
                return Err(ConfigError::new(
                    format!("events[{i}].kind"),
                    "with [endurance] enabled, flight time triggers departures and arrivals; remove the scripted \
                     ones or disable endurance",
                ));
            }
        }
        if self.algorithm == AssignmentKind::Centralised {
            if self.endurance.enabled {
                return Err(ConfigError::new(
                    "endurance.enabled",
                    "the centralised baseline plans a fixed team; departures and arrivals need an assignment layer",
                ));
            }
            if !self.events.is_empty() {
                return Err(ConfigError::new(
                    "events",
                    "the centralised baseline plans a fixed team; departures and arrivals need an assignment layer",
                ));
            }
            if self.collision.enabled {
                return Err(ConfigError::new(
                    "collision.enabled",
                    "collision avoidance acts through the agents' own tracking problems, which the centralised \
                     baseline does not have",
                ));
            }
        }
        Ok(())
    }

    /// The vehicle agent `i` flies.
    pub fn vehicle_of(&self, i: usize) -> Vehicle {
        self.agents.models.as_ref().and_then(|m| m.get(i).copied()).unwrap_or(self.agents.model)
    }

    /// The model (with its limits) agent `i` flies.
    pub fn model_of(&self, i: usize) -> swarmtrack_core::AgentModel {
        match self.vehicle_of(i) {
            Vehicle::Quadrotor => swarmtrack_core::AgentModel::Quadrotor(self.quadrotor),
            Vehicle::FixedWing => swarmtrack_core::AgentModel::FixedWing(self.fixed_wing),
        }
    }

    /// The sensing range of agent `i`.
    pub fn range_of(&self, i: usize) -> f64 {
        self.agents.ranges.as_ref().and_then(|r| r.get(i).copied()).unwrap_or(self.sensing.range)
    }

    /// The altitude band of random starts.
    pub fn start_altitudes(&self) -> [f64; 2] {
        self.agents.altitude.unwrap_or([self.quadrotor.h_min, 3.0 * self.quadrotor.h_min.max(1.0 / 3.0)])
    }
}

fn finite_scale(v: f64) -> Result<(), ConfigError> {
    swarmtrack_core::error::non_negative("power.scale", v).map(|_| ())
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_scenario_is_table_9_1() {
        let s = Scenario::from_toml("").unwrap();
        assert_eq!(s.agents.count(), 10);
        assert_eq!(s.targets.count(), 100);
        assert_eq!(s.sensing.range, 40.0);
        assert_eq!(s.steps, 60);
    }

    #[test]
    fn bad_scenarios_name_the_field() {
        let cases = [
            ("bogus = 1", "bogus"),
            ("[agents]\ncount = 0", "agents.count"),
            ("[sensing]\nrange = 0.0", "sensing.range"),
            ("[sensing]\nrange = -3.0", "sensing.range"),
            ("[tracking]\nhorizon = 1", "tracking.horizon"),
            ("[tracking]\nworst_case = \"three-steps\"", "tracking.worst_case"),
            ("[targets]\npositions = [[10.0, 10.0], [150.0, 3.0]]", "targets.positions[1]"),
            ("[quadrotor]\nv_max = nan", "quadrotor.v_max"),
            ("[quadrotor]\nh_min = inf", "quadrotor.h_min"),
            ("[targets]\nw_max = -1.0", "targets.w_max"),
            ("[targets]\nmotion = \"persistent\"\npersistence = 1.5", "targets.persistence"),
            ("[targets]\nmotion = \"sideways\"", "targets.motion"),
            ("algorithm = \"magic\"", "algorithm"),
            ("[agents]\npositions = [[1.0, 2.0]]", "agents.positions[0]"),
            ("[fixed_wing]\nu_max = 0.0", "fixed_wing.u_max"),
            ("[fixed_wing]\nspeed = nan", "fixed_wing.speed"),
            ("[agents]\ncount = 2\nmodels = [\"quadrotor\"]", "agents.models"),
            ("[agents]\ncount = 2\nmodels = [\"quadrotor\", \"glider\"]", "agents.models[1]"),
            ("[agents]\ncount = 1\nheadings = [inf]", "agents.headings[0]"),
            ("[agents]\nmodel = \"fixed_wing\"\n[sensing]\nrange = 9.0", "sensing.range"),
            ("[solver.scp]\ni_max = 0", "solver.scp.i_max"),
            ("[actuation]\nnoise = -0.1", "actuation.noise"),
            ("[actuation]\nnoise_bound = nan", "actuation.noise_bound"),
            ("[centralised]\nstarts = 0", "centralised.starts"),
            ("[solver.scp]\nalpha = 1.5", "solver.scp.alpha"),
            ("[solver.scp]\nmethod = \"newton\"", "solver.scp.method"),
            ("[solver]\nbackend = \"cplex\"", "solver.backend"),
            ("[network]\np_loss = 2.0", "network.p_loss"),
            ("[gossip]\np_gossip = -0.5", "gossip.p_gossip"),
            ("[agents]\ncount = 2\nranges = [40.0]", "agents.ranges"),
            ("[agents]\ncount = 2\nranges = [40.0, -1.0]", "agents.ranges[1]"),
            ("[area]\ne_max = -5.0", "area.e_max"),
            ("steps = 0", "steps"),
            ("[agents]\nvelocity = 3", "agents.velocity"),
            ("[agents]\nplacement = \"hex\"", "agents.placement"),
            ("[agents]\njitter = 1.5", "agents.jitter"),
            ("[agents]\njitter = nan", "agents.jitter"),
            ("record = \"everything\"", "record"),
            ("[collision]\nrange = 0.0", "collision.range"),
            ("[collision]\nclimb_rate = nan", "collision.climb_rate"),
            ("[collision]\nalert = 5.0", "collision.alert"),
            ("[[events]]\nstep = 3\nkind = \"depart\"\nagent = 10", "events[0].agent"),
            ("[[events]]\nstep = 3\nkind = \"leave\"\nagent = 1", "events[0].kind"),
            ("[[events]]\nstep = 3\nkind = \"depart\"", "events[0]"),
            ("[agents]\ncount = 1\n[[events]]\nstep = 3\nkind = \"depart\"\nagent = 0", "events[0].agent"),
            ("algorithm = \"centralised\"\n[[events]]\nstep = 3\nkind = \"depart\"\nagent = 0", "events"),
            ("[endurance]\nflight_steps = 0", "endurance.flight_steps"),
            ("[endurance]\nenabled = true\nturnaround_steps = 0", "endurance.turnaround_steps"),
            ("[endurance]\nenabled = true\nmax_away = 0", "endurance.max_away"),
            ("[endurance]\nrange = 3", "endurance.range"),
            (
                "[endurance]\nenabled = true\n[[events]]\nstep = 3\nkind = \"swap_regions\"\nagent = 0\nwith = 1\n\
                 [[events]]\nstep = 3\nkind = \"depart\"\nagent = 1",
                "events[1].kind",
            ),
            ("algorithm = \"centralised\"\n[endurance]\nenabled = true", "endurance.enabled"),
        ];
        for (text, field) in cases {
            let err = Scenario::from_toml(text).unwrap_err();
            assert_eq!(err.field, field, "{text:?}: {err}");
        }
    }

    #[test]
    fn unreadable_file_is_an_error() {
        let err = Scenario::from_file(Path::new("/nonexistent/x.toml")).unwrap_err();
        assert_eq!(err.field, "scenario");
        assert!(err.message.contains("cannot read"));
    }
}
