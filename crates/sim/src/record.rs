//! What a run records: one [`StepRecord`] per step (a line of `trace.jsonl`)
//! and a [`Summary`] (`summary.json`).

use serde::{Deserialize, Serialize};
use swarmtrack_core::Area;

/// A tracking problem that ended without a plan: the agent braked (a
/// fixed-wing flew straight on) for the reason its tracker gave.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrackingFailure {
    /// The agent whose problem failed.
    pub agent: usize,
    /// The tracker's error, in words.
    pub reason: String,
}

/// Wall time of each phase of a step (s), in the order they run. In a
/// multi-process fleet's world only the second half's phases (metrics,
/// recording, actuation) are the world's own; the rest happen in the agent
/// processes and stay 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct PhaseTimes {
    /// Scripted events, endurance, and the assignment layer told of them.
    pub events: f64,
    /// Sensing (2.15): every agent's measurements.
    pub sensing: f64,
    /// Track filters' updates and the hand-over of tracks between regions.
    pub estimation: f64,
    /// The assignment layer with its exchanges, the centroids and the
    /// regions' index.
    pub assignment: f64,
    /// Collision avoidance's vertical commands (Algorithm 6).
    pub collision: f64,
    /// Every agent's tracking problem (the controller's plans).
    pub tracking: f64,
    /// The step's metrics against the true targets (costs, coverage,
    /// owners, H, estimation metrics).
    pub metrics: f64,
    /// Copying the state into the record (targets, assignment, regions).
    pub recording: f64,
    /// The first inputs applied (with actuator noise), the targets moved.
    pub actuation: f64,
}

impl PhaseTimes {
    /// `(name, seconds)` of every phase, in order.
    pub fn named(&self) -> [(&'static str, f64); 9] {
        [
            ("events", self.events),
            ("sensing", self.sensing),
            ("estimation", self.estimation),
            ("assignment", self.assignment),
            ("collision", self.collision),
            ("tracking", self.tracking),
            ("metrics", self.metrics),
            ("recording", self.recording),
            ("actuation", self.actuation),
        ]
    }

    /// The phases' medians over `steps`.
    pub fn medians(steps: &[PhaseTimes]) -> PhaseTimes {
        let of = |f: fn(&PhaseTimes) -> f64| median(&steps.iter().map(f).collect::<Vec<f64>>());
        PhaseTimes {
            events: of(|p| p.events),
            sensing: of(|p| p.sensing),
            estimation: of(|p| p.estimation),
            assignment: of(|p| p.assignment),
            collision: of(|p| p.collision),
            tracking: of(|p| p.tracking),
            metrics: of(|p| p.metrics),
            recording: of(|p| p.recording),
            actuation: of(|p| p.actuation),
        }
    }
}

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
    /// Tracking problems with no plan this step (agent braked); each is
    /// listed with its reason in `tracking_failures`.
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
    /// Wall time of each phase of the step (s); they add up to about
    /// `step_time_s`.
    #[serde(default)]
    pub phase_times_s: PhaseTimes,
    /// Agent positions `[E, N, h]` at `k`.
    pub agents: Vec<[f64; 3]>,
    /// True positions `[E, N]` at `k` of the targets present (all of
    /// them for synthetic motion).
    pub targets: Vec<[f64; 2]>,
    /// With recorded targets: the recorded id of each entry of `targets`
    /// (and of `assignment`), when the record is full.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub target_ids: Vec<String>,
    /// With recorded targets: how many targets exist at `k`. Every
    /// per-target metric of the step (cost, coverage, assignment,
    /// estimation) is over these.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets_present: Option<usize>,
    /// With recorded targets: `cost / targets_present` (0 with none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_per_target: Option<f64>,
    /// With recorded targets: targets present at `k - 1` and `k` that moved
    /// more than `W_max dt` between them (a breach of the speed bound the
    /// worst case (7.8) assumes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets_over_w_max: Option<usize>,
    /// Each agent's centroid (6.13) used by the assignment layer.
    pub centroids: Vec<[f64; 2]>,
    /// Targets in no region (a gap in the partition; should be 0).
    pub targets_unassigned: usize,
    /// Targets in more than one region (an unfinished gossip exchange).
    pub targets_in_overlap: usize,
    /// For each target of `targets`, the agent whose region holds it
    /// (`null` if none; the lowest index when regions overlap).
    pub assignment: Vec<Option<usize>>,
    /// Each agent's region as convex rings `[[E, N], ...]`.
    pub regions: Vec<Vec<Vec<[f64; 2]>>>,
    /// Whether each agent is in the team at `k` (a departed agent keeps its
    /// slot, its last position and an empty region). Empty in traces from
    /// before events existed: everyone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub active: Vec<bool>,
    /// In a fleet: the payloads each agent has dropped so far (too large,
    /// malformed, not finite, a wrong id, or replayed), as its reply for
    /// `k` reported them. Empty in process.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub messages_rejected: Vec<u64>,
    /// Events applied at the start of step `k` (departures, arrivals,
    /// swaps; in the fleet also losses and missed deadlines), as data.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<crate::trace_event::TraceEvent>,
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
    /// The tracking problems of step `k` that ended without a plan, each
    /// with the tracker's reason (`failed` counts them). Empty when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tracking_failures: Vec<TrackingFailure>,
    /// RMSE of the target positions the agents planned on (their own
    /// region's, measured or estimated) against the truth (m), when
    /// `estimation.metrics`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate_rmse: Option<f64>,
    /// OSPA distance of those positions to the true target set (m), when
    /// `estimation.metrics`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ospa: Option<f64>,
    /// GOSPA (alpha = 2, cut-off `estimation.ospa_cutoff`, order
    /// `estimation.ospa_order`) of those positions to the true target set
    /// (m), when `estimation.metrics`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gospa: Option<f64>,
    /// What each agent planned on, when `estimation.metrics`: for every
    /// (measured or estimated) position in its region, the index in
    /// `targets` of the target it belongs to (`null` for a recorded target
    /// that is no longer there) and the position. With `targets`, every
    /// estimation metric can be recomputed from the trace alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub estimates: Vec<Vec<TrackEstimate>>,
    /// Targets in some region that are in the tracking problem of no agent
    /// whose region holds them (the measurement or estimate fell outside
    /// it, or that agent does not see them), when `estimation.metrics`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets_off_plan: Option<usize>,
    /// Targets in the tracking problem of an agent whose region does not
    /// hold their true position, when `estimation.metrics`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub targets_planned_elsewhere: Option<usize>,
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

/// One position an agent planned on ([`StepRecord::estimates`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackEstimate {
    /// Index in the step's `targets` of the target it is of (`None` for a
    /// recorded target not present).
    pub target: Option<usize>,
    /// Estimated `[E, N]` (m).
    pub position: [f64; 2],
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

impl StepRecord {
    /// Whether agent `i` is in the team at this step.
    pub fn is_active(&self, i: usize) -> bool {
        self.active.get(i).copied().unwrap_or(true)
    }

    /// The agent in the team closest in 3-D to the ground point `t` (the
    /// min of (2.7) and (2.8)); `None` when the team is empty.
    pub fn closest_agent(&self, t: &[f64; 2]) -> Option<usize> {
        let d = |a: &[f64; 3]| (a[0] - t[0]).powi(2) + (a[1] - t[1]).powi(2) + a[2] * a[2];
        (0..self.agents.len())
            .filter(|&i| self.is_active(i))
            .min_by(|&i, &j| d(&self.agents[i]).total_cmp(&d(&self.agents[j])))
    }

    /// For each agent, whether it is some target's closest
    /// ([`StepRecord::closest_agent`]); an agent that is not is idle in
    /// (2.7) and (2.8), which charge it only its input cost.
    pub fn closest_to_a_target(&self) -> Vec<bool> {
        let mut closest = vec![false; self.agents.len()];
        for t in &self.targets {
            if let Some(i) = self.closest_agent(t) {
                closest[i] = true;
            }
        }
        closest
    }
}

/// The distance term of J (2.7) with every target charged to its owner
/// (the agent whose region holds it, [`StepRecord::assignment`]), split by
/// the parallel-axis theorem: for agent `i` at ground position `x_i` and
/// height `h_i`, owning `M_i` targets with ground centroid `c_i`,
///
/// ```text
/// sum_q in i ||x_i - t_q||^2 = M_i h_i^2 + M_i ||x_i - c_i||^2 + sum_q in i ||t_q - c_i||^2
/// ```
///
/// The middle term is how far the tracking layer left each agent from its
/// targets' centroid, the last how tightly the assignment layer grouped the
/// targets. Targets in no region are left out (counted in
/// [`OwnerCost::unowned`]). Charging each target to its owner rather than
/// its closest agent makes the sum at least the distance term of (2.7).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OwnerCost {
    /// `sum_i M_i h_i^2` (m^2).
    pub altitude: f64,
    /// `sum_i M_i ||x_i - c_i||^2` (m^2).
    pub offset: f64,
    /// `sum_i sum_q in i ||t_q - c_i||^2` (m^2).
    pub spread: f64,
    /// Targets charged (owned by an agent in the record).
    pub owned: usize,
    /// Targets in no region.
    pub unowned: usize,
}

impl OwnerCost {
    /// The split of `record`'s owner distances (empty when the record holds
    /// no targets, as a `record = "metrics"` trace).
    pub fn of(record: &StepRecord) -> Self {
        let n = record.agents.len();
        let mut sum = vec![[0.0_f64; 2]; n];
        let mut count = vec![0_usize; n];
        let mut out = OwnerCost::default();
        let owner = |q: usize| record.assignment.get(q).copied().flatten().filter(|&i| i < n);
        for (q, t) in record.targets.iter().enumerate() {
            match owner(q) {
                Some(i) => {
                    sum[i][0] += t[0];
                    sum[i][1] += t[1];
                    count[i] += 1;
                }
                None => out.unowned += 1,
            }
        }
        let centroid: Vec<[f64; 2]> = sum
            .iter()
            .zip(&count)
            .map(|(s, &c)| if c == 0 { [0.0, 0.0] } else { [s[0] / c as f64, s[1] / c as f64] })
            .collect();
        for (q, t) in record.targets.iter().enumerate() {
            if let Some(i) = owner(q) {
                let c = centroid[i];
                out.spread += (t[0] - c[0]).powi(2) + (t[1] - c[1]).powi(2);
            }
        }
        for (i, (x, &m)) in record.agents.iter().zip(&count).enumerate() {
            let c = centroid[i];
            out.altitude += m as f64 * x[2] * x[2];
            out.offset += m as f64 * ((x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2));
            out.owned += m;
        }
        out
    }

    /// `altitude + offset + spread`: `sum_q ||x_owner(q) - t_q||^2`.
    pub fn total(&self) -> f64 {
        self.altitude + self.offset + self.spread
    }

    /// Root mean square ground distance of an agent from its targets'
    /// centroid, per owned target (m); 0 when none is owned.
    pub fn rms_offset(&self) -> f64 {
        if self.owned == 0 { 0.0 } else { (self.offset / self.owned as f64).sqrt() }
    }

    /// The component-wise sum (for averaging over steps and runs).
    pub fn add(&mut self, other: &OwnerCost) {
        self.altitude += other.altitude;
        self.offset += other.offset;
        self.spread += other.spread;
        self.owned += other.owned;
        self.unowned += other.unowned;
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
    /// Number of targets (with recorded motion: the target slots, each
    /// an id seen in the run's window).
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
    /// Median of each phase's time (`phase_times_s`) (s).
    #[serde(default)]
    pub phase_time_medians_s: PhaseTimes,
    /// Wall time of the whole run (s).
    pub wall_time_s: f64,
    /// With recorded targets: how many were present, and the speed bound's
    /// breaches against the coverage violations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded: Option<RecordedSummary>,
}

/// What a run on recorded targets adds to its [`Summary`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecordedSummary {
    /// The speed bound the agents planned against (m/s; `"auto"` resolved).
    pub w_max: f64,
    /// The recording's time at step 0 (s).
    pub start: f64,
    /// Mean of `targets_present` over the steps.
    pub mean_targets_present: f64,
    /// Fewest targets present at a step.
    pub min_targets_present: usize,
    /// Most targets present at a step.
    pub max_targets_present: usize,
    /// Mean of `cost_per_target` over the steps with a target present.
    pub mean_cost_per_target: f64,
    /// Sum of `targets_over_w_max`.
    pub targets_over_w_max_total: usize,
    /// Steps with at least one target over `W_max`.
    pub steps_with_breach: usize,
    /// Coverage violations at steps with a breach of `W_max`.
    pub coverage_violations_with_breach: usize,
    /// Coverage violations at steps without one.
    pub coverage_violations_without_breach: usize,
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

/// The mean of `a[s] - b[s]` over paired runs `s` (the same seeds) and its
/// standard error (sample deviation over the square root of the count; 0
/// for fewer than two pairs).
pub fn paired_difference(a: &[f64], b: &[f64]) -> (f64, f64) {
    let d: Vec<f64> = a.iter().zip(b).map(|(a, b)| a - b).collect();
    let m = mean(&d);
    if d.len() < 2 {
        return (m, 0.0);
    }
    let var = d.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (d.len() - 1) as f64;
    (m, (var / d.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_paired_difference_is_the_mean_difference_and_its_standard_error() {
        let (m, se) = paired_difference(&[3.0, 5.0, 10.0], &[1.0, 1.0, 4.0]);
        // differences 2, 4, 6: mean 4, sample deviation 2, over sqrt(3)
        assert!((m - 4.0).abs() < 1e-12);
        assert!((se - 2.0 / 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(paired_difference(&[2.0], &[1.0]), (1.0, 0.0));
    }

    #[test]
    fn the_owner_split_adds_up_to_the_owner_distances() {
        let record = StepRecord {
            agents: vec![[0.0, 0.0, 10.0], [50.0, 50.0, 12.0], [90.0, 90.0, 11.0]],
            targets: vec![[3.0, 4.0], [-1.0, 2.0], [55.0, 48.0], [52.0, 41.0], [60.0, 60.0], [20.0, 20.0]],
            assignment: vec![Some(0), Some(0), Some(1), Some(1), Some(1), None],
            ..StepRecord::default()
        };
        let split = OwnerCost::of(&record);
        let direct: f64 = record
            .targets
            .iter()
            .zip(&record.assignment)
            .filter_map(|(t, a)| a.map(|i| (t, record.agents[i])))
            .map(|(t, x)| (x[0] - t[0]).powi(2) + (x[1] - t[1]).powi(2) + x[2] * x[2])
            .sum();
        assert!((split.total() - direct).abs() < 1e-9 * direct, "{} vs {direct}", split.total());
        assert_eq!((split.owned, split.unowned), (5, 1));
        // agent 0 owns (3, 4) and (-1, 2): centroid (1, 3), so it is sqrt(10) off, twice
        // agent 1 owns three targets with centroid (55.667, 49.667): 1.667^2 + ... off, thrice
        let c1 = [(55.0 + 52.0 + 60.0) / 3.0, (48.0 + 41.0 + 60.0) / 3.0];
        let offset = 2.0 * 10.0 + 3.0 * ((50.0_f64 - c1[0]).powi(2) + (50.0_f64 - c1[1]).powi(2));
        assert!((split.offset - offset).abs() < 1e-9);
        assert_eq!(split.altitude, 2.0 * 100.0 + 3.0 * 144.0);
        // the agent with no target adds nothing
        assert!((split.rms_offset() - (offset / 5.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn median_and_mean() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        assert_eq!(mean(&[1.0, 2.0, 6.0]), 3.0);
    }
}
