//! Shared test problems: the same instances feed tests and benches.

use crate::problem::LocalProblem;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmtrack_core::{AgentModel, AgentState, QuadrotorParams, QuadrotorState, TrackingParams, Vec2, Vec3};

/// A quadrotor tracking problem as an agent meets it in steady state under
/// Table 9.1: `m` targets uniform in a 30 m square (about one region of a
/// 10-agent partition of the 100 m square) around the agent, which hovers
/// at 12 m drifting at 0.5 m/s; `W_max = 1`, `R = 40`.
pub fn steady_state_quadrotor(m: usize, seed: u64) -> LocalProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centre = Vec2::new(50.0, 50.0);
    let targets =
        (0..m).map(|_| centre + Vec2::new(rng.random_range(-15.0..15.0), rng.random_range(-15.0..15.0))).collect();
    let state = AgentState::Quadrotor(QuadrotorState {
        position: Vec3::new(48.0, 51.0, 12.0),
        velocity: Vec3::new(0.5, -0.3, -0.2),
    });
    LocalProblem::new(
        TrackingParams::default(),
        AgentModel::Quadrotor(QuadrotorParams::default()),
        state,
        targets,
        1.0,
        40.0,
    )
}

/// A problem whose coverage constraints bind: a tight group on one side of
/// the range, a few targets near its edge on the other (`W_max = 3`).
pub fn binding_coverage_quadrotor(m: usize, seed: u64) -> LocalProblem {
    let mut p = steady_state_quadrotor(m, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let n = p.targets.len();
    for (i, t) in p.targets.iter_mut().enumerate() {
        *t = if i * 5 < n {
            Vec2::new(84.0 + rng.random_range(-1.0..1.0), 50.0 + rng.random_range(-6.0..6.0))
        } else {
            Vec2::new(25.0 + rng.random_range(-3.0..3.0), 50.0 + rng.random_range(-3.0..3.0))
        };
    }
    p.state = AgentState::Quadrotor(QuadrotorState { position: Vec3::new(52.0, 50.0, 10.0), velocity: Vec3::zeros() });
    p.w_max = 3.0;
    p
}

/// A fixed-wing in the middle of `m` targets spread over a 40 m square
/// (Table 7.2: `W_max = 3`, `R = 50`), flying heading `heading`.
pub fn fixed_wing(m: usize, seed: u64, heading: f64) -> LocalProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centre = Vec2::new(50.0, 50.0);
    let targets =
        (0..m).map(|_| centre + Vec2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0))).collect();
    let offset = Vec2::new(rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
    let params = swarmtrack_core::FixedWingParams::default();
    let state = AgentState::FixedWing {
        state: swarmtrack_core::FixedWingState { position: centre + offset, heading },
        altitude: params.altitude,
    };
    LocalProblem::new(TrackingParams::default(), AgentModel::FixedWing(params), state, targets, 3.0, 50.0)
}
