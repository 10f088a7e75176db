//! What a fleet process accepts off the wire: every payload is checked
//! before it is used, whoever sent it. A payload is dropped and counted
//! ([`Rejections`]) when it is larger than [`MAX_PAYLOAD`], does not
//! decode, holds a number that is not finite or a count past the bounds
//! here, names an agent outside the team or another sender than its key,
//! or comes again from an earlier point of its sender's stream (a replay).
//! Nothing here panics on any input.
//!
//! Replays: exchange messages carry a sequence number per sender that only
//! grows ([`Sequencer`]; it starts at the sender's start time in
//! microseconds, so a restarted process starts above its past), and a
//! receiver takes a message only above the last it took from that sender
//! ([`Replays`]). Beacons, hand-over batches and grants carry their step;
//! each is taken only past the last of its kind taken from that sender
//! (beacons: not before it, since a member re-sends its beacon within a
//! step).

use swarmtrack_assign::exchange::ExchangeMessage;

/// The largest payload taken in (bytes). A region message of a few
/// hundred vertices is a few kilobytes; ticks with thousands of
/// observations stay well below this.
pub const MAX_PAYLOAD: usize = 1 << 20;

/// Most rings in a region (its convex pieces).
pub const MAX_RINGS: usize = 256;

/// Most vertices in one ring.
pub const MAX_RING_VERTICES: usize = 4096;

/// Most tracks in one hand-over batch.
pub const MAX_TRACKS: usize = 100_000;

/// Why a payload was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Over [`MAX_PAYLOAD`].
    Oversized,
    /// Not a message of its key's kind.
    Malformed,
    /// A number that is not finite, or a count past the bounds.
    OutOfBounds,
    /// An agent outside the team, or a sender other than its key names.
    WrongId,
    /// Not past what was last taken from its sender.
    Replayed,
}

/// Rejections counted, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Rejections {
    /// Over the size bound.
    pub oversized: u64,
    /// Did not decode.
    pub malformed: u64,
    /// Not finite, or past a count bound.
    pub out_of_bounds: u64,
    /// Outside the team, or not its key's sender.
    pub wrong_id: u64,
    /// Replayed.
    pub replayed: u64,
}

impl Rejections {
    /// Counts one.
    pub fn count(&mut self, r: Rejection) {
        let c = match r {
            Rejection::Oversized => &mut self.oversized,
            Rejection::Malformed => &mut self.malformed,
            Rejection::OutOfBounds => &mut self.out_of_bounds,
            Rejection::WrongId => &mut self.wrong_id,
            Rejection::Replayed => &mut self.replayed,
        };
        *c += 1;
    }

    /// Both counts together.
    pub fn plus(&self, o: &Rejections) -> Rejections {
        Rejections {
            oversized: self.oversized + o.oversized,
            malformed: self.malformed + o.malformed,
            out_of_bounds: self.out_of_bounds + o.out_of_bounds,
            wrong_id: self.wrong_id + o.wrong_id,
            replayed: self.replayed + o.replayed,
        }
    }

    /// All of them.
    pub fn total(&self) -> u64 {
        self.oversized + self.malformed + self.out_of_bounds + self.wrong_id + self.replayed
    }

    /// Counts the rejection of a check's result, if any; whether it passed.
    pub fn pass<T>(&mut self, r: Result<T, Rejection>) -> Option<T> {
        r.map_err(|e| self.count(e)).ok()
    }
}

/// The size bound.
///
/// # Errors
/// [`Rejection::Oversized`].
pub fn size(payload: &[u8]) -> Result<&[u8], Rejection> {
    if payload.len() > MAX_PAYLOAD { Err(Rejection::Oversized) } else { Ok(payload) }
}

/// Decodes a JSON payload within the size bound.
///
/// # Errors
/// [`Rejection::Oversized`] or [`Rejection::Malformed`].
pub fn json<T: serde::de::DeserializeOwned>(payload: &[u8]) -> Result<T, Rejection> {
    serde_json::from_slice(size(payload)?).map_err(|_| Rejection::Malformed)
}

/// Finite numbers.
///
/// # Errors
/// [`Rejection::OutOfBounds`] naming nothing more: one is not finite.
pub fn finite(values: impl IntoIterator<Item = f64>) -> Result<(), Rejection> {
    if values.into_iter().all(f64::is_finite) { Ok(()) } else { Err(Rejection::OutOfBounds) }
}

/// A region as convex rings: within the counts, every vertex finite.
///
/// # Errors
/// [`Rejection::OutOfBounds`].
pub fn rings(rings: &[Vec<[f64; 2]>]) -> Result<(), Rejection> {
    if rings.len() > MAX_RINGS || rings.iter().any(|r| r.len() > MAX_RING_VERTICES) {
        return Err(Rejection::OutOfBounds);
    }
    finite(rings.iter().flatten().flatten().copied())
}

/// An agent id of a team of `n`.
///
/// # Errors
/// [`Rejection::WrongId`].
pub fn agent(id: usize, n: usize) -> Result<usize, Rejection> {
    if id < n { Ok(id) } else { Err(Rejection::WrongId) }
}

/// That a payload's sender is a member of a team of `n` and the one its
/// key names.
///
/// # Errors
/// [`Rejection::WrongId`].
pub fn sender(claimed: usize, key: Option<usize>, n: usize) -> Result<usize, Rejection> {
    if key == Some(claimed) { agent(claimed, n) } else { Err(Rejection::WrongId) }
}

/// An exchange-protocol message: decodes, and its numbers are finite and
/// its region within the counts.
///
/// # Errors
/// The [`Rejection`].
pub fn exchange(payload: &[u8]) -> Result<ExchangeMessage, Rejection> {
    let m = ExchangeMessage::decode(size(payload)?).ok_or(Rejection::Malformed)?;
    match &m {
        ExchangeMessage::Offer { centroid, weight, region, .. }
        | ExchangeMessage::Answer { centroid, weight, region, .. } => {
            finite(centroid.iter().copied().chain([*weight]))?;
            rings(region)?;
        }
        ExchangeMessage::Confirm { .. } | ExchangeMessage::Cancel { .. } | ExchangeMessage::Decline { .. } => {}
    }
    Ok(m)
}

/// The sending side of the exchange messages' sequence numbers.
#[derive(Debug, Clone)]
pub struct Sequencer(u64);

impl Sequencer {
    /// Starts at the time now in microseconds since the Unix epoch (above
    /// any number an earlier process of the same agent sent).
    pub fn new() -> Self {
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Self(u64::try_from(now.as_micros()).unwrap_or(u64::MAX / 2))
    }

    /// The next number.
    pub fn fresh(&mut self) -> u64 {
        self.0 = self.0.saturating_add(1);
        self.0
    }
}

impl Default for Sequencer {
    fn default() -> Self {
        Self::new()
    }
}

/// The receiving side: the last number or step taken from each sender.
#[derive(Debug, Clone, Default)]
pub struct Replays {
    last: Vec<Option<u64>>,
}

impl Replays {
    /// For a team of `n`.
    pub fn new(n: usize) -> Self {
        Self { last: vec![None; n] }
    }

    /// Takes `stamp` from `from` if it is past the last taken (`strict`)
    /// or not before it.
    ///
    /// # Errors
    /// [`Rejection::Replayed`], or [`Rejection::WrongId`] for a sender
    /// outside the team.
    pub fn take(&mut self, from: usize, stamp: u64, strict: bool) -> Result<(), Rejection> {
        let last = self.last.get_mut(from).ok_or(Rejection::WrongId)?;
        let fresh = match *last {
            None => true,
            Some(l) => stamp > l || (!strict && stamp == l),
        };
        if !fresh {
            return Err(Rejection::Replayed);
        }
        *last = Some(stamp);
        Ok(())
    }
}

/// Splits an exchange frame: its sequence number (8 bytes, little-endian)
/// and the message.
///
/// # Errors
/// [`Rejection::Oversized`] or [`Rejection::Malformed`] (too short).
pub fn frame(payload: &[u8]) -> Result<(u64, &[u8]), Rejection> {
    let payload = size(payload)?;
    let (seq, rest) = payload.split_first_chunk::<8>().ok_or(Rejection::Malformed)?;
    Ok((u64::from_le_bytes(*seq), rest))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_and_decoding() {
        assert_eq!(size(&vec![0u8; MAX_PAYLOAD + 1]), Err(Rejection::Oversized));
        assert!(size(&vec![0u8; MAX_PAYLOAD]).is_ok());
        assert_eq!(json::<Vec<f64>>(b"not json"), Err(Rejection::Malformed));
        assert_eq!(finite([1.0, f64::NAN]), Err(Rejection::OutOfBounds));
        assert_eq!(finite([1.0, f64::INFINITY]), Err(Rejection::OutOfBounds));
        assert!(rings(&[vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]]).is_ok());
        assert_eq!(rings(&[vec![[0.0, f64::NAN]]]), Err(Rejection::OutOfBounds));
        assert_eq!(rings(&vec![Vec::new(); MAX_RINGS + 1]), Err(Rejection::OutOfBounds));
        assert_eq!(agent(5, 5), Err(Rejection::WrongId));
        assert_eq!(sender(4, Some(3), 5), Err(Rejection::WrongId));
        assert_eq!(sender(5, Some(5), 5), Err(Rejection::WrongId), "outside the team");
        assert_eq!(sender(3, Some(3), 5), Ok(3));
        assert_eq!(frame(b"short"), Err(Rejection::Malformed));
        let mut f = 7u64.to_le_bytes().to_vec();
        f.extend_from_slice(b"{}");
        assert_eq!(frame(&f), Ok((7, &b"{}"[..])));
    }

    #[test]
    fn exchange_messages_are_checked_for_finite_numbers() {
        let ok = ExchangeMessage::Offer { id: 1, centroid: [1.0, 2.0], weight: 0.0, region: vec![] };
        assert!(exchange(&ok.encode()).is_ok());
        // JSON has no NaN: serde writes null, which does not decode as a number
        let bad = ExchangeMessage::Offer { id: 1, centroid: [f64::NAN, 2.0], weight: 0.0, region: vec![] };
        assert!(exchange(&bad.encode()).is_err());
        let huge = br#"{"offer":{"id":1,"centroid":[1e999,0],"weight":0,"region":[]}}"#;
        assert!(exchange(huge).is_err(), "an overflowing number is no finite centroid");
        assert_eq!(exchange(b"\xff\xfe"), Err(Rejection::Malformed));
    }

    #[test]
    fn replays_are_refused_per_sender() {
        let mut r = Replays::new(3);
        assert!(r.take(1, 10, true).is_ok());
        assert_eq!(r.take(1, 10, true), Err(Rejection::Replayed));
        assert_eq!(r.take(1, 9, true), Err(Rejection::Replayed));
        assert!(r.take(2, 9, true).is_ok(), "another sender's stream");
        assert!(r.take(1, 11, true).is_ok());
        assert!(r.take(0, 4, false).is_ok());
        assert!(r.take(0, 4, false).is_ok(), "not strict: the same step again");
        assert_eq!(r.take(0, 3, false), Err(Rejection::Replayed));
        assert_eq!(r.take(3, 1, true), Err(Rejection::WrongId));
        let mut s = Sequencer::new();
        let (a, b) = (s.fresh(), s.fresh());
        assert!(b > a);
    }
}
