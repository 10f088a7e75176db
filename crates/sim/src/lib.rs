//! # swarmtrack-sim
//!
//! The closed-loop simulator of the two-layer method (Algorithms 4 and 5 of
//! the thesis): scenarios in TOML ([`Scenario`]), the world and its agents
//! ([`Simulation`]), per-step metrics and traces ([`StepRecord`],
//! [`Summary`]), observers ([`Observer`]) and figures ([`plot`]).
//!
//! Metrics per step, all against the true target positions at `k`:
//! `cost` (J-bar (2.8) of all agents' plans with the min over agents),
//! `cost_single_step` (J (2.7)), `energy` (H (6.9)), `covered_fraction` and
//! `coverage_violations` ((2.17)), `softened`, `messages`,
//! `tp_solve_time_s` (max over agents) and `step_time_s`.
#![deny(missing_docs)]

pub mod estimation;
pub mod events;
pub mod experiments;
pub mod manoeuvre;
pub mod observer;
pub mod plot;
pub mod record;
pub mod replay;
pub mod runner;
pub mod scenario;
pub mod simulation;

pub use experiments::{ExperimentKind, ExperimentOptions, ExperimentReport, run_all};
pub use observer::{Observer, Progress, RecordCollector, SummaryAccumulator, TraceWriter, run, run_with};
pub use record::{StepRecord, Summary};
pub use replay::write_replay;
pub use runner::{RunError, RunFiles, run_sim_to_dir, run_to_dir};
pub use scenario::Scenario;
pub use simulation::{AgentRuntime, Simulation, TrackingInputs};
