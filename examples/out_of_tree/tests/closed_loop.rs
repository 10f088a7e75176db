//! Each of this crate's parts in the closed loop, through the public API
//! only, with a check of what it did; the public conformance suites on the
//! back-end and the assignment algorithm.

use swarmtrack::assign::testing::{PartitionSuite, check_partition_properties};
use swarmtrack::core::CustomModel;
use swarmtrack::sim::{RecordCollector, Scenario, Simulation, SimulationBuilder, StepRecord, library};
use swarmtrack::solvers::{BackendKind, SolverSettings};
use swarmtrack::track::{ConicTracker, FormulationKind, QuadrotorQp, QuadrotorSocp, TrackingSolver, fixtures};
use swarmtrack_out_of_tree::{CentroidSeeking, DenseAdmm, QuadrotorCylinder, RandomPair, Unicycle, UnicycleSampler};

fn scenario(name: &str, steps: usize) -> Scenario {
    let mut s = library::scenario(name).expect("built-in scenario");
    s.steps = steps;
    s
}

/// Every record of a whole run, collected by the public observer.
fn run(mut sim: Simulation) -> Vec<StepRecord> {
    let mut records = RecordCollector::default();
    swarmtrack::sim::run(&mut sim, &mut [&mut records]);
    records.records
}

fn mean(records: &[StepRecord], f: impl Fn(&StepRecord) -> f64) -> f64 {
    records.iter().map(f).sum::<f64>() / records.len() as f64
}

#[test]
fn the_back_end_passes_the_public_conformance_suite() {
    swarmtrack::solvers::testing::conformance(&mut || Box::new(DenseAdmm::default()));
}

#[test]
fn the_back_end_agrees_with_clarabel_on_the_qp_formulation() {
    let settings = SolverSettings::default();
    let mut mine = ConicTracker::new(QuadrotorQp::new(16), Box::new(DenseAdmm::default()), true, 1e6);
    let mut clarabel = ConicTracker::new(QuadrotorQp::new(16), BackendKind::Clarabel.create(settings), true, 1e6);
    for (seed, problem) in [
        fixtures::steady_state_quadrotor(10, 1),
        fixtures::steady_state_quadrotor(100, 2),
        fixtures::binding_coverage_quadrotor(10, 3),
        fixtures::binding_coverage_quadrotor(100, 4),
    ]
    .into_iter()
    .enumerate()
    {
        let a = mine.solve(&problem).expect("well-formed");
        let c = clarabel.solve(&problem).expect("well-formed");
        assert_eq!(a.status, c.status, "problem {seed}");
        let diff = (a.objective - c.objective).abs() / c.objective.abs().max(1.0);
        println!("problem {seed}: dense-admm {:.6}, clarabel {:.6}, relative {diff:.2e}", a.objective, c.objective);
        assert!(diff < 1e-6, "problem {seed}: {} vs {} ({diff:.2e})", a.objective, c.objective);
    }
}

#[test]
fn the_back_end_runs_the_closed_loop_like_a_built_in_qp_solver() {
    // the qp formulation on the ADMM back-end against the same formulation
    // on the built-in dense QP solver: the same world, the same plans to
    // the solvers' tolerance, so the same costs
    let s = scenario("table-9-1-slow-quadrotor-sync", 10);
    let qp = |t: &swarmtrack::track::TrackerSettings| FormulationKind::Qp.create(t);
    let mine = run(Simulation::builder(&s)
        .formulation(qp)
        .backend(|_, _| Box::new(DenseAdmm::default()))
        .build()
        .expect("build"));
    let theirs = run(Simulation::builder(&s)
        .formulation(qp)
        .backend(|_, t| BackendKind::DenseQp.create(t.solver))
        .build()
        .expect("build"));
    for (a, b) in mine.iter().zip(&theirs) {
        assert_eq!(a.failed, 0, "step {}", a.k);
        let rel = (a.cost - b.cost).abs() / b.cost.abs().max(1.0);
        assert!(rel < 1e-4, "step {}: cost {} vs {} ({rel:.2e})", a.k, a.cost, b.cost);
    }
}

#[test]
fn the_formulation_is_sound_and_no_better_than_the_exact_ball() {
    let settings = SolverSettings::default();
    for (seed, problem) in [
        fixtures::binding_coverage_quadrotor(10, 3),
        fixtures::binding_coverage_quadrotor(100, 4),
        fixtures::steady_state_quadrotor(30, 5),
    ]
    .into_iter()
    .enumerate()
    {
        let mut cylinder =
            ConicTracker::new(QuadrotorCylinder::default(), BackendKind::Clarabel.create(settings), true, 1e6);
        let mut ball = ConicTracker::new(QuadrotorSocp::default(), BackendKind::Clarabel.create(settings), true, 1e6);
        let c = cylinder.solve(&problem).expect("well-formed");
        let b = ball.solve(&problem).expect("well-formed");
        // the cylinder lies inside the ball: its optimum is never below the
        // exact one, and its plan keeps the true coverage constraint
        assert!(c.objective >= b.objective * (1.0 - 1e-6), "problem {seed}: {} < {}", c.objective, b.objective);
        assert!(c.coverage_ok, "problem {seed}: the cylinder's plan leaves a target out of range");
        // ... and it is the cylinder that the program holds p_{k+2} to
        let tp = cylinder.last_data();
        let (h_cap, r_g) = QuadrotorCylinder::cylinder(tp);
        let p2 = c.positions[1];
        assert!(p2.z <= h_cap + 1e-6, "problem {seed}: altitude {} above the cap {h_cap}", p2.z);
        for w in &tp.worst {
            let g = ((p2.x - w.x).powi(2) + (p2.y - w.y).powi(2)).sqrt();
            assert!(g <= r_g * (1.0 + 1e-6), "problem {seed}: ground distance {g} beyond {r_g}");
        }
    }
}

#[test]
fn the_formulation_runs_the_closed_loop_keeping_every_target_covered() {
    // fast targets and a short range, so that coverage binds: the cylinder
    // is then a constraint of its own, tighter than the ball
    let mut s = scenario("table-9-1-fast-quadrotor-sync", 20);
    s.sensing.range = 28.0;
    s.agents.placement = swarmtrack::sim::scenario::Placement::Grid;
    let records =
        run(Simulation::builder(&s).formulation(|_| Box::new(QuadrotorCylinder::default())).build().expect("build"));
    let exact = run(Simulation::new(&s).expect("build"));
    let count = |r: &[StepRecord], f: fn(&StepRecord) -> usize| r.iter().map(f).sum::<usize>();
    println!(
        "cylinder: mean J-bar {:.4e}, {} softened, {} violations; socp: {:.4e}, {} softened, {} violations",
        mean(&records, |r| r.cost),
        count(&records, |r| r.softened),
        count(&records, |r| r.coverage_violations),
        mean(&exact, |r| r.cost),
        count(&exact, |r| r.softened),
        count(&exact, |r| r.coverage_violations),
    );
    assert!(records.iter().all(|r| r.failed == 0));
    assert_eq!(count(&records, |r| r.coverage_violations), 0);
    assert_ne!(records.last().map(|r| r.agents.clone()), exact.last().map(|r| r.agents.clone()), "a plan of its own");
}

#[test]
fn the_assignment_keeps_the_partition_properties() {
    check_partition_properties(&mut || Box::new(RandomPair), &PartitionSuite::default());
}

#[test]
fn the_assignment_runs_the_closed_loop_and_lowers_the_energy() {
    let s = scenario("table-9-1-slow-quadrotor-sync", 40);
    let sim = Simulation::builder(&s).assignment(Box::new(RandomPair)).build().expect("build");
    assert_eq!(sim.assignment_name(), "random-pair");
    let records = run(sim);
    // one exchange at most per step, and it moved the regions
    assert!(records.iter().all(|r| r.exchanges <= 1 && r.targets_unassigned == 0));
    assert!(records.iter().map(|r| r.exchanges).sum::<usize>() > 5);
    let (first, last) = (records[0].energy, records.last().expect("steps").energy);
    println!("H: {first:.4e} -> {last:.4e}");
    assert!(last < first, "H did not fall: {first} -> {last}");
}

#[test]
fn the_controller_runs_the_closed_loop_and_moves_the_agents_to_their_centroids() {
    let s = scenario("table-9-1-slow-quadrotor-sync", 60);
    let sim = Simulation::builder(&s).controller(Box::new(CentroidSeeking::default())).build().expect("build");
    assert_eq!(sim.assignment_name(), "centroid-seeking");
    let records = run(sim);
    let distance = |r: &StepRecord| {
        r.agents
            .iter()
            .zip(&r.centroids)
            .map(|(a, c)| ((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2)).sqrt())
            .sum::<f64>()
            / r.agents.len() as f64
    };
    let (first, last) = (&records[0], records.last().expect("steps"));
    println!("mean distance to the centroid: {:.3} -> {:.3} m", distance(first), distance(last));
    println!("H: {:.4e} -> {:.4e}", first.energy, last.energy);
    assert!(distance(last) < 0.5 * distance(first), "{} -> {}", distance(first), distance(last));
    assert!(last.energy < first.energy);
    // no solver ran: the law's plans cost no solve time
    assert!(records.iter().all(|r| r.failed == 0 && r.tp_solve_time_s == 0.0));
}

#[test]
fn a_controller_and_an_assignment_together_are_refused_naming_the_field() {
    let s = scenario("table-9-1-slow-quadrotor-sync", 1);
    let err = Simulation::builder(&s)
        .controller(Box::new(CentroidSeeking::default()))
        .assignment(Box::new(RandomPair))
        .build()
        .err()
        .expect("refused");
    assert_eq!(err.field, "assignment");
}

/// A builder of `s` whose every agent is `unicycle`, planned by its sampler.
fn unicycles(s: &Scenario, unicycle: Unicycle) -> SimulationBuilder {
    Simulation::builder(s).vehicle(CustomModel::leak(unicycle), move |_, _| Box::new(UnicycleSampler::new(unicycle)))
}

#[test]
fn the_vehicle_flies_its_own_dynamics_in_the_closed_loop_and_keeps_the_targets_covered() {
    let s = scenario("table-9-1-slow-quadrotor-sync", 40);
    let unicycle = Unicycle::default();
    let sim = unicycles(&s, unicycle).build().expect("build");
    assert!(sim.agents.iter().all(|a| a.model.name() == "unicycle"));
    let records = run(sim);
    let dt = s.tracking.dt;
    for w in records.windows(2) {
        for (a, b) in w[0].agents.iter().zip(&w[1].agents) {
            // the unicycle's own motion: at its altitude, no faster than v_max
            let moved = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            assert!(moved <= unicycle.v_max * dt + 1e-9, "step {}: moved {moved}", w[1].k);
            assert_eq!(b[2], unicycle.altitude);
        }
    }
    let violations: usize = records.iter().map(|r| r.coverage_violations).sum();
    let softened: usize = records.iter().map(|r| r.softened).sum();
    let (first, last) = (records[0].cost, records.last().expect("steps").cost);
    println!("unicycles: J-bar {first:.4e} -> {last:.4e}, {softened} softened plans, {violations} coverage violations");
    assert!(records.iter().all(|r| r.failed == 0 && r.tracking_failures.is_empty()));
    assert_eq!(violations, 0);
    assert!(last < first, "the unicycles did not close in on their targets: {first} -> {last}");
}

#[test]
fn a_custom_vehicle_with_the_centralised_baseline_or_collision_avoidance_is_refused_naming_the_field() {
    let s = scenario("table-9-1-slow-quadrotor-centralised", 1);
    let unicycle = Unicycle::default();
    let err = unicycles(&s, unicycle).build().err().expect("refused");
    assert_eq!(err.field, "algorithm");
    // nor collision avoidance, which commands the built-in vehicles' altitude
    let mut s = scenario("table-9-1-slow-quadrotor-sync", 1);
    s.collision.enabled = true;
    let err = unicycles(&s, unicycle).build().err().expect("refused");
    assert_eq!(err.field, "collision.enabled");
}
