//! A new controller: Voronoi coverage control in the manner of Cortés,
//! Martínez, Karataş and Bullo (2004), without any optimisation.
//!
//! Each step the controller's own assignment algorithm updates the regions
//! (Lloyd by default: the Voronoi partition of the centroids), and every
//! quadrotor then flies towards the centroid (6.13) of its region with a
//! proportional-derivative law on the double integrator (2.9):
//!
//! ```text
//! u = k_p (c - g) - k_d v_g        (ground axes; the altitude is held: u_h = -k_d v_h)
//! ```
//!
//! clipped so that the next velocity stays within `v_max` and the input
//! within `f_max` (2.10). The plan over the horizon is that law rolled out
//! with the centroid held fixed. It keeps no coverage constraint, which is
//! the point of comparing it with the thesis's controller on the same
//! work: it is the textbook law that moves the agents down the energy H
//! (6.9), and nothing more. A vehicle it has no law for (a fixed-wing)
//! plans with its own tracking solver, as in the two-layer team.

use swarmtrack::assign::{AssignContext, AssignmentAlgorithm, ExchangeStats, LloydAssignment, Partition};
use swarmtrack::core::{AgentModel, AgentState, QuadrotorModel, QuadrotorState, Vec3};
use swarmtrack::sim::{Controller, Planned, Team};
use swarmtrack::track::{Plan, PlanStatus};

/// The coverage-control law (module docs).
pub struct CentroidSeeking {
    assignment: Box<dyn AssignmentAlgorithm>,
    /// Proportional gain (1/s^2).
    pub k_p: f64,
    /// Derivative gain (1/s).
    pub k_d: f64,
}

impl Default for CentroidSeeking {
    fn default() -> Self {
        Self::new(Box::new(LloydAssignment))
    }
}

impl CentroidSeeking {
    /// The law on the regions of `assignment`, with gains `k_p = 0.5`,
    /// `k_d = 1.2` (slightly over-damped on the double integrator).
    pub fn new(assignment: Box<dyn AssignmentAlgorithm>) -> Self {
        Self { assignment, k_p: 0.5, k_d: 1.2 }
    }

    /// One input of the law at `state`, towards `goal` (ground).
    pub fn input(&self, model: &QuadrotorModel, state: &QuadrotorState, goal: [f64; 2]) -> Vec3 {
        let (p, v) = (state.position, state.velocity);
        let wanted = Vec3::new(
            self.k_p * (goal[0] - p.x) - self.k_d * v.x,
            self.k_p * (goal[1] - p.y) - self.k_d * v.y,
            -self.k_d * v.z,
        );
        let limits = model.params;
        let dt = model.dt;
        let u = model.clamp_input(&wanted);
        // the next velocity within v_max
        u.zip_map(&v, |u, v| {
            let next = (v + u * dt).clamp(-limits.v_max, limits.v_max);
            (next - v) / dt
        })
    }
}

impl Controller for CentroidSeeking {
    fn name(&self) -> &'static str {
        "centroid-seeking"
    }

    fn assign(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        self.assignment.step(partition, ctx)
    }

    fn membership_changed(&mut self, partition: &Partition, changed: &[usize], active: &[bool]) {
        self.assignment.membership_changed(partition, changed, active);
    }

    fn plan(&mut self, team: &mut Team<'_>) -> Planned {
        let params = *team.inputs.params;
        for i in 0..team.agents.len() {
            let a = &mut team.agents[i];
            if !team.inputs.active[i] {
                a.plan = Plan::default();
                continue;
            }
            let (AgentState::Quadrotor(start), AgentModel::Quadrotor(limits)) = (a.state, a.model) else {
                a.plan_step(i, &team.inputs);
                continue;
            };
            let model = QuadrotorModel { params: limits, dt: params.dt };
            let c = team.inputs.centroids[i];
            let mut state = start;
            let mut inputs = Vec::with_capacity(3 * params.horizon);
            let mut positions = Vec::with_capacity(params.horizon);
            for _ in 0..params.horizon {
                let u = self.input(&model, &state, [c.x, c.y]);
                state = model.step(&state, &u);
                inputs.extend([u.x, u.y, u.z]);
                positions.push(state.position);
            }
            a.plan = Plan { status: PlanStatus::Solved, inputs, input_dim: 3, positions, ..Plan::default() };
        }
        Planned::default()
    }
}
