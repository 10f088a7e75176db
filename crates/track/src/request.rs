//! The `swarmtrack solve` request and response (one local tracking problem
//! as JSON).
//!
//! Request (every field but `state` and `targets` optional, defaults of
//! Table 9.1, `"worst_case": "one-step"` or `"two-steps"` among them;
//! unknown fields are refused):
//!
//! ```json
//! {"model": "quadrotor", "horizon": 3, "dt": 1.0, "rho": 0.01, "phi": 0.01,
//!  "quadrotor": {"h_min": 10.0, "v_max": 2.0, "f_max": 2.0},
//!  "w_max": 3.0, "range": 50.0,
//!  "state": {"position": [50.0, 50.0, 15.0], "velocity": [0.5, -0.3, 0.0]},
//!  "targets": [[40.1, 52.3], [61.0, 47.5]],
//!  "formulation": "socp", "backend": "clarabel", "prune": true}
//! ```
//!
//! Response: `{"status", "objective", "inputs", "positions", "coverage_ok",
//! "solve_time_s", "iterations"}` where `objective` is (7.2) with its
//! constant terms.

use crate::fixedwing::{ScpMethod, ScpSettings};
use crate::formulation::{FormulationKind, TrackerSettings, make_tracker_for};
use crate::plan::Plan;
use crate::problem::{LocalProblem, TrackError};
use serde::{Deserialize, Serialize};
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{
    AgentModel, AgentState, FixedWingParams, FixedWingState, QuadrotorParams, QuadrotorState, TrackingParams, Vec2,
    Vec3, WorstCase,
};
use swarmtrack_solvers::{BackendKind, SolverSettings};

/// Vehicle model named in a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ModelName {
    /// Quadrotor (2.9)-(2.10).
    #[default]
    Quadrotor,
    /// Fixed-wing (2.11)-(2.12).
    FixedWing,
}

/// The formulation named in a request: a quadrotor formulation, or how a
/// fixed-wing TP is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FormulationName {
    /// `socp`, `sdp` or `qp` (quadrotors).
    Quadrotor(FormulationKind),
    /// `scp-trust-region`, `scp-line-search` or `nonlinear` (fixed-wings).
    FixedWing(ScpMethod),
}

impl Default for FormulationName {
    fn default() -> Self {
        FormulationName::Quadrotor(FormulationKind::default())
    }
}

/// The agent's state in a request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// `[E, N, h]` (m) for a quadrotor, `[E, N]` for a fixed-wing.
    pub position: Vec<f64>,
    /// `[v_E, v_N, v_h]` (m/s) of a quadrotor; zero when absent.
    #[serde(default)]
    pub velocity: Option<[f64; 3]>,
    /// Heading `theta` (rad) of a fixed-wing.
    #[serde(default)]
    pub heading: Option<f64>,
}

/// A `swarmtrack solve` request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolveRequest {
    /// Vehicle model.
    #[serde(default)]
    pub model: ModelName,
    /// Horizon `N` (>= 2).
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    /// Time step (s).
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Input weight.
    #[serde(default = "default_weight")]
    pub rho: f64,
    /// Terminal weight.
    #[serde(default = "default_weight")]
    pub phi: f64,
    /// Quadrotor limits.
    #[serde(default)]
    pub quadrotor: QuadrotorParams,
    /// Fixed-wing specifications.
    #[serde(default)]
    pub fixed_wing: FixedWingParams,
    /// Settings of Algorithm 3 (fixed-wings); `formulation` sets the method.
    #[serde(default)]
    pub scp: ScpSettings,
    /// Target speed bound of the worst case (7.8).
    #[serde(default = "default_w_max")]
    pub w_max: f64,
    /// How far ahead the worst case looks: `"one-step"` ((7.8), the
    /// default) or `"two-steps"` (see [`WorstCase`]).
    #[serde(default)]
    pub worst_case: WorstCase,
    /// Sensing range `R`.
    #[serde(default = "default_range")]
    pub range: f64,
    /// Current state.
    pub state: StateSpec,
    /// Target positions `[E, N]`.
    pub targets: Vec<[f64; 2]>,
    /// Formulation (quadrotors) or method (fixed-wings).
    #[serde(default)]
    pub formulation: Option<FormulationName>,
    /// Back-end.
    #[serde(default)]
    pub backend: BackendKind,
    /// Exact pruning of coverage constraints.
    #[serde(default = "default_true")]
    pub prune: bool,
}

fn default_horizon() -> usize {
    TrackingParams::default().horizon
}
fn default_dt() -> f64 {
    TrackingParams::default().dt
}
fn default_weight() -> f64 {
    0.01
}
fn default_w_max() -> f64 {
    1.0
}
fn default_range() -> f64 {
    40.0
}
fn default_true() -> bool {
    true
}

/// The `swarmtrack solve` response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolveResponse {
    /// `solved`, `softened` or `failed`.
    pub status: String,
    /// (7.2) with its constant terms, of the plan rolled out.
    pub objective: f64,
    /// Planned inputs, one array per horizon step.
    pub inputs: Vec<Vec<f64>>,
    /// Planned positions `x_{k+1}..x_{k+N}`.
    pub positions: Vec<[f64; 3]>,
    /// Whether `x_{k+2}` covers every worst-case target.
    pub coverage_ok: bool,
    /// Wall time of the problem (s).
    pub solve_time_s: f64,
    /// Back-end iterations.
    pub iterations: u32,
}

/// Parses a request, naming the offending field on error.
///
/// # Errors
/// A [`ConfigError`] whose field is the JSON path of the problem (unknown
/// field, wrong length, wrong type) or of the invalid value.
pub fn parse_request(json: &str) -> Result<SolveRequest, ConfigError> {
    let de = &mut serde_json::Deserializer::from_str(json);
    let req: SolveRequest = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." || path == "?" { String::new() } else { path };
        let mut message = e.into_inner().to_string();
        if message.contains("untagged enum FormulationName") {
            message = "unknown formulation; quadrotors take socp, sdp or qp, fixed-wings scp-trust-region, \
                       scp-line-search or nonlinear"
                .into();
        }
        ConfigError::new(if path.is_empty() { "request".to_string() } else { path }, message)
    })?;
    req.problem()?;
    req.settings().validate()?;
    Ok(req)
}

impl SolveRequest {
    /// The tracking problem it describes.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the invalid field.
    pub fn problem(&self) -> Result<LocalProblem, ConfigError> {
        let st = &self.state;
        let (model, state) = match self.model {
            ModelName::Quadrotor => {
                let [e, n, h] = st.position[..] else {
                    return Err(ConfigError::new(
                        "state.position",
                        format!("a quadrotor needs [E, N, h], got {} numbers", st.position.len()),
                    ));
                };
                if st.heading.is_some() {
                    return Err(ConfigError::new("state.heading", "a quadrotor has no heading (it has a velocity)"));
                }
                (
                    AgentModel::Quadrotor(self.quadrotor),
                    AgentState::Quadrotor(QuadrotorState {
                        position: Vec3::new(e, n, h),
                        velocity: Vec3::from(st.velocity.unwrap_or_default()),
                    }),
                )
            }
            ModelName::FixedWing => {
                let [e, n] = st.position[..] else {
                    return Err(ConfigError::new(
                        "state.position",
                        format!(
                            "a fixed-wing needs [E, N] (it flies at fixed_wing.altitude), got {} numbers",
                            st.position.len()
                        ),
                    ));
                };
                let Some(heading) = st.heading else {
                    return Err(ConfigError::new("state.heading", "a fixed-wing needs its heading (rad)"));
                };
                if st.velocity.is_some() {
                    return Err(ConfigError::new("state.velocity", "a fixed-wing flies at fixed_wing.speed"));
                }
                (
                    AgentModel::FixedWing(self.fixed_wing),
                    AgentState::FixedWing {
                        state: FixedWingState { position: Vec2::new(e, n), heading },
                        altitude: self.fixed_wing.altitude,
                    },
                )
            }
        };
        match (self.model, self.formulation) {
            (ModelName::Quadrotor, Some(FormulationName::FixedWing(m))) => {
                return Err(ConfigError::new(
                    "formulation",
                    format!("`{}` is for fixed-wings; a quadrotor takes socp, sdp or qp", m.as_str()),
                ));
            }
            (ModelName::FixedWing, Some(FormulationName::Quadrotor(f))) => {
                return Err(ConfigError::new(
                    "formulation",
                    format!(
                        "`{f}` is for quadrotors; a fixed-wing takes scp-trust-region, scp-line-search or nonlinear"
                    ),
                ));
            }
            _ => {}
        }
        let params = TrackingParams {
            horizon: self.horizon,
            dt: self.dt,
            rho: self.rho,
            phi: self.phi,
            worst_case: self.worst_case,
        };
        let targets = self.targets.iter().map(|t| Vec2::new(t[0], t[1])).collect();
        let problem = LocalProblem::new(params, model, state, targets, self.w_max, self.range);
        problem.validate()?;
        Ok(problem)
    }

    /// The tracker settings it names.
    pub fn settings(&self) -> TrackerSettings {
        let mut scp = self.scp;
        let mut formulation = FormulationKind::default();
        match self.formulation {
            Some(FormulationName::Quadrotor(f)) => formulation = f,
            Some(FormulationName::FixedWing(m)) => scp.method = m,
            None => {}
        }
        TrackerSettings {
            formulation,
            backend: self.backend,
            prune: self.prune,
            solver: SolverSettings::default(),
            scp,
            ..TrackerSettings::default()
        }
    }

    /// Solves it.
    ///
    /// # Errors
    /// [`TrackError`] for an invalid request.
    pub fn solve(&self) -> Result<(Plan, SolveResponse), TrackError> {
        let problem = self.problem()?;
        let mut tracker = make_tracker_for(&problem.model, &self.settings())?;
        let plan = tracker.solve(&problem)?;
        let response = SolveResponse {
            status: plan.status.as_str().to_string(),
            objective: plan.objective,
            inputs: (0..self.horizon).map(|t| plan.input(t).to_vec()).collect(),
            positions: plan.positions.iter().map(|p| [p.x, p.y, p.z]).collect(),
            coverage_ok: plan.coverage_ok,
            solve_time_s: plan.solve_time_s,
            iterations: plan.iterations,
        };
        Ok((plan, response))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = r#"{"model": "quadrotor", "horizon": 3, "dt": 1.0, "rho": 0.01, "phi": 0.01,
 "quadrotor": {"h_min": 10.0, "v_max": 2.0, "f_max": 2.0},
 "w_max": 3.0, "range": 50.0,
 "state": {"position": [50.0, 50.0, 15.0], "velocity": [0.5, -0.3, 0.0]},
 "targets": [[40.1, 52.3], [61.0, 47.5]],
 "formulation": "socp", "backend": "clarabel"}"#;

    #[test]
    fn fixed_wing_requests_solve_with_every_method() {
        for method in ["scp-trust-region", "scp-line-search", "nonlinear"] {
            let json = format!(
                r#"{{"model": "fixed_wing", "fixed_wing": {{"speed": 2.0, "u_max": 0.8, "altitude": 10.0}},
                  "state": {{"position": [50.0, 50.0], "heading": 0.3}}, "w_max": 3.0, "range": 50.0,
                  "targets": [[40.0, 52.0], [61.0, 47.0], [55.0, 60.0]], "formulation": "{method}"}}"#
            );
            let req = parse_request(&json).unwrap();
            let (plan, resp) = req.solve().unwrap();
            assert_eq!(resp.status, "solved", "{method}");
            assert!(resp.coverage_ok && plan.inputs.iter().all(|u| u.abs() <= 0.8), "{method}");
            assert!(resp.positions.iter().all(|p| p[2] == 10.0));
        }
        for (json, field) in [
            (
                r#"{"model": "fixed_wing", "state": {"position": [1.0, 2.0, 3.0], "heading": 0.0}, "targets": []}"#,
                "state.position",
            ),
            (r#"{"model": "fixed_wing", "state": {"position": [1.0, 2.0]}, "targets": []}"#, "state.heading"),
            (r#"{"state": {"position": [1.0, 2.0, 20.0]}, "targets": [], "formulation": "nonlinear"}"#, "formulation"),
            (r#"{"state": {"position": [1.0, 2.0, 20.0]}, "targets": [], "formulation": "bogus"}"#, "formulation"),
        ] {
            let e = parse_request(json).unwrap_err();
            assert_eq!(e.field, field, "{json}: {e}");
        }
    }

    #[test]
    fn example_request_solves() {
        let req = parse_request(EXAMPLE).unwrap();
        let (plan, resp) = req.solve().unwrap();
        assert_eq!(resp.status, "solved");
        assert_eq!(resp.inputs.len(), 3);
        assert!(resp.coverage_ok);
        assert!(plan.objective.is_finite());
        let two = parse_request(&EXAMPLE.replace("\"w_max\"", "\"worst_case\": \"two-steps\", \"w_max\"")).unwrap();
        assert_eq!(two.worst_case, WorstCase::TwoSteps);
        assert_eq!(two.problem().unwrap().params.worst_case, WorstCase::TwoSteps);
    }

    #[test]
    fn errors_name_the_field() {
        let cases = [
            (EXAMPLE.replace("\"w_max\"", "\"w_maxx\""), "w_maxx"),
            (EXAMPLE.replace("[50.0, 50.0, 15.0]", "[50.0, 50.0]"), "state.position"),
            (EXAMPLE.replace("\"horizon\": 3", "\"horizon\": 1"), "horizon"),
            (EXAMPLE.replace("\"range\": 50.0", "\"range\": -5"), "range"),
            (EXAMPLE.replace("\"h_min\": 10.0", "\"h_min\": 10.0, \"hmin\": 1"), "quadrotor.hmin"),
            (EXAMPLE.replace("\"socp\"", "\"lp\""), "formulation"),
            (EXAMPLE.replace("\"w_max\": 3.0", "\"worst_case\": \"never\", \"w_max\": 3.0"), "worst_case"),
            (EXAMPLE.replace("[61.0, 47.5]", "[61.0, 47.5, 1.0]"), "targets[1]"),
        ];
        for (json, field) in cases {
            let err = parse_request(&json).unwrap_err();
            assert_eq!(err.field, field, "{err}");
        }
        let err = parse_request(&EXAMPLE.replace("\"w_max\"", "\"w_maxx\"")).unwrap_err();
        assert!(err.message.contains("w_maxx"), "{err}");
    }
}
