//! # swarmtrack-sim
//!
//! The closed-loop simulator of the two-layer method (Algorithms 4 and 5 of
//! the thesis): scenarios in TOML ([`Scenario`]), the world and its agents
//! ([`Simulation`]), per-step metrics and traces ([`StepRecord`],
//! [`Summary`]), observers ([`Observer`]) and, with feature `plots`,
//! figures (`plot`); the built-in scenario files ([`library`]).
//!
//! Features (all on by default): `plots` (figures with plotters: `run`'s
//! `cost.svg`, `paths.svg`), `progress` (progress bars with indicatif),
//! `replay` (the self-contained replay page of a trace).
//!
//! Metrics per step, all against the true target positions at `k`:
//! `cost` (J-bar (2.8) of all agents' plans with the min over agents),
//! `cost_single_step` (J (2.7)), `energy` (H (6.9)), `covered_fraction` and
//! `coverage_violations` ((2.17)), `softened`, `messages`,
//! `tp_solve_time_s` (max over agents) and `step_time_s`.
#![deny(missing_docs)]

pub mod baseline;
pub mod builder;
pub mod controller;
pub mod environment;
pub mod estimation;
pub mod events;
pub mod library;
pub mod manoeuvre;
pub mod member;
pub mod member_team;
pub mod observer;
pub mod palette;
#[cfg(feature = "plots")]
pub mod plot;
pub mod record;
pub mod recorded;
#[cfg(feature = "replay")]
pub mod replay;
pub mod runner;
pub mod scenario;
pub mod simulation;
mod target_pass;
pub mod trace_event;

pub use baseline::CentralisedBaseline;
pub use builder::SimulationBuilder;
pub use controller::{Controller, Planned, Team, TwoLayer};
pub use environment::{EnvOptions, Environment, Transition};
pub use member::{Admission, Member, TeamView};
pub use member_team::MemberTeam;
#[cfg(feature = "progress")]
pub use observer::Progress;
pub use observer::{Observer, RecordCollector, SummaryAccumulator, TraceWriter, run, run_with};
pub use record::{RecordedSummary, StepRecord, Summary, TrackEstimate, TrackingFailure};
#[cfg(feature = "replay")]
pub use replay::write_replay;
pub use runner::{RunError, RunFiles, run_sim_to_dir, run_to_dir};
pub use scenario::{FleetOptions, Scenario};
pub use simulation::{AgentRuntime, PendingStep, Simulation, TeamStart, TrackingInputs, arrival_state, braking_plan};
pub use trace_event::{TraceEvent, TraceEventCause, TraceEventKind, TraceEventRefusal};
