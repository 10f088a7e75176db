//! Parameters as serde structs. Every default is Table 9.1 of the thesis
//! (N = 3, rho = phi = 0.01, h_min = 10, v_max = 2, f_max = 2, R = 40,
//! dt = 1, W_max = 1 for the "slow" targets).
//!
//! Each struct has `serde(default)`, so a scenario names only what it changes,
//! and a `validate()` that names the bad field.

use crate::error::{ConfigError, finite, non_negative, positive};
use serde::{Deserialize, Serialize};

/// Receding-horizon settings shared by every tracking problem (2.8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingParams {
    /// Prediction horizon `N` (at least 2: the coverage constraint acts on
    /// `x_{k+2}`).
    pub horizon: usize,
    /// Time step `dt` (s).
    pub dt: f64,
    /// Input weight `rho` of (2.8).
    pub rho: f64,
    /// Terminal weight `phi` of (2.8).
    pub phi: f64,
    /// How far ahead the coverage constraint's worst case (7.8) looks.
    pub worst_case: WorstCase,
}

impl Default for TrackingParams {
    fn default() -> Self {
        Self { horizon: 3, dt: 1.0, rho: 0.01, phi: 0.01, worst_case: WorstCase::OneStep }
    }
}

/// How far each target is moved away from the agent in the worst case the
/// coverage constraint holds `x_{k+2}` to.
///
/// `x_{k+1}` is fixed by the state at `k` (the input `u_k` first moves
/// `x_{k+2}`), so the constraint at `k` is the first that can act, and it
/// acts on `x_{k+2}`, two steps after the measurement `t_k`. Problem 6
/// pairs it with (7.8)'s one-step worst case `t*_{k+1}`, which leaves a
/// target that runs away at full speed for both steps up to `W_max dt`
/// beyond the range at `k + 2`: rare, and the next problems can no longer
/// see it (docs/DECISIONS.md, "The worst case's look-ahead").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WorstCase {
    /// (7.8) as the thesis prints it: `t_k` moved `W_max dt` away.
    #[default]
    OneStep,
    /// `t_k` moved `2 W_max dt` away: every point the target can reach by
    /// `k + 2`, so the target stays in range at `k + 2` whatever it does.
    TwoSteps,
}

impl WorstCase {
    /// Steps of target motion the worst case assumes (1 or 2).
    pub fn steps(self) -> f64 {
        match self {
            WorstCase::OneStep => 1.0,
            WorstCase::TwoSteps => 2.0,
        }
    }

    /// The name a scenario or a request spells it with (serde's).
    pub fn as_str(self) -> &'static str {
        match self {
            WorstCase::OneStep => "one-step",
            WorstCase::TwoSteps => "two-steps",
        }
    }
}

impl TrackingParams {
    /// Largest horizon accepted; longer horizons are a typo, not a study.
    pub const MAX_HORIZON: usize = 200;
    /// Largest time step accepted (s): the condensed programs hold powers
    /// of `dt` up to the fourth, which overflow for astronomical steps.
    pub const MAX_DT: f64 = 1e4;
    /// Largest weight `rho` or `phi` accepted (the thesis uses 0.01): the
    /// weights set the spread of a program's data, and beyond it the
    /// interior-point solves start to break down (measured on a Table 9.1
    /// problem: the SDP formulation fails from `phi = 1e9` and
    /// `rho = 1e12`; at 1e6 every formulation and back-end solves).
    pub const MAX_WEIGHT: f64 = 1e6;

    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.horizon < 2 {
            return Err(ConfigError::new(
                "horizon",
                format!("must be at least 2 (the coverage constraint acts on x_(k+2)), got {}", self.horizon),
            ));
        }
        if self.horizon > Self::MAX_HORIZON {
            return Err(ConfigError::new(
                "horizon",
                format!("must be at most {}, got {}", Self::MAX_HORIZON, self.horizon),
            ));
        }
        positive("dt", self.dt)?;
        if self.dt > Self::MAX_DT {
            return Err(ConfigError::new("dt", format!("must be at most {} s, got {}", Self::MAX_DT, self.dt)));
        }
        for (field, w) in [("rho", self.rho), ("phi", self.phi)] {
            non_negative(field, w)?;
            if w > Self::MAX_WEIGHT {
                return Err(ConfigError::new(field, format!("must be at most {:e}, got {w}", Self::MAX_WEIGHT)));
            }
        }
        Ok(())
    }
}

/// Quadrotor limits (2.10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadrotorParams {
    /// Minimum flying altitude `h_min` (m).
    pub h_min: f64,
    /// Bound on each velocity component `v_max` (m/s).
    pub v_max: f64,
    /// Bound on each force (acceleration) component `f_max` (m/s^2).
    pub f_max: f64,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        Self { h_min: 10.0, v_max: 2.0, f_max: 2.0 }
    }
}

impl QuadrotorParams {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("h_min", self.h_min)?;
        positive("v_max", self.v_max)?;
        positive("f_max", self.f_max)?;
        Ok(())
    }
}

/// How targets move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TargetMotion {
    /// Static targets (2.13).
    Static,
    /// Bounded random walk (2.14), reflected at the borders of `Q`.
    #[default]
    RandomWalk,
    /// Beyond the thesis: a bounded random walk whose velocity persists,
    /// a first-order Gauss-Markov process per axis,
    /// `w_k = a w_{k-1} + sqrt(1 - a^2) sigma e_k` with `a` the
    /// `persistence`, clipped to `W_max` and mirrored with the position at
    /// the borders of `Q` (a target keeps a heading for about
    /// `1 / (1 - a)` steps). `a = 0` is (2.14).
    Persistent,
    /// Beyond the thesis: positions replayed from a recording (the
    /// simulator's `[targets] file`), interpolated linearly between samples;
    /// a target exists only while the recording has it. `W_max` is what the
    /// agents assume in (7.8); real motion may break it.
    Recorded,
}

/// Target motion parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TargetParams {
    /// Static or random walk.
    pub motion: TargetMotion,
    /// Maximum target speed `W_max` (m/s); also what the agents assume in
    /// the worst case (7.8). Static targets use 0 in (7.8).
    pub w_max: f64,
    /// Per-axis standard deviation of the random-walk velocity before
    /// clipping to `W_max` (m/s). `None` means `W_max / 2` (DESIGN.md).
    pub velocity_std: Option<f64>,
    /// Correlation `a` in `[0, 1]` of a `persistent` target's velocity from
    /// one step to the next (unused by the other motions).
    pub persistence: f64,
}

impl Default for TargetParams {
    fn default() -> Self {
        Self { motion: TargetMotion::RandomWalk, w_max: 1.0, velocity_std: None, persistence: 0.9 }
    }
}

impl TargetParams {
    /// The speed bound the agents plan against in (7.8).
    pub fn worst_case_speed(&self) -> f64 {
        match self.motion {
            TargetMotion::Static => 0.0,
            TargetMotion::RandomWalk | TargetMotion::Persistent | TargetMotion::Recorded => self.w_max,
        }
    }

    /// The share `sqrt(1 - a^2)` of a fresh draw in a persistent target's
    /// next velocity (`a` the persistence), which keeps the velocity's
    /// spread at [`TargetParams::std`].
    pub fn fresh_share(&self) -> f64 {
        (1.0 - self.persistence * self.persistence).max(0.0).sqrt()
    }

    /// The per-axis standard deviation actually used.
    pub fn std(&self) -> f64 {
        self.velocity_std.unwrap_or(0.5 * self.w_max)
    }

    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("w_max", self.w_max)?;
        if let Some(s) = self.velocity_std {
            non_negative("velocity_std", s)?;
        }
        non_negative("persistence", self.persistence)?;
        if self.persistence > 1.0 {
            return Err(ConfigError::new("persistence", format!("must be at most 1, got {}", self.persistence)));
        }
        Ok(())
    }
}

/// Sensing model (2.15).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensingParams {
    /// Sensing range `R` (m), the 3-D distance within which a target is seen.
    pub range: f64,
    /// Noise level `xi`: standard deviation of each component of `zeta` in
    /// (2.15). 0 means perfect measurements.
    pub noise: f64,
    /// `zeta` is a *bounded* Gaussian: each component is clipped to
    /// `noise_bound * xi` (default 3 standard deviations).
    pub noise_bound: f64,
    /// Move each measurement onto what the agent knows of the target: it
    /// lies within the sensing range (else it would not be seen) and in
    /// `Q` ([`crate::sensing::clip_to_footprint`]). Default on; off gives
    /// (2.15)'s raw measurements.
    pub clip: bool,
}

impl Default for SensingParams {
    fn default() -> Self {
        Self { range: 40.0, noise: 0.0, noise_bound: 3.0, clip: true }
    }
}

impl SensingParams {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("range", self.range)?;
        non_negative("noise", self.noise)?;
        positive("noise_bound", self.noise_bound)?;
        Ok(())
    }
}

/// Validates an optional finite value.
///
/// # Errors
/// A [`ConfigError`] naming `field` when the value is present and not finite.
pub fn finite_opt(field: &str, v: Option<f64>) -> Result<(), ConfigError> {
    if let Some(v) = v {
        finite(field, v)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_worst_case_is_named_as_serde_spells_it() {
        for w in [WorstCase::OneStep, WorstCase::TwoSteps] {
            assert_eq!(serde_json::to_value(w).unwrap(), serde_json::Value::from(w.as_str()));
        }
    }

    #[test]
    fn defaults_are_table_9_1() {
        let t = TrackingParams::default();
        assert_eq!((t.horizon, t.dt, t.rho, t.phi), (3, 1.0, 0.01, 0.01));
        let q = QuadrotorParams::default();
        assert_eq!((q.h_min, q.v_max, q.f_max), (10.0, 2.0, 2.0));
        assert_eq!(SensingParams::default().range, 40.0);
        t.validate().unwrap();
        q.validate().unwrap();
    }

    #[test]
    fn short_horizon_is_refused() {
        let t = TrackingParams { horizon: 1, ..Default::default() };
        assert_eq!(t.validate().unwrap_err().field, "horizon");
        let s = SensingParams { range: 0.0, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "range");
    }
}
