//! [`ZenohNetwork`]: the simulator's [`Network`] over Zenoh, one per agent
//! process, with the simulator's faults (loss, delay) injected on sending.

use crate::{FleetError, FleetSettings, id_in_key, wire, zerr};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use swarmtrack_core::{AgentId, Envelope, Network, NetworkKind, NetworkSettings, NetworkStats};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

/// Agent `me`'s network: `send` puts the payload, after its sequence
/// number, on `swarmtrack/<run>/agent/<to>/inbox/<me>`; `receive` takes
/// what arrived on its own inbox, the sender read from the key, and drops
/// (and counts) what fails the checks of [`crate::wire`]. A lossy kind drops each message with probability
/// `p_loss` (from the agent's own random stream); a delayed kind holds it
/// `delay` ticks ([`ZenohNetwork::set_tick`]) before putting it.
pub struct ZenohNetwork {
    session: zenoh::Session,
    settings: FleetSettings,
    me: AgentId,
    faults: NetworkSettings,
    rng: ChaCha8Rng,
    inbox: Subscriber<FifoChannelHandler<Sample>>,
    /// A message [`ZenohNetwork::wait_until`] took off the inbox, for the
    /// next `receive`.
    waiting: Option<Sample>,
    held: Vec<(u64, AgentId, Vec<u8>)>,
    tick: u64,
    stats: NetworkStats,
    /// Team size (an id at or past it is no member).
    n: usize,
    seq: wire::Sequencer,
    replays: wire::Replays,
    rejected: wire::Rejections,
}

impl ZenohNetwork {
    /// Agent `me`'s network over `session`.
    ///
    /// # Errors
    /// [`FleetError::Zenoh`] when the inbox cannot be subscribed.
    pub fn new(
        session: zenoh::Session,
        settings: &FleetSettings,
        me: AgentId,
        n: usize,
        faults: NetworkSettings,
        rng: ChaCha8Rng,
    ) -> Result<Self, FleetError> {
        let inbox = session.declare_subscriber(settings.key(&format!("agent/{me}/inbox/*"))).wait().map_err(zerr)?;
        Ok(Self {
            session,
            settings: settings.clone(),
            me,
            faults,
            rng,
            inbox,
            waiting: None,
            held: Vec::new(),
            tick: 0,
            stats: NetworkStats::default(),
            n,
            seq: wire::Sequencer::new(),
            replays: wire::Replays::new(n),
            rejected: wire::Rejections::default(),
        })
    }

    /// Time advances: messages held for delay are put once due.
    pub fn set_tick(&mut self, tick: u64) {
        self.tick = tick;
        let due: Vec<(u64, AgentId, Vec<u8>)>;
        (due, self.held) = std::mem::take(&mut self.held).into_iter().partition(|(t, _, _)| *t <= tick);
        for (_, to, payload) in due {
            self.put(to, payload);
        }
    }

    /// Counts bytes this agent put on the wire outside the exchange
    /// protocol (beacons), so the stats say all it sent.
    pub fn count_other(&mut self, bytes: usize) {
        self.stats.sent += 1;
        self.stats.bytes_sent += bytes as u64;
    }

    /// Blocks until a message is on the inbox or `until` has come;
    /// whether one is. The message stays for the next `receive`: an agent
    /// waiting for its exchange's answer wakes when it arrives, instead of
    /// polling.
    ///
    /// # Errors
    /// [`FleetError::Zenoh`] when the inbox's channel has closed.
    pub fn wait_until(&mut self, until: std::time::Instant) -> Result<bool, FleetError> {
        if self.waiting.is_some() {
            return Ok(true);
        }
        let Some(left) = until.checked_duration_since(std::time::Instant::now()) else { return Ok(false) };
        self.waiting = self.inbox.recv_timeout(left).map_err(zerr)?;
        Ok(self.waiting.is_some())
    }

    /// What the checks of [`crate::wire`] dropped of the exchange messages
    /// that arrived.
    pub fn rejected(&self) -> wire::Rejections {
        self.rejected
    }

    fn put(&mut self, to: AgentId, payload: Vec<u8>) {
        // framed with this sender's next sequence number: a receiver takes
        // only numbers past the last it took from here (no replays)
        let mut framed = self.seq.fresh().to_le_bytes().to_vec();
        framed.extend_from_slice(&payload);
        // a put fails only when the session is closing; the protocol's
        // retries treat it as a lost message
        let _ = self.session.put(self.settings.key(&format!("agent/{to}/inbox/{}", self.me)), framed).wait();
    }

    /// An arrived exchange message, checked: from a member named by the
    /// key, a frame past the last taken from it, a message within bounds.
    fn check(&mut self, sample: &Sample) -> Result<(AgentId, Vec<u8>), wire::Rejection> {
        // the sender is the last part of the key, which the router's
        // access control lets only that agent publish on
        let from = id_in_key(sample.key_expr().as_str(), "inbox").ok_or(wire::Rejection::WrongId)?;
        wire::agent(from, self.n)?;
        let bytes = sample.payload().to_bytes();
        let (seq, body) = wire::frame(&bytes)?;
        wire::exchange(body)?;
        self.replays.take(from, seq, true)?;
        Ok((from, body.to_vec()))
    }
}

impl Network for ZenohNetwork {
    fn send(&mut self, _from: AgentId, to: AgentId, payload: Vec<u8>) {
        self.stats.sent += 1;
        self.stats.bytes_sent += payload.len() as u64;
        let lossy = matches!(self.faults.kind, NetworkKind::Lossy | NetworkKind::LossyDelayed);
        if lossy && self.rng.random::<f64>() < self.faults.p_loss {
            self.stats.dropped += 1;
            return;
        }
        let delayed = matches!(self.faults.kind, NetworkKind::Delayed | NetworkKind::LossyDelayed);
        if delayed && self.faults.delay > 0 {
            self.held.push((self.tick + self.faults.delay as u64, to, payload));
            return;
        }
        self.put(to, payload);
    }

    fn receive(&mut self, to: AgentId, out: &mut Vec<Envelope>) {
        // the message a wait took off the inbox first, then the rest
        while let Some(sample) = self.waiting.take().or_else(|| self.inbox.try_recv().ok().flatten()) {
            let checked = self.check(&sample);
            let Some((from, payload)) = self.rejected.pass(checked) else { continue };
            self.stats.delivered += 1;
            self.stats.bytes_delivered += payload.len() as u64;
            out.push(Envelope { from, to, payload });
        }
    }

    fn end_round(&mut self) {}

    fn stats(&self) -> NetworkStats {
        self.stats
    }
}
