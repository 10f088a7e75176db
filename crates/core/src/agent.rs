//! Agent models and states, one variant per vehicle type.
//!
//! The model only changes an agent's own tracking problem (Section 8.3); the
//! assignment layer sees nothing but ground positions.
//!
//! Besides the thesis's two vehicles, a model of the caller's own
//! ([`VehicleDynamics`]) flies as [`AgentModel::Custom`] with its state in
//! [`AgentState::Custom`]: the simulator moves it by its own dynamics and
//! its own tracking solver plans for it (both given to the simulation's
//! builder). Custom models are code, not data: scenario files cannot name
//! them and they do not serialise.

use crate::fixedwing::{FixedWingModel, FixedWingParams, FixedWingState};
use crate::geometry::Vec3;
use crate::params::QuadrotorParams;
use crate::quadrotor::{QuadrotorModel, QuadrotorState};
use serde::{Deserialize, Serialize};
use std::fmt;

/// A vehicle model of the caller's own: its dynamics and limits, as the
/// world needs them. (Its tracking solver is a
/// `swarmtrack_track::TrackingSolver` given beside it to the builder.)
pub trait VehicleDynamics: Send + Sync {
    /// The model's name.
    fn name(&self) -> &'static str;

    /// Numbers per input `u_k`.
    fn input_dim(&self) -> usize;

    /// The state of an agent that starts at `position` facing `heading`
    /// (rad, from East towards North).
    fn initial(&self, position: Vec3, heading: f64) -> CustomState;

    /// The state after `dt` seconds under `input` (the model clips the
    /// input to its own limits; a short or long input is the model's to
    /// read as it sees fit, the simulator passes `input_dim` numbers).
    fn step(&self, state: &CustomState, input: &[f64], dt: f64) -> CustomState;

    /// Largest ground speed (m/s): the margins of the start placement and
    /// of the hand-over escort assume the agent may move this far per
    /// second.
    fn max_ground_speed(&self) -> f64;

    /// The altitude it always flies at, if fixed (a start at any other is
    /// moved to it); `None`: the start band's.
    fn fixed_altitude(&self) -> Option<f64> {
        None
    }

    /// The input of a plan that could not be computed: the vehicle's safest
    /// (default: all zeros).
    fn fallback_input(&self, state: &CustomState) -> Vec<f64> {
        let _ = state;
        vec![0.0; self.input_dim()]
    }
}

/// The state of a custom vehicle: its position and up to four more numbers
/// of its own (a heading, a speed, ...), whose meaning is the model's.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CustomState {
    /// Position `(E, N, h)`.
    pub position: Vec3,
    /// The rest of the state, as the model defines it.
    pub extra: [f64; 4],
}

/// A custom vehicle model: a shared reference to its dynamics (a `static`,
/// or `Box::leak` of a model built at run time), so that models stay
/// `Copy` like the built-in ones. Two are equal when they are the same
/// object.
#[derive(Clone, Copy)]
pub struct CustomModel(pub &'static dyn VehicleDynamics);

impl CustomModel {
    /// The model of `dynamics`, kept for the rest of the program.
    pub fn leak(dynamics: impl VehicleDynamics + 'static) -> Self {
        Self(Box::leak(Box::new(dynamics)))
    }
}

impl PartialEq for CustomModel {
    fn eq(&self, other: &Self) -> bool {
        std::ptr::addr_eq(self.0 as *const dyn VehicleDynamics, other.0 as *const dyn VehicleDynamics)
    }
}

impl fmt::Debug for CustomModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CustomModel({})", self.0.name())
    }
}

/// Which vehicle model an agent flies, with its limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentModel {
    /// Point-mass double integrator (2.9)-(2.10).
    Quadrotor(QuadrotorParams),
    /// Dubins vehicle at constant speed and altitude (2.11)-(2.12).
    FixedWing(FixedWingParams),
    /// A model of the caller's own (module docs).
    #[serde(skip)]
    Custom(CustomModel),
}

impl AgentModel {
    /// snake_case name of the model.
    pub fn name(&self) -> &'static str {
        match self {
            AgentModel::Quadrotor(_) => "quadrotor",
            AgentModel::FixedWing(_) => "fixed_wing",
            AgentModel::Custom(m) => m.0.name(),
        }
    }

    /// Dimension of one input `u_k`.
    pub fn input_dim(&self) -> usize {
        match self {
            AgentModel::Quadrotor(_) => 3,
            AgentModel::FixedWing(_) => 1,
            AgentModel::Custom(m) => m.0.input_dim(),
        }
    }

    /// The bound on each component of an input: `f_max` of a quadrotor,
    /// `u_max` of a fixed-wing; infinite for a custom vehicle (its
    /// [`VehicleDynamics::step`] clips to its own limits).
    pub fn input_bound(&self) -> f64 {
        match self {
            AgentModel::Quadrotor(p) => p.f_max,
            AgentModel::FixedWing(p) => p.u_max,
            AgentModel::Custom(_) => f64::INFINITY,
        }
    }

    /// `input` clipped as [`AgentState::step`] clips it (a custom vehicle's
    /// is passed through: its model clips it).
    pub fn clamp_input(&self, input: &[f64]) -> Vec<f64> {
        match self {
            AgentModel::Custom(_) => input.to_vec(),
            _ => {
                let b = self.input_bound();
                input.iter().map(|u| if u.is_nan() { 0.0 } else { u.clamp(-b, b) }).collect()
            }
        }
    }
}

/// The state of one agent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentState {
    /// Position and velocity of a quadrotor.
    Quadrotor(QuadrotorState),
    /// Ground position and heading of a fixed-wing, at `altitude`.
    FixedWing {
        /// Ground position and heading.
        state: FixedWingState,
        /// Its altitude (m): `h-bar`, except while a collision-avoidance
        /// manoeuvre (Algorithm 6) moves it by a vertical command outside
        /// the Dubins model.
        altitude: f64,
    },
    /// The state of a custom model.
    #[serde(skip)]
    Custom(CustomState),
}

impl AgentState {
    /// Position `(E, N, h)`.
    pub fn position(&self) -> Vec3 {
        match self {
            AgentState::Quadrotor(s) => s.position,
            AgentState::FixedWing { state, altitude } => Vec3::new(state.position.x, state.position.y, *altitude),
            AgentState::Custom(s) => s.position,
        }
    }

    /// Applies one input of `model` for `dt` seconds. The input is clipped
    /// to the model's bounds first; a fixed-wing keeps its altitude (only a
    /// manoeuvre's vertical command changes it). Returns `None` when the
    /// state and model are of different vehicle types.
    pub fn step(&self, model: &AgentModel, input: &[f64], dt: f64) -> Option<AgentState> {
        match (self, model) {
            (AgentState::Quadrotor(s), AgentModel::Quadrotor(p)) => {
                let m = QuadrotorModel { params: *p, dt };
                let u = m.clamp_input(&Vec3::new(
                    input.first().copied().unwrap_or(0.0),
                    input.get(1).copied().unwrap_or(0.0),
                    input.get(2).copied().unwrap_or(0.0),
                ));
                Some(AgentState::Quadrotor(m.step(s, &u)))
            }
            (AgentState::FixedWing { state, altitude }, AgentModel::FixedWing(p)) => {
                let m = FixedWingModel { params: *p, dt };
                let u = m.clamp_input(input.first().copied().unwrap_or(0.0));
                Some(AgentState::FixedWing { state: m.step(state, u), altitude: *altitude })
            }
            (AgentState::Custom(s), AgentModel::Custom(m)) => Some(AgentState::Custom(m.0.step(s, input, dt))),
            _ => None,
        }
    }
}
