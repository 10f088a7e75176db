//! Gossip assignment: Algorithm 2 (one random neighbour pair starts an
//! exchange per step) and Algorithm 5 (each agent starts one with
//! probability `p_gossip` with a uniformly chosen neighbour), every exchange
//! run by the loss-tolerant protocol of [`crate::exchange`] over a
//! [`Network`].

use crate::exchange::{ExchangeAgent, ProtocolSettings};
use crate::partition::{NeighbourCache, Partition};
use crate::{AssignContext, AssignmentAlgorithm, ExchangeStats};
use rand::Rng;
use serde::{Deserialize, Serialize};
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{Envelope, Network};

/// Which gossip rule starts exchanges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GossipVariant {
    /// Algorithm 2: exactly one random neighbour pair (both idle) starts an
    /// exchange per step.
    Pairwise,
    /// Algorithm 5: each idle agent starts one with probability `p_gossip`
    /// with a uniformly chosen neighbour.
    #[default]
    PerAgent,
}

/// The `[gossip]` table of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct GossipSettings {
    /// Algorithm 2 or 5.
    pub variant: GossipVariant,
    /// Probability that an agent starts an exchange in a step (Algorithm 5);
    /// `None` means `1 / n`.
    pub p_gossip: Option<f64>,
    /// Retries of the exchange protocol.
    pub protocol: ProtocolSettings,
}

/// Algorithm 5's choice for one agent and step: with probability `p` a
/// neighbour drawn uniformly, else none (also none without neighbours).
/// Two numbers are drawn whatever the outcome, so the stream does not
/// depend on the protocol's timing. The simulator's gossip and a fleet
/// agent both choose with it.
pub fn pick_peer<R: Rng + ?Sized>(rng: &mut R, p: f64, neighbours: &[usize]) -> Option<usize> {
    let go = rng.random::<f64>() < p;
    let pick = rng.random::<f64>();
    (go && !neighbours.is_empty())
        .then(|| neighbours[((pick * neighbours.len() as f64) as usize).min(neighbours.len() - 1)])
}

/// Where Algorithm 5's choice of agent `i` at step `k` draws in the
/// scenario's assignment stream ([`swarmtrack_core::rng::RngStream::Assignment`])
/// of a team of `n`, in 32-bit words: the simulator's gossip makes
/// [`pick_peer`]'s two draws (four words) for every agent of the team, in
/// agent order, every step, and nothing else draws from that stream. A
/// fleet agent sets its copy of the stream there, so it chooses as the
/// simulator's agent does on the same neighbours.
pub fn per_agent_draw_position(k: u64, n: usize, i: usize) -> u128 {
    (u128::from(k) * n as u128 + i as u128) * 4
}

impl GossipSettings {
    /// Algorithm 5's probability for a team of `members`: `p_gossip`, or
    /// `1 / n` by default.
    pub fn start_probability(&self, members: usize) -> f64 {
        self.p_gossip.unwrap_or(1.0 / members.max(1) as f64)
    }
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(p) = self.p_gossip
            && !(p.is_finite() && (0.0..=1.0).contains(&p))
        {
            return Err(ConfigError::new("p_gossip", format!("must be in [0, 1], got {p}")));
        }
        self.protocol.validate().map_err(|e| e.within("protocol"))
    }
}

/// Gossip over a network; the agents' regions are written back into the
/// partition after every step (a region that holds gains of an unfinished
/// exchange overlaps its peer's).
pub struct GossipAssignment {
    settings: GossipSettings,
    network: Box<dyn Network>,
    rounds_per_step: usize,
    agents: Vec<ExchangeAgent>,
    /// Who is in the team (all, until a departure says otherwise).
    active: Vec<bool>,
    step: u64,
    inbox: Vec<Envelope>,
    /// The neighbour pairs, tested again only where a region changed.
    neighbours: NeighbourCache,
}

impl GossipAssignment {
    /// Gossip with `settings` over `network`, `rounds_per_step` communication
    /// rounds per time step.
    pub fn new(settings: GossipSettings, network: Box<dyn Network>, rounds_per_step: usize) -> Self {
        Self {
            settings,
            network,
            rounds_per_step: rounds_per_step.max(1),
            agents: Vec::new(),
            active: Vec::new(),
            neighbours: NeighbourCache::default(),
            step: 0,
            inbox: Vec::new(),
        }
    }

    /// The agents (their regions and protocol states).
    pub fn agents(&self) -> &[ExchangeAgent] {
        &self.agents
    }

    /// Mutable access to the agents (departures and arrivals).
    pub fn agents_mut(&mut self) -> &mut Vec<ExchangeAgent> {
        &mut self.agents
    }

    /// Whether no exchange is in progress (every region is settled).
    pub fn settled(&self) -> bool {
        self.agents.iter().all(|a| !a.busy())
    }

    /// The network's counters.
    pub fn network_stats(&self) -> swarmtrack_core::NetworkStats {
        self.network.stats()
    }

    fn ensure_agents(&mut self, partition: &Partition, weights: &[f64]) {
        if self.agents.len() != partition.len() {
            self.agents = partition
                .regions
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    ExchangeAgent::new(
                        i,
                        r.clone(),
                        weights.get(i).copied().unwrap_or(0.0),
                        partition.area,
                        self.settings.protocol,
                    )
                })
                .collect();
        }
        self.active.resize(self.agents.len(), true);
    }
}

impl GossipVariant {
    /// The algorithm's name, as a record names the assignment layer.
    pub fn algorithm_name(self) -> &'static str {
        match self {
            GossipVariant::Pairwise => "gossip (Algorithm 2)",
            GossipVariant::PerAgent => "gossip (Algorithm 5)",
        }
    }
}

/// One step of Algorithm 2 or 5 (`settings.variant`) on the protocol
/// states `agents` over `net`: the protocol's timers, the step's starts
/// (drawn from `ctx.rng` over the neighbour pairs `pairs` of the partition
/// the agents hold), then `rounds_per_step` rounds of messages (at least one); an agent
/// out of the team (`active`) starts nothing and answers nothing. The
/// states may be kept by [`GossipAssignment`] or each by its own agent (a
/// simulator's team of members): the step is the same. What it exchanged,
/// counted from the network's and the agents' counters.
#[allow(clippy::too_many_arguments)]
pub fn step_agents<A: AsRef<ExchangeAgent> + AsMut<ExchangeAgent>>(
    settings: &GossipSettings,
    net: &mut dyn Network,
    rounds_per_step: usize,
    agents: &mut [A],
    active: &[bool],
    pairs: &[(usize, usize)],
    ctx: &mut AssignContext<'_>,
    step: u64,
    inbox: &mut Vec<Envelope>,
) -> ExchangeStats {
    let before = net.stats();
    let completed = |agents: &[A]| -> u64 { agents.iter().map(|a| a.as_ref().counters.completed).sum() };
    let completed_before = completed(agents);
    let busy = |agents: &[A], i: usize| agents[i].as_ref().busy();
    for a in agents.iter_mut() {
        a.as_mut().on_step(step, net);
    }
    match settings.variant {
        GossipVariant::Pairwise => {
            let idle: Vec<(usize, usize)> =
                pairs.iter().copied().filter(|&(i, j)| !busy(agents, i) && !busy(agents, j)).collect();
            if !idle.is_empty() {
                let (i, j) = idle[ctx.rng.random_range(0..idle.len())];
                let (a, b) = if ctx.rng.random::<bool>() { (i, j) } else { (j, i) };
                agents[a].as_mut().start(b, &ctx.observations[a], step, net);
            }
        }
        GossipVariant::PerAgent => {
            let n = agents.len();
            let members = active.iter().filter(|a| **a).count();
            let p = settings.start_probability(members);
            let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
            for &(i, j) in pairs {
                neighbours[i].push(j);
                neighbours[j].push(i);
            }
            for i in 0..n {
                if let Some(j) = pick_peer(ctx.rng, p, &neighbours[i])
                    && active[i]
                    && !busy(agents, i)
                {
                    agents[i].as_mut().start(j, &ctx.observations[i], step, net);
                }
            }
        }
    }
    for _ in 0..rounds_per_step.max(1) {
        net.end_round();
        for i in 0..agents.len() {
            inbox.clear();
            net.receive(i, inbox);
            if !active[i] {
                continue; // out of the team: its radio is off
            }
            for env in inbox.iter() {
                agents[i].as_mut().handle(env, &ctx.observations[i], step, net);
            }
        }
    }
    let after = net.stats();
    ExchangeStats {
        exchanges: (completed(agents) - completed_before) as usize,
        messages: (after.sent - before.sent) as usize,
        bytes: (after.bytes_sent - before.bytes_sent) as usize,
    }
}

/// After a membership change ([`AssignmentAlgorithm::membership_changed`]):
/// the agents whose region was replaced (`changed`), every agent in an
/// exchange with one of them, and every agent out of the team drop their
/// exchange and start again from the partition's region (what they held,
/// overlaps included, so no gap opens; an overlap left behind goes at the
/// pair's next exchange).
pub fn restart_changed<A: AsRef<ExchangeAgent> + AsMut<ExchangeAgent>>(
    agents: &mut [A],
    partition: &Partition,
    changed: &[usize],
    active: &[bool],
) {
    for (i, a) in agents.iter_mut().enumerate() {
        let touched = changed.contains(&i) || a.as_ref().peer().is_some_and(|p| changed.contains(&p));
        if touched || !active[i] {
            a.as_mut().reset_region(partition.regions[i].clone());
        }
    }
}

impl AssignmentAlgorithm for GossipAssignment {
    fn name(&self) -> &'static str {
        self.settings.variant.algorithm_name()
    }

    fn step(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        self.ensure_agents(partition, ctx.weights);
        // the neighbour sets, an input of Algorithms 2 and 5
        let pairs = self.neighbours.neighbours(partition).to_vec();
        let stats = step_agents(
            &self.settings,
            self.network.as_mut(),
            self.rounds_per_step,
            &mut self.agents,
            &self.active,
            &pairs,
            ctx,
            self.step,
            &mut self.inbox,
        );
        for (r, a) in partition.regions.iter_mut().zip(&self.agents) {
            // most regions are as they were: no copy for them
            if r != a.held() {
                r.clone_from(a.held());
            }
        }
        self.step += 1;
        stats
    }

    /// Agents whose region was replaced, and every agent in an exchange
    /// with one of them, start again from the partition's region
    /// ([`restart_changed`]). Agents out of the team stop answering.
    fn membership_changed(&mut self, partition: &Partition, changed: &[usize], active: &[bool]) {
        self.active.clear();
        self.active.extend((0..partition.len()).map(|i| active.get(i).copied().unwrap_or(true)));
        if self.agents.len() != partition.len() {
            return; // not started: the first step reads the partition
        }
        restart_changed(&mut self.agents, partition, changed, &self.active);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmtrack_core::rng::{RngStream, stream_rng};
    use swarmtrack_core::{Area, NetworkSettings, SimulatedNetwork, Vec2};

    #[test]
    fn algorithm_5_draws_where_a_fleet_agent_expects() {
        let area = Area { e_min: 0.0, e_max: 100.0, n_min: 0.0, n_max: 100.0 };
        let sites: Vec<Vec2> =
            (0..6).map(|i| Vec2::new(10.0 + 15.0 * i as f64, 20.0 + 11.0 * (i % 3) as f64)).collect();
        let mut partition = Partition::voronoi(&area, &sites);
        let observations: Vec<Vec<Vec2>> = sites.iter().map(|s| vec![*s + Vec2::new(3.0, 4.0)]).collect();
        let weights = vec![0.0; sites.len()];
        let net = SimulatedNetwork::new(&NetworkSettings::default(), stream_rng(1, RngStream::Network));
        let settings = GossipSettings { p_gossip: Some(0.5), ..GossipSettings::default() };
        let mut gossip = GossipAssignment::new(settings, Box::new(net), 1);
        let mut rng = stream_rng(7, RngStream::Assignment);
        for k in 0..10u64 {
            assert_eq!(rng.get_word_pos(), per_agent_draw_position(k, sites.len(), 0), "k = {k}");
            let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            gossip.step(&mut partition, &mut ctx);
        }
        // and a fleet agent's own copy draws what the simulator drew
        let mut ours = stream_rng(7, RngStream::Assignment);
        ours.set_word_pos(per_agent_draw_position(3, sites.len(), 2));
        let mut theirs = stream_rng(7, RngStream::Assignment);
        for _ in 0..(3 * sites.len() + 2) {
            pick_peer(&mut theirs, 0.5, &[1, 2, 3]);
        }
        assert_eq!(pick_peer(&mut ours, 0.5, &[1, 2, 3]), pick_peer(&mut theirs, 0.5, &[1, 2, 3]));
    }
}
