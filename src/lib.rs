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
//! ```no_run
//! use swarmtrack::sim::{Scenario, Simulation, run};
//! let scenario = Scenario::from_toml("steps = 20\nalgorithm = \"lloyd\"").unwrap();
//! let mut sim = Simulation::new(&scenario).unwrap();
//! let summary = run(&mut sim, &mut []);
//! println!("mean cost {}", summary.mean_cost);
//! ```

pub use swarmtrack_assign as assign;
pub use swarmtrack_core as core;
pub use swarmtrack_fleet as fleet;
pub use swarmtrack_sim as sim;
pub use swarmtrack_solvers as solvers;
pub use swarmtrack_track as track;

/// The scenario `swarmtrack run` uses when none is given: Table 9.1, slow
/// targets, quadrotors, synchronous assignment.
pub const DEFAULT_SCENARIO: &str = include_str!("../scenarios/table-9-1-slow-quadrotor-sync.toml");
