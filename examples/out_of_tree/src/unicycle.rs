//! A new vehicle model, a unicycle at constant altitude, and its tracking
//! solver.
//!
//! **Dynamics.** State `(E, N)` at altitude `h`, heading `theta`, forward
//! speed `v`; input `(a, omega)`, the forward acceleration and the turn
//! rate, each clipped to its bound, and the speed kept in `[0, v_max]`:
//!
//! ```text
//! v'     = clip(v + a dt, 0, v_max)
//! theta' = theta + omega dt
//! g'     = g + v' dt (cos theta', sin theta')
//! ```
//!
//! Unlike the thesis's Dubins vehicle it can slow down and stop, unlike its
//! quadrotor it cannot move sideways.
//!
//! **Tracking.** The tracking problem is not convex in `(a, omega)`, so
//! [`UnicycleSampler`] searches: every pair of a grid of accelerations and
//! turn rates, held for the first two steps and then straightened for the
//! rest of the horizon, is rolled out through the exact dynamics and
//! scored by the problem's own criterion (7.2) against the tracked targets
//! ([`swarmtrack::track::LocalProblem::score_rollout`]); the cheapest
//! rollout whose `x_{k+2}` keeps every worst-case point (7.8) in range
//! wins. When none does, the one with the smallest worst shortfall is
//! planned and the plan is marked softened, as the convex trackers mark
//! their re-solve.

use std::time::Instant;
use swarmtrack::core::{CustomState, Vec2, Vec3, VehicleDynamics};
use swarmtrack::track::{LocalProblem, Plan, PlanStatus, TrackError, TrackingSolver};

/// A unicycle's limits (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unicycle {
    /// Largest forward speed (m/s).
    pub v_max: f64,
    /// Largest forward acceleration or deceleration (m/s^2).
    pub a_max: f64,
    /// Largest turn rate (rad/s).
    pub omega_max: f64,
    /// Its altitude (m).
    pub altitude: f64,
}

impl Default for Unicycle {
    fn default() -> Self {
        Self { v_max: 2.0, a_max: 1.0, omega_max: 1.0, altitude: 10.0 }
    }
}

/// Where the heading and the speed sit in [`CustomState::extra`].
const HEADING: usize = 0;
const SPEED: usize = 1;

impl VehicleDynamics for Unicycle {
    fn name(&self) -> &'static str {
        "unicycle"
    }

    fn input_dim(&self) -> usize {
        2
    }

    fn initial(&self, position: Vec3, heading: f64) -> CustomState {
        let mut extra = [0.0; 4];
        extra[HEADING] = heading;
        CustomState { position: Vec3::new(position.x, position.y, self.altitude), extra }
    }

    fn step(&self, state: &CustomState, input: &[f64], dt: f64) -> CustomState {
        let a = input.first().copied().unwrap_or(0.0).clamp(-self.a_max, self.a_max);
        let omega = input.get(1).copied().unwrap_or(0.0).clamp(-self.omega_max, self.omega_max);
        let v = (state.extra[SPEED] + a * dt).clamp(0.0, self.v_max);
        let theta = state.extra[HEADING] + omega * dt;
        let mut next = *state;
        next.position.x += v * dt * theta.cos();
        next.position.y += v * dt * theta.sin();
        next.extra[HEADING] = theta;
        next.extra[SPEED] = v;
        next
    }

    fn max_ground_speed(&self) -> f64 {
        self.v_max
    }

    fn fixed_altitude(&self) -> Option<f64> {
        Some(self.altitude)
    }

    fn fallback_input(&self, _: &CustomState) -> Vec<f64> {
        // brake hard, no turn
        vec![-self.a_max, 0.0]
    }
}

/// The sampling tracker of a [`Unicycle`] (module docs).
#[derive(Debug, Clone)]
pub struct UnicycleSampler {
    model: Unicycle,
    /// Accelerations tried, as fractions of `a_max`.
    accelerations: Vec<f64>,
    /// Turn rates tried, as fractions of `omega_max`.
    turns: Vec<f64>,
    worst: Vec<Vec2>,
}

impl UnicycleSampler {
    /// A sampler of `model` with 5 accelerations and 11 turn rates.
    pub fn new(model: Unicycle) -> Self {
        let grid = |k: usize| (0..k).map(|i| -1.0 + 2.0 * i as f64 / (k - 1) as f64).collect();
        Self { model, accelerations: grid(5), turns: grid(11), worst: Vec::new() }
    }

    /// The inputs of candidate `(a, omega)` over `horizon` steps: held for
    /// two steps, then the same acceleration without turning.
    fn candidate(&self, a: f64, omega: f64, horizon: usize) -> Vec<f64> {
        (0..horizon).flat_map(|t| [a, if t < 2 { omega } else { 0.0 }]).collect()
    }
}

impl TrackingSolver for UnicycleSampler {
    fn name(&self) -> &'static str {
        "unicycle-sampler"
    }

    fn solve(&mut self, problem: &LocalProblem) -> Result<Plan, TrackError> {
        let start_time = Instant::now();
        problem.validate()?;
        let swarmtrack::core::AgentState::Custom(start) = problem.state else {
            return Err(TrackError::UnsupportedModel {
                formulation: "unicycle-sampler",
                model: problem.model.name(),
                supported: "unicycle",
            });
        };
        let (n, dt, range) = (problem.params.horizon, problem.params.dt, problem.range);
        problem.worst_cases(&start.position, &mut self.worst);
        // with nothing to track, head for home as one virtual target
        let homeward;
        let scored = if problem.targets.is_empty() && problem.home.is_some() {
            homeward = LocalProblem { targets: problem.home.into_iter().collect(), ..problem.clone() };
            &homeward
        } else {
            problem
        };
        // (cost, worst shortfall, inputs, positions)
        let mut best: Option<(f64, f64, Vec<f64>, Vec<Vec3>)> = None;
        for &fa in &self.accelerations {
            for &fo in &self.turns {
                let inputs = self.candidate(fa * self.model.a_max, fo * self.model.omega_max, n);
                let mut state = start;
                let positions: Vec<Vec3> = inputs
                    .chunks(2)
                    .map(|u| {
                        state = self.model.step(&state, u, dt);
                        state.position
                    })
                    .collect();
                let p2 = positions[1];
                let shortfall = self
                    .worst
                    .iter()
                    .map(|w| ((p2.x - w.x).powi(2) + (p2.y - w.y).powi(2) + p2.z * p2.z).sqrt() - range)
                    .fold(0.0, f64::max);
                let input_sq: f64 = inputs.iter().map(|u| u * u).sum();
                let (cost, _) = scored.score_rollout(&positions, input_sq, &[]);
                let better = match &best {
                    None => true,
                    Some((c, s, _, _)) => {
                        if (shortfall > 0.0) != (*s > 0.0) {
                            shortfall <= 0.0
                        } else if shortfall > 0.0 {
                            shortfall < *s
                        } else {
                            cost < *c
                        }
                    }
                };
                if better {
                    best = Some((cost, shortfall, inputs, positions));
                }
            }
        }
        let Some((_, shortfall, inputs, positions)) = best else {
            return Ok(Plan { status: PlanStatus::Failed, ..Plan::default() });
        };
        let input_sq: f64 = inputs.iter().map(|u| u * u).sum();
        let (objective, coverage_ok) = problem.score_rollout(&positions, input_sq, &self.worst);
        Ok(Plan {
            status: if shortfall <= 0.0 { PlanStatus::Solved } else { PlanStatus::Softened },
            inputs,
            input_dim: 2,
            positions,
            objective,
            coverage_ok,
            coverage_constraints: self.worst.len(),
            solve_time_s: start_time.elapsed().as_secs_f64(),
            solved_by: "unicycle-sampler",
            ..Plan::default()
        })
    }
}
