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

/// A number every process of a fleet computes alike from the seed and
/// `words` (a step, agent identities, ...), without talking: for choices a
/// simulator draws from a shared stream but separate processes cannot.
/// SplitMix64's finaliser over the seed and each word in turn.
pub fn shared_hash(seed: u64, words: &[u64]) -> u64 {
    const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;
    let mix = |mut z: u64| {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    words.iter().fold(mix(seed.wrapping_add(GOLDEN)), |h, w| mix(h ^ w.wrapping_add(GOLDEN)))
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

    #[test]
    fn the_shared_hash_depends_on_every_word() {
        let h = shared_hash(7, &[1, 2, 3]);
        assert_eq!(h, shared_hash(7, &[1, 2, 3]));
        for other in [shared_hash(8, &[1, 2, 3]), shared_hash(7, &[1, 2, 4]), shared_hash(7, &[2, 1, 3])] {
            assert_ne!(h, other);
        }
    }
}
