//! # swarmtrack
//!
//! A research framework for collaborative multi-UAV multi-target tracking
//! with the two-layer method of "Distributed Two-Layer Algorithms for
//! Collaborative Multi-UAV Multi-Target Tracking" (`thesis.md`):
//!
//! 1. **assignment** ([`assign`]): the ground plane is split into one region
//!    per agent (Voronoi partitions refined by Lloyd's centring and
//!    partitioning, central or distributed);
//! 2. **tracking** ([`track`]): each agent solves its own receding-horizon
//!    convex program for the targets in its region, with a worst-case full
//!    coverage constraint, on a solver back-end ([`solvers`]);
//!
//! run in closed loop by the simulator ([`sim`]) over the domain model of
//! [`core`].
//!
//! Features (all on by default): `plots` (figures, and the studies of
//! `swarmtrack experiment`, `studies`), `replay` (`swarmtrack view`),
//! `progress` (progress bars), `fleet` (agents as processes over Zenoh,
//! `fleet`). `cargo build --no-default-features` builds the simulator and
//! the `run` and `solve` commands without any of them.
//!
//! ```no_run
//! use swarmtrack::sim::{Scenario, Simulation, run};
//! let scenario = Scenario::from_toml("steps = 20\nalgorithm = \"lloyd\"").unwrap();
//! let mut sim = Simulation::new(&scenario).unwrap();
//! let summary = run(&mut sim, &mut []);
//! println!("mean cost {}", summary.mean_cost);
//! ```

pub use swarmtrack_assign as assign;
pub use swarmtrack_core as core;
#[cfg(feature = "fleet")]
pub use swarmtrack_fleet as fleet;
pub use swarmtrack_sim as sim;
pub use swarmtrack_solvers as solvers;
#[cfg(feature = "plots")]
pub use swarmtrack_studies as studies;
pub use swarmtrack_track as track;

/// The scenario `swarmtrack run` uses when none is given: Table 9.1, slow
/// targets, quadrotors, synchronous assignment.
pub const DEFAULT_SCENARIO: &str = swarmtrack_sim::library::TABLE_9_1_SLOW_QUADROTOR_SYNC;
