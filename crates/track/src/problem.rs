//! The input of one local tracking problem.

use swarmtrack_core::error::{ConfigError, finite, finite_lazy, non_negative, positive};
use swarmtrack_core::{AgentModel, AgentState, TrackingParams, Vec2};

/// One agent's tracking problem at time `k`.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalProblem {
    /// Horizon, time step and weights.
    pub params: TrackingParams,
    /// Vehicle model and limits.
    pub model: AgentModel,
    /// Current state `x_k` (known exactly, Assumption 1).
    pub state: AgentState,
    /// Measured positions of the targets the agent tracks (those it observes
    /// inside its region).
    pub targets: Vec<Vec2>,
    /// Targets the agent keeps within range without tracking them: targets
    /// it observes that now lie in a neighbour's region but outside that
    /// neighbour's range (the hand-over escort of the simulator). They enter
    /// the coverage constraint, not the cost.
    pub escort: Vec<Vec2>,
    /// Target speed bound `W_max` the worst case (7.8) assumes.
    pub w_max: f64,
    /// Sensing range `R` of this agent.
    pub range: f64,
    /// Where to go when there is no target to track (the simulator passes the
    /// centroid of the agent's region). It steers the plan as one virtual
    /// target but is not counted in the reported objective. `None`: hold
    /// still at minimum effort.
    pub home: Option<Vec2>,
    /// A quadrotor's altitude floor over `h_{k+2..k+N}`, above `h_min`
    /// (the collision-avoidance climb of Algorithm 6); `None` for none.
    /// `h_{k+1}` is fixed by the state and only checked against `h_min`.
    pub altitude_floor: Option<f64>,
    /// Predicted velocity of each tracked target over the next step (same
    /// order as `targets`), or empty: the horizon steps then aim at the
    /// targets' current positions (the thesis). With velocities, step `t`
    /// aims at `t_{k+t|k} = t_k + dt v (1 + a + ... + a^(t-1))`, `a` the
    /// [`LocalProblem::velocity_decay`] (an estimator's prediction).
    pub velocities: Vec<Vec2>,
    /// Factor `a` in `[0, 1]` by which the predicted velocities shrink from
    /// one horizon step to the next: 1 for constant velocity, a persistent
    /// target's persistence for its Gauss-Markov mean (the velocity's mean
    /// `j` steps on is `a^j` times today's). Unused without velocities.
    pub velocity_decay: f64,
    /// Extra distance (m) added to each tracked target's worst case (7.8)
    /// (same order as `targets`), or empty: a margin for the position
    /// estimate's uncertainty.
    pub margins: Vec<f64>,
}

/// Errors of the tracking layer: only input that cannot describe a problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// A field of the problem is invalid.
    #[error("{0}")]
    Invalid(#[from] ConfigError),
    /// The formulation does not handle this vehicle model.
    #[error("formulation `{formulation}` does not handle the {model} model (use one of: {supported})")]
    UnsupportedModel {
        /// Formulation name.
        formulation: &'static str,
        /// Model name.
        model: &'static str,
        /// Formulations that do.
        supported: &'static str,
    },
    /// The formulation and back-end do not fit together.
    #[error("{0}")]
    Backend(#[from] swarmtrack_solvers::SolverError),
}

impl LocalProblem {
    /// The problem of tracking `targets` from `state` under `params`, with
    /// nothing else: no escort, no home, no altitude floor, no predicted
    /// velocities or margins (the thesis's problem). Set those fields after.
    pub fn new(
        params: TrackingParams,
        model: AgentModel,
        state: AgentState,
        targets: Vec<Vec2>,
        w_max: f64,
        range: f64,
    ) -> Self {
        Self {
            params,
            model,
            state,
            targets,
            escort: Vec::new(),
            w_max,
            range,
            home: None,
            altitude_floor: None,
            velocities: Vec::new(),
            velocity_decay: 1.0,
            margins: Vec::new(),
        }
    }

    /// Mean predicted velocity of the tracked targets (zero without
    /// velocities): how the targets' mean moves over the horizon.
    pub fn mean_velocity(&self) -> Vec2 {
        if self.velocities.is_empty() || self.targets.is_empty() {
            return Vec2::zeros();
        }
        self.velocities.iter().sum::<Vec2>() / self.velocities.len() as f64
    }

    /// What the cost pulls the agent towards: the number of tracked targets
    /// and their mean, or, with none, the [`LocalProblem::home`] as one
    /// virtual target (weight 1), or nothing (weight 0, at the origin).
    /// Every formulation's sum of squared distances to the targets is this
    /// weight times the squared distance to this mean, plus a constant.
    pub fn aim(&self) -> (f64, Vec2) {
        if self.targets.is_empty() {
            return self.home.map_or((0.0, Vec2::zeros()), |h| (1.0, h));
        }
        let m = self.targets.len() as f64;
        (m, self.targets.iter().sum::<Vec2>() / m)
    }

    /// How far the tracked targets' mean has moved by each horizon step
    /// `t = 1..N`: `dt v (1 + a + ... + a^(t-1))` with `v` the
    /// [`LocalProblem::mean_velocity`] and `a` the
    /// [`LocalProblem::velocity_decay`]; zero without velocities.
    pub fn mean_drifts(&self) -> impl Iterator<Item = Vec2> + '_ {
        let v = self.mean_velocity();
        (1..=self.params.horizon)
            .map(move |t| v * (swarmtrack_core::estimation::decayed_steps(self.velocity_decay, t) * self.params.dt))
    }

    /// What every formulation reports of a rollout `positions`
    /// (`x_{k+1..k+N}`) with inputs of squared norms summing to
    /// `input_sq_sum`: the local criterion (7.2) with its constants against
    /// the tracked targets, and whether `x_{k+2}` is within range of every
    /// point of `worst` (relative tolerance 1e-6). Public for a tracking
    /// solver of the caller's own, so that its plans report the same.
    pub fn score_rollout(&self, positions: &[swarmtrack_core::Vec3], input_sq_sum: f64, worst: &[Vec2]) -> (f64, bool) {
        let objective = swarmtrack_core::cost::local_objective(
            positions,
            input_sq_sum,
            &self.targets,
            self.params.rho,
            self.params.phi,
        );
        let p2 = positions[1];
        let r_tol = self.range * (1.0 + 1e-6);
        let covered = worst.iter().all(|w| ((p2.x - w.x).powi(2) + (p2.y - w.y).powi(2) + p2.z * p2.z).sqrt() <= r_tol);
        (objective, covered)
    }

    /// The worst-case points (7.8) of the tracked targets (moved out by
    /// their margins too) and of the escorted ones, seen from `agent`, over
    /// the steps `params.worst_case` says.
    pub fn worst_cases(&self, agent: &swarmtrack_core::Vec3, out: &mut Vec<Vec2>) {
        // the time the targets may move for (`params.worst_case`)
        let span = self.params.dt * self.params.worst_case.steps();
        swarmtrack_core::buffer::reserve_headroom(out, self.targets.len() + self.escort.len());
        if self.margins.is_empty() {
            swarmtrack_core::worst_case_targets(agent, &self.targets, self.w_max, span, out);
        } else {
            out.clear();
            let g = Vec2::new(agent.x, agent.y);
            out.extend(
                self.targets
                    .iter()
                    .zip(&self.margins)
                    .map(|(t, m)| swarmtrack_core::coverage::worst_case_point(&g, t, self.w_max * span + m)),
            );
        }
        swarmtrack_core::coverage::extend_worst_case_targets(agent, &self.escort, self.w_max, span, out);
    }

    /// Checks every field: finite numbers, horizon >= 2, positive range,
    /// model parameters.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params.validate()?;
        match (&self.model, &self.state) {
            (AgentModel::Quadrotor(q), AgentState::Quadrotor(s)) => {
                q.validate().map_err(|e| e.within("quadrotor"))?;
                for (i, v) in s.position.iter().enumerate() {
                    finite_lazy(|| format!("state.position[{i}]"), *v)?;
                }
                for (i, v) in s.velocity.iter().enumerate() {
                    finite_lazy(|| format!("state.velocity[{i}]"), *v)?;
                }
            }
            (AgentModel::FixedWing(p), AgentState::FixedWing { state, .. }) => {
                p.validate().map_err(|e| e.within("fixed_wing"))?;
                finite("state.position[0]", state.position.x)?;
                finite("state.position[1]", state.position.y)?;
                finite("state.heading", state.heading)?;
                if let AgentState::FixedWing { altitude, .. } = &self.state {
                    finite("state.altitude", *altitude)?;
                }
            }
            (AgentModel::Custom(_), AgentState::Custom(s)) => {
                for (i, v) in s.position.iter().enumerate() {
                    finite_lazy(|| format!("state.position[{i}]"), *v)?;
                }
                for (i, v) in s.extra.iter().enumerate() {
                    finite_lazy(|| format!("state.extra[{i}]"), *v)?;
                }
            }
            (m, _) => {
                return Err(ConfigError::new("state", format!("the state is not a {} state", m.name())));
            }
        }
        for (q, t) in self.targets.iter().enumerate() {
            finite_lazy(|| format!("targets[{q}][0]"), t.x)?;
            finite_lazy(|| format!("targets[{q}][1]"), t.y)?;
        }
        for (q, t) in self.escort.iter().enumerate() {
            finite_lazy(|| format!("escort[{q}][0]"), t.x)?;
            finite_lazy(|| format!("escort[{q}][1]"), t.y)?;
        }
        non_negative("w_max", self.w_max)?;
        positive("range", self.range)?;
        if let Some(h) = self.home {
            finite("home[0]", h.x)?;
            finite("home[1]", h.y)?;
        }
        if let Some(f) = self.altitude_floor {
            finite("altitude_floor", f)?;
        }
        for (name, len) in [("velocities", self.velocities.len()), ("margins", self.margins.len())] {
            if len != 0 && len != self.targets.len() {
                return Err(ConfigError::new(name, format!("has {len} entries for {} targets", self.targets.len())));
            }
        }
        for (q, v) in self.velocities.iter().enumerate() {
            finite_lazy(|| format!("velocities[{q}][0]"), v.x)?;
            finite_lazy(|| format!("velocities[{q}][1]"), v.y)?;
        }
        for (q, m) in self.margins.iter().enumerate() {
            non_negative(&format!("margins[{q}]"), *m)?;
        }
        if !(0.0..=1.0).contains(&self.velocity_decay) {
            return Err(ConfigError::new("velocity_decay", format!("must lie in [0, 1], got {}", self.velocity_decay)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::fixtures::steady_state_quadrotor;
    use swarmtrack_core::Vec2;

    #[test]
    fn the_mean_drifts_by_the_geometric_sum_of_the_decayed_velocity() {
        let mut p = steady_state_quadrotor(3, 1);
        p.params.dt = 0.5;
        p.velocities = vec![Vec2::new(2.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(1.0, -1.0)];
        assert_eq!(p.mean_drifts().nth(1), Some(Vec2::new(1.0, 0.0) * (2.0 * 0.5)));
        p.velocity_decay = 0.5;
        // dt v (1 + a + a^2) at t = 3: 0.5 (1, 0) 1.75
        let d = p.mean_drifts().nth(2).expect("a horizon of 3");
        assert!((d - Vec2::new(0.875, 0.0)).norm() < 1e-15, "{d:?}");
        p.velocities.clear();
        assert!(p.mean_drifts().all(|d| d == Vec2::zeros()));
    }

    #[test]
    fn the_aim_is_the_targets_mean_or_home_or_nothing() {
        let mut p = steady_state_quadrotor(3, 1);
        p.targets = vec![Vec2::new(1.0, 2.0), Vec2::new(3.0, -2.0), Vec2::new(5.0, 3.0)];
        p.home = Some(Vec2::new(-7.0, 7.0));
        assert_eq!(p.aim(), (3.0, Vec2::new(3.0, 1.0)));
        // the sum of squared distances is the weight times the squared
        // distance to the mean, plus a constant
        let (m, mean) = p.aim();
        let spread: f64 = p.targets.iter().map(|t| (t - mean).norm_squared()).sum();
        let at = Vec2::new(0.5, -4.0);
        let sum: f64 = p.targets.iter().map(|t| (t - at).norm_squared()).sum();
        assert!((sum - (m * (at - mean).norm_squared() + spread)).abs() < 1e-12);
        p.targets.clear();
        assert_eq!(p.aim(), (1.0, Vec2::new(-7.0, 7.0)));
        p.home = None;
        assert_eq!(p.aim(), (0.0, Vec2::zeros()));
    }

    #[test]
    fn a_decay_outside_the_unit_interval_is_refused() {
        for bad in [-0.1, 1.5, f64::NAN] {
            let mut p = steady_state_quadrotor(3, 1);
            p.velocity_decay = bad;
            let err = p.validate().expect_err("refused").to_string();
            assert!(err.contains("velocity_decay"), "{err}");
        }
    }
}
