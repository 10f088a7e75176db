//! Parts of the caller's own in the closed loop, through the builder: an
//! assignment algorithm, a quadrotor formulation, a conic back-end and a
//! whole tracking solver each run a simulation and leave their mark on its
//! records; a back-end that cannot take a formulation's cones is refused
//! from the two declarations, naming the field.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use swarmtrack::assign::{AssignContext, AssignmentAlgorithm, ExchangeStats, partition::Partition};
use swarmtrack::core::{AgentModel, AgentState, Vec3};
use swarmtrack::sim::{Scenario, Simulation, StepRecord};
use swarmtrack::solvers::{BackendKind, ConeKind, ConicBackend, ConicProblem, Solution, SolverError};
use swarmtrack::track::{
    ConicFormulation, FormulationKind, LocalProblem, Plan, PlanStatus, QuadrotorQp, QuadrotorTp, TrackError,
    TrackingSolver,
};

fn scenario(steps: usize) -> Scenario {
    let mut s = swarmtrack::sim::library::scenario("table-9-1-slow-quadrotor-gossip").expect("built-in");
    s.steps = steps;
    s
}

fn run(mut sim: Simulation) -> Vec<StepRecord> {
    let mut out = Vec::new();
    while !sim.finished() {
        out.push(sim.step());
    }
    out
}

/// Keeps the partition as it started.
struct Frozen(Arc<AtomicUsize>);

impl AssignmentAlgorithm for Frozen {
    fn name(&self) -> &'static str {
        "frozen"
    }

    fn step(&mut self, _: &mut Partition, _: &mut AssignContext<'_>) -> ExchangeStats {
        self.0.fetch_add(1, Ordering::Relaxed);
        ExchangeStats::default()
    }
}

#[test]
fn a_user_assignment_runs_in_the_closed_loop() {
    let s = scenario(6);
    let calls = Arc::new(AtomicUsize::new(0));
    let mut sim = Simulation::builder(&s).assignment(Box::new(Frozen(calls.clone()))).build().expect("build");
    assert_eq!(sim.assignment_name(), "frozen");
    let start = sim.partition.regions.clone();
    while !sim.finished() {
        let r = sim.step();
        assert_eq!(r.exchanges, 0);
    }
    assert_eq!(calls.load(Ordering::Relaxed), 6, "one step of the algorithm per closed-loop step");
    assert_eq!(sim.partition.regions, start, "the regions never moved");
}

/// The qp formulation under another name: the same programs.
struct Renamed(QuadrotorQp);

impl ConicFormulation for Renamed {
    fn name(&self) -> &'static str {
        "renamed-qp"
    }
    fn cones(&self) -> &'static [ConeKind] {
        self.0.cones()
    }
    fn select(&mut self, tp: &QuadrotorTp, prune: bool) {
        self.0.select(tp, prune);
    }
    fn selected(&self) -> usize {
        self.0.selected()
    }
    fn build(&mut self, tp: &QuadrotorTp, soft: bool, penalty: f64, out: &mut ConicProblem) {
        self.0.build(tp, soft, penalty, out);
    }
    fn inputs(&self, tp: &QuadrotorTp, x: &[f64], out: &mut Vec<f64>) {
        self.0.inputs(tp, x, out);
    }
}

/// Dense QP, counting its solves.
struct Counting(Box<dyn ConicBackend>, Arc<AtomicUsize>);

impl ConicBackend for Counting {
    fn name(&self) -> &'static str {
        "counting"
    }
    fn cones(&self) -> &'static [ConeKind] {
        self.0.cones()
    }
    fn takes_semidefinite_p(&self) -> bool {
        self.0.takes_semidefinite_p()
    }
    fn solve(&mut self, problem: &ConicProblem) -> Result<Solution, SolverError> {
        self.1.fetch_add(1, Ordering::Relaxed);
        self.0.solve(problem)
    }
}

#[test]
fn a_user_formulation_and_back_end_solve_every_tracking_problem() {
    let mut s = scenario(5);
    s.solver.formulation = FormulationKind::Qp;
    s.solver.backend = BackendKind::DenseQp;
    s.solver.qp_backend = None;
    let named = run(Simulation::new(&s).expect("set up"));
    let solves = Arc::new(AtomicUsize::new(0));
    let counter = solves.clone();
    let sim = Simulation::builder(&s)
        .formulation(|settings| Box::new(Renamed(QuadrotorQp::new(settings.qp_facets))))
        .backend(move |_, settings| Box::new(Counting(BackendKind::DenseQp.create(settings.solver), counter.clone())))
        .build()
        .expect("build");
    let plugged = run(sim);
    assert!(solves.load(Ordering::Relaxed) >= 5 * 10, "every agent's problem went through it");
    for (a, b) in named.iter().zip(&plugged) {
        // the same programs on the same solver: the same closed loop
        assert_eq!(a.cost, b.cost, "k = {}", a.k);
        assert_eq!(a.agents, b.agents, "k = {}", a.k);
    }
}

#[test]
fn a_back_end_that_cannot_take_the_formulation_s_cones_is_refused() {
    let s = scenario(2); // socp: second-order cones
    let err = Simulation::builder(&s)
        .backend(|_, settings| BackendKind::DenseQp.create(settings.solver))
        .build()
        .err()
        .expect("dense_qp takes no second-order cones");
    assert_eq!(err.field, "solver.backend");
    assert!(err.message.contains("second-order"), "{}", err.message);
}

/// Holds every quadrotor where it is: zero inputs over the horizon.
struct Hover;

impl TrackingSolver for Hover {
    fn name(&self) -> &'static str {
        "hover"
    }

    fn solve(&mut self, p: &LocalProblem) -> Result<Plan, TrackError> {
        let AgentState::Quadrotor(q) = p.state else {
            return Err(TrackError::UnsupportedModel { formulation: "hover", model: p.model.name(), supported: "" });
        };
        let n = p.params.horizon;
        Ok(Plan {
            status: PlanStatus::Solved,
            inputs: vec![0.0; 3 * n],
            input_dim: 3,
            positions: (1..=n).map(|t| q.position + q.velocity * (t as f64 * p.params.dt)).collect(),
            coverage_ok: true,
            ..Plan::default()
        })
    }
}

#[test]
fn a_user_tracking_solver_flies_every_agent() {
    let s = scenario(4);
    let sim = Simulation::builder(&s)
        .tracker(|_, model, _| {
            assert!(matches!(model, AgentModel::Quadrotor(_)));
            Ok(Box::new(Hover))
        })
        .build()
        .expect("build");
    let start: Vec<Vec3> = sim.agents.iter().map(|a| a.state.position()).collect();
    let records = run(sim);
    // the agents start at rest, so with zero inputs they never move
    for r in &records {
        for (a, p) in r.agents.iter().zip(&start) {
            assert!((Vec3::new(a[0], a[1], a[2]) - p).norm() < 1e-12, "k = {}", r.k);
        }
        assert_eq!(r.failed, 0);
    }
}
