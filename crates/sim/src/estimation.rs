//! Per-agent target estimation in the closed loop (beyond the thesis,
//! which plans on raw measurements): each agent keeps a Kalman track
//! ([`swarmtrack_core::estimation::Track`]) per target it senses, owns the
//! targets whose estimate lies in its region, hands an own target's track
//! to the neighbour whose region the estimate entered, and plans (and
//! computes its centroid) on the estimates.
//!
//! ```toml
//! [estimation]
//! mode = "filtered"   # raw (the thesis) | filtered | predicted
//! metrics = true      # RMSE and OSPA of the positions the agents use, every step
//! ospa_cutoff = 10.0  # c (m)
//! ospa_order = 2.0    # p
//! max_coast = 3       # steps a track lives without a measurement
//! association = "identity"  # identity | nearest | global (gated, without identities)
//! gate = 9.21         # nearest: largest squared Mahalanobis distance
//! ```
//!
//! Association is by identity (each measurement carries its target's
//! index, [`swarmtrack_core::Observation::target`]) or, with
//! `association = "nearest"`, without it: gated nearest neighbour on the
//! predicted tracks ([`Association::Nearest`], nearest pairs first, or
//! [`Association::Global`], the least total distance), the identities then used
//! only to count identity switches; a handed-over track meets the
//! receiver's nearest track inside the gate. Per step, after
//! sensing: each agent predicts its tracks one step, takes in its
//! measurement of each target it sees (variance `(xi d)^2` at distance
//! `d`, at least a millimetre squared), starting a track for a target it has
//! none of, and drops a track not measured for `max_coast` steps (counted
//! as lost when the target was its own). Every measurement of a tracked
//! target is then replaced by its estimate, so nothing an agent plans on
//! is a raw measurement once its track has a history; in particular the
//! measurement of a neighbour's target that the noise throws into the
//! region is the estimate of a track fed from every step, not a one-off.
//! After the assignment step, the track of an own target whose estimate
//! left the region goes, state and covariance, to the owner of the
//! estimate's position in a message over a network with the scenario's
//! `[network]` faults (its own random stream); the sender keeps its copy
//! while it still sees the target. A receiver that already has a track of
//! the target keeps the one with the smaller position variance; a lost
//! message means it goes on with its own track, or starts one from its own
//! measurements.

use crate::simulation::AgentRuntime;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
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

/// How measurements find their tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Association {
    /// By the target's identity, which every measurement carries.
    #[default]
    Identity,
    /// Without identities: each track takes the nearest measurement inside
    /// its gate (squared Mahalanobis distance of the innovation at most
    /// `gate`), nearest pairs first, one measurement per track; a
    /// measurement no track takes starts a track. The identities are used
    /// only to count the association errors.
    Nearest,
    /// As `nearest`, but the pairs are the least-total-distance one-to-one
    /// assignment inside the gates (global nearest neighbour: the Hungarian
    /// method, a track left without a measurement costing `gate`).
    Global,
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
    /// White acceleration of the tracks' persistent velocity (m/s^2): 0 for
    /// the random walk (2.14), whose velocity has no memory.
    pub acceleration_std: f64,
    /// How measurements are associated with tracks.
    pub association: Association,
    /// Gate of `nearest` association: the largest squared Mahalanobis
    /// distance of an accepted pair (9.21: 99 % of a target's own
    /// measurements, chi-squared with 2 degrees of freedom).
    pub gate: f64,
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
            acceleration_std: 0.0,
            association: Association::Identity,
            gate: 9.21,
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
        non_negative("acceleration_std", self.acceleration_std)?;
        positive("gate", self.gate)?;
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
    /// Measurements taken into a track (`nearest` association).
    pub associations: usize,
    /// Of those, identity switches: measurements of another target than
    /// the track's previous one (the identities are known to the
    /// simulator, not to the association).
    pub association_errors: usize,
}

/// The agents' tracks and the hand-over network.
pub struct Estimator {
    settings: EstimationSettings,
    model: CvModel,
    speed: f64,
    xi: f64,
    /// Per agent, its tracks by target.
    pub tracks: Vec<BTreeMap<usize, Track>>,
    /// Per agent, the targets it owns: those whose estimate lay in its
    /// region after the last hand-over.
    pub owned: Vec<BTreeSet<usize>>,
    net: SimulatedNetwork,
    rounds: usize,
    inbox: Vec<Envelope>,
    step: EstimationStep,
    clip: Option<swarmtrack_core::Area>,
    /// Per agent, per observation of the last sensing step: the key of its
    /// track.
    assoc: Vec<Vec<Option<usize>>>,
    /// Next key of a track started under `nearest` association.
    next_label: usize,
}

impl Estimator {
    /// The motion model of every track.
    pub fn model(&self) -> &CvModel {
        &self.model
    }

    /// Tracks for `n` agents of targets moving as `targets` says;
    /// hand-overs over a network with `network`'s faults drawing from
    /// `rng`.
    pub fn new(
        settings: EstimationSettings,
        n: usize,
        targets: &swarmtrack_core::TargetParams,
        dt: f64,
        xi: f64,
        network: &NetworkSettings,
        rng: rand_chacha::ChaCha8Rng,
    ) -> Self {
        // the model of the targets' motion, and the speed bound as the
        // spread of a new track's velocity (none for static targets)
        Self {
            settings,
            model: CvModel::for_motion(targets, dt, settings.acceleration_std),
            speed: targets.worst_case_speed(),
            xi,
            tracks: vec![BTreeMap::new(); n],
            owned: vec![BTreeSet::new(); n],
            net: SimulatedNetwork::new(network, rng),
            rounds: network.rounds_per_step.max(1),
            inbox: Vec::new(),
            step: EstimationStep::default(),
            clip: None,
            assoc: vec![Vec::new(); n],
            next_label: 0,
        }
    }

    /// Moves what the agents plan on into the sensed disc and `area`
    /// (`sensing.clip`): the estimates, where the sensing step would have
    /// moved the measurements. The filters take the measurements as they
    /// are: a measurement moved towards the agent is biased, and a filter
    /// averaging biased measurements keeps the bias.
    pub fn clip_to(mut self, area: Option<swarmtrack_core::Area>) -> Self {
        self.clip = area;
        self
    }

    /// The variance `(xi d)^2` of a measurement from `agent` of a target at
    /// `z` whose position is uncertain by `spread` (the sum of the
    /// position variances): the expected `(xi d)^2` over that uncertainty.
    /// A track's prior gives `z` and `spread`; a new track has only the
    /// measurement (`spread` 0). Taking `d` from the measurement itself
    /// would trust most the measurements the noise threw towards the
    /// agent, and so pull every estimate towards it.
    fn variance(xi: f64, agent: &swarmtrack_core::Vec3, z: &Vec2, spread: f64) -> f64 {
        let d = swarmtrack_core::sensing::distance_to_ground_point(agent, z);
        (xi * xi * (d * d + spread)).max(1e-6)
    }

    /// [`Estimator::variance`] of the next measurement of track `t`, from
    /// its prior.
    fn track_variance(xi: f64, agent: &swarmtrack_core::Vec3, t: &Track) -> f64 {
        Self::variance(xi, agent, &t.position(), t.position_variance())
    }

    /// Finds agent `i`'s track of each of its observations (`None`: a new
    /// target). By identity, the track of the observed target; `nearest`,
    /// gated nearest neighbour on the predicted tracks, nearest pairs first.
    fn associate(&mut self, i: usize, at: &swarmtrack_core::Vec3, observations: &[swarmtrack_core::Observation]) {
        let assoc = &mut self.assoc[i];
        assoc.clear();
        assoc.resize(observations.len(), None);
        let tracks = &self.tracks[i];
        match self.settings.association {
            Association::Identity => {
                for (slot, o) in assoc.iter_mut().zip(observations) {
                    *slot = tracks.contains_key(&o.target).then_some(o.target);
                }
            }
            Association::Global => {
                // rows: tracks; columns: the measurements, then one "no
                // measurement" per track at the gate's cost (a pair beyond
                // the gate costs more and is never taken)
                let keys: Vec<usize> = tracks.keys().copied().collect();
                let (n, m) = (keys.len(), observations.len());
                let gate = self.settings.gate;
                let cost: Vec<Vec<f64>> = keys
                    .iter()
                    .map(|key| {
                        let t = &tracks[key];
                        let r = Self::track_variance(self.xi, at, t);
                        let mut row: Vec<f64> = observations
                            .iter()
                            .map(|o| {
                                let d = t.innovation_distance(o.position, r);
                                if d <= gate { d } else { gate + 1.0 }
                            })
                            .collect();
                        row.resize(m + n, gate);
                        row
                    })
                    .collect();
                for (row, j) in swarmtrack_core::estimation::assignment(&cost).into_iter().enumerate() {
                    if j < m && cost[row][j] <= gate {
                        assoc[j] = Some(keys[row]);
                    }
                }
            }
            Association::Nearest => {
                let mut pairs = Vec::new();
                for (key, t) in tracks {
                    let r = Self::track_variance(self.xi, at, t);
                    for (j, o) in observations.iter().enumerate() {
                        let d = t.innovation_distance(o.position, r);
                        if d <= self.settings.gate {
                            pairs.push((d, *key, j));
                        }
                    }
                }
                pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
                let mut taken = BTreeSet::new();
                for (_, key, j) in pairs {
                    if assoc[j].is_none() && taken.insert(key) {
                        assoc[j] = Some(key);
                    }
                }
            }
        }
    }

    /// After sensing at step `k`: predict, take in, start and drop tracks,
    /// and put the estimates in place of the measurements (`observed` too,
    /// the assignment layer's copy).
    pub fn update(&mut self, k: usize, agents: &mut [AgentRuntime], observed: &mut [Vec<Vec2>], active: &[bool]) {
        self.step = EstimationStep::default();
        // a new track's velocity: at rest, any speed up to W_max plausible
        let v_var = (0.5 * self.speed * self.speed).max(1e-6);
        for i in 0..agents.len() {
            if !active[i] {
                self.tracks[i].clear();
                self.owned[i].clear();
                continue;
            }
            for t in self.tracks[i].values_mut() {
                t.predict(&self.model);
            }
            let at = agents[i].state.position();
            let observations = &agents[i].observations;
            self.associate(i, &at, observations);
            for (j, o) in observations.iter().enumerate() {
                match self.assoc[i][j].and_then(|key| self.tracks[i].get_mut(&key)) {
                    Some(t) => {
                        let r = Self::track_variance(self.xi, &at, t);
                        t.update(o.position, r, k);
                        if self.settings.association != Association::Identity {
                            // an identity switch: the track's last
                            // measurement was of another target
                            self.step.associations += 1;
                            self.step.association_errors += usize::from(t.target != o.target);
                            t.target = o.target;
                        }
                    }
                    None => {
                        let key = match self.settings.association {
                            Association::Identity => o.target,
                            Association::Nearest | Association::Global => {
                                self.next_label += 1;
                                self.next_label - 1
                            }
                        };
                        let r = Self::variance(self.xi, &at, &o.position, 0.0);
                        self.tracks[i].insert(key, Track::start(o.target, o.position, r, v_var, k));
                        self.assoc[i][j] = Some(key);
                        self.step.started += 1;
                    }
                }
                let key = self.assoc[i][j];
                if let (Some(area), Some(t)) = (&self.clip, key.and_then(|key| self.tracks[i].get_mut(&key))) {
                    // the target was seen, so it is in the sensed disc (and Q)
                    let p = swarmtrack_core::sensing::project_to_footprint(&at, agents[i].range, area, t.position());
                    t.state[0] = p.x;
                    t.state[1] = p.y;
                }
            }
            // a track not measured for `max_coast` steps is dropped; it is
            // lost when its target was the agent's own
            let coast = self.settings.max_coast;
            let owned = &mut self.owned[i];
            let mut lost = 0;
            self.tracks[i].retain(|q, t| {
                let keep = k - t.last_update.min(k) <= coast;
                if !keep && owned.remove(q) {
                    lost += 1;
                }
                keep
            });
            self.step.lost += lost;
            self.refresh(i, agents, observed);
        }
    }

    /// Puts agent `i`'s estimates in place of its measurements.
    fn refresh(&self, i: usize, agents: &mut [AgentRuntime], observed: &mut [Vec<Vec2>]) {
        let tracks = &self.tracks[i];
        let a = &mut agents[i];
        a.estimates.clear();
        for (j, o) in a.observations.iter_mut().enumerate() {
            match self.assoc[i].get(j).copied().flatten().and_then(|key| tracks.get(&key)) {
                Some(t) => {
                    o.position = t.position();
                    // the next step's mean velocity (the current one for
                    // constant velocity); the horizon decays it by the
                    // model's `a` (`LocalProblem::velocity_decay`)
                    a.estimates.push(Some((self.model.next_velocity(t.velocity()), t.position_sigma())));
                }
                None => a.estimates.push(None),
            }
        }
        if let Some(area) = &self.clip {
            let at = a.state.position();
            swarmtrack_core::sensing::clip_to_footprint(&at, a.range, area, &mut a.observations);
        }
        observed[i].clear();
        observed[i].extend(agents[i].observations.iter().map(|o| o.position));
    }

    /// After the assignment step: every track of an agent's own target
    /// whose estimate left its region goes (a copy: the sender keeps
    /// following what it still sees) to the owner of the estimate's
    /// position; then every agent owns the targets whose estimate lies in
    /// its region.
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
            let leaving: Vec<usize> = self.owned[i]
                .iter()
                .filter(|q| self.tracks[i].get(q).is_some_and(|t| !partition.regions[i].contains(&t.position(), eps)))
                .copied()
                .collect();
            for q in leaving {
                self.owned[i].remove(&q);
                let t = &self.tracks[i][&q];
                let Some(j) = index.owner_of(partition, &t.position()) else { continue };
                if j == i || !active[j] {
                    continue;
                }
                let payload = serde_json::to_vec(t).unwrap_or_default();
                self.net.send(i, j, payload);
                self.step.handovers += 1;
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
                    // the receiver's own track of the same target: by
                    // identity, or the nearest inside the gate
                    let key = match self.settings.association {
                        Association::Identity => Some(t.target),
                        Association::Nearest | Association::Global => self.tracks[j]
                            .iter()
                            .map(|(key, mine)| (mine.track_distance(&t), *key))
                            .filter(|(d, _)| *d <= self.settings.gate)
                            .min_by(|a, b| a.0.total_cmp(&b.0))
                            .map(|(_, key)| key),
                    };
                    let mine = key.and_then(|key| self.tracks[j].get(&key));
                    let keep_mine = mine.is_some_and(|m| m.position_variance() <= t.position_variance());
                    if keep_mine {
                        continue;
                    }
                    let key = match (key, mine.is_some()) {
                        (Some(key), true) => key,
                        (Some(key), false) if self.settings.association == Association::Identity => key,
                        _ => {
                            self.next_label += 1;
                            self.next_label - 1
                        }
                    };
                    self.tracks[j].insert(key, t);
                }
            }
        }
        let after = self.net.stats();
        self.step.handover_bytes = (after.bytes_sent - before.bytes_sent) as usize;
        self.step.handovers_lost = (after.dropped - before.dropped) as usize;
        for j in 0..agents.len() {
            if active[j] {
                let region = &partition.regions[j];
                let owned = &mut self.owned[j];
                owned.extend(
                    self.tracks[j].iter().filter(|(_, t)| region.contains(&t.position(), eps)).map(|(q, _)| *q),
                );
                self.refresh(j, agents, observed);
            }
        }
    }

    /// This step's counts.
    pub fn step(&self) -> EstimationStep {
        self.step
    }
}

/// What the agents planned on, against the truth ([`metrics`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanMetrics {
    /// RMSE of the planned positions against the true ones (m); `None`
    /// when no agent planned on any target.
    pub rmse: Option<f64>,
    /// OSPA distance of the planned set to the true set (m).
    pub ospa: f64,
    /// Targets in some region that are in the tracking problem of no agent
    /// whose region holds them (measured or estimated outside it, or not
    /// seen).
    pub off_plan: usize,
    /// Targets in the tracking problem of an agent whose region does not
    /// hold them (their position in its region, the truth outside).
    pub elsewhere: usize,
}

/// RMSE and OSPA of the positions the agents plan on: for every agent in
/// the team, its (measured or estimated) positions of the targets in its
/// region, against the true positions (`truth[q]`), and that set against
/// the true set; and how far the agents' target sets differ from the
/// partition's, by the identity each position carries (`owners[q]`: the
/// region holding target `q`'s true position, if any).
pub fn metrics(
    agents: &[AgentRuntime],
    active: &[bool],
    partition: &Partition,
    truth: &[Vec2],
    owners: &[Option<usize>],
    settings: &EstimationSettings,
) -> PlanMetrics {
    let eps = partition.eps();
    let mut used = Vec::new();
    let mut sq = 0.0;
    let mut in_owner_plan = vec![false; truth.len()];
    let mut elsewhere = 0;
    for (i, a) in agents.iter().enumerate().filter(|(i, _)| active[*i]) {
        for o in &a.observations {
            if partition.regions[i].contains(&o.position, eps) {
                sq += (o.position - truth[o.target]).norm_squared();
                used.push(o.position);
                if partition.regions[i].contains(&truth[o.target], eps) {
                    in_owner_plan[o.target] = true;
                } else {
                    elsewhere += 1;
                }
            }
        }
    }
    let off_plan = owners.iter().zip(&in_owner_plan).filter(|(o, planned)| o.is_some() && !**planned).count();
    PlanMetrics {
        rmse: (!used.is_empty()).then(|| (sq / used.len() as f64).sqrt()),
        ospa: ospa(&used, truth, settings.ospa_cutoff, settings.ospa_order),
        off_plan,
        elsewhere,
    }
}
