//! The centralised baseline (Chapter 4): Problems 2 (quadrotors) and 3
//! (fixed-wings) for all `n` agents jointly, without the coverage
//! constraint (as in Chapter 4; optionally with it), every target charged
//! to its closest agent:
//!
//! ```text
//! J-bar(u) = sum_{t=k}^{k+N-1} [ sum_q min_i ||x^i_{t+1} - t^q||^2 + rho sum_i ||u^i_t||^2 ]
//!          + phi sum_q min_i ||x^i_{k+N} - t^q||^2
//! ```
//!
//! **Majorise-minimise.** Fix, for each horizon step, each target's closest
//! agent in the current plan. The cost with that assignment fixed is at
//! least J-bar everywhere (a fixed agent is never closer than the closest)
//! and equal to it at the current plan, and it separates into one convex
//! problem per agent with per-step target sets: a quadratic program in the
//! quadrotor's inputs under (2.10), or, for a fixed-wing, the SCP
//! subproblem linearised at its current headings with the trust region.
//! Each agent's candidate is kept only if it does not raise that agent's
//! share of the majoriser on the exact rollout, so J-bar never increases:
//! `J(u') <= M(u' | a) <= M(u | a) = J(u)`. Repeat until the assignment
//! stops changing or `max_iter`. Optional multi-start: `starts - 1` more
//! runs from random inputs (the scenario's seed), the best kept. The first
//! run starts from the previous step's plan, shifted by one step. A start
//! that breaks a quadrotor's limits (2.10), or the coverage constraint when
//! it is on, is replaced by that agent's first minimiser whatever its cost,
//! and the non-increasing record of J-bar begins at the first plan within
//! the constraints.
//!
//! **Optional coverage** (`coverage = true`): each agent keeps the worst
//! cases (7.8) of the targets it is closest to at `k+2` within its range at
//! `x_{k+2}`: second-order cones on the quadrotor's first input (the
//! subproblem then goes to Clarabel), the exact heading intervals of the
//! local TP for a fixed-wing.
//!
//! The joint problem is solved as `n` independent programs per iteration
//! because, once the assignment is fixed, no term couples two agents.

use crate::fixedwing::{FixedWingTracker, ScpSettings, append_rows, write_rows};
use crate::plan::{Plan, PlanStatus};
use crate::problem::{LocalProblem, TrackError};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use swarmtrack_core::cost::{PlannedPath, horizon_cost};
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{AgentModel, AgentState, FixedWingModel, QuadrotorModel, TrackingParams, Vec2, Vec3};
use swarmtrack_solvers::{BackendKind, Cone, ConicBackend, ConicProblem, SolverSettings};

/// Settings of the centralised solver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CentralisedSettings {
    /// Largest number of majorise-minimise iterations per start.
    pub max_iter: usize,
    /// Runs per step: the warm start plus `starts - 1` random ones.
    pub starts: usize,
    /// Trust region (rad) of a fixed-wing's linearised step.
    pub tau: f64,
    /// With the worst-case coverage constraint: each agent keeps the
    /// targets it is closest to at `k+2` within range there (their worst
    /// case (7.8)); quadrotor subproblems become SOCPs (Clarabel).
    pub coverage: bool,
}

impl Default for CentralisedSettings {
    fn default() -> Self {
        Self { max_iter: 30, starts: 1, tau: 0.7, coverage: false }
    }
}

impl CentralisedSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.max_iter == 0 {
            return Err(ConfigError::new("centralised.max_iter", "must be at least 1"));
        }
        if self.starts == 0 {
            return Err(ConfigError::new("centralised.starts", "must be at least 1"));
        }
        swarmtrack_core::error::positive("centralised.tau", self.tau)?;
        Ok(())
    }
}

/// One agent as the centralised solver sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAgent {
    /// Model and limits.
    pub model: AgentModel,
    /// Current state.
    pub state: AgentState,
    /// Sensing range `R^i` (used with `coverage`).
    pub range: f64,
}

/// What one centralised solve produced.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointPlan {
    /// One plan per agent (inputs, exact rollout).
    pub plans: Vec<Plan>,
    /// J-bar of the plans.
    pub cost: f64,
    /// J-bar after each iteration of the kept start (first entry: the
    /// start), non-increasing.
    pub history: Vec<f64>,
    /// Iterations over all starts.
    pub iterations: usize,
    /// Wall time (s).
    pub solve_time_s: f64,
}

/// One majorise-minimise run: the inputs, their J-bar, the record of J-bar
/// and the iterations.
type Run = (Vec<Vec<f64>>, f64, Vec<f64>, usize);

/// The centralised majorise-minimise solver with its workspaces.
pub struct CentralisedSolver {
    settings: CentralisedSettings,
    qp: Box<dyn ConicBackend>,
    socp: Box<dyn ConicBackend>,
    w_max: f64,
    fixed_wing: Option<FixedWingTracker>,
    program: ConicProblem,
    warm: Vec<Vec<f64>>,
    rng: ChaCha8Rng,
    infeasible_start: bool,
}

fn input_dim(model: &AgentModel) -> usize {
    model.input_dim()
}

/// Exact positions `x_{k+1..k+N}` of `inputs` (flattened).
pub fn rollout(agent: &JointAgent, params: &TrackingParams, inputs: &[f64]) -> Vec<Vec3> {
    match (&agent.model, &agent.state) {
        (AgentModel::Quadrotor(p), AgentState::Quadrotor(s)) => {
            let m = QuadrotorModel { params: *p, dt: params.dt };
            let us: Vec<Vec3> = inputs.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
            m.rollout(s, &us)
        }
        (AgentModel::FixedWing(p), AgentState::FixedWing { state, .. }) => {
            let m = FixedWingModel { params: *p, dt: params.dt };
            m.rollout(state, inputs).iter().map(|x| m.position3(x)).collect()
        }
        _ => Vec::new(),
    }
}

/// J-bar (2.8) of a joint plan against `targets`.
pub fn joint_cost(agents: &[JointAgent], params: &TrackingParams, inputs: &[Vec<f64>], targets: &[Vec2]) -> f64 {
    let positions: Vec<Vec<Vec3>> = agents.iter().zip(inputs).map(|(a, u)| rollout(a, params, u)).collect();
    let paths: Vec<PlannedPath<'_>> = positions
        .iter()
        .zip(inputs)
        .map(|(p, u)| PlannedPath { positions: p, input_sq_sum: u.iter().map(|v| v * v).sum() })
        .collect();
    horizon_cost(&paths, targets, params.rho, params.phi)
}

impl CentralisedSolver {
    /// A solver; random starts draw from `rng`.
    pub fn new(settings: CentralisedSettings, rng: ChaCha8Rng) -> Self {
        Self {
            settings,
            qp: BackendKind::DenseQp.create(SolverSettings::default()),
            socp: BackendKind::Clarabel.create(SolverSettings::default()),
            w_max: 0.0,
            fixed_wing: None,
            program: ConicProblem::default(),
            warm: Vec::new(),
            rng,
            infeasible_start: false,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &CentralisedSettings {
        &self.settings
    }

    /// Plans every agent jointly against `targets`, with the coverage
    /// constraint when the settings ask for it, assuming targets move at
    /// most `w_max` (7.8).
    ///
    /// # Errors
    /// As [`Self::solve`].
    pub fn solve_covering(
        &mut self,
        agents: &[JointAgent],
        params: &TrackingParams,
        targets: &[Vec2],
        w_max: f64,
    ) -> Result<JointPlan, TrackError> {
        self.w_max = w_max;
        self.solve(agents, params, targets)
    }

    /// Plans every agent jointly against `targets`.
    ///
    /// # Errors
    /// [`TrackError`] for an agent whose state does not fit its model or a
    /// back-end that refuses the subproblem.
    pub fn solve(
        &mut self,
        agents: &[JointAgent],
        params: &TrackingParams,
        targets: &[Vec2],
    ) -> Result<JointPlan, TrackError> {
        let start = Instant::now();
        params.validate()?;
        if let Some(m) = agents.iter().find_map(|a| match a.model {
            AgentModel::Custom(m) => Some(m),
            _ => None,
        }) {
            return Err(TrackError::UnsupportedModel {
                formulation: "centralised",
                model: m.0.name(),
                supported: "quadrotor, fixed_wing",
            });
        }
        let n_steps = params.horizon;
        // the warm start: the last plan shifted by one step
        let mut first: Vec<Vec<f64>> = agents
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let d = input_dim(&a.model);
                match self.warm.get(i) {
                    Some(w) if w.len() == d * n_steps => {
                        let mut u = w[d..].to_vec();
                        u.extend_from_slice(&w[w.len() - d..]);
                        u
                    }
                    _ => vec![0.0; d * n_steps],
                }
            })
            .collect();
        clip_inputs(agents, &mut first);
        let mut best: Option<(Vec<Vec<f64>>, f64, Vec<f64>)> = None;
        let mut iterations = 0;
        for s in 0..self.settings.starts {
            let init = if s == 0 {
                first.clone()
            } else {
                agents
                    .iter()
                    .map(|a| {
                        let bound = input_bound(&a.model);
                        (0..input_dim(&a.model) * n_steps).map(|_| self.rng.random_range(-bound..=bound)).collect()
                    })
                    .collect()
            };
            let (u, cost, history, it) = self.minimise(agents, params, targets, init)?;
            iterations += it;
            if best.as_ref().is_none_or(|(_, c, _)| cost < *c) {
                best = Some((u, cost, history));
            }
        }
        let (inputs, cost, history) = best.unwrap_or_default();
        self.warm = inputs.clone();
        let plans = agents
            .iter()
            .zip(&inputs)
            .map(|(a, u)| {
                let positions = rollout(a, params, u);
                Plan {
                    status: PlanStatus::Solved,
                    inputs: u.clone(),
                    input_dim: input_dim(&a.model),
                    positions,
                    objective: f64::NAN,
                    coverage_ok: true,
                    solved_by: "centralised-mm",
                    ..Plan::default()
                }
            })
            .collect();
        Ok(JointPlan { plans, cost, history, iterations, solve_time_s: start.elapsed().as_secs_f64() })
    }

    /// One majorise-minimise run from `u`.
    fn minimise(
        &mut self,
        agents: &[JointAgent],
        params: &TrackingParams,
        targets: &[Vec2],
        mut u: Vec<Vec<f64>>,
    ) -> Result<Run, TrackError> {
        let n_steps = params.horizon;
        let mut cost = joint_cost(agents, params, &u, targets);
        let mut history = vec![cost];
        let mut assignment: Vec<usize> = Vec::new();
        let mut it = 0;
        for _ in 0..self.settings.max_iter {
            it += 1;
            // each target's closest agent at each horizon step
            let positions: Vec<Vec<Vec3>> = agents.iter().zip(&u).map(|(a, ui)| rollout(a, params, ui)).collect();
            let mut next_assignment = Vec::with_capacity(n_steps * targets.len());
            for t in 0..n_steps {
                for q in targets {
                    let (mut bi, mut bd) = (0, f64::INFINITY);
                    for (i, p) in positions.iter().enumerate() {
                        let x = p[t];
                        let d = (x.x - q.x).powi(2) + (x.y - q.y).powi(2) + x.z * x.z;
                        if d < bd {
                            (bi, bd) = (i, d);
                        }
                    }
                    next_assignment.push(bi);
                }
            }
            if next_assignment == assignment {
                break;
            }
            assignment = next_assignment;
            self.infeasible_start = false;
            for (i, agent) in agents.iter().enumerate() {
                // per step: weight (7.2) times the count, and the mean
                let mut w = vec![0.0; n_steps];
                let mut means = vec![Vec2::zeros(); n_steps];
                for t in 0..n_steps {
                    let mut sum = Vec2::zeros();
                    let mut count = 0.0;
                    for (q, target) in targets.iter().enumerate() {
                        if assignment[t * targets.len() + q] == i {
                            sum += target;
                            count += 1.0;
                        }
                    }
                    let weight = if t + 1 == n_steps { 1.0 + params.phi } else { 1.0 };
                    w[t] = weight * count;
                    means[t] = if count > 0.0 { sum / count } else { Vec2::zeros() };
                }
                let covered: Vec<Vec2> = if self.settings.coverage && n_steps >= 2 {
                    targets
                        .iter()
                        .enumerate()
                        .filter(|(q, _)| assignment[targets.len() + q] == i)
                        .map(|(_, t)| *t)
                        .collect()
                } else {
                    Vec::new()
                };
                if let Some(candidate) = self.agent_step(agent, params, &w, &means, &covered, &u[i])? {
                    u[i] = candidate;
                }
            }
            let new_cost = joint_cost(agents, params, &u, targets);
            if self.infeasible_start {
                // the record starts at the first plan within the limits:
                // an infeasible start may cost less than any feasible plan
                history.clear();
            }
            history.push(new_cost);
            cost = new_cost;
        }
        Ok((u, cost, history, it))
    }

    /// Agent `agent`'s minimiser of its share of the majoriser, if it does
    /// not raise that share.
    fn agent_step(
        &mut self,
        agent: &JointAgent,
        params: &TrackingParams,
        w: &[f64],
        means: &[Vec2],
        covered: &[Vec2],
        current: &[f64],
    ) -> Result<Option<Vec<f64>>, TrackError> {
        match (&agent.model, &agent.state) {
            (AgentModel::Quadrotor(p), AgentState::Quadrotor(s)) => {
                let n = params.horizon;
                let dt = params.dt;
                let share = |u: &[f64]| -> f64 {
                    let pos = rollout(agent, params, u);
                    let mut c = params.rho * u.iter().map(|v| v * v).sum::<f64>();
                    for t in 0..n {
                        let x = pos[t];
                        c += w[t] * ((x.x - means[t].x).powi(2) + (x.y - means[t].y).powi(2) + x.z * x.z);
                    }
                    c
                };
                // p_t = p0 + t dt v0 + sum_{s <= t-2} dt^2 (t-1-s) u_s,  t = 1..N
                let coef = |t: usize, s: usize| if s + 2 <= t { dt * dt * (t - 1 - s) as f64 } else { 0.0 };
                let free = |t: usize| s.position + s.velocity * (t as f64 * dt);
                let nv = 3 * n;
                let pr = &mut self.program;
                pr.p.begin_columns(nv, nv);
                for c in 0..nv {
                    let (sc, ac) = (c / 3, c % 3);
                    for r in 0..=c {
                        let (sr, ar) = (r / 3, r % 3);
                        if ar != ac {
                            continue;
                        }
                        let mut v: f64 = (1..=n).map(|t| w[t - 1] * coef(t, sr) * coef(t, sc)).sum();
                        if r == c {
                            v += params.rho;
                        }
                        pr.p.push_entry(r, 2.0 * v);
                    }
                    pr.p.end_column();
                }
                pr.q.clear();
                for c in 0..nv {
                    let (sc, ac) = (c / 3, c % 3);
                    let target = |t: usize| if ac == 2 { 0.0 } else { means[t - 1][ac] };
                    pr.q.push((1..=n).map(|t| 2.0 * w[t - 1] * coef(t, sc) * (free(t)[ac] - target(t))).sum());
                }
                // rows: |u| <= f_max; |v_t| <= v_max; h_t >= h_min (t >= 2)
                let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
                for c in 0..nv {
                    rows.push((vec![(c, 1.0)], p.f_max));
                    rows.push((vec![(c, -1.0)], p.f_max));
                }
                for t in 1..=n {
                    for a in 0..3 {
                        let e: Vec<(usize, f64)> = (0..t).map(|s| (3 * s + a, dt)).collect();
                        let neg: Vec<(usize, f64)> = e.iter().map(|&(c, v)| (c, -v)).collect();
                        rows.push((e, p.v_max - s.velocity[a]));
                        rows.push((neg, p.v_max + s.velocity[a]));
                    }
                }
                for t in 2..=n {
                    let e: Vec<(usize, f64)> = (0..t - 1).map(|s| (3 * s + 2, -coef(t, s))).collect();
                    rows.push((e, free(t).z - p.h_min));
                }
                let m = rows.len();
                write_rows(&rows, nv, &mut pr.a, &mut pr.b);
                pr.cones.clear();
                pr.cones.push(Cone::Nonneg(m));
                // coverage: ||p_2 - t*|| <= R, p_2 = free(2) + dt^2 u_0
                let mut worst = Vec::new();
                let span = dt * params.worst_case.steps();
                swarmtrack_core::coverage::worst_case_targets(&s.position, covered, self.w_max, span, &mut worst);
                let p2 = free(2);
                let cover_ok = |u: &[f64]| {
                    let x = p2 + Vec3::new(u[0], u[1], u[2]) * (dt * dt);
                    worst.iter().all(|t| {
                        ((x.x - t.x).powi(2) + (x.y - t.y).powi(2) + x.z * x.z).sqrt() <= agent.range * (1.0 + 1e-9)
                    })
                };
                // one cone per worst case: (R, p_2 - t*), p_2 - t* = free(2) - t* + dt^2 u_0
                let mut cone_rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
                for t in &worst {
                    cone_rows.push((Vec::new(), agent.range));
                    for (a, offset) in [p2.x - t.x, p2.y - t.y, p2.z].into_iter().enumerate() {
                        cone_rows.push((vec![(a, -dt * dt)], offset));
                    }
                    pr.cones.push(Cone::Soc(4));
                }
                append_rows(&mut pr.a, &mut pr.b, &cone_rows, nv);
                let sol =
                    if worst.is_empty() { self.qp.solve(&self.program)? } else { self.socp.solve(&self.program)? };
                if !sol.status.is_solved() || sol.x.iter().any(|v| !v.is_finite()) {
                    return Ok(None);
                }
                let candidate: Vec<f64> = sol.x.iter().map(|v| v.clamp(-p.f_max, p.f_max)).collect();
                // a current plan that breaks (2.10) (a shifted warm start
                // can) is replaced whatever its cost
                let feasible =
                    rows.iter().all(|(e, b)| e.iter().map(|&(c, v)| v * current[c]).sum::<f64>() <= b + 1e-9)
                        && cover_ok(current);
                self.infeasible_start |= !feasible;
                Ok((!feasible || share(&candidate) <= share(current) * (1.0 + 1e-12)).then_some(candidate))
            }
            (AgentModel::FixedWing(_), AgentState::FixedWing { .. }) => {
                let settings = ScpSettings { tau: self.settings.tau, ..ScpSettings::default() };
                let tracker = self.fixed_wing.get_or_insert_with(|| {
                    FixedWingTracker::new(settings, BackendKind::DenseQp.create(SolverSettings::default()))
                });
                let range = if covered.is_empty() { f64::MAX } else { agent.range };
                let problem = LocalProblem {
                    escort: covered.to_vec(),
                    ..LocalProblem::new(*params, agent.model, agent.state, Vec::new(), self.w_max, range)
                };
                let theta0 = FixedWingTracker::headings_of(&problem, current);
                let Some((candidate, cost)) = tracker.majorised_step(&problem, w, means, &theta0)? else {
                    return Ok(None);
                };
                let before = tracker.majorised_cost(current);
                let current_ok = tracker.majorised_covers(current);
                self.infeasible_start |= !current_ok;
                Ok((!current_ok || cost <= before * (1.0 + 1e-12)).then_some(candidate))
            }
            (model, _) => Err(TrackError::Invalid(ConfigError::new(
                "state",
                format!("the state is not a {} state", model.name()),
            ))),
        }
    }
}

/// The bound on each number of an agent's input.
fn input_bound(model: &AgentModel) -> f64 {
    match model {
        AgentModel::Quadrotor(p) => p.f_max,
        AgentModel::FixedWing(p) => p.u_max,
        // refused by `solve` before any input is made
        AgentModel::Custom(_) => 0.0,
    }
}

/// Clips each agent's inputs to its bounds.
fn clip_inputs(agents: &[JointAgent], inputs: &mut [Vec<f64>]) {
    for (a, u) in agents.iter().zip(inputs.iter_mut()) {
        let bound = input_bound(&a.model);
        for v in u.iter_mut() {
            *v = if v.is_finite() { v.clamp(-bound, bound) } else { 0.0 };
        }
    }
}
