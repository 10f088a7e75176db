//! The centralised baseline: J-bar never increases over the
//! majorise-minimise iterations; on Table 4.1's two squares the two
//! quadrotors end over the squares' centres at h_min.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmtrack_core::{
    AgentModel, AgentState, FixedWingParams, FixedWingState, QuadrotorParams, QuadrotorState, TrackingParams, Vec2,
    Vec3,
};
use swarmtrack_track::{CentralisedSettings, CentralisedSolver, JointAgent};

fn quad(p: Vec3, v: Vec3) -> JointAgent {
    JointAgent {
        model: AgentModel::Quadrotor(QuadrotorParams::default()),
        state: AgentState::Quadrotor(QuadrotorState { position: p, velocity: v }),
    }
}

fn wing(p: Vec2, heading: f64) -> JointAgent {
    let f = FixedWingParams::default();
    JointAgent {
        model: AgentModel::FixedWing(f),
        state: AgentState::FixedWing { state: FixedWingState { position: p, heading }, altitude: f.altitude },
    }
}

#[test]
fn cost_never_increases_over_the_iterations() {
    let params = TrackingParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut checked = 0;
    for case in 0..40 {
        let n = 2 + case % 6;
        let agents: Vec<JointAgent> = (0..n)
            .map(|i| {
                let g = Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0));
                if (case + i) % 3 == 0 {
                    wing(g, rng.random_range(-3.0..3.0))
                } else {
                    quad(
                        Vec3::new(g.x, g.y, rng.random_range(10.0..30.0)),
                        Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), 0.0),
                    )
                }
            })
            .collect();
        let targets: Vec<Vec2> =
            (0..50).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        let settings = CentralisedSettings { starts: 1 + case % 3, ..CentralisedSettings::default() };
        let mut solver = CentralisedSolver::new(settings, ChaCha8Rng::seed_from_u64(case as u64));
        let plan = solver.solve(&agents, &params, &targets).unwrap();
        for w in plan.history.windows(2) {
            assert!(w[1] <= w[0] * (1.0 + 1e-12), "case {case}: J-bar rose from {} to {}", w[0], w[1]);
            checked += 1;
        }
        assert!(plan.history.len() >= 2, "case {case}: no iteration");
        assert!(plan.cost <= plan.history[0] * (1.0 + 1e-12));
    }
    assert!(checked > 40);
}

#[test]
fn two_squares_end_with_one_quadrotor_over_each_centre() {
    // Table 4.1: two quadrotors, eight static targets in two squares of four
    let params = TrackingParams::default();
    let square = |c: Vec2| [(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)].map(|(e, n)| c + Vec2::new(e, n));
    let (c1, c2) = (Vec2::new(25.0, 30.0), Vec2::new(70.0, 65.0));
    let targets: Vec<Vec2> = square(c1).into_iter().chain(square(c2)).collect();
    let mut agents =
        vec![quad(Vec3::new(40.0, 20.0, 25.0), Vec3::zeros()), quad(Vec3::new(55.0, 80.0, 18.0), Vec3::zeros())];
    let mut solver = CentralisedSolver::new(CentralisedSettings::default(), ChaCha8Rng::seed_from_u64(1));
    for _ in 0..60 {
        let plan = solver.solve(&agents, &params, &targets).unwrap();
        for (a, p) in agents.iter_mut().zip(&plan.plans) {
            let next = a.state.step(&a.model, &p.inputs[..3], params.dt).unwrap();
            a.state = next;
        }
    }
    let mut ends: Vec<Vec3> = agents.iter().map(|a| a.state.position()).collect();
    ends.sort_by(|a, b| a.x.total_cmp(&b.x));
    for (end, c) in ends.iter().zip([c1, c2]) {
        let ground = ((end.x - c.x).powi(2) + (end.y - c.y).powi(2)).sqrt();
        assert!(ground < 0.05, "an agent ended {ground} m from its square's centre: {end:?}");
        assert!((end.z - 10.0).abs() < 0.05, "altitude {}", end.z);
    }
}
