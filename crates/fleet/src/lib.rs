//! # swarmtrack-fleet
//!
//! The same agents as the simulator, each its own OS process, talking over
//! [Zenoh](https://zenoh.io). A *world* process simulates what is physical
//! (targets, vehicle dynamics, sensing) and writes the trace; each *agent*
//! process runs the agent's part of the assignment (Algorithms 1, 2 or 5):
//! the loss-tolerant exchange protocol ([`swarmtrack_assign::ExchangeAgent`],
//! over [`ZenohNetwork`], an implementation of the simulator's
//! [`swarmtrack_core::Network`]) and its own tracking problem
//! ([`swarmtrack_sim::AgentRuntime::plan_step`], the simulator's code path).
//!
//! ## Key expressions (`<run>` names one run)
//!
//! | key | from -> to | what |
//! | --- | --- | --- |
//! | `swarmtrack/<run>/agent/<i>/tick` | world -> agent i | step `k`: its state and observations (and traffic) |
//! | `swarmtrack/<run>/agent/<i>/reply` | agent i -> world | its plan, region, centroid (and vertical command) for step `k` |
//! | `swarmtrack/<run>/agent/<i>/beacon` | agent i -> all agents | its position, region and centroid (neighbour discovery, and the region a departure hands on) |
//! | `swarmtrack/<run>/agent/<i>/inbox/<j>` | agent j -> agent i | gossip exchange messages |
//! | `swarmtrack/<run>/agent/<i>/handover/<j>` | agent j -> agent i | estimation on: the tracks j hands i at a step (maybe none) |
//! | `swarmtrack/<run>/agent/<i>/grant/<j>` | host j -> newcomer i | Algorithm 8: the newcomer's half of the host's region |
//! | `swarmtrack/<run>/alive/<i>` | liveliness token of agent i | membership |
//! | `swarmtrack/<run>/stop` | world -> all | the run is over |
//!
//! Every key an agent publishes on names it (`<i>` in its own keys, `<j>`
//! last in another's), and a receiver takes the sender from the key and
//! drops a payload that claims another; with TLS on, the router's access
//! control lets each certificate publish only on its own agent's keys
//! (see [Authentication](#authentication-and-permissions)).
//!
//! ## Lock-step ticks
//!
//! The world applies the step's team changes, senses for step `k`, sends
//! each live agent its tick, and waits for the replies until
//! `tick_timeout`; an agent that misses the deadline keeps its last plan
//! (the world applies that plan's next input). Each agent, on its tick:
//! applies the team's changes, updates its tracks (estimation on), handles
//! the exchange messages that arrived (offers aside), retries, starts the
//! step's exchanges of its assignment (Algorithm 5: with the simulator's
//! draw; then the step's offers in initiator order, the simulator's first
//! round), handles messages until its exchange is over, hands over tracks
//! (estimation on), then plans and replies. Every process draws every
//! member's choice alike, so an agent knows which offers its view expects
//! at the step: the first round ends when those are in, and the exchange
//! window when its own exchange is over and those offers are handled. Over
//! a perfect network either waits for an expected offer up to a quarter of
//! `tick_timeout` (it comes unless its sender is still in an older
//! exchange); over a lossy or delayed one the first round lasts at most
//! 5 ms and the window at most `exchange_window`, and on past it while its own
//! exchange is in progress, up to a quarter of `tick_timeout`: an offer
//! that reached a peer which had already replied waits out that bound).
//! The waits block on the inbox (no polling), so a tick takes about the
//! middleware's round trips, not the windows' lengths. Every message an
//! agent handles is handled before its reply, so the regions the replies
//! carry never leave a gap (the exchange protocol takes in before it gives
//! up), and they overlap only when an exchange outlasts that bound.
//!
//! ## Membership
//!
//! Each agent declares a liveliness token; the world and the agents watch
//! `alive/*`. When a token goes without notice (process killed, link gone)
//! the survivors run the departure (Algorithm 7) without a coordinator:
//! each applies [`swarmtrack_assign::membership::choose_receiver`] to its
//! view with the draw all of them compute alike (a hash of the seed and the
//! departed agent); the one
//! chosen takes the region whole and re-sends its reply for the step at
//! once; the others only drop an exchange in progress with it. The world
//! does not close a tick while a lost agent's region has not been taken (up
//! to `tick_timeout`), so no target is in no region at any step. The Zenoh
//! lease is `lease_ms` (default 1000 ms, keep-alive four times per lease),
//! so a lost link is noticed within about a second; a killed process closes
//! its TCP link and is noticed at once.
//!
//! Scripted changes (the scenario's `depart` and `arrive` events) and
//! processes that ask to join (a token that appears for an agent out of
//! the team, `fleet launch --late AGENT@STEP`) are announced by the world
//! in the ticks of their step ([`Tick::changes`]), each with the position
//! of the scenario's event stream its random choice draws from
//! ([`TeamChange::pick`]); every member applies them, in order, before it
//! assigns. For an arrival (Algorithm 8) the host
//! ([`swarmtrack_assign::membership::choose_host`]) splits its region with
//! the newcomer ([`swarmtrack_assign::membership::arrive`], the
//! simulator's split), keeps one half, sends the other on
//! `agent/<j>/grant`, and both re-send their replies; the world does not
//! close the tick until the newcomer holds its half. An agent a departure
//! names drops its token and waits, out of the team, for an arrival.
//!
//! ## Assignment
//!
//! Gossip runs Algorithm 5 (each agent starts with probability
//! `p_gossip`) or Algorithm 2 (one pair of the team drawn alike by every
//! process); sync runs Algorithm 1 in the rounds of
//! [`swarmtrack_assign::sync::rounds`], one exchange per agent at a time
//! (docs/fleet.md).
//!
//! ## Collision avoidance
//!
//! With `collision.enabled`, each agent runs Algorithm 6 for itself, the
//! simulator's rule ([`swarmtrack_sim::manoeuvre::update`]) on what it
//! senses of the traffic: the world's tick carries the states at `k` of the
//! other members within the team's largest alert radius (a transponder's
//! report, so both agents of a pair see the same two states at the same
//! step), and a tie in altitude is broken by the coin the world draws where
//! the simulator does and announces to the pair ([`Tick::ties`]; else
//! [`swarmtrack_sim::manoeuvre::shared_coin`] from the seed, the step and
//! the pair, which both toss alike). The two therefore agree on who climbs
//! without a message. The agent keeps its manoeuvres from tick to tick,
//! plans with its vertical command (a quadrotor's altitude floor, a
//! fixed-wing's climb) and replies it; the world applies a fixed-wing's
//! climb with the first input, and traces the manoeuvres the replies
//! report. An agent that misses a deadline keeps its last command; a
//! fixed-wing's climb is replayed towards the altitude it headed for
//! ([`swarmtrack_sim::manoeuvre::Vertical::replayed`]) and stops there.
//!
//! ## Loopback
//!
//! The world hosts the Zenoh router on `tcp/127.0.0.1:<port>`; agents are
//! clients with that one explicit connect endpoint; multicast scouting is
//! off. Runs are bounded in steps, and every wait in time.
#![deny(missing_docs)]

mod agent;
pub mod certs;
pub mod denials;
mod launch;
mod network;
pub mod probe;
pub mod relay;
pub mod timeline;
pub mod wire;
mod world;

pub use agent::{check_scenario, run_agent};
pub use launch::{AgentAt, FLEET_ZENOH_RUNTIME, endpoint_host, free_port, launch};
pub use network::ZenohNetwork;
pub use world::run_world;

use serde::{Deserialize, Serialize};
use std::time::Duration;
use swarmtrack_assign::{Partition, membership};
use swarmtrack_core::{AgentState, NetworkStats};
use swarmtrack_sim::manoeuvre::Vertical;
use zenoh::Wait;

/// Why a fleet process stopped early.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    /// Zenoh refused or failed.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A run's certificates could not be made or are not there.
    #[error("certificates: {0}")]
    Certs(String),
    /// The scenario is not one a fleet can run.
    #[error("{0}")]
    Config(#[from] swarmtrack_core::error::ConfigError),
    /// Writing results failed.
    #[error("{0}")]
    Run(#[from] swarmtrack_sim::RunError),
    /// A wait ran out.
    #[error("timed out: {0}")]
    Timeout(String),
    /// Starting or watching a child process failed.
    #[error("process: {0}")]
    Process(String),
}

pub(crate) fn zerr(e: impl std::fmt::Display) -> FleetError {
    FleetError::Zenoh(e.to_string())
}

/// How a fleet run talks and waits.
#[derive(Debug, Clone)]
pub struct FleetSettings {
    /// Names the run in every key expression.
    pub run: String,
    /// The router's endpoint, e.g. `tcp/127.0.0.1:7447` (with
    /// [`FleetSettings::certs`], a `tcp/` endpoint is taken as `quic/`,
    /// the same port over UDP).
    pub endpoint: String,
    /// How long the world waits for the replies of a tick.
    pub tick_timeout: Duration,
    /// How long an agent keeps handling exchange messages before it plans.
    pub exchange_window: Duration,
    /// Zenoh's link lease (ms).
    pub lease_ms: u64,
    /// How long anyone waits for the others to show up, or an agent for its
    /// next tick, before giving up.
    pub patience: Duration,
    /// Agents out of the team at the start (they may join later).
    pub absent: Vec<usize>,
    /// The run's certificates ([`certs::write_certs`]): TLS with mutual
    /// authentication and the router's access control. `None`: plain TCP,
    /// no access control.
    pub certs: Option<certs::CertDir>,
}

impl Default for FleetSettings {
    fn default() -> Self {
        Self {
            run: "run".into(),
            endpoint: "tcp/127.0.0.1:7447".into(),
            tick_timeout: Duration::from_millis(2000),
            exchange_window: Duration::from_millis(15),
            lease_ms: 1000,
            patience: Duration::from_secs(30),
            absent: Vec::new(),
            certs: None,
        }
    }
}

impl FleetSettings {
    pub(crate) fn key(&self, rest: &str) -> String {
        format!("swarmtrack/{}/{rest}", self.run)
    }

    /// The endpoint as the processes use it: `quic/` (TLS 1.3 inside QUIC)
    /// when the run has certificates. Not Zenoh's `tls/` link: in Zenoh
    /// 1.10 it reads and writes one rustls stream from two tasks at once
    /// (eclipse-zenoh/zenoh#2557), and here it closed a link in the middle
    /// of 7 of 12 five-agent runs ("TX task failed: handshake not
    /// complete"), which the team took for a departure.
    pub fn link_endpoint(&self) -> String {
        match (&self.certs, self.endpoint.strip_prefix("tcp/")) {
            (Some(_), Some(rest)) => format!("quic/{rest}"),
            _ => self.endpoint.clone(),
        }
    }

    /// The Zenoh configuration of a member (`None` the world, `Some(i)`
    /// agent `i`) of a team of `n`: the world is the router listening on
    /// the endpoint, agents are clients connecting to it (retrying for
    /// [`FleetSettings::patience`]); multicast
    /// scouting off, the lease set. With certificates: QUIC, each side
    /// showing its own certificate and trusting the run's authority alone
    /// (an agent checks the world's name against the endpoint's host), and
    /// on the router the access control of [`access_control`].
    ///
    /// # Errors
    /// [`FleetError::Certs`] when a member's files are missing;
    /// [`FleetError::Zenoh`] when Zenoh refuses a setting.
    pub fn config(&self, who: Option<usize>, n: usize) -> Result<zenoh::Config, FleetError> {
        let router = who.is_none();
        // keep trying (a handshake over a lossy link can fail) for as long
        // as anyone waits for the others to show up
        let mut c = self.base_config(router, &self.link_endpoint(), self.patience)?;
        if let Some(dir) = &self.certs {
            dir.check(who)?;
            let (cert, key) = dir.member(who);
            if router {
                set_json(&mut c, "transport/link/tls/root_ca_certificate", &json_path(&dir.ca())?)?;
                set_json(&mut c, "transport/link/tls/enable_mtls", "true")?;
                set_json(&mut c, "transport/link/tls/listen_certificate", &json_path(&cert)?)?;
                set_json(&mut c, "transport/link/tls/listen_private_key", &json_path(&key)?)?;
                set_json(&mut c, "access_control", &access_control(&self.run, n).to_string())?;
            } else {
                set_client_tls(&mut c, &dir.ca(), Some((&cert, &key)))?;
                set_json(&mut c, "transport/link/tls/verify_name_on_connect", "true")?;
            }
        }
        Ok(c)
    }

    /// What every process of a run sets alike: the router listening on
    /// `endpoint`, or a client connecting to it (retrying for
    /// `connect_timeout`); multicast scouting off, the lease set.
    pub(crate) fn base_config(
        &self,
        router: bool,
        endpoint: &str,
        connect_timeout: Duration,
    ) -> Result<zenoh::Config, FleetError> {
        let mut c = zenoh::Config::default();
        let endpoints = serde_json::to_string(&[endpoint]).map_err(zerr)?;
        if router {
            set_json(&mut c, "mode", "\"router\"")?;
            set_json(&mut c, "listen/endpoints", &endpoints)?;
        } else {
            set_json(&mut c, "mode", "\"client\"")?;
            set_json(&mut c, "connect/endpoints", &endpoints)?;
            set_json(&mut c, "listen/endpoints", "[]")?;
            set_json(&mut c, "connect/timeout_ms", &connect_timeout.as_millis().to_string())?;
        }
        set_json(&mut c, "scouting/multicast/enabled", "false")?;
        set_json(&mut c, "scouting/gossip/enabled", "false")?;
        set_json(&mut c, "transport/link/tx/lease", &self.lease_ms.to_string())?;
        set_json(&mut c, "transport/link/tx/keep_alive", "4")?;
        Ok(c)
    }

    /// Whether these settings run `scenario` as it asks: with its
    /// `[fleet] tls` on, only with certificates (a member does not fall
    /// back to plain TCP).
    ///
    /// # Errors
    /// [`FleetError::Certs`] naming `fleet.tls` when certificates are
    /// asked for and none were given.
    pub fn check_security(&self, scenario: &swarmtrack_sim::Scenario) -> Result<(), FleetError> {
        if scenario.fleet.tls && self.certs.is_none() {
            return Err(FleetError::Certs(
                "fleet.tls: the scenario asks for authenticated links; give --certs DIR (made by `swarmtrack fleet \
                 certs`) or set [fleet] tls = false"
                    .into(),
            ));
        }
        Ok(())
    }

    pub(crate) fn open(&self, who: Option<usize>, n: usize) -> Result<zenoh::Session, FleetError> {
        zenoh::open(self.config(who, n)?).wait().map_err(zerr)
    }
}

/// Sets one Zenoh setting from its JSON5 text.
pub(crate) fn set_json(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), FleetError> {
    c.insert_json5(key, value).map_err(zerr)
}

/// A path as a JSON string.
pub(crate) fn json_path(p: &std::path::Path) -> Result<String, FleetError> {
    serde_json::to_string(&p.display().to_string()).map_err(zerr)
}

/// A TLS client's side: it trusts `ca` alone and, given a certificate and
/// its key, shows them (mutual authentication).
pub(crate) fn set_client_tls(
    c: &mut zenoh::Config,
    ca: &std::path::Path,
    shown: Option<(&std::path::Path, &std::path::Path)>,
) -> Result<(), FleetError> {
    set_json(c, "transport/link/tls/root_ca_certificate", &json_path(ca)?)?;
    if let Some((cert, key)) = shown {
        set_json(c, "transport/link/tls/enable_mtls", "true")?;
        set_json(c, "transport/link/tls/connect_certificate", &json_path(cert)?)?;
        set_json(c, "transport/link/tls/connect_private_key", &json_path(key)?)?;
    }
    Ok(())
}

/// The router's access control for run `run` and agents `0..n`: nothing
/// is allowed but what a rule names. Agent `i` (its certificate's common
/// name `agent-<i>`) may publish its replies and beacons
/// (`agent/<i>/reply`, `agent/<i>/beacon`), messages signed with its own
/// id into the others' inboxes (`agent/*/inbox/<i>`, `agent/*/handover/<i>`,
/// `agent/*/grant/<i>`), and its own liveliness token (`alive/<i>`); it
/// may subscribe to its own keys (`agent/<i>/...`), the beacons, the
/// tokens and the stop. Ticks and the stop come from the world, which is
/// the router itself and so under no rule; no agent may put them. The
/// router forwards to an agent only what it may subscribe to. A denied
/// message is dropped by the router and reported by Zenoh as a trace
/// event, which the world counts ([`denials`]).
pub fn access_control(run: &str, n: usize) -> serde_json::Value {
    use serde_json::json;
    let p = format!("swarmtrack/{run}");
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for i in 0..n {
        let own_subs = [
            format!("{p}/agent/{i}/tick"),
            format!("{p}/agent/{i}/inbox/*"),
            format!("{p}/agent/{i}/handover/*"),
            format!("{p}/agent/{i}/grant/*"),
            format!("{p}/agent/*/beacon"),
            format!("{p}/stop"),
        ];
        let puts = [
            format!("{p}/agent/{i}/reply"),
            format!("{p}/agent/{i}/beacon"),
            format!("{p}/agent/*/inbox/{i}"),
            format!("{p}/agent/*/handover/{i}"),
            format!("{p}/agent/*/grant/{i}"),
        ];
        let r = |id: &str| format!("{id}-{i}");
        rules.push(json!({"id": r("put"), "messages": ["put"], "flows": ["ingress"], "permission": "allow", "key_exprs": puts}));
        rules.push(json!({"id": r("subscribe"), "messages": ["declare_subscriber"], "flows": ["ingress"], "permission": "allow", "key_exprs": own_subs}));
        rules.push(json!({"id": r("receive"), "messages": ["put"], "flows": ["egress"], "permission": "allow", "key_exprs": own_subs}));
        rules.push(json!({"id": r("token"), "messages": ["liveliness_token"], "flows": ["ingress"], "permission": "allow", "key_exprs": [format!("{p}/alive/{i}")]}));
        subjects.push(json!({"id": format!("agent-{i}"), "cert_common_names": [certs::member_name(Some(i))]}));
        policies.push(json!({"rules": [r("put"), r("subscribe"), r("receive"), r("token"), "team", "team-egress"], "subjects": [format!("agent-{i}")]}));
    }
    // the world's certificate is the router's own: a client showing it is
    // under no allowing rule, and its denials are logged like any other
    subjects.push(json!({"id": "world", "cert_common_names": [certs::member_name(None)]}));
    policies.push(json!({"rules": ["nothing"], "subjects": ["world"]}));
    rules.push(
        json!({"id": "nothing", "messages": ["put"], "flows": ["ingress"], "permission": "deny", "key_exprs": ["**"]}),
    );
    // what every member needs alike: who is alive, and which keys have
    // subscribers (the router tells a client where its puts are wanted)
    rules.push(json!({
        "id": "team",
        "messages": ["declare_liveliness_subscriber", "liveliness_query"],
        "flows": ["ingress", "egress"],
        "permission": "allow",
        "key_exprs": [format!("{p}/alive/*")],
    }));
    rules.push(json!({
        "id": "team-egress",
        "messages": ["liveliness_token", "declare_subscriber"],
        "flows": ["egress"],
        "permission": "allow",
        "key_exprs": [format!("{p}/**")],
    }));
    json!({"enabled": true, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies})
}

/// World -> agent: step `k`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Tick {
    /// Step.
    pub k: usize,
    /// The agent's state at `k`.
    pub state: AgentState,
    /// Its observations `(target, [E, N])`.
    pub observations: Vec<(usize, [f64; 2])>,
    /// Traffic (collision avoidance on): the states at `k` of the other
    /// members within the team's largest alert radius, as a transponder
    /// would report them (`manoeuvre::traffic_radius`).
    #[serde(default)]
    pub traffic: Vec<(usize, AgentState)>,
    /// The team's changes at `k`, in order: every member applies them
    /// before it assigns, as the simulator applies its events.
    #[serde(default)]
    pub changes: Vec<TeamChange>,
    /// Collision avoidance on: the coins of the altitude ties of Algorithm 6
    /// this agent is in at `k`, `(i, j, coin)`, drawn by the world where
    /// the simulator draws them (its event stream); a pair not listed tosses
    /// [`swarmtrack_sim::manoeuvre::shared_coin`].
    #[serde(default)]
    pub ties: Vec<(usize, usize, bool)>,
}

/// A change of the team that the world announces with a tick: a scripted
/// departure or arrival, or a process that asked to join. `draw` is the
/// position (in 32-bit words) of the scenario's event stream
/// ([`swarmtrack_core::rng::RngStream::Events`]) at which the simulator
/// would draw the random choice of Algorithm 7 or 8 for it; every member
/// draws from there ([`TeamChange::pick`]), so all of them choose alike,
/// and alike with the in-process run whenever their view of the team is
/// the simulator's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TeamChange {
    /// `agent` leaves the team (Algorithm 7): a neighbour takes its region,
    /// and the agent named holds nothing from this tick on.
    Depart {
        /// The agent leaving.
        agent: usize,
        /// Where the choice of receiver draws.
        draw: u64,
    },
    /// `agent` joins at `at` (Algorithm 8): a member splits its region
    /// with it.
    Arrive {
        /// The agent arriving.
        agent: usize,
        /// Where it enters, `[E, N, h]`.
        at: [f64; 3],
        /// Where the choice of host draws.
        draw: u64,
    },
}

impl TeamChange {
    /// The agent the change is about.
    pub fn agent(&self) -> usize {
        match *self {
            TeamChange::Depart { agent, .. } | TeamChange::Arrive { agent, .. } => agent,
        }
    }

    /// The choice `pick(len)` of Algorithms 7 and 8 for this change: the
    /// simulator's draw (`random_range(0..len)` on the event stream) from
    /// the position the world announced.
    pub fn pick(&self, seed: u64) -> impl FnMut(usize) -> usize {
        let draw = match *self {
            TeamChange::Depart { draw, .. } | TeamChange::Arrive { draw, .. } => draw,
        };
        let mut rng = swarmtrack_core::rng::stream_rng(seed, swarmtrack_core::rng::RngStream::Events);
        rng.set_word_pos(u128::from(draw));
        move |len| rand::Rng::random_range(&mut rng, 0..len.max(1))
    }
}

/// Agent -> world: its answer to step `k`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Reply {
    /// Step.
    pub k: usize,
    /// Agent.
    pub id: usize,
    /// Plan status (`solved`, `softened`, `failed`).
    pub status: swarmtrack_track::PlanStatus,
    /// Inputs over the horizon, flattened.
    pub inputs: Vec<f64>,
    /// Numbers per input.
    pub input_dim: usize,
    /// Planned positions `x_{k+1..k+N}`.
    pub positions: Vec<[f64; 3]>,
    /// Time of its tracking problem (s).
    pub solve_time_s: f64,
    /// The region it holds, as convex rings.
    pub region: Vec<Vec<[f64; 2]>>,
    /// Its centroid (6.13).
    pub centroid: [f64; 2],
    /// Agents whose region it took in since its last reply (departures).
    pub merged: Vec<usize>,
    /// Exchanges it completed as initiator, in all.
    pub exchanges: u64,
    /// What its network carried, in all (gossip and beacons).
    pub network: NetworkStats,
    /// Its collision-avoidance command for the step (Algorithm 6), which
    /// the world applies with the first input.
    #[serde(default)]
    pub vertical: Vertical,
    /// The manoeuvres it takes part in, `[climber, holder]`.
    #[serde(default)]
    pub avoiding: Vec<[usize; 2]>,
    /// Why its tracker gave no plan (status `failed`), in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// With estimation on: the positions it planned on, `(target, [E, N])`
    /// (its estimates where it has a track), for the world's metrics.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub planned_on: Vec<(usize, [f64; 2])>,
    /// A newcomer whose host could not split its region: it is out of the
    /// team again (the reply carries nothing else).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub refused_arrival: bool,
    /// With estimation on: its filter's counts for the step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimation: Option<swarmtrack_sim::estimation::EstimationStep>,
    /// What it has dropped off the wire so far ([`wire`]), by reason.
    #[serde(default)]
    pub rejected: wire::Rejections,
}

/// Agent -> newcomer: the half of its region a newcomer takes (Algorithm 8).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Grant {
    /// The agent that split its region.
    pub from: usize,
    /// The step of the split (a grant is taken once: a replay of an
    /// earlier one is dropped).
    #[serde(default)]
    pub k: usize,
    /// The newcomer's half, as convex rings.
    pub region: Vec<Vec<[f64; 2]>>,
    /// The host's region was too small to split (Algorithm 8 refused): the
    /// newcomer stays out of the team.
    #[serde(default)]
    pub refused: bool,
}

/// Agent -> agents: what a neighbour needs to know.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Beacon {
    /// Agent.
    pub id: usize,
    /// Step.
    pub k: usize,
    /// Position `[E, N, h]`.
    pub position: [f64; 3],
    /// Region, as convex rings.
    pub region: Vec<Vec<[f64; 2]>>,
    /// Centroid.
    pub centroid: [f64; 2],
    /// A host's beacon right after Algorithm 8's split: the newcomer and
    /// the half it was granted, so the members see both halves at once.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub granted: Option<(usize, Vec<Vec<[f64; 2]>>)>,
}

impl Beacon {
    /// Agent `id`'s beacon of step `k`: at `x`, holding `region`, with its
    /// centroid; no grant.
    pub(crate) fn at(
        id: usize,
        k: usize,
        x: swarmtrack_core::Vec3,
        region: Vec<Vec<[f64; 2]>>,
        centroid: [f64; 2],
    ) -> Self {
        Beacon { id, k, position: [x.x, x.y, x.z], region, centroid, granted: None }
    }
}

/// The team at the start, the same in every process: the scenario's
/// initial partition with each absent agent's region handed over by
/// Algorithm 7 ([`membership::choose_receiver`], the simulator's rule, with
/// the pick every process computes alike: [`shared_pick`]). Returns who is
/// in the team.
pub(crate) fn initial_team(partition: &mut Partition, seed: u64, absent: &[usize]) -> Vec<bool> {
    let n = partition.len();
    let mut alive = vec![true; n];
    for &a in absent.iter().filter(|&&a| a < n) {
        if !alive[a] || alive.iter().filter(|x| **x).count() <= 1 {
            continue;
        }
        // `a` is never its own receiver: neither a neighbour nor the fallback
        if let Some(i) = membership::choose_receiver(partition, a, &alive, &mut shared_pick(seed, a)) {
            membership::depart(partition, a, i);
            alive[a] = false;
        }
    }
    alive
}

/// The draw in `0..len` that every process of a fleet makes alike for a
/// membership change of agent `j` (Algorithms 7 and 8): a hash of the seed
/// and `j`, where the simulator draws from its event stream.
pub(crate) fn shared_pick(seed: u64, j: usize) -> impl FnMut(usize) -> usize {
    move |len| (swarmtrack_core::rng::shared_hash(seed, &[j as u64]) % len.max(1) as u64) as usize
}

/// The agent identity in a key `.../<kind>/<id>[/...]`.
pub(crate) fn id_in_key(key: &str, kind: &str) -> Option<usize> {
    let mut parts = key.split('/');
    parts.by_ref().find(|p| *p == kind)?;
    parts.next()?.parse().ok()
}
