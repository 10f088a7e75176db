//! `swarmtrack fleet relay`: a UDP relay that loses and delays datagrams,
//! for running a fleet over links that fail below the middleware. The
//! fleet's links with certificates are QUIC, so every packet of a run
//! (handshakes, data, acknowledgements, retransmissions) is a datagram
//! the relay can drop or hold back.
//!
//! Clients send to the relay's `listen` address. The relay keeps one
//! upstream socket per client address, so the server sees each client as
//! its own peer. Each datagram, in either direction, is dropped with
//! probability `loss` (a draw of a stream seeded by `seed`) or sent on
//! `delay` later. The relay stops by itself after `lifetime`.

use crate::FleetError;
use rand::{Rng as _, SeedableRng as _};
use std::collections::{BinaryHeap, HashMap};
use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// What the relay does to each datagram.
#[derive(Debug, Clone, Copy)]
pub struct Faults {
    /// Probability of dropping a datagram, in `[0, 1)`.
    pub loss: f64,
    /// Time each datagram is held before it is sent on.
    pub delay: Duration,
    /// Seed of the drops.
    pub seed: u64,
}

impl Faults {
    /// # Errors
    /// [`FleetError::Process`] naming `loss` when it is not in `[0, 1)`.
    pub fn validate(&self) -> Result<(), FleetError> {
        if !(0.0..1.0).contains(&self.loss) {
            return Err(FleetError::Process(format!("loss: must be in [0, 1), got {}", self.loss)));
        }
        Ok(())
    }
}

/// What went through, at the end.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RelayCounts {
    /// Datagrams received.
    pub received: u64,
    /// Of them, dropped.
    pub dropped: u64,
}

struct Held {
    due: Instant,
    order: u64,
    bytes: Vec<u8>,
    /// Upstream (client -> server) through the client's socket, or back
    /// to the client through the listening socket.
    up: Option<Arc<UdpSocket>>,
    to: SocketAddr,
}

impl PartialEq for Held {
    fn eq(&self, o: &Self) -> bool {
        (self.due, self.order) == (o.due, o.order)
    }
}
impl Eq for Held {}
impl PartialOrd for Held {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Held {
    // the earliest first out of the max-heap
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (o.due, o.order).cmp(&(self.due, self.order))
    }
}

struct Shared {
    queue: Mutex<(BinaryHeap<Held>, u64, RelayCounts, rand_chacha::ChaCha8Rng)>,
    wake: Condvar,
}

impl Shared {
    /// Counts a datagram, draws its fate, and holds it for `delay`.
    fn hold(&self, faults: &Faults, bytes: Vec<u8>, up: Option<Arc<UdpSocket>>, to: SocketAddr) {
        let Ok(mut q) = self.queue.lock() else { return };
        let (heap, order, counts, rng) = &mut *q;
        counts.received += 1;
        if rng.random::<f64>() < faults.loss {
            counts.dropped += 1;
            return;
        }
        *order += 1;
        heap.push(Held { due: Instant::now() + faults.delay, order: *order, bytes, up, to });
        self.wake.notify_one();
    }
}

/// Relays datagrams from clients at `listen` to `server` and back, with
/// `faults`, for `lifetime`; prints `relaying LISTEN -> SERVER` once it
/// listens. Returns what went through.
///
/// # Errors
/// [`FleetError::Process`] for bad faults or a socket that cannot be bound.
pub fn relay(
    listen: SocketAddr,
    server: SocketAddr,
    faults: Faults,
    lifetime: Duration,
) -> Result<RelayCounts, FleetError> {
    faults.validate()?;
    let perr = |e: std::io::Error| FleetError::Process(format!("relay: {e}"));
    let down = Arc::new(UdpSocket::bind(listen).map_err(perr)?);
    let tick = Duration::from_millis(50);
    down.set_read_timeout(Some(tick)).map_err(perr)?;
    let shared = Arc::new(Shared {
        queue: Mutex::new((
            BinaryHeap::new(),
            0,
            RelayCounts::default(),
            rand_chacha::ChaCha8Rng::seed_from_u64(faults.seed),
        )),
        wake: Condvar::new(),
    });
    let end = Instant::now() + lifetime;
    println!("relaying {listen} -> {server}");
    let _ = std::io::Write::flush(&mut std::io::stdout());
    std::thread::scope(|scope| -> Result<(), FleetError> {
        // the sender: datagrams out when due
        let sender = scope.spawn(|| {
            let Ok(mut q) = shared.queue.lock() else { return };
            while Instant::now() < end {
                let now = Instant::now();
                while q.0.peek().is_some_and(|h| h.due <= now) {
                    if let Some(h) = q.0.pop() {
                        // a send that fails is one more datagram lost
                        let _ = match &h.up {
                            Some(up) => up.send(&h.bytes),
                            None => down.send_to(&h.bytes, h.to),
                        };
                    }
                }
                let wait = q.0.peek().map_or(tick, |h| h.due.saturating_duration_since(now)).min(tick);
                q = match shared.wake.wait_timeout(q, wait) {
                    Ok((q, _)) => q,
                    Err(_) => return,
                };
            }
        });
        let mut clients: HashMap<SocketAddr, Arc<UdpSocket>> = HashMap::new();
        let mut buf = vec![0u8; 65_536];
        let mut failure = None;
        while Instant::now() < end {
            let (len, from) = match down.recv_from(&mut buf) {
                Ok(x) => x,
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                    continue;
                }
                Err(e) => {
                    failure = Some(perr(e));
                    break;
                }
            };
            let up = match clients.get(&from) {
                Some(up) => Arc::clone(up),
                None => {
                    // a new client: its own upstream socket, and a reader
                    // that sends the server's answers back to it
                    let bind: SocketAddr = if server.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }
                        .parse()
                        .map_err(|e: std::net::AddrParseError| FleetError::Process(e.to_string()))?;
                    let up = UdpSocket::bind(bind).map_err(perr)?;
                    up.connect(server).map_err(perr)?;
                    up.set_read_timeout(Some(tick)).map_err(perr)?;
                    let up = Arc::new(up);
                    clients.insert(from, Arc::clone(&up));
                    let (reader, shared) = (Arc::clone(&up), Arc::clone(&shared));
                    scope.spawn(move || {
                        let mut buf = vec![0u8; 65_536];
                        while Instant::now() < end {
                            match reader.recv(&mut buf) {
                                Ok(len) => shared.hold(&faults, buf[..len].to_vec(), None, from),
                                Err(e)
                                    if matches!(
                                        e.kind(),
                                        std::io::ErrorKind::WouldBlock
                                            | std::io::ErrorKind::TimedOut
                                            | std::io::ErrorKind::ConnectionRefused
                                    ) => {}
                                Err(_) => break,
                            }
                        }
                    });
                    up
                }
            };
            shared.hold(&faults, buf[..len].to_vec(), Some(up), server);
        }
        let _ = sender.join();
        failure.map_or(Ok(()), Err)
    })?;
    let counts = shared.queue.lock().map(|q| q.2).unwrap_or_default();
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loses_and_delays_datagrams_both_ways() {
        let server = UdpSocket::bind("127.0.0.1:0").expect("server");
        let server_addr = server.local_addr().expect("addr");
        let probe = UdpSocket::bind("127.0.0.1:0").expect("port");
        let listen = probe.local_addr().expect("addr");
        drop(probe);
        let faults = Faults { loss: 0.3, delay: Duration::from_millis(40), seed: 1 };
        let relay = std::thread::spawn(move || relay(listen, server_addr, faults, Duration::from_secs(3)));
        std::thread::sleep(Duration::from_millis(200));
        let client = UdpSocket::bind("127.0.0.1:0").expect("client");
        client.set_read_timeout(Some(Duration::from_millis(300))).expect("timeout");
        server.set_read_timeout(Some(Duration::from_millis(300))).expect("timeout");
        // 200 out at once; what reaches the server it answers at once
        let sent = Instant::now();
        for i in 0..200u32 {
            client.send_to(&i.to_le_bytes(), listen).expect("send");
        }
        let (mut through, mut first) = (0u32, None);
        let mut b = [0u8; 4];
        while let Ok((_, from)) = server.recv_from(&mut b) {
            first.get_or_insert(sent.elapsed());
            through += 1;
            server.send_to(&b, from).expect("answer");
        }
        let mut back = 0u32;
        while client.recv(&mut b).is_ok() {
            back += 1;
        }
        let counts = relay.join().expect("joined").expect("relayed");
        // about 70 % through each way, and each held about 40 ms
        assert!((110..=170).contains(&through), "{through} of 200 through");
        assert!(back < through && back > through / 2, "{back} of {through} back");
        assert!(first.expect("some through") >= Duration::from_millis(40), "held less than the delay");
        assert_eq!(counts.received, 200 + u64::from(through));
        assert!(counts.dropped > 0);
    }

    #[test]
    fn refuses_a_loss_outside_0_1() {
        let f = Faults { loss: 1.0, delay: Duration::ZERO, seed: 0 };
        assert!(f.validate().unwrap_err().to_string().contains("loss"));
    }
}
