//! How agents talk: a [`Network`] carries serde-encoded messages between
//! agents, and counts what it carries.
//!
//! The in-process [`SimulatedNetwork`] is perfect, lossy (each message
//! dropped independently with probability `p_loss`), delayed (delivered `d`
//! time steps later than on a perfect network), or both. Time advances in
//! communication rounds, `rounds_per_step` of them per time step: a message
//! sent in one round is delivered at the next round (perfect), or at that
//! round `d` steps later (delayed).
//!
//! The agent code that uses a network never knows which implementation it
//! talks to; a multi-process run swaps in another one.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};

/// An agent's identity.
pub type AgentId = usize;

/// One message in transit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Envelope {
    /// Sender.
    pub from: AgentId,
    /// Receiver.
    pub to: AgentId,
    /// The serde encoding of the message.
    pub payload: Vec<u8>,
}

/// What a network has carried so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct NetworkStats {
    /// Messages handed to the network.
    pub sent: u64,
    /// Messages handed to their receiver.
    pub delivered: u64,
    /// Messages lost.
    pub dropped: u64,
    /// Bytes handed to the network (sum of payload lengths).
    pub bytes_sent: u64,
    /// Bytes delivered.
    pub bytes_delivered: u64,
}

impl std::ops::Sub for NetworkStats {
    type Output = NetworkStats;
    fn sub(self, o: NetworkStats) -> NetworkStats {
        NetworkStats {
            sent: self.sent - o.sent,
            delivered: self.delivered - o.delivered,
            dropped: self.dropped - o.dropped,
            bytes_sent: self.bytes_sent - o.bytes_sent,
            bytes_delivered: self.bytes_delivered - o.bytes_delivered,
        }
    }
}

/// Carries messages between agents.
pub trait Network: Send {
    /// Hands a message to the network.
    fn send(&mut self, from: AgentId, to: AgentId, payload: Vec<u8>);

    /// Moves every message due for `to` by now into `out` (appended).
    fn receive(&mut self, to: AgentId, out: &mut Vec<Envelope>);

    /// Ends the current communication round.
    fn end_round(&mut self);

    /// What the network has carried so far.
    fn stats(&self) -> NetworkStats;
}

/// Which in-process network a scenario uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NetworkKind {
    /// Every message delivered at the next round.
    #[default]
    Perfect,
    /// Each message dropped independently with probability `p_loss`.
    Lossy,
    /// Every message delivered `delay` steps late.
    Delayed,
    /// Both lossy and delayed.
    LossyDelayed,
}

/// The `[network]` table of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkSettings {
    /// Kind of network.
    pub kind: NetworkKind,
    /// Loss probability (lossy kinds).
    pub p_loss: f64,
    /// Delay in time steps (delayed kinds).
    pub delay: usize,
    /// Communication rounds per time step (3 let an offer, its answer and
    /// the confirmation all arrive within one step on a perfect network).
    pub rounds_per_step: usize,
}

impl Default for NetworkSettings {
    fn default() -> Self {
        Self { kind: NetworkKind::Perfect, p_loss: 0.0, delay: 0, rounds_per_step: 3 }
    }
}

impl NetworkSettings {
    /// # Errors
    /// A [`crate::ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), crate::ConfigError> {
        crate::error::finite("p_loss", self.p_loss)?;
        if !(0.0..=1.0).contains(&self.p_loss) {
            return Err(crate::ConfigError::new("p_loss", format!("must be in [0, 1], got {}", self.p_loss)));
        }
        if self.p_loss >= 1.0 && matches!(self.kind, NetworkKind::Lossy | NetworkKind::LossyDelayed) {
            return Err(crate::ConfigError::new(
                "p_loss",
                "must be below 1 (a network that loses everything cannot converge)",
            ));
        }
        if self.delay > 1000 {
            return Err(crate::ConfigError::new("delay", format!("must be at most 1000 steps, got {}", self.delay)));
        }
        if self.rounds_per_step == 0 || self.rounds_per_step > 100 {
            return Err(crate::ConfigError::new("rounds_per_step", "must be in 1..=100"));
        }
        Ok(())
    }

    /// Loss probability actually applied.
    pub fn loss(&self) -> f64 {
        match self.kind {
            NetworkKind::Lossy | NetworkKind::LossyDelayed => self.p_loss,
            _ => 0.0,
        }
    }

    /// Delay in steps actually applied.
    pub fn steps_late(&self) -> usize {
        match self.kind {
            NetworkKind::Delayed | NetworkKind::LossyDelayed => self.delay,
            _ => 0,
        }
    }
}

/// The in-process network (perfect, lossy, delayed).
pub struct SimulatedNetwork {
    p_loss: f64,
    delay_rounds: u64,
    round: u64,
    /// Per receiver, `(due round, envelope)` in sending order (all delays
    /// are equal, so due rounds never decrease along a queue).
    queues: HashMap<AgentId, VecDeque<(u64, Envelope)>>,
    rng: ChaCha8Rng,
    stats: NetworkStats,
}

impl SimulatedNetwork {
    /// A network with `settings`, drawing losses from `rng`.
    pub fn new(settings: &NetworkSettings, rng: ChaCha8Rng) -> Self {
        Self {
            p_loss: settings.loss(),
            delay_rounds: (settings.steps_late() * settings.rounds_per_step) as u64,
            round: 0,
            queues: HashMap::new(),
            rng,
            stats: NetworkStats::default(),
        }
    }

    /// A perfect network.
    pub fn perfect(rng: ChaCha8Rng) -> Self {
        Self::new(&NetworkSettings::default(), rng)
    }

    /// Messages in transit.
    pub fn in_transit(&self) -> usize {
        self.queues.values().map(VecDeque::len).sum()
    }
}

impl Network for SimulatedNetwork {
    fn send(&mut self, from: AgentId, to: AgentId, payload: Vec<u8>) {
        self.stats.sent += 1;
        self.stats.bytes_sent += payload.len() as u64;
        if self.p_loss > 0.0 && self.rng.random::<f64>() < self.p_loss {
            self.stats.dropped += 1;
            return;
        }
        let due = self.round + 1 + self.delay_rounds;
        self.queues.entry(to).or_default().push_back((due, Envelope { from, to, payload }));
    }

    fn receive(&mut self, to: AgentId, out: &mut Vec<Envelope>) {
        let Some(q) = self.queues.get_mut(&to) else { return };
        while q.front().is_some_and(|(due, _)| *due <= self.round) {
            let (_, env) = q.pop_front().expect("checked");
            self.stats.delivered += 1;
            self.stats.bytes_delivered += env.payload.len() as u64;
            out.push(env);
        }
    }

    fn end_round(&mut self) {
        self.round += 1;
    }

    fn stats(&self) -> NetworkStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{RngStream, stream_rng};

    #[test]
    fn perfect_network_delivers_next_round() {
        let mut n = SimulatedNetwork::perfect(stream_rng(1, RngStream::Network));
        n.send(0, 1, vec![1, 2, 3]);
        let mut out = Vec::new();
        n.receive(1, &mut out);
        assert!(out.is_empty(), "not before the round ends");
        n.end_round();
        n.receive(0, &mut out);
        assert!(out.is_empty(), "not to another agent");
        n.receive(1, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(n.stats().bytes_delivered, 3);
    }

    #[test]
    fn lossy_network_drops_about_p_loss() {
        let s = NetworkSettings { kind: NetworkKind::Lossy, p_loss: 0.3, ..Default::default() };
        let mut n = SimulatedNetwork::new(&s, stream_rng(1, RngStream::Network));
        for _ in 0..10_000 {
            n.send(0, 1, vec![0]);
        }
        let st = n.stats();
        assert!((st.dropped as f64 / 10_000.0 - 0.3).abs() < 0.02, "{st:?}");
        assert_eq!(st.sent, 10_000);
    }

    #[test]
    fn delayed_network_delivers_steps_later() {
        let s = NetworkSettings { kind: NetworkKind::Delayed, delay: 2, rounds_per_step: 3, ..Default::default() };
        let mut n = SimulatedNetwork::new(&s, stream_rng(1, RngStream::Network));
        n.send(0, 1, vec![7]);
        let mut out = Vec::new();
        for round in 0..7 {
            n.end_round();
            n.receive(1, &mut out);
            if round < 6 {
                assert!(out.is_empty(), "delivered early at round {round}");
            }
        }
        assert_eq!(out.len(), 1);
    }

    #[test]
    fn bad_settings_name_the_field() {
        let s = NetworkSettings { p_loss: 1.5, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "p_loss");
        let s = NetworkSettings { rounds_per_step: 0, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "rounds_per_step");
    }
}
