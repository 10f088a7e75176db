//! One agent of a team as its own process runs it: what it knows of the
//! team and of the targets, and every decision it takes at a step, without
//! I/O.
//!
//! A [`Member`] owns the agent's exchange-protocol state
//! ([`ExchangeAgent`]), its view of the team ([`TeamView`]: the regions,
//! positions and centroids the others last reported, who is in the team),
//! its tracker and plan ([`AgentRuntime`]), its tracks (with `filtered` or
//! `predicted` estimation) and its collision-avoidance manoeuvres. Its
//! methods are the step's decisions in the order a step takes them:
//! membership changes (Algorithms 7 and 8, by the rules of
//! [`swarmtrack_assign::membership`] that the simulator applies too),
//! sensing and estimation, the exchanges' peers (Algorithms 1, 2 and 5 by
//! the draws the simulator makes), the hand-over of tracks, collision
//! avoidance (Algorithm 6) and the tracking step
//! ([`AgentRuntime::plan_step`], the simulator's own code path).
//!
//! Exchange messages go through a [`swarmtrack_core::Network`] the caller
//! gives; everything else that crosses a link (what the member reports,
//! the tracks it hands over, a newcomer's grant) is returned as data for
//! the caller to carry, and what arrives is given back the same way. So a
//! fleet process (crate `swarmtrack-fleet`) is this type plus its links and
//! its clocks: it decides when a window of the step is over, the member
//! decides everything else.

use crate::estimation::{AgentTracks, EstimationMode, EstimationStep, TrackFilter};
use crate::manoeuvre::{self, Manoeuvre, Vertical};
use crate::scenario::Scenario;
use crate::simulation::{AgentRuntime, TeamStart, TrackingInputs};
use std::collections::BTreeMap;
use swarmtrack_assign::partition::region_centroid;
use swarmtrack_assign::{AssignmentKind, ExchangeAgent, GossipVariant, Partition, Region, gossip, membership, sync};
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::estimation::Track;
use swarmtrack_core::rng::{RngStream, stream_rng};
use swarmtrack_core::{AgentModel, AgentState, Area, Envelope, Network, Observation, Vec2, Vec3};
use swarmtrack_track::{Plan, TrackingSolver};

/// What a member knows of the team: each agent's region, position and
/// centroid as last reported (its own as they are), and who is in the team.
#[derive(Debug, Clone)]
pub struct TeamView {
    /// The regions.
    pub regions: Vec<Region>,
    /// The positions.
    pub positions: Vec<Vec3>,
    /// The centroids of the regions.
    pub centroids: Vec<Vec2>,
    /// Who is in the team.
    pub alive: Vec<bool>,
}

/// What a member decides when agent `j` arrives (Algorithm 8).
#[derive(Debug, Clone, PartialEq)]
pub enum Admission {
    /// Another member hosts the newcomer (or no one can: `None`).
    Elsewhere(Option<usize>),
    /// This member hosts it and gives it this half of its region.
    Granted(Region),
    /// This member hosts it but its region is too small to split: the
    /// newcomer stays out.
    Refused,
}

/// One agent of the team (module docs).
pub struct Member {
    id: usize,
    scenario: Scenario,
    agent: AgentRuntime,
    exchange: ExchangeAgent,
    view: TeamView,
    /// Every agent's model, and the others' states as far as this one
    /// knows them (their start: the world tells it the traffic it senses).
    models: Vec<AgentModel>,
    states: Vec<AgentState>,
    reach: Vec<f64>,
    filter: Option<TrackFilter>,
    tracks: AgentTracks,
    labels: usize,
    manoeuvres: Vec<Manoeuvre>,
    observed: Vec<Vec2>,
    merged_since: Vec<usize>,
    eps: f64,
    tol: f64,
}

impl Member {
    /// Agent `id` of the team that `start` describes, with the team `alive`
    /// (the start's partition already without the absent), planned by
    /// `tracker`.
    ///
    /// # Errors
    /// A [`ConfigError`] naming `id` when the team has no agent `id`, or
    /// `alive` when its length is not the team's.
    pub fn new(
        start: &TeamStart,
        id: usize,
        alive: Vec<bool>,
        tracker: Box<dyn TrackingSolver>,
    ) -> Result<Self, ConfigError> {
        Self::build(start, id, alive, tracker, true)
    }

    /// Agent `id` of a team the simulator runs in one process
    /// ([`crate::member_team::MemberTeam`]), all in the team. It keeps
    /// nothing of the size of the team: its view, the others' models,
    /// states and reach are empty, since there the team's partition,
    /// positions and centroids are what every member knows, kept once by
    /// the world and given to each at the step (so `n` members do not keep
    /// `n` copies, `n^2` in all). Such a member is driven by the team's
    /// own methods only, never by the fleet's.
    pub(crate) fn in_world(
        start: &TeamStart,
        id: usize,
        tracker: Box<dyn TrackingSolver>,
    ) -> Result<Self, ConfigError> {
        Self::build(start, id, vec![true; start.states.len()], tracker, false)
    }

    fn build(
        start: &TeamStart,
        id: usize,
        alive: Vec<bool>,
        tracker: Box<dyn TrackingSolver>,
        whole_view: bool,
    ) -> Result<Self, ConfigError> {
        let n = start.states.len();
        if id >= n {
            return Err(ConfigError::new("id", format!("no agent {id} in a team of {n}")));
        }
        if alive.len() != n {
            return Err(ConfigError::new("alive", format!("{} entries for a team of {n}", alive.len())));
        }
        let s = &start.scenario;
        let area = s.area;
        let dt = s.tracking.dt;
        let agent =
            AgentRuntime::new(s, start.states[id], start.models[id], start.ranges[id], start.weights[id], tracker);
        let w_max = s.targets.params().worst_case_speed();
        let exchange =
            ExchangeAgent::new(id, start.partition.regions[id].clone(), start.weights[id], area, s.gossip.protocol);
        // the team-sized part: the whole view (a fleet's member), or none
        let team = if whole_view { n } else { 0 };
        let reach = (0..team).map(|i| crate::simulation::reach(start.ranges[i], w_max, &start.models[i], dt)).collect();
        let regions = start.partition.regions[..team].to_vec();
        let filter = (s.estimation.mode != EstimationMode::Raw).then(|| {
            TrackFilter::new(s.estimation, &s.targets.params(), dt, s.sensing.noise)
                .clip_to((s.sensing.clip && s.sensing.noise > 0.0).then_some(area))
        });
        let view = TeamView {
            centroids: regions.iter().map(|r| r.area_centroid().unwrap_or(area.centre())).collect(),
            positions: start.states[..team].iter().map(AgentState::position).collect(),
            regions,
            alive: if whole_view { alive } else { Vec::new() },
        };
        Ok(Member {
            id,
            scenario: s.clone(),
            agent,
            exchange,
            view,
            models: start.models[..team].to_vec(),
            states: start.states[..team].to_vec(),
            reach,
            filter,
            tracks: AgentTracks::default(),
            labels: id << 40,
            manoeuvres: Vec::new(),
            observed: Vec::new(),
            merged_since: Vec::new(),
            eps: start.partition.eps(),
            tol: start.partition.touch_tolerance(),
        })
    }

    /// Its identity.
    pub fn id(&self) -> usize {
        self.id
    }

    /// The scenario, as resolved.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The size of the team (in it or not).
    pub fn team_size(&self) -> usize {
        self.view.alive.len()
    }

    /// Whether it is in the team.
    pub fn is_in_team(&self) -> bool {
        self.view.alive[self.id]
    }

    /// Its view of the team.
    pub fn view(&self) -> &TeamView {
        &self.view
    }

    /// Its exchange-protocol state.
    pub fn exchange(&self) -> &ExchangeAgent {
        &self.exchange
    }

    /// The region it holds.
    pub fn held(&self) -> &Region {
        self.exchange.held()
    }

    /// Its state, tracker and last plan.
    pub fn agent(&self) -> &AgentRuntime {
        &self.agent
    }

    /// Its runtime, for the simulator's team to plan with its tracker on
    /// the world's buffers of the agent (`AgentRuntime::plan_for`).
    pub(crate) fn agent_mut(&mut self) -> &mut AgentRuntime {
        &mut self.agent
    }

    /// Its protocol state, for the simulator's team (`gossip::step_agents`).
    pub(crate) fn exchange_mut(&mut self) -> &mut ExchangeAgent {
        &mut self.exchange
    }

    /// Its region after a pair's exchange of Algorithm 1, or a membership
    /// change: any exchange of the protocol in progress is dropped.
    pub(crate) fn take_region(&mut self, region: Region) {
        self.exchange.reset_region(region);
        if let Some(mine) = self.view.regions.get_mut(self.id) {
            mine.clone_from(self.exchange.held());
        }
    }

    /// The positions of the targets it plans on (observed, or estimated).
    pub fn observed(&self) -> &[Vec2] {
        &self.observed
    }

    /// Whether it keeps tracks (`filtered` or `predicted` estimation).
    pub fn estimating(&self) -> bool {
        self.filter.is_some()
    }

    /// The manoeuvres of Algorithm 6 it is in.
    pub fn manoeuvres(&self) -> &[Manoeuvre] {
        &self.manoeuvres
    }

    /// Whether it took in a leaving agent's region since the last call of
    /// [`Member::take_merged`].
    pub fn has_merged(&self) -> bool {
        !self.merged_since.is_empty()
    }

    /// The agents whose regions it took in since the last call.
    pub fn take_merged(&mut self) -> Vec<usize> {
        std::mem::take(&mut self.merged_since)
    }

    /// What agent `j` reported: its position, region and centroid, and a
    /// host's grant to a newcomer (the newcomer's half). A member listens
    /// to the members it knows; an agent out of the team to everyone.
    /// Whether it took the report in.
    pub fn heard(
        &mut self,
        j: usize,
        position: Vec3,
        region: Region,
        centroid: Vec2,
        granted: Option<(usize, Region)>,
    ) -> bool {
        let listens = self.view.alive.get(j).copied().unwrap_or(false) || !self.is_in_team();
        if j == self.id || j >= self.team_size() || !listens {
            return false;
        }
        self.view.regions[j] = region;
        self.view.positions[j] = position;
        self.view.centroids[j] = centroid;
        if let Some((g, r)) = granted.filter(|(g, _)| *g != self.id && *g < self.team_size()) {
            self.view.regions[g] = r;
        }
        true
    }

    /// Agent `j` left the team (Algorithm 7 in this member's view): the
    /// receiver [`membership::choose_receiver`] picks with `pick` (the draw
    /// every member makes alike) takes the region whole. An exchange in
    /// progress with `j` is dropped. Outside the team it only forgets `j`.
    pub fn depart(&mut self, j: usize, pick: &mut dyn FnMut(usize) -> usize) {
        if j >= self.team_size() || j == self.id {
            return;
        }
        let lost = std::mem::take(&mut self.view.regions[j]);
        self.view.alive[j] = false;
        if !self.is_in_team() || lost.is_empty() {
            // it held nothing (a newcomer before its grant): nothing to take
            return;
        }
        if self.exchange.peer() == Some(j) {
            let held = self.exchange.held().clone();
            self.exchange.reset_region(held);
        }
        let me = self.id;
        self.view.regions[me] = self.exchange.held().clone();
        let mut local = self.partition();
        local.regions[j] = lost.clone();
        let taker = membership::choose_receiver(&local, j, &self.view.alive, pick);
        if taker == Some(me) {
            let merged = membership::merged(self.exchange.held(), &lost, self.eps);
            self.exchange.reset_region(merged.clone());
            self.view.regions[me] = merged;
            self.merged_since.push(j);
        } else if let Some(t) = taker {
            // the taker's region as it is now, in this member's view too
            self.view.regions[t] = membership::merged(&self.view.regions[t], &lost, self.eps);
        }
    }

    /// Agent `j` arrives at `at` (Algorithm 8 in this member's view): the
    /// host [`membership::choose_host`] picks with `pick` splits its region
    /// with it ([`membership::arrive`]). This member at `position`.
    pub fn admit(&mut self, j: usize, at: Vec3, position: Vec3, pick: &mut dyn FnMut(usize) -> usize) -> Admission {
        if j >= self.team_size() || j == self.id {
            return Admission::Elsewhere(None);
        }
        let me = self.id;
        self.view.positions[j] = at;
        self.view.regions[me] = self.exchange.held().clone();
        let mut local = self.partition();
        let host = membership::choose_host(&local, j, &self.view.alive, pick);
        self.view.alive[j] = true;
        if host != Some(me) {
            return Admission::Elsewhere(host);
        }
        if !membership::arrive(
            &mut local,
            me,
            j,
            &self.observed,
            Vec2::new(position.x, position.y),
            Vec2::new(at.x, at.y),
        ) {
            self.view.alive[j] = false;
            return Admission::Refused;
        }
        self.exchange.reset_region(local.regions[me].clone());
        self.view.regions[me] = local.regions[me].clone();
        self.view.regions[j] = local.regions[j].clone();
        Admission::Granted(local.regions[j].clone())
    }

    /// A newcomer takes in its host's grant (`granted`, the half of the
    /// host `from`'s region); `false` when the host refused and it holds
    /// nothing, so stays out.
    pub fn take_grant(&mut self, from: usize, granted: &Region, refused: bool) -> bool {
        if refused && self.exchange.held().is_empty() {
            return false;
        }
        let mine = membership::merged(self.exchange.held(), granted, self.eps);
        self.exchange.reset_region(mine);
        self.view.regions[self.id] = self.exchange.held().clone();
        if let Some(host) = self.view.regions.get_mut(from) {
            let mut left = host.difference(granted, self.eps);
            left.merge_pieces(self.eps);
            *host = left;
        }
        true
    }

    /// It arrives at `at` (its scripted arrival): in the team now, with the
    /// agents `others` says are in it; its region comes by grant.
    pub fn join(&mut self, at: Vec3, others: impl Fn(usize) -> bool) {
        let me = self.id;
        for x in 0..self.team_size() {
            self.view.alive[x] = x == me || others(x);
            if !self.view.alive[x] {
                self.view.regions[x] = Region::empty();
            }
        }
        self.view.positions[me] = at;
    }

    /// It leaves the team (a scripted departure, or a refused arrival):
    /// holding nothing, knowing no tracks, in no manoeuvre.
    pub fn leave(&mut self) {
        let me = self.id;
        self.view.alive[me] = false;
        self.view.regions[me] = Region::empty();
        self.exchange.reset_region(Region::empty());
        self.merged_since.clear();
        self.manoeuvres.clear();
        self.tracks.clear();
    }

    /// Out of the team after its host refused to split: nothing else
    /// changes (its region stays as the grant left it).
    pub fn withdraw(&mut self) {
        self.view.alive[self.id] = false;
        self.tracks.clear();
    }

    /// Sensing at step `k`: its state and what it observes, as the world
    /// reports them; with estimation, its tracks' filter step. Returns the
    /// estimation counts of the step so far.
    pub fn observe(&mut self, k: usize, state: AgentState, observations: Vec<Observation>) -> EstimationStep {
        self.agent.state = state;
        self.states[self.id] = state;
        self.view.positions[self.id] = state.position();
        self.agent.set_observations(observations);
        self.observed.clear();
        self.observed.extend(self.agent.observations().iter().map(|o| o.position));
        let mut counts = EstimationStep::default();
        if let Some(f) = &self.filter {
            self.tracks.update(f, k, &mut self.agent, &mut self.observed, &mut self.labels, &mut counts);
        }
        counts
    }

    /// Handles one exchange message at step `k`.
    pub fn handle(&mut self, env: &Envelope, k: u64, net: &mut dyn Network) {
        self.exchange.handle(env, &self.observed, k, net);
    }

    /// Offers `peer` an exchange at step `k`; whether it did.
    pub fn start_exchange(&mut self, peer: usize, k: u64, net: &mut dyn Network) -> bool {
        self.exchange.start(peer, &self.observed, k, net)
    }

    /// The protocol's timers at step `k` (retries, give-ups).
    pub fn on_step(&mut self, k: u64, net: &mut dyn Network) {
        self.exchange.on_step(k, net);
        self.view.regions[self.id] = self.exchange.held().clone();
    }

    /// The view's partition (its own region as last recorded there: at
    /// [`Member::on_step`], or by the method that calls this).
    fn partition(&self) -> Partition {
        Partition { area: self.scenario.area, regions: self.view.regions.clone() }
    }

    /// Algorithm 1's peers of this member at a step: its pairs of
    /// [`sync::rounds`] over the view's neighbour pairs, in round order
    /// (every member computes the same rounds from the same view).
    pub fn sync_peers(&self) -> Vec<usize> {
        let me = self.id;
        sync::rounds(&self.partition().neighbours())
            .iter()
            .filter_map(|r| r.iter().find(|p| p.0 == me || p.1 == me).map(|p| p.0 + p.1 - me))
            .collect()
    }

    /// Algorithm 2's pair at step `k` in this view, (initiator, responder):
    /// one neighbour pair, drawn alike by every member.
    pub fn pairwise_pair(&self, k: u64) -> Option<(usize, usize)> {
        let pairs = self.partition().neighbours();
        if pairs.is_empty() {
            return None;
        }
        let h = swarmtrack_core::rng::shared_hash(self.scenario.seed, &[k, 2]);
        let (a, b) = pairs[(h % pairs.len() as u64) as usize];
        Some(if h >> 63 == 1 { (b, a) } else { (a, b) })
    }

    /// Algorithm 5's choice of member `i` at step `k` in this view: the
    /// neighbour it offers an exchange, if any, by the simulator's draw for
    /// that agent and step ([`gossip::per_agent_draw_position`]).
    pub fn per_agent_choice(&self, i: usize, k: u64) -> Option<usize> {
        let v = &self.view;
        let n = v.alive.len();
        let members = v.alive.iter().filter(|a| **a).count();
        let p = self.scenario.gossip.start_probability(members);
        let neighbours: Vec<usize> =
            (0..n).filter(|&j| j != i && v.alive[j] && v.regions[j].touches(&v.regions[i], self.tol)).collect();
        let mut rng = stream_rng(self.scenario.seed, RngStream::Assignment);
        rng.set_word_pos(gossip::per_agent_draw_position(k, n, i));
        gossip::pick_peer(&mut rng, p, &neighbours)
    }

    /// The offers this member expects at step `k`, and it starts its own
    /// (gossip, both variants): Algorithm 2's drawn pair, or Algorithm 5's
    /// choice of every member as this view draws them.
    pub fn start_gossip(&mut self, k: u64, net: &mut dyn Network) -> Vec<usize> {
        let me = self.id;
        match self.scenario.gossip.variant {
            GossipVariant::Pairwise => {
                let pair = self.pairwise_pair(k);
                if let Some((from, to)) = pair
                    && from == me
                    && !self.exchange.busy()
                {
                    self.start_exchange(to, k, net);
                }
                pair.filter(|p| p.1 == me).map(|p| p.0).into_iter().collect()
            }
            GossipVariant::PerAgent => {
                if let Some(j) = self.per_agent_choice(me, k)
                    && !self.exchange.busy()
                {
                    self.start_exchange(j, k, net);
                }
                (0..self.team_size())
                    .filter(|&i| i != me && self.view.alive[i] && self.per_agent_choice(i, k) == Some(me))
                    .collect()
            }
        }
    }

    /// Whether its scenario assigns by Algorithm 1.
    pub fn is_sync(&self) -> bool {
        self.scenario.algorithm == AssignmentKind::Sync
    }

    /// Whether its scenario's gossip is Algorithm 5's (each agent its own
    /// draw).
    pub fn is_per_agent(&self) -> bool {
        self.scenario.algorithm == AssignmentKind::Gossip && self.scenario.gossip.variant == GossipVariant::PerAgent
    }

    /// The hand-over of step `k` (the simulator's,
    /// [`crate::estimation::Estimator::hand_over`]): each own target whose
    /// estimate left its region, its track to the member whose region (in
    /// the view) holds the estimate, in one batch (maybe empty) per
    /// neighbour (and one to an owner that is no neighbour). Returns the
    /// neighbours, whose batches it awaits, and the batches. Counts into
    /// `counts`.
    pub fn hand_over(&mut self, counts: &mut EstimationStep) -> (Vec<usize>, BTreeMap<usize, Vec<Track>>) {
        let me = self.id;
        self.view.regions[me] = self.exchange.held().clone();
        let view = self.partition();
        let alive = &self.view.alive;
        let index = view.index();
        let neighbours: Vec<usize> =
            (0..view.len()).filter(|&j| j != me && alive[j] && view.are_neighbours(me, j)).collect();
        let mut batches: BTreeMap<usize, Vec<Track>> = neighbours.iter().map(|&j| (j, Vec::new())).collect();
        for (q, j) in self.tracks.hand_over_to(me, &view, &index, alive) {
            batches.entry(j).or_default().push(self.tracks.tracks[&q].clone());
            counts.handovers += 1;
        }
        (neighbours, batches)
    }

    /// A track a neighbour handed over.
    pub fn take_track(&mut self, t: Track) {
        if let Some(f) = &self.filter {
            self.tracks.take_in(f, t, &mut self.labels);
        }
    }

    /// After the hand-over: it owns the tracks whose estimate lies in its
    /// region, and plans on its tracks' estimates.
    pub fn settle_tracks(&mut self) {
        if let Some(f) = &self.filter {
            self.tracks.own(self.exchange.held(), self.eps);
            self.tracks.refresh(f, &mut self.agent, &mut self.observed);
        }
    }

    /// Algorithm 6 at step `k`: the simulator's rule over itself and the
    /// traffic it senses (everyone else out of reach), a tie in altitude
    /// broken by `tie(i, j)` where given, else by the coin both agents of
    /// the pair toss alike ([`manoeuvre::shared_coin`]). Keeps only the
    /// manoeuvres it is in; sets its command.
    pub fn avoid(&mut self, k: usize, traffic: &[(usize, AgentState)], tie: impl Fn(usize, usize) -> Option<bool>) {
        if !self.scenario.collision.enabled {
            return;
        }
        let me = self.id;
        let n = self.team_size();
        let mut states = self.states.clone();
        let mut sensed = vec![false; n];
        sensed[me] = true;
        for (j, state) in traffic.iter().filter(|(j, _)| *j < n && *j != me) {
            states[*j] = *state;
            sensed[*j] = true;
        }
        let seed = self.scenario.seed;
        let mut out = Vec::new();
        manoeuvre::update(
            &self.scenario.collision,
            self.scenario.tracking.dt,
            &states,
            &self.models,
            &sensed,
            &mut self.manoeuvres,
            &mut |i, j| tie(i, j).unwrap_or_else(|| manoeuvre::shared_coin(seed, k as u64, i, j)),
            &mut out,
        );
        self.manoeuvres.retain(|m| m.climber == me || m.holder == me);
        self.agent.set_vertical(out[me]);
    }

    /// The tracking step: its region's centroid (6.13) on what it plans
    /// on, then its own problem on its view of the team
    /// ([`AgentRuntime::plan_step`]). Returns the plan and the centroid.
    pub fn plan(&mut self) -> (&Plan, Vec2) {
        let s = &self.scenario;
        let me = self.id;
        let area: Area = s.area;
        let region = self.exchange.held().clone();
        let centroid = region_centroid(&region, &self.observed, self.eps).unwrap_or(area.centre());
        self.view.regions[me] = region;
        self.view.positions[me] = self.agent.state.position();
        self.view.centroids[me] = centroid;
        let partition = self.partition();
        let index = partition.index();
        let inputs = TrackingInputs {
            partition: &partition,
            index: &index,
            positions: &self.view.positions,
            reach: &self.reach,
            centroids: &self.view.centroids,
            escort: s.escort,
            params: &s.tracking,
            active: &self.view.alive,
            prediction: (s.estimation.mode == EstimationMode::Predicted).then_some(s.estimation.margin_sigmas),
            velocity_decay: self.filter.as_ref().map_or(1.0, |f| f.model().decay),
            inside: None,
        };
        self.agent.plan_step(me, &inputs);
        (&self.agent.plan, centroid)
    }

    /// Its collision-avoidance command of the step.
    pub fn vertical(&self) -> Vertical {
        self.agent.vertical()
    }

    /// What it planned on, with estimation: each target it tracks and its
    /// estimate (empty without).
    pub fn planned_on(&self) -> Vec<(usize, [f64; 2])> {
        match self.filter {
            Some(_) => self.agent.observations().iter().map(|o| (o.target, [o.position.x, o.position.y])).collect(),
            None => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Simulation;
    use swarmtrack_core::SimulatedNetwork;
    use swarmtrack_core::rng::RngStream;

    fn team(text: &str) -> (TeamStart, Vec<Member>) {
        let s = Scenario::from_toml(text).expect("valid scenario");
        let start = Simulation::builder(&s).start().expect("a start");
        let n = start.states.len();
        let members =
            (0..n).map(|i| Simulation::builder(&s).member(&start, i, vec![true; n]).expect("a member")).collect();
        (start, members)
    }

    /// The partition the members hold, without those holding nothing.
    fn held(members: &[Member], area: Area) -> Partition {
        Partition { area, regions: members.iter().map(|m| m.held().clone()).filter(|r| !r.is_empty()).collect() }
    }

    const FIVE: &str = "algorithm = \"gossip\"\nseed = 7\n[agents]\ncount = 5\n[targets]\ncount = 40";

    #[test]
    fn a_member_names_a_bad_id_or_team() {
        let s = Scenario::from_toml(FIVE).expect("valid");
        let start = Simulation::builder(&s).start().expect("a start");
        for (id, alive, field) in [(5, vec![true; 5], "id"), (0, vec![true; 4], "alive")] {
            match Simulation::builder(&s).member(&start, id, alive) {
                Err(e) => assert_eq!(e.field, field),
                Ok(_) => panic!("agent {id} accepted"),
            }
        }
    }

    #[test]
    fn every_member_applies_algorithms_7_and_8_alike() {
        let (start, mut members) = team(FIVE);
        let area = start.scenario.area;
        // agent 2 leaves: every other member picks the same receiver, and
        // its view of the receiver is the region the receiver now holds
        let pick = |len: usize| 1 % len.max(1);
        members[2].leave();
        for m in members.iter_mut().filter(|m| m.id() != 2) {
            m.depart(2, &mut { pick });
        }
        let takers: Vec<usize> = members.iter().filter(|m| m.has_merged()).map(Member::id).collect();
        assert_eq!(takers.len(), 1, "one receiver: {takers:?}");
        let t = takers[0];
        for m in members.iter().filter(|m| m.id() != 2) {
            assert!(!m.view().alive[2] && m.view().regions[2].is_empty());
            assert!(
                (m.view().regions[t].area() - members[t].held().area()).abs()
                    < 1e-9 * (area.e_max - area.e_min) * (area.n_max - area.n_min),
                "agent {}'s view of the receiver {t}",
                m.id()
            );
        }
        assert!(held(&members, area).check().is_valid(1e-9));
        // and arrives again at the centre: one host, named alike by all,
        // grants it half of its region
        let at = Vec3::new(area.centre().x, area.centre().y, 10.0);
        let mut grants = Vec::new();
        let mut hosts = Vec::new();
        for i in [0, 1, 3, 4] {
            let me = members[i].agent().state.position();
            match members[i].admit(2, at, me, &mut { pick }) {
                Admission::Granted(r) => grants.push((i, r)),
                Admission::Elsewhere(h) => hosts.push(h),
                Admission::Refused => panic!("agent {i} refused a newcomer at the centre"),
            }
        }
        assert_eq!(grants.len(), 1, "one host");
        let (host, region) = grants.pop().expect("a grant");
        assert!(hosts.iter().all(|h| *h == Some(host)), "{hosts:?} against {host}");
        members[2].join(at, |x| x != 2);
        assert!(members[2].take_grant(host, &region, false));
        assert!(members[2].is_in_team() && !members[2].held().is_empty());
        let p = held(&members, area);
        assert_eq!(p.len(), 5);
        assert!(p.check().is_valid(1e-9), "{:?}", p.check());
        // a refused grant leaves a newcomer that holds nothing out
        members[4].leave();
        assert!(!members[4].take_grant(0, &Region::empty(), true));
    }

    #[test]
    fn members_gossip_over_a_simulated_network_to_a_valid_lower_energy_partition() {
        for variant in ["pairwise", "per_agent"] {
            let (start, mut members) = team(&format!("{FIVE}\n[gossip]\nvariant = \"{variant}\""));
            let area = start.scenario.area;
            let targets = start.targets.present_positions();
            let observations: Vec<Observation> =
                targets.iter().enumerate().map(|(q, p)| Observation { target: q, position: *p }).collect();
            let mut net = SimulatedNetwork::perfect(stream_rng(7, RngStream::Network));
            let energy = |members: &[Member]| held(members, area).energy(&targets);
            let before = energy(&members);
            let mut inbox = Vec::new();
            for k in 0..60u64 {
                for m in &mut members {
                    let state = m.agent().state;
                    m.observe(k as usize, state, observations.clone());
                }
                for m in &mut members {
                    m.on_step(k, &mut net);
                    m.start_gossip(k, &mut net);
                }
                // rounds until the step's exchanges are over
                for _ in 0..8 {
                    net.end_round();
                    for m in &mut members {
                        inbox.clear();
                        net.receive(m.id(), &mut inbox);
                        for env in &inbox {
                            m.handle(env, k, &mut net);
                        }
                    }
                }
                if members.iter().all(|m| !m.exchange().busy()) {
                    let c = held(&members, area).check();
                    assert!(c.is_valid(1e-9), "{variant}, step {k}: {c:?}");
                }
            }
            let exchanges: u64 = members.iter().map(|m| m.exchange().counters.completed).sum();
            assert!(exchanges >= 10, "{variant}: {exchanges} exchanges");
            let after = energy(&members);
            assert!(after < before, "{variant}: H {before} -> {after}");
            // every member plans on its own region
            for m in &mut members {
                let (plan, centroid) = m.plan();
                assert!(!plan.inputs.is_empty(), "{variant}: agent planned nothing");
                assert!(area.contains(&centroid));
            }
        }
    }
}
