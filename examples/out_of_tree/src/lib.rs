//! # swarmtrack-out-of-tree
//!
//! What a researcher writes in a crate of their own, against the public API
//! of the `swarmtrack` facade and nothing else, to compare a new idea with
//! the thesis's method in the same closed loop, scored by the same metrics:
//!
//! - [`RandomPair`], an assignment algorithm ([`swarmtrack::assign::AssignmentAlgorithm`]);
//! - [`QuadrotorCylinder`], a quadrotor tracking formulation ([`swarmtrack::track::ConicFormulation`]);
//! - [`DenseAdmm`], a conic back-end ([`swarmtrack::solvers::ConicBackend`]);
//! - [`CentroidSeeking`], a controller ([`swarmtrack::sim::Controller`]);
//! - [`Unicycle`], a vehicle model ([`swarmtrack::core::VehicleDynamics`]),
//!   with its tracking solver [`UnicycleSampler`] ([`swarmtrack::track::TrackingSolver`]).
//!
//! Each goes to [`swarmtrack::sim::SimulationBuilder`]; the tests in
//! `tests/` run each in the closed loop and check what it did, and run the
//! public conformance suites (feature `testing` of the facade) on the
//! back-end and the algorithm.
//!
//! `cargo test --manifest-path examples/out_of_tree/Cargo.toml`

pub mod admm;
pub mod centroid_seeking;
pub mod cylinder;
pub mod random_pair;
pub mod unicycle;

pub use admm::DenseAdmm;
pub use centroid_seeking::CentroidSeeking;
pub use cylinder::QuadrotorCylinder;
pub use random_pair::RandomPair;
pub use unicycle::{Unicycle, UnicycleSampler};
