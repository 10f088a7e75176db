//! The fixed-wing model: the discrete Dubins vehicle (2.11) at constant
//! speed `V_M` and fixed altitude `h-bar`, with the turn-rate bound (2.12).
//!
//! ```text
//! E_{k+1} = E_k + V_M cos(theta_k) dt
//! N_{k+1} = N_k + V_M sin(theta_k) dt
//! theta_{k+1} = theta_k + u_k dt,        -u_max <= u_k <= u_max
//! ```
//!
//! The position update uses the heading at `k`, so `x_{k+1}` is fixed by
//! the state and the first input acts on the position two steps ahead.

use crate::error::{ConfigError, positive};
use crate::geometry::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Fixed-wing specifications (2.11)-(2.12); defaults are Table 9.1's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FixedWingParams {
    /// Constant ground speed `V_M` (m/s).
    pub speed: f64,
    /// Turn-rate bound `u_max` (rad/s).
    pub u_max: f64,
    /// Fixed flying altitude `h-bar` (m).
    pub altitude: f64,
}

impl Default for FixedWingParams {
    fn default() -> Self {
        Self { speed: 2.0, u_max: 0.8, altitude: 10.0 }
    }
}

impl FixedWingParams {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("speed", self.speed)?;
        positive("u_max", self.u_max)?;
        positive("altitude", self.altitude)?;
        Ok(())
    }
}

/// Ground position `(E, N)` and heading `theta` (rad, from East towards
/// North) of a fixed-wing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct FixedWingState {
    /// Ground position (m).
    pub position: Vec2,
    /// Heading (rad).
    pub heading: f64,
}

/// The fixed-wing dynamics with its specifications and time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedWingModel {
    /// Specifications.
    pub params: FixedWingParams,
    /// Time step (s).
    pub dt: f64,
}

impl FixedWingModel {
    /// One exact step of (2.11); the turn rate is used as given.
    pub fn step(&self, s: &FixedWingState, u: f64) -> FixedWingState {
        let v = self.params.speed * self.dt;
        FixedWingState {
            position: s.position + Vec2::new(s.heading.cos(), s.heading.sin()) * v,
            heading: s.heading + u * self.dt,
        }
    }

    /// The turn rate clipped to `[-u_max, u_max]` (NaN becomes 0).
    pub fn clamp_input(&self, u: f64) -> f64 {
        if u.is_nan() { 0.0 } else { u.clamp(-self.params.u_max, self.params.u_max) }
    }

    /// Rolls `inputs` out from `state`; returns the states
    /// `x_{k+1}, ..., x_{k+len}`.
    pub fn rollout(&self, state: &FixedWingState, inputs: &[f64]) -> Vec<FixedWingState> {
        let mut s = *state;
        inputs
            .iter()
            .map(|&u| {
                s = self.step(&s, u);
                s
            })
            .collect()
    }

    /// The 3-D position `(E, N, h-bar)` of a state.
    pub fn position3(&self, s: &FixedWingState) -> Vec3 {
        Vec3::new(s.position.x, s.position.y, self.params.altitude)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_turn_at_the_bound_closes_a_polygon() {
        let m = FixedWingModel { params: FixedWingParams::default(), dt: 1.0 };
        // n steps of 2 pi / n rad: the path is a regular polygon
        let n = 16;
        let u = std::f64::consts::TAU / n as f64;
        assert!(u <= m.params.u_max);
        let s0 = FixedWingState { position: Vec2::new(3.0, -2.0), heading: 0.4 };
        let end = m.rollout(&s0, &vec![u; n]).pop().unwrap();
        assert!((end.position - s0.position).norm() < 1e-12);
        assert!((end.heading - s0.heading - std::f64::consts::TAU).abs() < 1e-12);
        // each step moves V_M dt
        let first = m.step(&s0, u);
        assert!(((first.position - s0.position).norm() - 2.0).abs() < 1e-12);
        assert_eq!(m.clamp_input(5.0), 0.8);
        assert_eq!(m.clamp_input(f64::NAN), 0.0);
    }
}
