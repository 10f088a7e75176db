//! The quadrotor tracking problem (Problem 6): the data every formulation
//! shares, and the driver that turns any [`ConicFormulation`] plus any
//! back-end into a [`TrackingSolver`].
//!
//! # The problem
//!
//! With `a_t = p_k + t dt v_k` the dynamics (7.4)-(7.5) give
//!
//! ```text
//! p_{k+t} = a_t + dt^2 sum_{r=0}^{t-2} (t-1-r) u_{k+r}        t = 1..N
//! v_{k+t} = v_k + dt  sum_{r=0}^{t-1} u_{k+r}
//! ```
//!
//! so `p_{k+1}` is fixed and `p_{k+2} = a_2 + dt^2 u_k`. With `m` targets of
//! mean `t-bar` the criterion (7.2) is, up to a constant,
//! `sum_t w_t m ||p_{k+t} - t-bar||^2 + rho ||U||^2` with `w_t = 1` for
//! `t < N` and `w_N = 1 + phi`. The constraints are (7.6)-(7.7) and the
//! coverage LMIs (2.20) `||p_{k+2} - (t*_q, 0)|| <= R` against the worst-case
//! targets (7.8).
//!
//! # The driver
//!
//! [`ConicTracker`] prepares [`QuadrotorTp`], lets the formulation pick its
//! coverage constraints (exactly pruned or not) and build the program,
//! solves it; when the program is infeasible or the back-end fails, it
//! solves the formulation's softened program (slacked state and coverage
//! constraints, exact penalty); it then clips the inputs to the force
//! bounds, rolls them out through the exact dynamics and reports (7.2) with
//! its constants on that rollout, so every formulation reports the same
//! objective.

use crate::formulation::TrackingSolver;
use crate::plan::{Plan, PlanStatus};
use crate::problem::{LocalProblem, TrackError};
use std::time::Instant;
use swarmtrack_core::{AgentModel, AgentState, QuadrotorModel, QuadrotorParams, Vec2, Vec3};
use swarmtrack_solvers::{Cone, ConeKind, ConicBackend, ConicProblem, Solution, SolveStatus};

/// Everything the formulations need about one quadrotor problem, computed
/// once per time step (buffers kept between steps).
#[derive(Debug, Clone, Default)]
pub struct QuadrotorTp {
    /// Horizon `N`.
    pub n: usize,
    /// Time step.
    pub dt: f64,
    /// Input weight.
    pub rho: f64,
    /// Terminal weight.
    pub phi: f64,
    /// Current position.
    pub p0: Vec3,
    /// Current velocity.
    pub v0: Vec3,
    /// Limits (2.10).
    pub limits: QuadrotorParams,
    /// Lower bound of `h_{k+2..k+N}`: `h_min`, or a collision-avoidance
    /// floor above it.
    pub h_floor: f64,
    /// Sensing range `R`.
    pub range: f64,
    /// Number of targets in the cost (1 for the virtual home target, 0 for
    /// none).
    pub m: f64,
    /// Mean of the targets in the cost (`h = 0`).
    pub mean: Vec3,
    /// Mean of the targets at each horizon step `t = 1..N` (index `t - 1`):
    /// `mean`, moved by the targets' predicted velocities when the problem
    /// has them.
    pub means: Vec<Vec3>,
    /// Sum of the targets in the cost (`h = 0`).
    pub sum: Vec3,
    /// Worst-case points (7.8) of the tracked and escorted targets.
    pub worst: Vec<Vec2>,
    /// `hessian[r * N + s]`: the scalar block `(r, s)` of `P` in the
    /// condensed variables (`P = kron(hessian, I3)`).
    pub hessian: Vec<f64>,
    /// Linear cost of `u_{k+r}` in the condensed variables.
    pub linear: Vec<Vec3>,
    /// Box of every reachable `p_{k+2}` (input and velocity bounds at
    /// `k + 1`, altitude bound), lower corner.
    pub reach_lo: [f64; 3],
    /// Upper corner of the reachable box.
    pub reach_hi: [f64; 3],
    /// Whether the reachable box is empty (the bounds at `k + 1` cannot be
    /// met; the program is then infeasible anyway).
    pub reach_empty: bool,
}

impl QuadrotorTp {
    /// `a_t = p_k + t dt v_k`, the position at `k + t` with zero inputs.
    pub fn free(&self, t: usize) -> Vec3 {
        self.p0 + self.v0 * (t as f64 * self.dt)
    }

    /// Coefficient of `u_{k+r}` in `p_{k+t}`.
    pub fn g(&self, t: usize, r: usize) -> f64 {
        if r + 2 <= t { self.dt * self.dt * (t - 1 - r) as f64 } else { 0.0 }
    }

    /// Weight `w_t` of step `t` in (7.2).
    pub fn weight(&self, t: usize) -> f64 {
        if t == self.n { 1.0 + self.phi } else { 1.0 }
    }

    /// Weight, in units of the penalty `M`, of the shared state slack
    /// `sigma_x` of the softened program with `constraints` coverage
    /// constraints (each with its own slack of weight 1 per metre). A unit
    /// of `sigma_x` moves `p_{k+2}` by at most `max(1, sqrt(3) dt)` (1 m on
    /// the altitude row; `dt` per axis through a velocity row), so it
    /// relieves each coverage constraint by no more than that; at
    /// `1 + constraints max(1, sqrt(3) dt)` giving up a vehicle limit never
    /// pays for coverage, and a softened plan goes below `h_min` or beyond
    /// `v_max` only when no plan keeps them.
    pub fn state_slack_weight(&self, constraints: usize) -> f64 {
        1.0 + constraints as f64 * (3f64.sqrt() * self.dt).max(1.0)
    }

    /// Whether `h_{k+1}`, fixed by the current state, satisfies the altitude
    /// bound (else only a softened program can be solved), to 1e-6 of
    /// `h_min`: an interior-point plan (the SDP's PSD cones especially) can
    /// leave the quadrotor that hair below the bound, which is the solver's
    /// accuracy, not an infeasible problem.
    pub fn fixed_altitude_ok(&self) -> bool {
        self.free(1).z >= self.limits.h_min - 1e-6 * self.limits.h_min.abs().max(1.0)
    }

    /// Fills the data for `problem` (a quadrotor problem).
    fn prepare(&mut self, problem: &LocalProblem, params: QuadrotorParams, position: Vec3, velocity: Vec3) {
        let tp = &problem.params;
        self.n = tp.horizon;
        self.dt = tp.dt;
        self.rho = tp.rho;
        self.phi = tp.phi;
        self.p0 = position;
        self.v0 = velocity;
        self.limits = params;
        self.h_floor = problem.altitude_floor.map_or(params.h_min, |f| f.max(params.h_min));
        self.range = problem.range;
        let (m, mean) = problem.aim();
        self.m = m;
        self.mean = Vec3::new(mean.x, mean.y, 0.0);
        self.sum = self.mean * m;
        let mean = self.mean;
        self.means.clear();
        self.means.extend(problem.mean_drifts().map(|d| mean + Vec3::new(d.x, d.y, 0.0)));
        let n = self.n;
        self.hessian.clear();
        self.hessian.resize(n * n, 0.0);
        self.linear.clear();
        self.linear.resize(n, Vec3::zeros());
        for r in 0..n {
            for s in r..n {
                let mut v: f64 = (1..=n).map(|t| self.weight(t) * m * self.g(t, r) * self.g(t, s)).sum();
                if r == s {
                    v += self.rho;
                }
                self.hessian[r * n + s] = 2.0 * v;
                self.hessian[s * n + r] = 2.0 * v;
            }
            self.linear[r] =
                (1..=n).map(|t| (self.free(t) - self.means[t - 1]) * (2.0 * self.weight(t) * m * self.g(t, r))).sum();
        }
        problem.worst_cases(&position, &mut self.worst);
        let a2 = self.free(2);
        let l = &self.limits;
        self.reach_empty = false;
        for ax in 0..3 {
            let ulo = (-l.f_max).max((-l.v_max - velocity[ax]) / self.dt);
            let uhi = l.f_max.min((l.v_max - velocity[ax]) / self.dt);
            self.reach_empty |= ulo > uhi;
            self.reach_lo[ax] = a2[ax] + self.dt * self.dt * ulo;
            self.reach_hi[ax] = a2[ax] + self.dt * self.dt * uhi;
        }
        self.reach_lo[2] = self.reach_lo[2].max(self.h_floor);
        self.reach_empty |= self.reach_lo[2] > self.reach_hi[2];
    }
}

/// One way of writing the quadrotor TP as a [`ConicProblem`].
pub trait ConicFormulation: Send {
    /// Name, as in files.
    fn name(&self) -> &'static str;

    /// The cone kinds [`ConicFormulation::build`] emits, hard or softened,
    /// declared once: which back-ends can run it is read from this list
    /// (and a test checks it against what `build` emits).
    fn cones(&self) -> &'static [ConeKind];

    /// Chooses the coverage constraints to emit from `tp.worst`; with
    /// `prune`, drops only constraints that cannot change the feasible set.
    fn select(&mut self, tp: &QuadrotorTp, prune: bool);

    /// Number of coverage constraints selected (cones or rows, as the
    /// formulation counts them).
    fn selected(&self) -> usize;

    /// Builds the program into `out` (buffers reused). `soft`: the softened
    /// program, whose feasible set is never empty; `penalty` is its exact
    /// penalty per unit of slack.
    fn build(&mut self, tp: &QuadrotorTp, soft: bool, penalty: f64, out: &mut ConicProblem);

    /// The inputs `u_k .. u_{k+N-1}` (`3N` numbers) of a primal solution.
    /// The default reads the condensed layout every formulation built on
    /// [`crate::socp::condensed_cost`] shares: `U` is the first `3N`
    /// variables.
    fn inputs(&self, tp: &QuadrotorTp, x: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(&x[..3 * tp.n]);
    }
}

/// A quadrotor tracker: a formulation on a back-end, with its workspace.
pub struct ConicTracker<F: ConicFormulation> {
    formulation: F,
    backend: Box<dyn ConicBackend>,
    qp_backend: Option<Box<dyn ConicBackend>>,
    prune: bool,
    soft_penalty: f64,
    tp: QuadrotorTp,
    program: ConicProblem,
    /// The last solve's answer (buffers reused).
    solution: Solution,
    u: Vec<f64>,
    /// The plan's inputs, clipped to the limits.
    us: Vec<Vec3>,
    solved_by: &'static str,
}

impl<F: ConicFormulation> ConicTracker<F> {
    /// `formulation` solved on `backend`; `prune` turns exact pruning on;
    /// `soft_penalty` is `M` of the softened re-solve.
    pub fn new(formulation: F, backend: Box<dyn ConicBackend>, prune: bool, soft_penalty: f64) -> Self {
        Self {
            formulation,
            backend,
            qp_backend: None,
            prune,
            soft_penalty,
            tp: QuadrotorTp::default(),
            program: ConicProblem::default(),
            solution: Solution::default(),
            u: Vec::new(),
            us: Vec::new(),
            solved_by: "",
        }
    }

    /// Hands hard programs that turn out to be quadratic programs (only zero
    /// and non-negative cones: for `socp`, when pruning left no coverage
    /// cone) to `qp_backend` instead (the same program, so the same
    /// optimum); a program it refuses (a singular `P`) or does not end
    /// with an optimum or an infeasibility certificate goes to the main
    /// back-end.
    pub fn with_qp_backend(mut self, qp_backend: Box<dyn ConicBackend>) -> Self {
        self.qp_backend = Some(qp_backend);
        self
    }

    /// The last program built (for inspection and tests).
    pub fn last_program(&self) -> &ConicProblem {
        &self.program
    }

    /// The data of the last problem.
    pub fn last_data(&self) -> &QuadrotorTp {
        &self.tp
    }

    /// Coverage constraints selected for the last problem.
    pub fn selected_constraints(&self) -> usize {
        self.formulation.selected()
    }

    /// Builds and solves one program; whether it produced inputs. The hard
    /// program must be solved; the softened one is a best effort, so an
    /// iterate stopped by an iteration or time limit is used as well (its
    /// inputs are clipped and rolled out like any other).
    fn attempt(&mut self, soft: bool, iterations: &mut u32, status: &mut SolveStatus) -> Result<bool, TrackError> {
        self.formulation.build(&self.tp, soft, self.soft_penalty, &mut self.program);
        keep_program_room(&mut self.program);
        let is_qp = self.program.cones.iter().all(|c| matches!(c, Cone::Zero(_) | Cone::Nonneg(_)));
        // A hard program with only zero and non-negative cones goes to the
        // QP back-end first; its answer is kept when it ends with one (an
        // optimum or a certificate of infeasibility); a refusal or a
        // breakdown goes to the main back-end.
        let fast = match &mut self.qp_backend {
            Some(b) if !soft && is_qp => {
                b.solve_into(&self.program, &mut self.solution).is_ok()
                    && (self.solution.status.is_solved() || self.solution.status.is_infeasible())
                    && {
                        self.solved_by = b.name();
                        true
                    }
            }
            _ => false,
        };
        if !fast {
            self.backend.solve_into(&self.program, &mut self.solution)?;
            self.solved_by = self.backend.name();
        }
        let sol = &self.solution;
        *iterations += sol.iterations;
        *status = sol.status;
        let usable =
            sol.status.is_solved() || (soft && matches!(sol.status, SolveStatus::MaxIterations | SolveStatus::MaxTime));
        if usable && sol.x.iter().all(|v| v.is_finite()) {
            self.formulation.inputs(&self.tp, &sol.x, &mut self.u);
            Ok(true)
        } else {
            Ok(false)
        }
    }
}

impl<F: ConicFormulation> TrackingSolver for ConicTracker<F> {
    fn name(&self) -> &'static str {
        self.formulation.name()
    }

    fn solve(&mut self, problem: &LocalProblem) -> Result<Plan, TrackError> {
        let mut plan = Plan::default();
        self.solve_into(problem, &mut plan)?;
        Ok(plan)
    }

    /// Writes into `plan`'s buffers and its own workspace: no allocation
    /// from one step to the next once they have held a problem of the size
    /// (with the `dense_qp` back-end on the hard program; a softened
    /// re-solve on Clarabel allocates inside Clarabel).
    fn solve_into(&mut self, problem: &LocalProblem, plan: &mut Plan) -> Result<(), TrackError> {
        let start = Instant::now();
        problem.validate()?;
        let (params, state) = match (&problem.model, &problem.state) {
            (AgentModel::Quadrotor(p), AgentState::Quadrotor(s)) => (*p, *s),
            (model, _) => {
                return Err(TrackError::UnsupportedModel {
                    formulation: self.formulation.name(),
                    model: model.name(),
                    supported: "scp-trust-region, scp-line-search, nonlinear",
                });
            }
        };
        self.tp.prepare(problem, params, state.position, state.velocity);
        self.formulation.select(&self.tp, self.prune);

        let mut iterations = 0;
        let mut solver_status = SolveStatus::NumericalError;
        let mut status = PlanStatus::Solved;
        let mut solved = self.tp.fixed_altitude_ok() && self.attempt(false, &mut iterations, &mut solver_status)?;
        if !solved {
            status = PlanStatus::Softened;
            solved = self.attempt(true, &mut iterations, &mut solver_status)?;
        }

        let n = self.tp.n;
        let model = QuadrotorModel { params, dt: problem.params.dt };
        self.us.clear();
        if solved {
            self.us.extend(self.u.chunks(3).take(n).map(|c| model.clamp_input(&Vec3::new(c[0], c[1], c[2]))));
        } else {
            status = PlanStatus::Failed;
            let mut s = state;
            self.us.extend((0..n).map(|_| {
                let u = model.braking_input(&s);
                s = model.step(&s, &u);
                u
            }));
        }
        model.rollout_into(&state, &self.us, &mut plan.positions);
        let input_sq_sum: f64 = self.us.iter().map(|u| u.norm_squared()).sum();
        let (objective, coverage_ok) = problem.score_rollout(&plan.positions, input_sq_sum, &self.tp.worst);
        plan.status = status;
        plan.solver_status = solver_status;
        plan.inputs.clear();
        plan.inputs.extend(self.us.iter().flat_map(|u| [u.x, u.y, u.z]));
        plan.input_dim = 3;
        plan.objective = objective;
        plan.coverage_ok = coverage_ok;
        plan.iterations = iterations;
        plan.coverage_constraints = self.formulation.selected();
        plan.solved_by = self.solved_by;
        plan.failure = None;
        plan.solve_time_s = start.elapsed().as_secs_f64();
        Ok(())
    }
}

/// Room in every buffer of `pr` for a larger program than this one
/// ([`swarmtrack_core::buffer::keep_room`]), so that the programs of the
/// following steps, whose sizes vary with the targets, are built without
/// allocating.
fn keep_program_room(pr: &mut ConicProblem) {
    use swarmtrack_core::buffer::keep_room;
    for m in [&mut pr.p, &mut pr.a] {
        keep_room(&mut m.colptr);
        keep_room(&mut m.rowval);
        keep_room(&mut m.nzval);
    }
    keep_room(&mut pr.q);
    keep_room(&mut pr.b);
    keep_room(&mut pr.cones);
}

/// The ball constraints `||p_{k+2} - w|| <= R` a conic formulation emits,
/// one per worst-case point `w` of `tp.worst`. With exact pruning, only the
/// points that some reachable `p_{k+2}` could push out of range (see
/// [`crate::pruning`]), reduced to the vertices of their convex hull.
/// Filtering first is exact: the dropped points can never bind, and among
/// the rest the farthest from any `p` is a hull vertex.
#[derive(Debug, Default)]
pub struct BallConstraints {
    order: Vec<usize>,
    hull: Vec<usize>,
    kept: Vec<Vec2>,
}

impl BallConstraints {
    /// Chooses the points of `tp.worst` to constrain (all of them without
    /// `prune`); buffers are reused.
    pub fn select(&mut self, tp: &QuadrotorTp, prune: bool) {
        self.kept.clear();
        if !prune {
            self.kept.extend_from_slice(&tp.worst);
            return;
        }
        self.kept.extend(
            tp.worst
                .iter()
                .filter(|w| tp.reach_empty || !crate::pruning::never_binds(w, &tp.reach_lo, &tp.reach_hi, tp.range)),
        );
        if self.kept.len() > 3 {
            crate::pruning::convex_hull_indices(&self.kept, &mut self.order, &mut self.hull);
            let vertices: Vec<Vec2> = self.hull.iter().map(|&i| self.kept[i]).collect();
            self.kept.clear();
            self.kept.extend(vertices);
        }
    }

    /// The points selected, in emission order.
    pub fn kept(&self) -> &[Vec2] {
        &self.kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{QuadrotorQp, QuadrotorSdp, QuadrotorSocp, fixtures};

    /// The kinds of every cone `build` emits for a problem whose coverage
    /// binds, hard and softened.
    fn emitted(f: &mut dyn ConicFormulation) -> Vec<ConeKind> {
        let problem = fixtures::binding_coverage_quadrotor(24, 3);
        let (AgentModel::Quadrotor(params), AgentState::Quadrotor(state)) = (problem.model, problem.state) else {
            unreachable!("a quadrotor fixture")
        };
        let mut tp = QuadrotorTp::default();
        tp.prepare(&problem, params, state.position, state.velocity);
        f.select(&tp, false);
        assert!(f.selected() > 0, "{}: the fixture has coverage constraints", f.name());
        let mut kinds = Vec::new();
        for soft in [false, true] {
            let mut program = ConicProblem::default();
            f.build(&tp, soft, 1e3, &mut program);
            kinds.extend(program.cones.iter().filter(|c| c.dim() > 0).map(Cone::cone_kind));
        }
        kinds.sort_unstable();
        kinds.dedup();
        kinds
    }

    #[test]
    fn each_formulation_emits_exactly_the_cones_it_declares() {
        let formulations: [Box<dyn ConicFormulation>; 3] =
            [Box::new(QuadrotorSocp::default()), Box::new(QuadrotorSdp::default()), Box::new(QuadrotorQp::new(8))];
        for mut f in formulations {
            let mut declared = f.cones().to_vec();
            declared.sort_unstable();
            assert_eq!(emitted(f.as_mut()), declared, "{}", f.name());
        }
    }
}
