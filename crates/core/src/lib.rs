//! # swarmtrack-core
//!
//! The domain model of collaborative multi-UAV multi-target tracking, as
//! formulated in Chapter 2 of the thesis (`thesis.md`):
//!
//! * the ground plane `Q` ([`Area`]) and its reflection rule for targets;
//! * agent models: the quadrotor double integrator (2.9) with the limits
//!   (2.10) ([`QuadrotorModel`]);
//! * targets: static (2.13) and bounded random walk (2.14) ([`TargetSet`]);
//! * sensing (2.15): agent `i` observes target `q` when
//!   `||x^i_pos - t^q_pos|| <= R^i`, with measurement
//!   `z = t + zeta * ||x - t||`, `zeta` a bounded zero-mean Gaussian of standard
//!   deviation `xi` ([`sense`]);
//! * cost functions: the single-step criterion `J` (2.7), the horizon criterion
//!   `J-bar` (2.8), the energy functional `H` (6.9) ([`cost`]);
//! * the full-coverage test (2.17) and the worst-case next target positions
//!   (7.8) ([`coverage`]);
//! * parameters as serde structs whose defaults are Table 9.1 ([`params`]);
//! * seeded random streams ([`rng`]): one `u64` seed, one ChaCha stream per
//!   purpose, so enabling one kind of noise never changes another draw;
//! * the [`Network`] trait agents talk through, with an in-process perfect /
//!   lossy / delayed implementation ([`SimulatedNetwork`]) and counters of
//!   messages and bytes.
//!
//! Nothing here depends on the solvers, the assignment layer or the simulator.
#![deny(missing_docs)]

pub mod agent;
pub mod buffer;
pub mod cost;
pub mod coverage;
pub mod error;
pub mod estimation;
pub mod fixedwing;
pub mod geometry;
pub mod network;
pub mod params;
pub mod quadrotor;
pub mod rng;
pub mod sensing;
pub mod spatial;
pub mod target;

/// The crates whose types appear in the public API (vectors, the random
/// streams handed to algorithms), re-exported so that a user's crate uses
/// the very versions swarmtrack was built with.
pub use nalgebra;
pub use rand;
pub use rand_chacha;

pub use agent::{AgentModel, AgentState, CustomModel, CustomState, VehicleDynamics};
pub use coverage::{covered_mask, worst_case_targets};
pub use error::ConfigError;
pub use fixedwing::{FixedWingModel, FixedWingParams, FixedWingState};
pub use geometry::{Area, Vec2, Vec3, ground};
pub use network::{AgentId, Envelope, Network, NetworkKind, NetworkSettings, NetworkStats, SimulatedNetwork};
pub use params::{QuadrotorParams, SensingParams, TargetMotion, TargetParams, TrackingParams, WorstCase};
pub use quadrotor::{QuadrotorModel, QuadrotorState};
pub use rng::{RngStream, stream_rng};
pub use sensing::{Observation, sense, sense_indexed};
pub use spatial::{GridFrame, PointGrid};
pub use target::TargetSet;
