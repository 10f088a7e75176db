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
        range: 40.0,
    }
}

fn wing(p: Vec2, heading: f64) -> JointAgent {
    let f = FixedWingParams::default();
    JointAgent {
        model: AgentModel::FixedWing(f),
        state: AgentState::FixedWing { state: FixedWingState { position: p, heading }, altitude: f.altitude },
        range: 40.0,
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

#[test]
fn the_coverage_option_keeps_far_targets_in_range() {
    // one agent, a crowd to the west and one target far east: without the
    // constraint the agent heads west and loses the far one
    let params = TrackingParams::default();
    let mut targets: Vec<Vec2> = (0..20).map(|i| Vec2::new(20.0 + 0.1 * i as f64, 50.0)).collect();
    targets.push(Vec2::new(84.0, 50.0));
    for model in ["quadrotor", "fixed_wing"] {
        let agent = if model == "quadrotor" {
            quad(Vec3::new(50.0, 50.0, 10.0), Vec3::new(-2.0, 0.0, 0.0))
        } else {
            wing(Vec2::new(50.0, 50.0), std::f64::consts::PI)
        };
        let w_max = 1.0;
        let mut far = Vec::new();
        for coverage in [false, true] {
            let settings = CentralisedSettings { coverage, ..CentralisedSettings::default() };
            let mut solver = CentralisedSolver::new(settings, ChaCha8Rng::seed_from_u64(1));
            let plan = solver.solve_covering(&[agent], &params, &targets, w_max).unwrap();
            let x2 = plan.plans[0].positions[1];
            let x0 = agent.state.position();
            let t = targets[20];
            let d0 = ((t.x - x0.x).powi(2) + (t.y - x0.y).powi(2)).sqrt();
            let worst = t + (t - Vec2::new(x0.x, x0.y)) * (w_max * params.dt / d0);
            far.push(((x2.x - worst.x).powi(2) + (x2.y - worst.y).powi(2) + x2.z * x2.z).sqrt());
            for w in plan.history.windows(2) {
                assert!(w[1] <= w[0] * (1.0 + 1e-12));
            }
        }
        assert!(far[0] > 40.0, "{model}: the case does not bind ({far:?})");
        assert!(far[1] <= 40.0 * (1.0 + 1e-6), "{model}: with coverage the far target is out of range ({far:?})");
    }
}
