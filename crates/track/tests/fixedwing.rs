//! The fixed-wing TP: SCP iterates keep the turn-rate bound and the trust
//! region; solved plans, re-simulated through the exact Dubins dynamics,
//! keep the bound and full coverage; SCP against the non-convex reference.

use swarmtrack_core::{AgentState, FixedWingParams, worst_case_targets};
use swarmtrack_solvers::{BackendKind, SolverSettings};
use swarmtrack_track::{FixedWingTracker, PlanStatus, ScpMethod, ScpSettings, TrackingSolver, fixtures};

fn tracker(method: ScpMethod, i_max: usize, tau: f64) -> FixedWingTracker {
    let settings = ScpSettings { method, i_max, tau, ..ScpSettings::default() };
    FixedWingTracker::new(settings, BackendKind::DenseQp.create(SolverSettings::default()))
}

#[test]
fn iterates_keep_the_turn_rate_bound_and_the_trust_region() {
    let u_max = FixedWingParams::default().u_max;
    let mut seen = 0;
    for seed in 0..60 {
        let heading = -3.0 + 0.1 * seed as f64;
        let problem = fixtures::fixed_wing(1 + (seed as usize % 20), seed, heading);
        for (i_max, tau) in [(1, 0.8), (2, 0.7), (5, 0.4)] {
            let mut t = tracker(ScpMethod::ScpTrustRegion, i_max, tau);
            let plan = t.solve(&problem).unwrap();
            assert!(t.iterates().len() <= i_max);
            for it in t.iterates() {
                seen += 1;
                assert!(it.inputs.iter().all(|u| u.abs() <= u_max + 1e-9), "seed {seed}: {:?}", it.inputs);
                for (k, (th, th0)) in it.theta_star.iter().zip(&it.theta0).enumerate() {
                    if k == 0 && it.trust_relaxed {
                        continue;
                    }
                    assert!((th - th0).abs() <= tau + 1e-9, "seed {seed}, heading {k}: |{th} - {th0}| > {tau}");
                }
            }
            assert!(plan.inputs.iter().all(|u| u.abs() <= u_max));
        }
    }
    assert!(seen > 200);
}

#[test]
fn solved_plans_keep_full_coverage_through_the_exact_dynamics() {
    let mut solved = 0;
    for seed in 0..200 {
        let mut problem = fixtures::fixed_wing(10, 1000 + seed, 0.03 * seed as f64);
        // a tighter range so that coverage binds in many instances
        problem.range = 40.0 + 0.2 * (seed % 40) as f64;
        for method in [ScpMethod::ScpTrustRegion, ScpMethod::ScpLineSearch, ScpMethod::Nonlinear] {
            let mut t = tracker(method, 2, 0.7);
            let plan = t.solve(&problem).unwrap();
            let AgentState::FixedWing { state, altitude } = problem.state else { unreachable!() };
            // the exact rollout, independently of the tracker
            let p = FixedWingParams::default();
            let m = swarmtrack_core::FixedWingModel { params: p, dt: problem.params.dt };
            assert!(plan.inputs.iter().all(|u| u.abs() <= p.u_max));
            let x2 = m.rollout(&state, &plan.inputs)[1].position;
            let mut worst = Vec::new();
            let x0 = swarmtrack_core::Vec3::new(state.position.x, state.position.y, altitude);
            worst_case_targets(&x0, &problem.targets, problem.w_max, problem.params.dt, &mut worst);
            let covered = worst
                .iter()
                .all(|w| ((x2 - w).norm_squared() + altitude * altitude).sqrt() <= problem.range * (1.0 + 1e-9));
            if plan.status == PlanStatus::Solved {
                solved += 1;
                assert!(covered, "seed {seed}, {method:?}: solved but a worst-case target is out of range");
                assert!(plan.coverage_ok);
            }
        }
    }
    assert!(solved > 300, "only {solved} solved instances");
    println!("{solved} of 600 plans solved (not softened), all covering");
}

/// Table 7.3's setting (alpha = 0.3) with i_max = 5, tau = 0.4 on 40
/// random instances. SCP is a local method started from the straight-on
/// heading: on most instances it reaches the reference's optimum, on a few
/// it settles in another local minimum (a turn and a counter-turn where the
/// reference, restarted from 8 points, keeps turning), up to about 3 % above
/// it: 28 of the 40 are within 2 %. The test bounds the median by 2 % and
/// shows that the reference is the better (or equal) local solution
/// everywhere.
#[test]
fn scp_objective_against_the_non_convex_reference() {
    let mut gaps = Vec::new();
    for seed in 0..40 {
        let problem = fixtures::fixed_wing(10, 500 + seed, 0.16 * seed as f64);
        let reference = tracker(ScpMethod::Nonlinear, 1, 0.7).solve(&problem).unwrap();
        let settings = ScpSettings { i_max: 5, tau: 0.4, alpha: 0.3, ..ScpSettings::default() };
        let mut t = FixedWingTracker::new(settings, BackendKind::DenseQp.create(SolverSettings::default()));
        let scp = t.solve(&problem).unwrap();
        gaps.push((scp.objective - reference.objective) / reference.objective);
    }
    gaps.sort_by(f64::total_cmp);
    let within = gaps.iter().filter(|g| **g <= 0.02).count();
    println!(
        "SCP (i_max 5, tau 0.4, alpha 0.3) against the reference: median {:.3} %, worst {:.3} %, {within} of 40 within 2 %",
        100.0 * gaps[20],
        100.0 * gaps[39]
    );
    assert!(gaps[20] <= 0.02, "median gap {:.3} % above 2 %", 100.0 * gaps[20]);
    assert!(gaps[0] >= -1e-3, "the reference is worse than SCP by {:.3} %", -100.0 * gaps[0]);
    // measured here: 28 of 40 (a regression guard, not a goal)
    assert!(within >= 25, "only {within} of 40 instances within 2 %");
}

#[test]
fn socp_and_sdp_subproblems_give_the_qp_plans() {
    use swarmtrack_track::{Subproblem, TrackerSettings, make_tracker_for};
    for seed in 0..20 {
        let problem = fixtures::fixed_wing(10, 2000 + seed, 0.3 * seed as f64);
        let mut objectives = Vec::new();
        for (subproblem, backend) in [
            (Subproblem::Qp, BackendKind::DenseQp),
            (Subproblem::Socp, BackendKind::Clarabel),
            (Subproblem::Sdp, BackendKind::Clarabel),
        ] {
            // the QP goes to the dense solver through qp_backend (the
            // default), the cone writings to Clarabel
            let qp_backend = (subproblem == Subproblem::Qp).then_some(backend);
            let settings = TrackerSettings {
                backend: BackendKind::Clarabel,
                qp_backend,
                scp: ScpSettings { subproblem, ..ScpSettings::default() },
                ..TrackerSettings::default()
            };
            let plan = make_tracker_for(&problem.model, &settings).unwrap().solve(&problem).unwrap();
            assert_eq!(plan.status, PlanStatus::Solved, "seed {seed}, {subproblem:?}");
            objectives.push(plan.objective);
        }
        for o in &objectives[1..] {
            assert!((o - objectives[0]).abs() <= 1e-5 * objectives[0], "seed {seed}: {objectives:?}");
        }
    }
    // a QP-only back-end cannot take the SOCP writing
    let settings = TrackerSettings {
        formulation: swarmtrack_track::FormulationKind::Qp,
        backend: BackendKind::DenseQp,
        scp: ScpSettings { subproblem: Subproblem::Socp, ..ScpSettings::default() },
        ..TrackerSettings::default()
    };
    let model = fixtures::fixed_wing(1, 1, 0.0).model;
    assert!(make_tracker_for(&model, &settings).is_err());
}
