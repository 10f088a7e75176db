//! What a run records: one [`StepRecord`] per step (a line of `trace.jsonl`)
//! and a [`Summary`] (`summary.json`).

use serde::{Deserialize, Serialize};
use swarmtrack_core::Area;

/// Metrics and state of one closed-loop step `k`.
///
/// State is as it was at time `k` (before the step's inputs were applied);
/// the partition and centroids are those the tracking problems of step `k`
/// used (after the step's assignment update).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct StepRecord {
    /// Time step.
    pub k: usize,
    /// J-bar (2.8) of all agents' planned trajectories, min over agents,
    /// against the true target positions at `k` (DESIGN.md).
    pub cost: f64,
    /// J (2.7) at `x_k` with the applied inputs `u_k`.
    pub cost_single_step: f64,
    /// H (6.9) of the partition with the true targets, each region centred
    /// at the mean of its targets.
    pub energy: f64,
    /// Fraction of targets within range of at least one agent at `k`.
    pub covered_fraction: f64,
    /// Targets within range of no agent at `k` (violations of (2.17)).
    pub coverage_violations: usize,
    /// Tracking problems solved in softened form this step.
    pub softened: usize,
    /// Tracking problems with no plan this step (agent braked).
    pub failed: usize,
    /// Assignment messages sent this step.
    pub messages: usize,
    /// Bytes of those messages.
    pub bytes: usize,
    /// Pairwise exchanges (6.14) this step.
    pub exchanges: usize,
    /// Longest tracking-problem time among the agents (s).
    pub tp_solve_time_s: f64,
    /// Sum of the agents' tracking-problem times (s).
    pub tp_solve_time_total_s: f64,
    /// Wall time of the whole step (s).
    pub step_time_s: f64,
    /// Agent positions `[E, N, h]` at `k`.
    pub agents: Vec<[f64; 3]>,
    /// True target positions `[E, N]` at `k`.
    pub targets: Vec<[f64; 2]>,
    /// Each agent's centroid (6.13) used by the assignment layer.
    pub centroids: Vec<[f64; 2]>,
    /// Targets in no region (a gap in the partition; should be 0).
    pub targets_unassigned: usize,
    /// Targets in more than one region (an unfinished gossip exchange).
    pub targets_in_overlap: usize,
    /// For each target, the agent whose region holds it (`null` if none;
    /// the lowest index when regions overlap).
    pub assignment: Vec<Option<usize>>,
    /// Each agent's region as convex rings `[[E, N], ...]`.
    pub regions: Vec<Vec<Vec<[f64; 2]>>>,
    /// Whether each agent is in the team at `k` (a departed agent keeps its
    /// slot, its last position and an empty region). Empty in traces from
    /// before events existed: everyone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub active: Vec<bool>,
    /// Events applied at the start of step `k` (departures, arrivals,
    /// swaps), in words.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<String>,
    /// Endurance model (`[endurance]`): steps of charge each agent has left
    /// after step `k` (0 for one away refuelling, or overdue). Empty
    /// without the model.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub charge: Vec<usize>,
    /// Collision-avoidance manoeuvres in progress at `k`, as
    /// `[climber, holder]` (Algorithm 6).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub avoiding: Vec<[usize; 2]>,
    /// Smallest 3-D distance between two agents in the team at `k` (m);
    /// `null` with fewer than two.
    #[serde(default)]
    pub min_separation: Option<f64>,
    /// RMSE of the target positions the agents planned on (their own
    /// region's, measured or estimated) against the truth (m), when
    /// `estimation.metrics`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate_rmse: Option<f64>,
    /// OSPA distance of those positions to the true target set (m), when
    /// `estimation.metrics`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ospa: Option<f64>,
    /// Tracks handed over this step (`estimation.mode = "filtered"`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub handovers: usize,
    /// Bytes of those hand-over messages.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub handover_bytes: usize,
    /// Hand-over messages lost.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub handovers_lost: usize,
    /// Tracks started from a measurement.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub tracks_started: usize,
    /// Tracks dropped for want of measurements.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub tracks_lost: usize,
    /// Measurements taken into a track (`estimation.association =
    /// "nearest"`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub associations: usize,
    /// Of those, identity switches: measurements of another target than the
    /// track's previous one.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub association_errors: usize,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

impl StepRecord {
    /// Whether agent `i` is in the team at this step.
    pub fn is_active(&self, i: usize) -> bool {
        self.active.get(i).copied().unwrap_or(true)
    }
}

/// The summary of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Steps run.
    pub steps: usize,
    /// Number of agents.
    pub agents: usize,
    /// Number of targets.
    pub targets: usize,
    /// The rectangle `Q` (m); older summaries without it read as the
    /// default area.
    #[serde(default)]
    pub area: Area,
    /// Assignment algorithm.
    pub algorithm: String,
    /// Tracking formulation.
    pub formulation: String,
    /// Solver back-end.
    pub backend: String,
    /// Mean of `cost` over the steps.
    pub mean_cost: f64,
    /// Mean of `cost` over the second half of the run (the "stationary"
    /// part).
    pub stationary_cost: f64,
    /// `cost` at the last step.
    pub final_cost: f64,
    /// `energy` at the first step.
    pub initial_energy: f64,
    /// `energy` at the last step.
    pub final_energy: f64,
    /// Sum of `coverage_violations`.
    pub coverage_violations_total: usize,
    /// Sum of `softened`.
    pub softened_total: usize,
    /// Sum of `failed`.
    pub failed_total: usize,
    /// Sum of `messages`.
    pub messages_total: usize,
    /// Sum of `bytes`.
    pub bytes_total: usize,
    /// Sum of `exchanges`.
    pub exchanges_total: usize,
    /// Median of `tp_solve_time_s` (s).
    pub tp_solve_time_median_s: f64,
    /// Median of `step_time_s` (s).
    pub step_time_median_s: f64,
    /// Wall time of the whole run (s).
    pub wall_time_s: f64,
}

/// Median of a slice (NaN for an empty one).
pub fn median(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// Mean of a slice (NaN for an empty one).
pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() { f64::NAN } else { values.iter().sum::<f64>() / values.len() as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_mean() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(mean(&[1.0, 2.0, 6.0]), 3.0);
    }
}
