//! The centralised baseline of Chapter 4 as a [`Controller`]: one planner
//! that plans every agent jointly on every target's true position, each
//! target charged to its closest agent (Problems 2 and 3, solved by
//! [`CentralisedSolver`]). It has no assignment layer and no per-agent
//! tracking problem; the partition stays as it started (only recorded).

use crate::controller::{Controller, Planned, Team};
use crate::simulation::braking_plan;
use rand_chacha::ChaCha8Rng;
use swarmtrack_track::{CentralisedSettings, CentralisedSolver, JointAgent, Plan};

/// The joint planner (module docs).
pub struct CentralisedBaseline {
    solver: CentralisedSolver,
}

impl CentralisedBaseline {
    /// The baseline with `settings`; its random starts draw from `rng`
    /// (the scenario's study stream).
    pub fn new(settings: CentralisedSettings, rng: ChaCha8Rng) -> Self {
        Self { solver: CentralisedSolver::new(settings, rng) }
    }
}

impl Controller for CentralisedBaseline {
    fn name(&self) -> &'static str {
        "centralised"
    }

    fn plan(&mut self, team: &mut Team<'_>) -> Planned {
        let joint: Vec<JointAgent> =
            team.agents.iter().map(|a| JointAgent { model: a.model, state: a.state, range: a.range }).collect();
        let params = team.inputs.params;
        match self.solver.solve_covering(&joint, params, team.truth, team.w_max) {
            Ok(plan) => {
                // one joint solve: every agent's plan carries its time
                let share = plan.solve_time_s;
                for (a, p) in team.agents.iter_mut().zip(plan.plans) {
                    a.plan = Plan { solve_time_s: share, ..p };
                }
            }
            Err(e) => {
                let why = format!("centralised baseline: {e}");
                for a in team.agents.iter_mut() {
                    a.plan = braking_plan(&a.state, &a.model, params, why.clone());
                }
            }
        }
        Planned { joint: true }
    }

    fn follows_partition(&self) -> bool {
        false
    }
}
