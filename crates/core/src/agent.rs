//! Agent models and states, one variant per vehicle type.
//!
//! The model only changes an agent's own tracking problem (Section 8.3); the
//! assignment layer sees nothing but ground positions.

use crate::fixedwing::{FixedWingModel, FixedWingParams, FixedWingState};
use crate::geometry::Vec3;
use crate::params::QuadrotorParams;
use crate::quadrotor::{QuadrotorModel, QuadrotorState};
use serde::{Deserialize, Serialize};

/// Which vehicle model an agent flies, with its limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentModel {
    /// Point-mass double integrator (2.9)-(2.10).
    Quadrotor(QuadrotorParams),
    /// Dubins vehicle at constant speed and altitude (2.11)-(2.12).
    FixedWing(FixedWingParams),
}

impl AgentModel {
    /// snake_case name of the model.
    pub fn name(&self) -> &'static str {
        match self {
            AgentModel::Quadrotor(_) => "quadrotor",
            AgentModel::FixedWing(_) => "fixed_wing",
        }
    }

    /// Dimension of one input `u_k`.
    pub fn input_dim(&self) -> usize {
        match self {
            AgentModel::Quadrotor(_) => 3,
            AgentModel::FixedWing(_) => 1,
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
}

impl AgentState {
    /// Position `(E, N, h)`.
    pub fn position(&self) -> Vec3 {
        match self {
            AgentState::Quadrotor(s) => s.position,
            AgentState::FixedWing { state, altitude } => Vec3::new(state.position.x, state.position.y, *altitude),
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
            _ => None,
        }
    }
}
