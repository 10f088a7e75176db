//! The pairwise exchange (6.14) as a protocol that survives a lossy,
//! delayed network.
//!
//! No protocol over a lossy link can make an update happen for both agents
//! or for neither. This one never leaves a gap (a piece of `Q` in no
//! region), only temporary overlaps (pieces in two regions, a target tracked
//! twice), which vanish once messages get through:
//!
//! ```text
//! initiator i                          responder j
//!   Offer(id, c_i, w_i, v_i)   ---->   computes the split of v_i ∪ v_j,
//!                                      takes in its gains at once
//!                                      (holds v_j ∪ gains_j)
//!   computes the same split    <----   Answer(id, c_j, w_j, v_j)
//!   becomes v_i' (its loss is
//!   already held by j)
//!   Confirm(id)                ---->   gives up its loss: becomes v_j'
//! ```
//!
//! Both sides compute the split from the same inputs (the regions as they
//! travel in the messages), so they agree bit for bit. An agent takes part
//! in one exchange at a time and answers any other offer with `Decline`.
//! Lost messages are retried: the initiator resends its offer every
//! `retry_after` steps (at most `max_attempts` times, then it aborts), the
//! responder resends its answer until it hears `Confirm` or `Cancel`. An
//! initiator answers a late `Answer` of a completed exchange with `Confirm`
//! and of an aborted one with `Cancel`, on which the responder gives its
//! gains back. A responder ignores an offer it has already served.
//!
//! The same agent code runs over any [`Network`].

use crate::partition::{eps_for, initiator_split, region_centroid, responder_split};
use crate::region::Region;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{AgentId, Area, Envelope, Network, Vec2};

/// The messages of the exchange protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExchangeMessage {
    /// Start of an exchange: the initiator's centroid, power weight and
    /// region.
    Offer {
        /// Initiator's exchange number.
        id: u64,
        /// `C(v_i)`.
        centroid: [f64; 2],
        /// Power weight `w_i`.
        weight: f64,
        /// `v_i` as convex rings.
        region: Vec<Vec<[f64; 2]>>,
    },
    /// The responder's side: its centroid, weight and region before the
    /// split.
    Answer {
        /// The exchange.
        id: u64,
        /// `C(v_j)`.
        centroid: [f64; 2],
        /// Power weight `w_j`.
        weight: f64,
        /// `v_j` as convex rings.
        region: Vec<Vec<[f64; 2]>>,
    },
    /// The initiator has taken its new region: the responder may give up
    /// its loss.
    Confirm {
        /// The exchange.
        id: u64,
    },
    /// The initiator aborted: the responder gives its gains back.
    Cancel {
        /// The exchange.
        id: u64,
    },
    /// The responder is busy.
    Decline {
        /// The exchange.
        id: u64,
    },
}

impl ExchangeMessage {
    /// The serde (JSON) encoding.
    pub fn encode(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }

    /// Decodes a payload; `None` for anything that is not a message.
    pub fn decode(payload: &[u8]) -> Option<Self> {
        serde_json::from_slice(payload).ok()
    }
}

/// Retry settings of the protocol.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolSettings {
    /// Steps without a reply before a message is sent again.
    pub retry_after: u64,
    /// Offers an initiator sends before it aborts.
    pub max_attempts: u32,
}

impl Default for ProtocolSettings {
    fn default() -> Self {
        Self { retry_after: 1, max_attempts: 8 }
    }
}

impl ProtocolSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.retry_after == 0 {
            return Err(ConfigError::new("retry_after", "must be at least 1 step"));
        }
        if self.max_attempts == 0 {
            return Err(ConfigError::new("max_attempts", "must be at least 1"));
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
enum State {
    Idle,
    Offering {
        peer: AgentId,
        id: u64,
        /// The region as offered (decoded form), centroid and weight.
        region: Region,
        centroid: Vec2,
        weight: f64,
        payload: Vec<u8>,
        since: u64,
        attempts: u32,
    },
    Answering {
        peer: AgentId,
        id: u64,
        old: Region,
        held: Region,
        new: Region,
        payload: Vec<u8>,
        since: u64,
    },
}

/// Counters of one agent's exchanges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ExchangeCounters {
    /// Exchanges completed as initiator (each an applied (6.14)).
    pub completed: u64,
    /// Exchanges aborted as initiator (no answer after `max_attempts`).
    pub aborted: u64,
    /// Offers declined by a busy responder.
    pub declined: u64,
}

/// One agent of the assignment layer: its region and its side of the
/// exchange protocol.
#[derive(Debug, Clone)]
pub struct ExchangeAgent {
    /// The agent's identity.
    pub id: AgentId,
    /// Power weight of its region.
    pub weight: f64,
    /// Its region when no exchange holds extra pieces.
    region: Region,
    state: State,
    seq: u64,
    /// Per peer, the last exchange completed as initiator. Exchanges with one
    /// peer complete in order and a peer answering one exchange declines the
    /// next, so a late answer of a completed exchange always carries this
    /// number; any other late answer is of an aborted one.
    completed: HashMap<AgentId, u64>,
    /// Per initiator, the last exchange served as responder.
    served: HashMap<AgentId, u64>,
    settings: ProtocolSettings,
    area: Area,
    /// Counters.
    pub counters: ExchangeCounters,
    /// Per peer of an exchange this agent completed as initiator, the
    /// peer's region after it, and whether its pieces are still to be
    /// merged ([`ExchangeAgent::known`] merges them when asked: the agent
    /// itself never reads it).
    known: HashMap<AgentId, (Region, bool)>,
}

// so that a step of gossip runs on protocol states kept alone or inside
// their agents alike (`gossip::step_agents`)
impl AsRef<ExchangeAgent> for ExchangeAgent {
    fn as_ref(&self) -> &ExchangeAgent {
        self
    }
}

impl AsMut<ExchangeAgent> for ExchangeAgent {
    fn as_mut(&mut self) -> &mut ExchangeAgent {
        self
    }
}

impl ExchangeAgent {
    /// Agent `id` owning `region` of `area`.
    pub fn new(id: AgentId, region: Region, weight: f64, area: Area, settings: ProtocolSettings) -> Self {
        Self {
            id,
            weight,
            region,
            state: State::Idle,
            seq: 0,
            completed: HashMap::new(),
            served: HashMap::new(),
            settings,
            area,
            counters: ExchangeCounters::default(),
            known: HashMap::new(),
        }
    }

    /// What this agent knows of `peer`'s region: the region the peer took
    /// in their last exchange that this agent completed as initiator (as
    /// the peer computed it), or the one it sent when the split did not
    /// apply; `None` before any.
    pub fn known(&self, peer: AgentId) -> Option<Region> {
        let (region, unmerged) = self.known.get(&peer)?;
        let mut region = region.clone();
        if *unmerged {
            region.merge_pieces(eps_for(&self.area));
        }
        Some(region)
    }

    /// The region the agent holds now (its own plus, while it answers an
    /// exchange, the gains it has taken in).
    pub fn held(&self) -> &Region {
        match &self.state {
            State::Answering { held, .. } => held,
            _ => &self.region,
        }
    }

    /// A short description of the protocol state (for traces and debugging).
    pub fn describe(&self) -> String {
        match &self.state {
            State::Idle => "idle".into(),
            State::Offering { peer, id, attempts, .. } => format!("offering to {peer} (#{id}, attempt {attempts})"),
            State::Answering { peer, id, .. } => format!("answering {peer} (#{id})"),
        }
    }

    /// Whether the agent is in an exchange.
    pub fn busy(&self) -> bool {
        !matches!(self.state, State::Idle)
    }

    /// The peer of the exchange in progress, if any.
    pub fn peer(&self) -> Option<AgentId> {
        match &self.state {
            State::Idle => None,
            State::Offering { peer, .. } | State::Answering { peer, .. } => Some(*peer),
        }
    }

    /// The last exchange this agent served as responder for `initiator`
    /// (its number), if any.
    pub fn last_served(&self, initiator: AgentId) -> Option<u64> {
        self.served.get(&initiator).copied()
    }

    /// Whether the agent holds pieces it may still give up (an overlap).
    pub fn holds_overlap(&self) -> bool {
        matches!(self.state, State::Answering { .. })
    }

    /// Replaces the region (departures, arrivals); any exchange in progress
    /// is dropped.
    pub fn reset_region(&mut self, region: Region) {
        self.region = region;
        self.state = State::Idle;
    }

    fn send(&self, net: &mut dyn Network, to: AgentId, msg: &ExchangeMessage) {
        net.send(self.id, to, msg.encode());
    }

    /// Starts an exchange with `peer` (ignored when busy). `observed`: the
    /// measured target positions this agent sees (its centroid comes from
    /// those inside its region).
    pub fn start(&mut self, peer: AgentId, observed: &[Vec2], step: u64, net: &mut dyn Network) -> bool {
        if self.busy() || peer == self.id {
            return false;
        }
        self.seq += 1;
        let centroid = self.centroid(observed);
        let rings = self.region.to_rings();
        let region = Region::from_rings(&rings);
        let msg = ExchangeMessage::Offer {
            id: self.seq,
            centroid: [centroid.x, centroid.y],
            weight: self.weight,
            region: rings,
        };
        let payload = msg.encode();
        net.send(self.id, peer, payload.clone());
        self.state = State::Offering {
            peer,
            id: self.seq,
            region,
            centroid,
            weight: self.weight,
            payload,
            since: step,
            attempts: 1,
        };
        true
    }

    fn centroid(&self, observed: &[Vec2]) -> Vec2 {
        region_centroid(&self.region, observed, eps_for(&self.area)).unwrap_or_else(|| self.area.centre())
    }

    /// Retries due at the start of `step`.
    pub fn on_step(&mut self, step: u64, net: &mut dyn Network) {
        let retry = self.settings.retry_after;
        let max = self.settings.max_attempts;
        match &mut self.state {
            State::Offering { payload, since, attempts, peer, .. } if step >= *since + retry => {
                if *attempts >= max {
                    self.counters.aborted += 1;
                    self.state = State::Idle;
                } else {
                    *attempts += 1;
                    *since = step;
                    net.send(self.id, *peer, payload.clone());
                }
            }
            State::Answering { peer, payload, since, .. } if step >= *since + retry => {
                *since = step;
                net.send(self.id, *peer, payload.clone());
            }
            _ => {}
        }
    }

    /// Handles one delivered message.
    pub fn handle(&mut self, env: &Envelope, observed: &[Vec2], step: u64, net: &mut dyn Network) {
        let Some(msg) = ExchangeMessage::decode(&env.payload) else { return };
        let from = env.from;
        match msg {
            ExchangeMessage::Offer { id, centroid, weight, region } => {
                self.on_offer(from, id, centroid, weight, &region, observed, step, net)
            }
            ExchangeMessage::Answer { id, centroid, weight, region } => {
                self.on_answer(from, id, centroid, weight, &region, net)
            }
            ExchangeMessage::Confirm { id } => {
                if let State::Answering { peer, id: cur, new, .. } = &self.state
                    && *peer == from
                    && *cur == id
                {
                    self.region = new.clone();
                    self.state = State::Idle;
                }
            }
            ExchangeMessage::Cancel { id } => {
                if let State::Answering { peer, id: cur, old, .. } = &self.state
                    && *peer == from
                    && *cur == id
                {
                    self.region = old.clone();
                    self.state = State::Idle;
                }
            }
            ExchangeMessage::Decline { id } => {
                if let State::Offering { peer, id: cur, .. } = &self.state
                    && *peer == from
                    && *cur == id
                {
                    self.counters.declined += 1;
                    self.state = State::Idle;
                }
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn on_offer(
        &mut self,
        from: AgentId,
        id: u64,
        centroid: [f64; 2],
        weight: f64,
        rings: &[Vec<[f64; 2]>],
        observed: &[Vec2],
        step: u64,
        net: &mut dyn Network,
    ) {
        if self.served.get(&from).is_some_and(|last| id < *last) {
            return; // stale duplicate of an exchange already served
        }
        match &self.state {
            State::Answering { peer, id: cur, payload, .. } if *peer == from && *cur == id => {
                net.send(self.id, from, payload.clone()); // duplicate offer: the answer was lost
                return;
            }
            State::Idle if self.served.get(&from) != Some(&id) => {}
            State::Idle => return, // served and finished
            _ => {
                self.send(net, from, &ExchangeMessage::Decline { id });
                return;
            }
        }
        let theirs = Region::from_rings(rings);
        let cj = Vec2::new(centroid[0], centroid[1]);
        let mine_rings = self.region.to_rings();
        let mine = Region::from_rings(&mine_rings);
        let ci = self.centroid(observed);
        // the initiator is `i` in (6.14): same argument order on both sides
        // only the responder's half and gains: the initiator computes its own
        let split = responder_split(&theirs, &cj, weight, &mine, &ci, self.weight, &self.area);
        let answer = ExchangeMessage::Answer { id, centroid: [ci.x, ci.y], weight: self.weight, region: mine_rings };
        let payload = answer.encode();
        net.send(self.id, from, payload.clone());
        self.served.insert(from, id);
        let (held, new) = match split {
            Some((vj, gains_j)) => (mine.union_disjoint(&gains_j), vj),
            None => (mine.clone(), mine.clone()),
        };
        self.state = State::Answering { peer: from, id, old: mine, held, new, payload, since: step };
    }

    fn on_answer(
        &mut self,
        from: AgentId,
        id: u64,
        centroid: [f64; 2],
        weight: f64,
        rings: &[Vec<[f64; 2]>],
        net: &mut dyn Network,
    ) {
        if let State::Offering { peer, id: cur, region, centroid: ci, weight: wi, .. } = &self.state
            && *peer == from
            && *cur == id
        {
            let theirs = Region::from_rings(rings);
            let cj = Vec2::new(centroid[0], centroid[1]);
            // the new region; the peer's only as far as `known` needs it,
            // the gains are the responder's
            if let Some((vi, vj)) = initiator_split(region, ci, *wi, &theirs, &cj, weight, &self.area) {
                self.region = vi;
                self.known.insert(from, (vj, true));
            } else {
                self.known.insert(from, (theirs, false));
            }
            self.completed.insert(from, id);
            self.counters.completed += 1;
            self.state = State::Idle;
            self.send(net, from, &ExchangeMessage::Confirm { id });
            return;
        }
        if self.completed.get(&from) == Some(&id) {
            self.send(net, from, &ExchangeMessage::Confirm { id });
        } else {
            self.send(net, from, &ExchangeMessage::Cancel { id });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::partition::Partition;
    use rand::SeedableRng;
    use swarmtrack_core::SimulatedNetwork;

    #[test]
    fn the_initiator_knows_the_region_its_peer_took() {
        let q = Area::default();
        let g: Vec<Vec2> =
            (0..9).map(|k| Vec2::new(15.0 + 35.0 * (k % 3) as f64, 15.0 + 35.0 * (k / 3) as f64)).collect();
        let p = Partition::voronoi(&q, &g);
        let mut agents: Vec<ExchangeAgent> =
            (0..9).map(|i| ExchangeAgent::new(i, p.regions[i].clone(), 0.0, q, ProtocolSettings::default())).collect();
        // the centre's targets lie left of its generator, its right
        // neighbour's right of its own: the border between them moves left
        // and the neighbour takes a strip of the centre's cell
        let mut observed = vec![Vec::new(); 9];
        observed[4] = vec![Vec2::new(38.0, 45.0), Vec2::new(42.0, 55.0)];
        observed[5] = vec![Vec2::new(90.0, 50.0)];
        let mut net = SimulatedNetwork::perfect(rand_chacha::ChaCha8Rng::seed_from_u64(3));
        assert!(agents[4].known(5).is_none());
        assert!(agents[4].start(5, &observed[4], 0, &mut net));
        let mut inbox = Vec::new();
        for round in 0..8 {
            net.end_round();
            for i in 0..9 {
                inbox.clear();
                net.receive(i, &mut inbox);
                for env in &inbox {
                    agents[i].handle(env, &observed[i], round, &mut net);
                }
            }
        }
        assert!(agents.iter().all(|a| !a.busy()), "{} / {}", agents[4].describe(), agents[5].describe());
        assert_eq!(agents[4].counters.completed, 1);
        assert_ne!(agents[5].held(), &p.regions[5], "the border moved");
        // the split left the peer's region in pieces that it merged
        let (unmerged, _) = &agents[4].known[&5];
        assert!(unmerged.piece_count() > agents[5].held().piece_count(), "{}", unmerged.piece_count());
        assert_eq!(agents[4].known(5).as_ref(), Some(agents[5].held()));
    }
}
