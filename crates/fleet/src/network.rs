//! [`ZenohNetwork`]: the simulator's [`Network`] over Zenoh, one per agent
//! process, with the simulator's faults (loss, delay) injected on sending.

use crate::{FleetError, FleetSettings, zerr};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use swarmtrack_core::{AgentId, Envelope, Network, NetworkKind, NetworkSettings, NetworkStats};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

/// Agent `me`'s network: `send` puts the payload, prefixed by the sender,
/// on `swarmtrack/<run>/agent/<to>/inbox`; `receive` takes what arrived on
/// its own inbox. A lossy kind drops each message with probability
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
        faults: NetworkSettings,
        rng: ChaCha8Rng,
    ) -> Result<Self, FleetError> {
        let inbox = session.declare_subscriber(settings.key(&format!("agent/{me}/inbox"))).wait().map_err(zerr)?;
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

    fn put(&self, to: AgentId, payload: Vec<u8>) {
        let mut framed = (self.me as u64).to_le_bytes().to_vec();
        framed.extend_from_slice(&payload);
        // a put fails only when the session is closing; the protocol's
        // retries treat it as a lost message
        let _ = self.session.put(self.settings.key(&format!("agent/{to}/inbox")), framed).wait();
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
        let first = self.waiting.take();
        let rest = std::iter::from_fn(|| self.inbox.try_recv().ok().flatten());
        for sample in first.into_iter().chain(rest) {
            let bytes = sample.payload().to_bytes();
            if bytes.len() < 8 {
                continue;
            }
            let mut from = [0u8; 8];
            from.copy_from_slice(&bytes[..8]);
            self.stats.delivered += 1;
            self.stats.bytes_delivered += (bytes.len() - 8) as u64;
            out.push(Envelope { from: u64::from_le_bytes(from) as AgentId, to, payload: bytes[8..].to_vec() });
        }
    }

    fn end_round(&mut self) {}

    fn stats(&self) -> NetworkStats {
        self.stats
    }
}
