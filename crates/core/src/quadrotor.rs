//! The quadrotor model: a discrete double integrator (2.9) with the limits
//! (2.10).
//!
//! ```text
//! x_{k+1} = A x_k + B u_k,   A = [I3  I3 dt; 0  I3],   B = [0; I3 dt]
//! h >= h_min,  |v_E|, |v_N|, |v_h| <= v_max,  |f_E|, |f_N|, |f_h| <= f_max
//! ```

use crate::geometry::Vec3;
use crate::params::QuadrotorParams;
use serde::{Deserialize, Serialize};

/// Position `(E, N, h)` and velocity `(v_E, v_N, v_h)` of a quadrotor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct QuadrotorState {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
}

/// The quadrotor dynamics with its limits and time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorModel {
    /// Limits (2.10).
    pub params: QuadrotorParams,
    /// Time step (s).
    pub dt: f64,
}

impl QuadrotorModel {
    /// One step of (2.9): `p' = p + dt v`, `v' = v + dt u`. The input is used
    /// as given (the caller decides whether to clamp it).
    pub fn step(&self, state: &QuadrotorState, input: &Vec3) -> QuadrotorState {
        QuadrotorState {
            position: state.position + state.velocity * self.dt,
            velocity: state.velocity + input * self.dt,
        }
    }

    /// The input clipped component-wise to `[-f_max, f_max]`.
    pub fn clamp_input(&self, input: &Vec3) -> Vec3 {
        input.map(|u| u.clamp(-self.params.f_max, self.params.f_max))
    }

    /// Rolls `inputs` out from `state`; returns the positions
    /// `x_{k+1}, ..., x_{k+len}`.
    pub fn rollout(&self, state: &QuadrotorState, inputs: &[Vec3]) -> Vec<Vec3> {
        let mut out = Vec::with_capacity(inputs.len());
        self.rollout_into(state, inputs, &mut out);
        out
    }

    /// [`QuadrotorModel::rollout`] into `out` (its buffer reused).
    pub fn rollout_into(&self, state: &QuadrotorState, inputs: &[Vec3], out: &mut Vec<Vec3>) {
        let mut s = *state;
        out.clear();
        out.extend(inputs.iter().map(|u| {
            s = self.step(&s, u);
            s.position
        }));
    }

    /// An input that brakes the current velocity as hard as the limits allow
    /// (used when no plan is available).
    pub fn braking_input(&self, state: &QuadrotorState) -> Vec3 {
        self.clamp_input(&(-state.velocity / self.dt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator_matches_closed_form() {
        let m = QuadrotorModel { params: QuadrotorParams::default(), dt: 0.5 };
        let s = QuadrotorState { position: Vec3::new(1.0, 2.0, 10.0), velocity: Vec3::new(1.0, 0.0, -1.0) };
        let u = Vec3::new(0.5, 1.0, 0.0);
        let p = m.rollout(&s, &[u, u]);
        // p_{k+2} = p + 2 dt v + dt^2 u
        let expected = s.position + s.velocity * 1.0 + u * 0.25;
        assert!((p[1] - expected).norm() < 1e-12);
    }
}
