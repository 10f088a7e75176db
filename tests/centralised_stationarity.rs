//! Theorem 4's practical face: a converged two-layer steady state with
//! static targets is a stationary point of the centralised problem, so the
//! centralised solver, started there, lowers J-bar by less than 1e-6
//! relative.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use swarmtrack::core::TargetMotion;
use swarmtrack::sim::{Scenario, Simulation};
use swarmtrack::track::{CentralisedSettings, CentralisedSolver, JointAgent};

#[test]
fn a_converged_two_layer_state_is_stationary_for_the_centralised_problem() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/table-9-1-static-quadrotor-sync.toml");
    let mut scenario = Scenario::from_file(&path).unwrap();
    scenario.targets.motion = TargetMotion::Static;
    scenario.steps = 200;
    let mut sim = Simulation::new(&scenario).unwrap();
    while !sim.finished() {
        sim.step();
    }
    let agents: Vec<JointAgent> =
        sim.agents.iter().map(|a| JointAgent { model: a.model, state: a.state, range: a.range }).collect();
    let mut solver = CentralisedSolver::new(CentralisedSettings::default(), ChaCha8Rng::seed_from_u64(1));
    let plan = solver.solve(&agents, &scenario.tracking, &sim.targets.positions).unwrap();
    let (start, end) = (plan.history[0], plan.cost);
    let decrease = (start - end) / start;
    println!("J-bar from the two-layer steady state {start:.6e} -> {end:.6e} (relative decrease {decrease:.3e})");
    assert!(decrease >= 0.0);
    assert!(decrease < 1e-6, "the centralised solver lowered J-bar by {decrease:.3e} relative");

    // the check can fail: moved 3 m off the steady state, the same solver
    // lowers J-bar markedly
    let moved: Vec<JointAgent> = agents
        .iter()
        .map(|a| {
            let mut a = *a;
            if let swarmtrack::core::AgentState::Quadrotor(s) = &mut a.state {
                s.position.x += 3.0;
            }
            a
        })
        .collect();
    let mut solver = CentralisedSolver::new(CentralisedSettings::default(), ChaCha8Rng::seed_from_u64(1));
    let plan = solver.solve(&moved, &scenario.tracking, &sim.targets.positions).unwrap();
    let moved_decrease = (plan.history[0] - plan.cost) / plan.history[0];
    println!("from 3 m off it: relative decrease {moved_decrease:.3e}");
    assert!(moved_decrease > 1e-3);
}
