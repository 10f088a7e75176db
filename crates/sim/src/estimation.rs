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
//! metrics = true      # RMSE, OSPA and GOSPA of the positions the agents use, and those positions, every step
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
use swarmtrack_core::estimation::{CvModel, Track, ospa_and_gospa};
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
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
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

impl EstimationStep {
    /// Adds `other`'s counts (a team's, from its agents').
    pub fn add(&mut self, other: &EstimationStep) {
        self.handovers += other.handovers;
        self.handover_bytes += other.handover_bytes;
        self.handovers_lost += other.handovers_lost;
        self.started += other.started;
        self.lost += other.lost;
        self.associations += other.associations;
        self.association_errors += other.association_errors;
    }
}

/// What every agent's tracking filter shares: the settings, the targets'
/// motion model, the spread of a new track's velocity, the noise factor
/// `xi` and the clip area.
#[derive(Debug, Clone)]
pub struct TrackFilter {
    settings: EstimationSettings,
    model: CvModel,
    speed: f64,
    xi: f64,
    clip: Option<swarmtrack_core::Area>,
}

impl TrackFilter {
    /// The filter of targets moving as `targets` says, measured with noise
    /// factor `xi`, every `dt`.
    pub fn new(settings: EstimationSettings, targets: &swarmtrack_core::TargetParams, dt: f64, xi: f64) -> Self {
        // the model of the targets' motion, and the speed bound as the
        // spread of a new track's velocity (none for static targets)
        Self {
            settings,
            model: CvModel::for_motion(targets, dt, settings.acceleration_std),
            speed: targets.worst_case_speed(),
            xi,
            clip: None,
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

    /// The motion model of every track.
    pub fn model(&self) -> &CvModel {
        &self.model
    }

    /// The variance `(xi d)^2` of a measurement from `agent` of a target at
    /// `z` whose position is uncertain by `spread` (the sum of the
    /// position variances): the expected `(xi d)^2` over that uncertainty.
    /// A track's prior gives `z` and `spread`; a new track has only the
    /// measurement (`spread` 0). Taking `d` from the measurement itself
    /// would trust most the measurements the noise threw towards the
    /// agent, and so pull every estimate towards it.
    fn variance(&self, agent: &swarmtrack_core::Vec3, z: &Vec2, spread: f64) -> f64 {
        let d = swarmtrack_core::sensing::distance_to_ground_point(agent, z);
        (self.xi * self.xi * (d * d + spread)).max(1e-6)
    }

    /// [`TrackFilter::variance`] of the next measurement of track `t`,
    /// from its prior.
    fn track_variance(&self, agent: &swarmtrack_core::Vec3, t: &Track) -> f64 {
        self.variance(agent, &t.position(), t.position_variance())
    }
}

/// What one agent knows of the targets: its tracks, the targets it owns,
/// and which track each of its last observations went to. The simulator
/// keeps one per agent ([`Estimator`]); a fleet agent keeps its own.
#[derive(Debug, Clone, Default)]
pub struct AgentTracks {
    /// Its tracks, by key (the target's index under `identity`
    /// association, a label otherwise).
    pub tracks: BTreeMap<usize, Track>,
    /// The targets it owns: those whose estimate lay in its region after
    /// the last hand-over.
    pub owned: BTreeSet<usize>,
    /// Per observation of the last sensing step: the key of its track.
    assoc: Vec<Option<usize>>,
}

impl AgentTracks {
    /// Forgets everything (the agent left the team).
    pub fn clear(&mut self) {
        self.tracks.clear();
        self.owned.clear();
    }

    /// Finds the track of each of the agent's observations (`None`: a new
    /// target). By identity, the track of the observed target; `nearest`,
    /// gated nearest neighbour on the predicted tracks, nearest pairs first.
    fn associate(
        &mut self,
        f: &TrackFilter,
        at: &swarmtrack_core::Vec3,
        observations: &[swarmtrack_core::Observation],
    ) {
        let assoc = &mut self.assoc;
        assoc.clear();
        assoc.resize(observations.len(), None);
        let tracks = &self.tracks;
        match f.settings.association {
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
                let gate = f.settings.gate;
                let cost: Vec<Vec<f64>> = keys
                    .iter()
                    .map(|key| {
                        let t = &tracks[key];
                        let r = f.track_variance(at, t);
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
                    let r = f.track_variance(at, t);
                    for (j, o) in observations.iter().enumerate() {
                        let d = t.innovation_distance(o.position, r);
                        if d <= f.settings.gate {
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

    /// After the agent sensed at step `k`: predict, take in, start and drop
    /// tracks, and put the estimates in place of the measurements (in
    /// `observed` too, the assignment layer's copy). `labels`: the next
    /// key of a track started without identities (shared by a team whose
    /// agents exchange tracks, or the agent's own range). Counts into
    /// `step`.
    pub fn update(
        &mut self,
        f: &TrackFilter,
        k: usize,
        agent: &mut AgentRuntime,
        observed: &mut Vec<Vec2>,
        labels: &mut usize,
        step: &mut EstimationStep,
    ) {
        // a new track's velocity: at rest, any speed up to W_max plausible
        let v_var = (0.5 * f.speed * f.speed).max(1e-6);
        for t in self.tracks.values_mut() {
            t.predict(&f.model);
        }
        let at = agent.state.position();
        self.associate(f, &at, &agent.observations);
        for (j, o) in agent.observations.iter().enumerate() {
            match self.assoc[j].and_then(|key| self.tracks.get_mut(&key)) {
                Some(t) => {
                    let r = f.track_variance(&at, t);
                    t.update(o.position, r, k);
                    if f.settings.association != Association::Identity {
                        // an identity switch: the track's last measurement
                        // was of another target
                        step.associations += 1;
                        step.association_errors += usize::from(t.target != o.target);
                        t.target = o.target;
                    }
                }
                None => {
                    let key = match f.settings.association {
                        Association::Identity => o.target,
                        Association::Nearest | Association::Global => {
                            *labels += 1;
                            *labels - 1
                        }
                    };
                    let r = f.variance(&at, &o.position, 0.0);
                    self.tracks.insert(key, Track::start(o.target, o.position, r, v_var, k));
                    self.assoc[j] = Some(key);
                    step.started += 1;
                }
            }
            let key = self.assoc[j];
            if let (Some(area), Some(t)) = (&f.clip, key.and_then(|key| self.tracks.get_mut(&key))) {
                // the target was seen, so it is in the sensed disc (and Q)
                let p = swarmtrack_core::sensing::project_to_footprint(&at, agent.range, area, t.position());
                t.state[0] = p.x;
                t.state[1] = p.y;
            }
        }
        // a track not measured for `max_coast` steps is dropped; it is lost
        // when its target was the agent's own
        let coast = f.settings.max_coast;
        let owned = &mut self.owned;
        let mut lost = 0;
        self.tracks.retain(|q, t| {
            let keep = k - t.last_update.min(k) <= coast;
            if !keep && owned.remove(q) {
                lost += 1;
            }
            keep
        });
        step.lost += lost;
        self.refresh(f, agent, observed);
    }

    /// Puts the agent's estimates in place of its measurements.
    pub fn refresh(&self, f: &TrackFilter, a: &mut AgentRuntime, observed: &mut Vec<Vec2>) {
        a.estimates.clear();
        for (j, o) in a.observations.iter_mut().enumerate() {
            match self.assoc.get(j).copied().flatten().and_then(|key| self.tracks.get(&key)) {
                Some(t) => {
                    o.position = t.position();
                    // the next step's mean velocity (the current one for
                    // constant velocity); the horizon decays it by the
                    // model's `a` (`LocalProblem::velocity_decay`)
                    a.estimates.push(Some((f.model.next_velocity(t.velocity()), t.position_sigma())));
                }
                None => a.estimates.push(None),
            }
        }
        if let Some(area) = &f.clip {
            let at = a.state.position();
            swarmtrack_core::sensing::clip_to_footprint(&at, a.range, area, &mut a.observations);
        }
        observed.clear();
        observed.extend(a.observations.iter().map(|o| o.position));
    }

    /// After the assignment step: the own targets whose estimate left
    /// `region`, no longer owned; the caller hands their tracks
    /// (`self.tracks[q]`, a copy: the agent keeps following what it still
    /// sees) to the owner of the estimate's position.
    pub fn leaving(&mut self, region: &swarmtrack_assign::Region, eps: f64) -> Vec<usize> {
        let tracks = &self.tracks;
        let out: Vec<usize> = self
            .owned
            .iter()
            .filter(|q| tracks.get(q).is_some_and(|t| !region.contains(&t.position(), eps)))
            .copied()
            .collect();
        for q in &out {
            self.owned.remove(q);
        }
        out
    }

    /// The hand-over rule of agent `me` after the assignment step (the
    /// simulator's and a fleet member's): each own target whose estimate
    /// left its region in `partition` goes to the member of the team
    /// (`active`) whose region holds the estimate, if any other does.
    /// Returns (the track's key, the receiver), in key order; the targets
    /// are no longer owned.
    pub fn hand_over_to(
        &mut self,
        me: usize,
        partition: &Partition,
        index: &RegionIndex,
        active: &[bool],
    ) -> Vec<(usize, usize)> {
        let eps = partition.eps();
        let leaving = self.leaving(&partition.regions[me], eps);
        leaving
            .into_iter()
            .filter_map(|q| {
                let j = index.owner_of(partition, &self.tracks[&q].position())?;
                (j != me && active.get(j).copied().unwrap_or(false)).then_some((q, j))
            })
            .collect()
    }

    /// Takes in a track handed over by a neighbour: it replaces the
    /// agent's own track of the same target (by identity, or the nearest
    /// inside the gate) unless that one's position variance is no larger.
    pub fn take_in(&mut self, f: &TrackFilter, t: Track, labels: &mut usize) {
        let key = match f.settings.association {
            Association::Identity => Some(t.target),
            Association::Nearest | Association::Global => self
                .tracks
                .iter()
                .map(|(key, mine)| (mine.track_distance(&t), *key))
                .filter(|(d, _)| *d <= f.settings.gate)
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, key)| key),
        };
        let mine = key.and_then(|key| self.tracks.get(&key));
        if mine.is_some_and(|m| m.position_variance() <= t.position_variance()) {
            return;
        }
        let key = match (key, mine.is_some()) {
            (Some(key), true) => key,
            (Some(key), false) if f.settings.association == Association::Identity => key,
            _ => {
                *labels += 1;
                *labels - 1
            }
        };
        self.tracks.insert(key, t);
    }

    /// After the hand-overs: the agent owns the targets whose estimate
    /// lies in `region`.
    pub fn own(&mut self, region: &swarmtrack_assign::Region, eps: f64) {
        let owned = &mut self.owned;
        owned.extend(self.tracks.iter().filter(|(_, t)| region.contains(&t.position(), eps)).map(|(q, _)| *q));
    }
}

/// The agents' tracks and the hand-over network.
pub struct Estimator {
    filter: TrackFilter,
    /// Per agent, what it knows of the targets.
    pub agents: Vec<AgentTracks>,
    net: SimulatedNetwork,
    rounds: usize,
    inbox: Vec<Envelope>,
    step: EstimationStep,
    /// Next key of a track started under `nearest` association.
    next_label: usize,
}

impl Estimator {
    /// The motion model of every track.
    pub fn model(&self) -> &CvModel {
        self.filter.model()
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
        Self {
            filter: TrackFilter::new(settings, targets, dt, xi),
            agents: vec![AgentTracks::default(); n],
            net: SimulatedNetwork::new(network, rng),
            rounds: network.rounds_per_step.max(1),
            inbox: Vec::new(),
            step: EstimationStep::default(),
            next_label: 0,
        }
    }

    /// See [`TrackFilter::clip_to`].
    pub fn clip_to(mut self, area: Option<swarmtrack_core::Area>) -> Self {
        self.filter = self.filter.clip_to(area);
        self
    }

    /// After sensing at step `k`: every agent in the team updates its
    /// tracks ([`AgentTracks::update`]); an agent out of it forgets them.
    pub fn update(&mut self, k: usize, agents: &mut [AgentRuntime], observed: &mut [Vec<Vec2>], active: &[bool]) {
        self.step = EstimationStep::default();
        for (i, (a, obs)) in agents.iter_mut().zip(observed.iter_mut()).enumerate() {
            if !active[i] {
                self.agents[i].clear();
                continue;
            }
            self.agents[i].update(&self.filter, k, a, obs, &mut self.next_label, &mut self.step);
        }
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
            for (q, j) in self.agents[i].hand_over_to(i, partition, index, active) {
                let payload = serde_json::to_vec(&self.agents[i].tracks[&q]).unwrap_or_default();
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
                    self.agents[j].take_in(&self.filter, t, &mut self.next_label);
                }
            }
        }
        let after = self.net.stats();
        self.step.handover_bytes = (after.bytes_sent - before.bytes_sent) as usize;
        self.step.handovers_lost = (after.dropped - before.dropped) as usize;
        for j in 0..agents.len() {
            if active[j] {
                self.agents[j].own(&partition.regions[j], eps);
                self.agents[j].refresh(&self.filter, &mut agents[j], &mut observed[j]);
            }
        }
    }

    /// This step's counts.
    pub fn step(&self) -> EstimationStep {
        self.step
    }

    /// Replaces this step's counts: a fleet world's, from what its agents
    /// report.
    pub fn set_step(&mut self, step: EstimationStep) {
        self.step = step;
    }
}

/// What the agents planned on, against the truth ([`metrics`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlanMetrics {
    /// RMSE of the planned positions against the true ones (m); `None`
    /// when no agent planned on any target.
    pub rmse: Option<f64>,
    /// OSPA distance of the planned set to the true set (m).
    pub ospa: f64,
    /// GOSPA (alpha = 2, the same cut-off and order) of the planned set
    /// to the true set (m).
    pub gospa: f64,
    /// What each agent planned on: for every position in its region, the
    /// target slot it carries and the position.
    pub planned: Vec<Vec<(usize, Vec2)>>,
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
/// region, against the true positions (`truth[q]`, by slot), and that set
/// against the true set of the targets present (`present_truth`); and how
/// far the agents' target sets differ from the partition's, by the
/// identity each position carries (`owners[q]`: the region holding target
/// `q`'s true position, if any; none for an absent target). A track of a
/// recorded target that has gone (`present[q]` false) is in the OSPA as a
/// false estimate but not in the RMSE, which has no truth for it.
#[allow(clippy::too_many_arguments)]
pub fn metrics(
    agents: &[AgentRuntime],
    active: &[bool],
    partition: &Partition,
    truth: &[Vec2],
    present: &[bool],
    present_truth: &[Vec2],
    owners: &[Option<usize>],
    settings: &EstimationSettings,
) -> PlanMetrics {
    let eps = partition.eps();
    let mut used = Vec::new();
    let mut sq = 0.0;
    let mut scored = 0;
    let mut in_owner_plan = vec![false; truth.len()];
    let mut elsewhere = 0;
    let mut planned = vec![Vec::new(); agents.len()];
    for (i, a) in agents.iter().enumerate().filter(|(i, _)| active[*i]) {
        for o in &a.observations {
            if partition.regions[i].contains(&o.position, eps) {
                used.push(o.position);
                planned[i].push((o.target, o.position));
                if !present[o.target] {
                    continue;
                }
                sq += (o.position - truth[o.target]).norm_squared();
                scored += 1;
                if partition.regions[i].contains(&truth[o.target], eps) {
                    in_owner_plan[o.target] = true;
                } else {
                    elsewhere += 1;
                }
            }
        }
    }
    let off_plan = owners.iter().zip(&in_owner_plan).filter(|(o, planned)| o.is_some() && !**planned).count();
    let (ospa, gospa) = ospa_and_gospa(&used, present_truth, settings.ospa_cutoff, settings.ospa_order);
    PlanMetrics { rmse: (scored > 0).then(|| (sq / scored as f64).sqrt()), ospa, gospa, planned, off_plan, elsewhere }
}
