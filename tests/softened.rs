//! The softened re-solve gives up coverage before vehicle limits: when no
//! plan covers every worst case, the quadrotor stays at or above `h_min`
//! (descending would widen its ground footprint, which a state slack
//! weighted like one coverage slack would buy).

use swarmtrack::core::{QuadrotorState, Vec2, Vec3};
use swarmtrack::track::fixtures::steady_state_quadrotor;
use swarmtrack::track::{FormulationKind, PlanStatus, TrackerSettings, make_tracker};

#[test]
fn a_softened_plan_keeps_the_altitude_floor() {
    // 24 targets on a ring at 38.5 m ground distance: their worst cases
    // (39.5 m) are in range from 10 m up only below 6.3 m, in every direction
    let mut p = steady_state_quadrotor(24, 1);
    let centre = Vec2::new(50.0, 50.0);
    p.targets = (0..24)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 24.0;
            centre + Vec2::new(a.cos(), a.sin()) * 38.5
        })
        .collect();
    p.state = swarmtrack::core::AgentState::Quadrotor(QuadrotorState {
        position: Vec3::new(50.0, 50.0, 10.0),
        velocity: Vec3::zeros(),
    });
    p.w_max = 1.0;
    p.range = 40.0;
    let h_min = 10.0;
    for &formulation in FormulationKind::ALL {
        let settings = TrackerSettings { formulation, ..TrackerSettings::default() };
        let mut tracker = make_tracker(&settings).expect("tracker");
        let plan = tracker.solve(&p).expect("a plan");
        assert_eq!(plan.status, PlanStatus::Softened, "{formulation:?}");
        assert!(!plan.coverage_ok, "{formulation:?}: coverage is infeasible here");
        let lowest = plan.positions.iter().map(|x| x.z).fold(f64::INFINITY, f64::min);
        assert!(lowest >= h_min - 1e-3, "{formulation:?}: down to {lowest} m, below h_min = {h_min}");
    }
}

#[test]
fn a_hair_below_h_min_is_solver_accuracy_not_infeasibility() {
    // an interior-point plan can leave the quadrotor 1e-7 m under h_min;
    // h_{k+1} is then fixed below the bound by that much, which is no
    // reason to soften the next program. A real dip (actuator noise,
    // 1 mm here) is.
    let mut p = steady_state_quadrotor(10, 3);
    for (dip, expected) in [(1e-7, PlanStatus::Solved), (1e-3, PlanStatus::Softened)] {
        p.state = swarmtrack::core::AgentState::Quadrotor(QuadrotorState {
            position: Vec3::new(50.0, 50.0, 10.0 - dip),
            velocity: Vec3::zeros(),
        });
        for &formulation in FormulationKind::ALL {
            let settings = TrackerSettings { formulation, ..TrackerSettings::default() };
            let mut tracker = make_tracker(&settings).expect("tracker");
            let plan = tracker.solve(&p).expect("a plan");
            assert_eq!(plan.status, expected, "{formulation:?}, {dip} m below h_min");
        }
    }
}
