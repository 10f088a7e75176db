//! Reproducible randomness: one `u64` seed, one ChaCha8 stream per purpose.
//!
//! Each purpose draws from its own stream of the same seed, so switching on
//! sensing noise, say, leaves the target trajectories bit-for-bit unchanged.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The purposes random numbers are drawn for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum RngStream {
    /// Initial agent placement.
    Placement = 1,
    /// Initial target placement.
    Targets = 2,
    /// Target motion (2.14).
    TargetMotion = 3,
    /// Sensing noise (2.15).
    Sensing = 4,
    /// Actuator noise.
    Actuation = 5,
    /// Assignment-layer choices (gossip pairs, ties).
    Assignment = 6,
    /// Network faults (loss, delay).
    Network = 7,
    /// Emergency manoeuvres and events.
    Events = 8,
    /// Anything a study needs beyond the above (multi-start, ...).
    Study = 9,
    /// Initial headings of fixed-wings.
    Headings = 10,
    /// The hand-over network of target tracks (losses).
    Handover = 11,
}

/// The generator for `stream` of `seed`.
pub fn stream_rng(seed: u64, stream: RngStream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_independent_and_reproducible() {
        let a: f64 = stream_rng(7, RngStream::Targets).random();
        let b: f64 = stream_rng(7, RngStream::Targets).random();
        let c: f64 = stream_rng(7, RngStream::Sensing).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
