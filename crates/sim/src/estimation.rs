//! Per-agent target estimation in the closed loop (beyond the thesis,
//! which plans on raw measurements): each agent keeps a Kalman track
//! ([`swarmtrack_core::estimation::Track`]) per target whose estimate lies
//! in its region, hands a track to the neighbour whose region the estimate
//! entered, and plans (and computes its centroid) on the estimates.
//!
//! ```toml
//! [estimation]
//! mode = "filtered"   # raw (the thesis) | filtered
//! metrics = true      # RMSE and OSPA of the positions the agents use, every step
//! ospa_cutoff = 10.0  # c (m)
//! ospa_order = 2.0    # p
//! max_coast = 3       # steps a track lives without a measurement
//! ```
//!
//! Association is by identity (each measurement carries its target's
//! index, [`swarmtrack_core::Observation::target`]). Per step, after
//! sensing: each agent predicts its tracks one step, takes in its
//! measurement of each tracked target (variance `(xi d)^2` at distance `d`,
//! at least a millimetre squared), starts a track for a measured target in
//! its region that it has none of, and drops a track not measured for
//! `max_coast` steps (counted as lost). After the assignment step, a track
//! whose estimate left the agent's region goes, state and covariance, to the
//! owner of the estimate's position in a message over a network with the
//! scenario's `[network]` faults (its own random stream); a lost message
//! means the receiver goes on with (or starts) a track from its own
//! measurements. A receiver that already has a track of the target keeps
//! the one with the smaller position variance.

use crate::simulation::AgentRuntime;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use swarmtrack_assign::{Partition, RegionIndex};
use swarmtrack_core::error::{ConfigError, non_negative, positive};
use swarmtrack_core::estimation::{CvModel, Track, ospa};
use swarmtrack_core::{Envelope, Network, NetworkSettings, SimulatedNetwork, Vec2};

/// What the agents plan on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EstimationMode {
    /// The measurements of (2.15), as the thesis.
    #[default]
    Raw,
    /// Kalman estimates, handed over at region borders.
    Filtered,
    /// Filtered, and every horizon step aims at the tracks' predicted
    /// positions; the worst case (7.8) adds `margin_sigmas` standard
    /// deviations of each estimate.
    Predicted,
}

/// The `[estimation]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimationSettings {
    /// Raw or filtered.
    pub mode: EstimationMode,
    /// Compute the RMSE and OSPA of the positions the agents use.
    pub metrics: bool,
    /// OSPA cut-off `c` (m).
    pub ospa_cutoff: f64,
    /// OSPA order `p`.
    pub ospa_order: f64,
    /// Steps a track lives without a measurement.
    pub max_coast: usize,
    /// Margin of the worst case in `predicted` mode, in standard deviations
    /// of the position estimate.
    pub margin_sigmas: f64,
}

impl Default for EstimationSettings {
    fn default() -> Self {
        Self {
            mode: EstimationMode::Raw,
            metrics: false,
            ospa_cutoff: 10.0,
            ospa_order: 2.0,
            max_coast: 3,
            margin_sigmas: 1.0,
        }
    }
}

impl EstimationSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("ospa_cutoff", self.ospa_cutoff)?;
        positive("ospa_order", self.ospa_order)?;
        non_negative("margin_sigmas", self.margin_sigmas)?;
        if self.ospa_order > 100.0 {
            return Err(ConfigError::new("ospa_order", format!("must be at most 100, got {}", self.ospa_order)));
        }
        Ok(())
    }
}

/// One step's estimation counts and metrics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimationStep {
    /// Tracks handed over (messages sent).
    pub handovers: usize,
    /// Hand-over bytes sent.
    pub handover_bytes: usize,
    /// Hand-over messages lost.
    pub handovers_lost: usize,
    /// Tracks started from a measurement.
    pub started: usize,
    /// Tracks dropped for want of measurements.
    pub lost: usize,
}

/// The agents' tracks and the hand-over network.
pub struct Estimator {
    settings: EstimationSettings,
    model: CvModel,
    xi: f64,
    /// Per agent, its tracks by target.
    pub tracks: Vec<BTreeMap<usize, Track>>,
    net: SimulatedNetwork,
    rounds: usize,
    inbox: Vec<Envelope>,
    step: EstimationStep,
}

impl Estimator {
    /// Tracks for `n` agents; hand-overs over a network with `network`'s
    /// faults drawing from `rng`.
    pub fn new(
        settings: EstimationSettings,
        n: usize,
        w_max: f64,
        dt: f64,
        xi: f64,
        network: &NetworkSettings,
        rng: rand_chacha::ChaCha8Rng,
    ) -> Self {
        Self {
            settings,
            model: CvModel::for_random_walk(w_max, dt),
            xi,
            tracks: vec![BTreeMap::new(); n],
            net: SimulatedNetwork::new(network, rng),
            rounds: network.rounds_per_step.max(1),
            inbox: Vec::new(),
            step: EstimationStep::default(),
        }
    }

    fn variance(xi: f64, agent: &swarmtrack_core::Vec3, z: &Vec2) -> f64 {
        let d = swarmtrack_core::sensing::distance_to_ground_point(agent, z);
        (xi * d).powi(2).max(1e-6)
    }

    /// After sensing at step `k`: predict, take in, start and drop tracks,
    /// and put the estimates in place of the measurements of the tracked
    /// targets (`observed` too, the assignment layer's copy).
    pub fn update(
        &mut self,
        k: usize,
        agents: &mut [AgentRuntime],
        observed: &mut [Vec<Vec2>],
        active: &[bool],
        partition: &Partition,
    ) {
        self.step = EstimationStep::default();
        let eps = partition.eps();
        // a new track's velocity: at rest, with the spread of one step's change
        let v_var = (self.model.sigma_a * self.model.dt).powi(2).max(1e-6);
        for i in 0..agents.len() {
            if !active[i] {
                self.tracks[i].clear();
                continue;
            }
            for t in self.tracks[i].values_mut() {
                t.predict(&self.model);
            }
            let region = &partition.regions[i];
            let at = agents[i].state.position();
            for o in &agents[i].observations {
                let r = Self::variance(self.xi, &at, &o.position);
                match self.tracks[i].get_mut(&o.target) {
                    Some(t) => t.update(o.position, r, k),
                    None if region.contains(&o.position, eps) => {
                        self.tracks[i].insert(o.target, Track::start(o.target, o.position, r, v_var, k));
                        self.step.started += 1;
                    }
                    None => {}
                }
            }
            let before = self.tracks[i].len();
            let coast = self.settings.max_coast;
            self.tracks[i].retain(|_, t| k - t.last_update.min(k) <= coast);
            self.step.lost += before - self.tracks[i].len();
            self.refresh(i, agents, observed);
        }
    }

    /// Puts agent `i`'s estimates in place of its measurements.
    fn refresh(&self, i: usize, agents: &mut [AgentRuntime], observed: &mut [Vec<Vec2>]) {
        let tracks = &self.tracks[i];
        let a = &mut agents[i];
        a.estimates.clear();
        for o in a.observations.iter_mut() {
            match tracks.get(&o.target) {
                Some(t) => {
                    o.position = t.position();
                    a.estimates.push(Some((t.velocity(), t.position_sigma())));
                }
                None => a.estimates.push(None),
            }
        }
        observed[i].clear();
        observed[i].extend(agents[i].observations.iter().map(|o| o.position));
    }

    /// After the assignment step: every track whose estimate left its
    /// agent's region goes to the owner of the estimate's position.
    pub fn hand_over(
        &mut self,
        agents: &mut [AgentRuntime],
        observed: &mut [Vec<Vec2>],
        active: &[bool],
        partition: &Partition,
        index: &RegionIndex,
    ) {
        let eps = partition.eps();
        let before = self.net.stats();
        for i in 0..agents.len() {
            if !active[i] {
                continue;
            }
            let leaving: Vec<usize> = self.tracks[i]
                .iter()
                .filter(|(_, t)| !partition.regions[i].contains(&t.position(), eps))
                .map(|(q, _)| *q)
                .collect();
            for q in leaving {
                let Some(j) = index.owner_of(partition, &self.tracks[i][&q].position()) else { continue };
                if j == i || !active[j] {
                    continue;
                }
                if let Some(t) = self.tracks[i].remove(&q) {
                    let payload = serde_json::to_vec(&t).unwrap_or_default();
                    self.net.send(i, j, payload);
                    self.step.handovers += 1;
                }
            }
        }
        for _ in 0..self.rounds {
            self.net.end_round();
            for j in 0..agents.len() {
                self.inbox.clear();
                self.net.receive(j, &mut self.inbox);
                if !active[j] {
                    continue;
                }
                for env in &self.inbox {
                    let Ok(t) = serde_json::from_slice::<Track>(&env.payload) else { continue };
                    let keep_mine = self.tracks[j].get(&t.target).is_some_and(|mine| {
                        mine.covariance[0] + mine.covariance[5] <= t.covariance[0] + t.covariance[5]
                    });
                    if !keep_mine {
                        self.tracks[j].insert(t.target, t);
                    }
                }
            }
        }
        let after = self.net.stats();
        self.step.handover_bytes = (after.bytes_sent - before.bytes_sent) as usize;
        self.step.handovers_lost = (after.dropped - before.dropped) as usize;
        for j in 0..agents.len() {
            if active[j] {
                self.refresh(j, agents, observed);
            }
        }
    }

    /// This step's counts.
    pub fn step(&self) -> EstimationStep {
        self.step
    }
}

/// RMSE and OSPA of the positions the agents plan on: for every agent in
/// the team, its (measured or estimated) positions of the targets in its
/// region, against the true positions (`truth[q]`), and that set against
/// the true set.
pub fn metrics(
    agents: &[AgentRuntime],
    active: &[bool],
    partition: &Partition,
    truth: &[Vec2],
    settings: &EstimationSettings,
) -> (Option<f64>, f64) {
    let eps = partition.eps();
    let mut used = Vec::new();
    let mut sq = 0.0;
    for (i, a) in agents.iter().enumerate().filter(|(i, _)| active[*i]) {
        for o in &a.observations {
            if partition.regions[i].contains(&o.position, eps) {
                sq += (o.position - truth[o.target]).norm_squared();
                used.push(o.position);
            }
        }
    }
    let rmse = (!used.is_empty()).then(|| (sq / used.len() as f64).sqrt());
    (rmse, ospa(&used, truth, settings.ospa_cutoff, settings.ospa_order))
}
