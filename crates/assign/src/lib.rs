//! # swarmtrack-assign
//!
//! The assignment layer, Chapter 6 of the thesis: split the ground plane `Q`
//! into one region per agent so that each target is tracked by the agent
//! whose region holds it.
//!
//! * Regions ([`Region`]) are `geo::MultiPolygon<f64>` kept as unions of
//!   convex pieces; the initial partition is the Voronoi partition (6.2) of
//!   the agents' ground positions (Remark 6) or the power partition
//!   (Definition 12, with squared distances).
//! * Centroids (6.13): the mean of the targets an agent observes inside its
//!   region; an empty region uses its area centroid.
//! * The energy (6.9) `H(v, y) = sum_i sum_{t in v^i} ||y^i - t||^2` never
//!   increases under the pairwise update (6.14)
//!   `v_i' = (v_i ∪ v_j) ∩ B(C(v_i), C(v_j))` (Proposition 3).
//! * Algorithms ([`AssignmentKind`]), each writing only its step
//!   ([`AssignmentAlgorithm`]): central Lloyd (Voronoi of the centroids),
//!   synchronous distributed (Algorithm 1, every neighbour pair once per
//!   step, Gauss-Seidel in a fixed order), gossip (Algorithms 2 and 5) over
//!   a lossy, delayed network with an exchange protocol that never leaves a
//!   gap ([`exchange`]).
#![deny(missing_docs)]

pub mod exchange;
pub mod gossip;
mod lloyd;
pub mod membership;
pub mod partition;
mod recompose;
pub mod region;
pub mod sync;
#[cfg(feature = "testing")]
pub mod testing;

pub use exchange::{ExchangeAgent, ExchangeMessage, ProtocolSettings};
pub use gossip::{GossipAssignment, GossipSettings, GossipVariant};
pub use lloyd::LloydAssignment;
pub use partition::{CoverCheck, NeighbourCache, Partition, PartitionCheck, RegionIndex};
pub use region::{HalfPlane, Region};
pub use sync::SyncAssignment;

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;
use swarmtrack_core::Vec2;

/// What one agent tells a neighbour in an exchange of (6.14): its centroid
/// and its region (the thesis counts only the centroid's two coordinates;
/// the update needs the region too, DESIGN.md "Messages").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionMessage {
    /// Sending agent.
    pub from: usize,
    /// Receiving agent.
    pub to: usize,
    /// `C(v_from)`.
    pub centroid: [f64; 2],
    /// `v_from` as convex rings.
    pub region: Vec<Vec<[f64; 2]>>,
}

impl RegionMessage {
    /// The message agent `from` sends to `to`.
    pub fn new(from: usize, to: usize, centroid: &Vec2, region: &Region) -> Self {
        Self { from, to, centroid: [centroid.x, centroid.y], region: region.to_rings() }
    }

    /// Size of its serde (JSON) encoding in bytes.
    pub fn encoded_len(&self) -> usize {
        let rings = self.region.iter().map(|r| r.iter().map(|p| (p[0], p[1])));
        message_json_len(self.from, self.to, self.centroid, rings)
    }

    /// [`RegionMessage::encoded_len`] of `RegionMessage::new(from, to,
    /// centroid, region)`, without building it.
    pub fn encoded_len_of(from: usize, to: usize, centroid: &Vec2, region: &Region) -> usize {
        let rings = region.pieces().iter().map(|p| crate::region::ring(p).iter().map(|c| (c.x, c.y)));
        message_json_len(from, to, [centroid.x, centroid.y], rings)
    }
}

/// The length of the compact JSON that serde writes for a
/// [`RegionMessage`] with these fields: the field names and punctuation
/// of its derived `Serialize`, the integers' digits, and each number's
/// own encoding (serde_json's, asked once per value and thread and then
/// remembered: a region sends mostly the vertices it sent before).
fn message_json_len<R, P>(from: usize, to: usize, centroid: [f64; 2], rings: R) -> usize
where
    R: Iterator<Item = P>,
    P: Iterator<Item = (f64, f64)>,
{
    let digits = |k: usize| k.checked_ilog10().map_or(1, |d| d as usize + 1);
    // {"from":F,"to":T,"centroid":[x,y],"region":[ rings ]}
    let mut len = "{\"from\":".len() + digits(from) + ",\"to\":".len() + digits(to);
    len += ",\"centroid\":".len() + 3 + number_len(centroid[0]) + number_len(centroid[1]);
    len += ",\"region\":".len() + 2 + "}".len();
    let mut ring_count = 0usize;
    for ring in rings {
        // [[x,y],[x,y]]
        let mut point_count = 0usize;
        len += 2;
        for (x, y) in ring {
            len += 3 + number_len(x) + number_len(y);
            point_count += 1;
        }
        len += point_count.saturating_sub(1);
        ring_count += 1;
    }
    len + ring_count.saturating_sub(1)
}

/// Bytes of serde_json's encoding of `x` (`null` when not finite),
/// remembered per thread in a table indexed by a hash of its bits.
fn number_len(x: f64) -> usize {
    const SLOTS: usize = 1 << 12;
    thread_local! {
        static LENGTHS: std::cell::RefCell<Vec<(u64, u8)>> = std::cell::RefCell::new(vec![(0, 0); SLOTS]);
    }
    let bits = x.to_bits();
    let slot = (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - 12)) as usize;
    LENGTHS.with(|table| {
        let mut table = table.borrow_mut();
        match table[slot] {
            // a length is never 0, so a slot holding one is filled
            (b, n) if n != 0 && b == bits => usize::from(n),
            _ => {
                let n = serde_json_len(&x);
                table[slot] = (bits, u8::try_from(n).unwrap_or(0));
                n
            }
        }
    })
}

/// Bytes serde_json writes for `value`, counted as written, not kept.
fn serde_json_len<T: Serialize + ?Sized>(value: &T) -> usize {
    struct Count(usize);
    impl std::io::Write for Count {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0 += buf.len();
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let mut count = Count(0);
    match serde_json::to_writer(&mut count, value) {
        Ok(()) => count.0,
        Err(_) => 0,
    }
}

/// Communication of one assignment step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ExchangeStats {
    /// Pairwise exchanges carried out (each an update (6.14)).
    pub exchanges: usize,
    /// Messages sent.
    pub messages: usize,
    /// Bytes sent (serde encoding of the messages).
    pub bytes: usize,
}

impl std::ops::AddAssign for ExchangeStats {
    fn add_assign(&mut self, o: Self) {
        self.exchanges += o.exchanges;
        self.messages += o.messages;
        self.bytes += o.bytes;
    }
}

/// From this many regions [`AssignContext::centroids`] runs on the pool's
/// threads when it is called inside one; below it the pool costs more than
/// it saves.
pub const PARALLEL_CENTROIDS_FROM: usize = 64;

/// What an assignment step may look at.
pub struct AssignContext<'a> {
    /// Per agent, the measured positions of the targets it observes
    /// (anywhere; each agent uses those inside its own region).
    pub observations: &'a [Vec<Vec2>],
    /// Per agent, its power weight (all zero for Voronoi).
    pub weights: &'a [f64],
    /// The assignment random stream of the scenario.
    pub rng: &'a mut ChaCha8Rng,
}

impl AssignContext<'_> {
    /// Centroid (6.13) of each region from its agent's observations.
    ///
    /// Inside a thread pool of more than one thread (the simulator installs
    /// its own when `threads` is not 1) and with at least
    /// [`PARALLEL_CENTROIDS_FROM`] regions, the regions are shared among
    /// the pool's threads: each centroid is the same arithmetic either way.
    pub fn centroids(&self, partition: &Partition) -> Vec<Vec2> {
        let centroid =
            |i: usize| partition.centroid(i, &self.observations[i]).unwrap_or_else(|| partition.area.centre());
        if partition.len() >= PARALLEL_CENTROIDS_FROM && on_several_threads() {
            use rayon::prelude::*;
            return (0..partition.len()).into_par_iter().map(centroid).collect();
        }
        (0..partition.len()).map(centroid).collect()
    }

    /// [`AssignContext::centroids`], keeping per region which of its
    /// agent's observations lie in it: `inside[i]` holds
    /// [`Region::contains_mask`] of each block of 64 of `observations[i]`,
    /// for a caller that tests the same observations against the same
    /// regions again (the simulator's tracking problems). The same
    /// centroids, the same points summed in the same order
    /// ([`partition::centroid_of_inside`]); `inside` keeps its capacity.
    pub fn centroids_keeping_inside(&self, partition: &Partition, inside: &mut Vec<Vec<u64>>) -> Vec<Vec2> {
        let eps = partition.eps();
        inside.resize_with(partition.len(), Vec::new);
        let one = |(i, masks): (usize, &mut Vec<u64>)| {
            let (region, points) = (&partition.regions[i], self.observations[i].as_slice());
            masks.clear();
            masks.extend(points.chunks(64).map(|block| region.contains_mask(block.len(), |k| block[k], eps)));
            partition::centroid_of_inside(region, points, masks.iter().copied())
                .unwrap_or_else(|| partition.area.centre())
        };
        if partition.len() >= PARALLEL_CENTROIDS_FROM && on_several_threads() {
            use rayon::prelude::*;
            return inside.par_iter_mut().enumerate().map(one).collect();
        }
        inside.iter_mut().enumerate().map(one).collect()
    }
}

/// Whether the caller runs inside a thread pool of more than one thread
/// (the simulator installs its own when `threads` is not 1), where work
/// shared among the pool's threads runs at once.
pub(crate) fn on_several_threads() -> bool {
    rayon::current_thread_index().is_some() && rayon::current_num_threads() > 1
}

/// One step of an assignment algorithm: updates the partition in place and
/// reports its communication. The simulator owns the loop.
///
/// An algorithm of the caller's own (here: the pairwise update (6.14) on
/// the first neighbour pair only, each step), stepped as the simulator
/// steps it:
///
/// ```
/// use swarmtrack_assign::{AssignContext, AssignmentAlgorithm, ExchangeStats, Partition};
/// use swarmtrack_core::{Area, Vec2};
/// use rand::SeedableRng;
///
/// struct FirstPair;
///
/// impl AssignmentAlgorithm for FirstPair {
///     fn name(&self) -> &'static str {
///         "first-pair"
///     }
///     fn step(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
///         let Some(&(i, j)) = partition.neighbours().first() else { return ExchangeStats::default() };
///         let c = ctx.centroids(partition);
///         let moved = partition.pairwise_update(i, j, &c[i], ctx.weights[i], &c[j], ctx.weights[j]);
///         ExchangeStats { exchanges: usize::from(moved), messages: 2, bytes: 0 }
///     }
/// }
///
/// let area = Area::default();
/// let mut partition = Partition::voronoi(&area, &[Vec2::new(20.0, 50.0), Vec2::new(40.0, 50.0)]);
/// // both agents see targets on the right: the border moves right
/// let seen = vec![vec![Vec2::new(60.0, 50.0), Vec2::new(70.0, 40.0)]; 2];
/// let weights = [0.0, 0.0];
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
/// let before = partition.regions[0].area();
/// let mut ctx = AssignContext { observations: &seen, weights: &weights, rng: &mut rng };
/// FirstPair.step(&mut partition, &mut ctx);
/// assert!(partition.regions[0].area() > before);
/// ```
pub trait AssignmentAlgorithm: Send {
    /// The algorithm's name.
    fn name(&self) -> &'static str;

    /// Runs one time step.
    fn step(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats;

    /// The partition was edited between steps (an agent departed or
    /// arrived, regions were swapped, [`membership`]): `changed` lists the
    /// agents whose regions were replaced, `active[i]` whether agent `i` is
    /// in the team. An algorithm that keeps state of its own (gossip's
    /// exchanges in flight) brings it in line; the default does nothing,
    /// for algorithms whose only state is the partition.
    fn membership_changed(&mut self, partition: &Partition, changed: &[usize], active: &[bool]) {
        let _ = (partition, changed, active);
    }
}

/// The assignment algorithms, as named in scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AssignmentKind {
    /// Central Lloyd: the Voronoi partition of the centroids, computed
    /// globally each step.
    Lloyd,
    /// Algorithm 1: every neighbour pair exchanges once per step.
    #[default]
    Sync,
    /// Algorithms 2 and 5: gossip over a network, with loss-tolerant
    /// exchanges.
    Gossip,
    /// No assignment layer: the centralised baseline (Problems 2 and 3)
    /// plans every agent jointly, each target charged to its closest agent;
    /// the partition is left as it started (it is only recorded).
    Centralised,
}

impl AssignmentKind {
    /// The name used in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            AssignmentKind::Lloyd => "lloyd",
            AssignmentKind::Sync => "sync",
            AssignmentKind::Gossip => "gossip",
            AssignmentKind::Centralised => "centralised",
        }
    }

    /// A fresh instance of the algorithm; gossip talks over `network`.
    /// `None` for `centralised`, which names no assignment layer (the
    /// simulator's centralised baseline is a controller of its own).
    pub fn create(
        &self,
        gossip: GossipSettings,
        network: Box<dyn swarmtrack_core::Network>,
        rounds_per_step: usize,
    ) -> Option<Box<dyn AssignmentAlgorithm>> {
        match self {
            AssignmentKind::Lloyd => Some(Box::new(LloydAssignment)),
            AssignmentKind::Sync => Some(Box::new(SyncAssignment)),
            AssignmentKind::Gossip => Some(Box::new(GossipAssignment::new(gossip, network, rounds_per_step))),
            AssignmentKind::Centralised => None,
        }
    }
}

impl fmt::Display for AssignmentKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::{Partition, Region, RegionMessage};
    use rand::{Rng, SeedableRng};
    use swarmtrack_core::{Area, Vec2};

    #[test]
    fn message_lengths_are_those_of_the_encoding() {
        // Voronoi cells of random points (vertices shared between cells,
        // so the remembered lengths are asked again), the empty region,
        // centroids of every kind of number, ids of every width; more
        // distinct numbers than the table has slots, so slots are taken
        // over and asked again
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let area = Area::default();
        let specials = [0.0, -0.0, 1.0, -1.5, 1e-300, 1e300, 5e-324, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let ids = [0, 7, 9, 10, 99, 100, 12_345, usize::MAX];
        let mut regions = vec![Region::empty()];
        let mut checked = 0;
        for round in 0..40 {
            let points: Vec<Vec2> =
                (0..30).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
            regions.extend(Partition::voronoi(&area, &points).regions);
            for (k, region) in regions.iter().enumerate() {
                let centroid = if k % 3 == 0 {
                    Vec2::new(specials[k % specials.len()], specials[(k + round) % specials.len()])
                } else {
                    Vec2::new(rng.random_range(-1e6..1e6), rng.random_range(-1e-3..1e-3))
                };
                let (from, to) = (ids[k % ids.len()], ids[(k + round) % ids.len()]);
                let message = RegionMessage::new(from, to, &centroid, region);
                let written = serde_json::to_vec(&message).expect("encodes").len();
                assert_eq!(message.encoded_len(), written, "{message:?}");
                assert_eq!(RegionMessage::encoded_len_of(from, to, &centroid, region), written);
                checked += 1;
            }
            regions.truncate(1);
        }
        assert!(checked > 1000);
    }
}
