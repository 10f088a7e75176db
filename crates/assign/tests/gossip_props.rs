//! Property tests of the gossip layer (Algorithms 1, 2, 5 and the
//! loss-tolerant exchange protocol):
//! * on a perfect network every step leaves a valid partition and H never
//!   increases with static targets;
//! * under loss and delay the regions cover Q at every step (no gap), the
//!   overlaps vanish within a bounded number of steps once messages get
//!   through, and H of the settled partition never increases;
//! * with static targets gossip reaches a fixed point of the Lloyd map.

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use swarmtrack_assign::{
    AssignContext, AssignmentAlgorithm, AssignmentKind, GossipAssignment, GossipSettings, GossipVariant,
    NeighbourCache, Partition, ProtocolSettings,
};
use swarmtrack_core::{
    AgentId, Area, Envelope, Network, NetworkKind, NetworkSettings, NetworkStats, SimulatedNetwork, Vec2,
};

fn points(n: std::ops::Range<usize>) -> impl Strategy<Value = Vec<(f64, f64)>> {
    prop::collection::vec((0.0f64..100.0, 0.0f64..100.0), n)
}

fn to_vec2(p: &[(f64, f64)]) -> Vec<Vec2> {
    p.iter().map(|&(x, y)| Vec2::new(x, y)).collect()
}

/// A network that can be switched between lossy-and-delayed and perfect:
/// "once messages get through".
struct Switchable {
    bad: SimulatedNetwork,
    good: SimulatedNetwork,
    healed: Arc<AtomicBool>,
}

impl Network for Switchable {
    fn send(&mut self, from: AgentId, to: AgentId, payload: Vec<u8>) {
        if self.healed.load(Ordering::Relaxed) {
            self.good.send(from, to, payload)
        } else {
            self.bad.send(from, to, payload)
        }
    }
    fn receive(&mut self, to: AgentId, out: &mut Vec<Envelope>) {
        // messages already on the bad link still arrive late (or not at all)
        self.bad.receive(to, out);
        self.good.receive(to, out);
    }
    fn end_round(&mut self) {
        self.bad.end_round();
        self.good.end_round();
    }
    fn stats(&self) -> NetworkStats {
        let (a, b) = (self.bad.stats(), self.good.stats());
        NetworkStats {
            sent: a.sent + b.sent,
            delivered: a.delivered + b.delivered,
            dropped: a.dropped + b.dropped,
            bytes_sent: a.bytes_sent + b.bytes_sent,
            bytes_delivered: a.bytes_delivered + b.bytes_delivered,
        }
    }
}

/// What the runs below start from: the Voronoi partition of `agents` over
/// the default area, every agent observing every target, zero weights
/// (Voronoi) and the assignment's random stream from `seed`.
struct Start {
    partition: Partition,
    targets: Vec<Vec2>,
    observations: Vec<Vec<Vec2>>,
    weights: Vec<f64>,
    rng: ChaCha8Rng,
}

fn start(agents: &[(f64, f64)], targets: &[(f64, f64)], seed: u64) -> Start {
    let (agents, targets) = (to_vec2(agents), to_vec2(targets));
    let partition = Partition::voronoi(&Area::default(), &agents);
    let observations = vec![targets.clone(); agents.len()];
    let weights = vec![0.0; agents.len()];
    Start { partition, targets, observations, weights, rng: ChaCha8Rng::seed_from_u64(seed) }
}

fn gossip(variant: GossipVariant, network: Box<dyn Network>, rounds: usize) -> GossipAssignment {
    let settings = GossipSettings { variant, p_gossip: Some(0.3), protocol: ProtocolSettings::default() };
    GossipAssignment::new(settings, network, rounds)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    #[test]
    fn perfect_network_keeps_partition_and_lowers_energy(
        agents in points(2..10), targets in points(5..80), alg in 0usize..3, seed in 0u64..1000,
    ) {
        let Start { mut partition, targets, observations, weights, mut rng } = start(&agents, &targets, seed);
        let net = || Box::new(SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(seed))) as Box<dyn Network>;
        let mut algo: Box<dyn AssignmentAlgorithm> = match alg {
            0 => AssignmentKind::Sync.create(GossipSettings::default(), net(), 3).expect("sync is an algorithm"),
            1 => Box::new(gossip(GossipVariant::Pairwise, net(), 3)),
            _ => Box::new(gossip(GossipVariant::PerAgent, net(), 3)),
        };
        let mut h = partition.energy(&targets);
        for k in 0..30 {
            let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            algo.step(&mut partition, &mut ctx);
            let check = partition.check();
            prop_assert!(check.is_valid(1e-9), "step {}: {:?}", k, check);
            for t in &targets {
                prop_assert_eq!(partition.containing_count(t), 1);
            }
            let h2 = partition.energy(&targets);
            prop_assert!(h2 <= h * (1.0 + 1e-12) + 1e-9, "H rose at step {}: {} -> {}", k, h, h2);
            h = h2;
        }
    }

    #[test]
    fn the_kept_neighbour_list_is_the_one_computed_afresh(
        agents in points(9..40), targets in points(20..120), pairwise in any::<bool>(), seed in 0u64..1000,
    ) {
        // gossip over a lossy network: a few regions change at each step
        // (overlapping ones too), sometimes none, sometimes many
        let Start { mut partition, targets: _, observations, weights, mut rng } = start(&agents, &targets, seed);
        let lossy = NetworkSettings { kind: NetworkKind::LossyDelayed, p_loss: 0.3, delay: 1, rounds_per_step: 2 };
        let network = Box::new(SimulatedNetwork::new(&lossy, ChaCha8Rng::seed_from_u64(seed ^ 3)));
        let variant = if pairwise { GossipVariant::Pairwise } else { GossipVariant::PerAgent };
        let settings = GossipSettings { variant, p_gossip: Some(0.05), protocol: ProtocolSettings::default() };
        let mut algo = GossipAssignment::new(settings, network, 2);
        let mut cache = NeighbourCache::default();
        for k in 0..40 {
            prop_assert_eq!(cache.neighbours(&partition).to_vec(), partition.neighbours(), "step {}", k);
            let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            algo.step(&mut partition, &mut ctx);
        }
    }

    #[test]
    fn loss_and_delay_never_leave_a_gap(
        agents in points(3..9), targets in points(10..60), pairwise in any::<bool>(),
        p_loss in 0.1f64..0.6, delay in 0usize..3, seed in 0u64..1000,
    ) {
        let Start { mut partition, targets, observations, weights, mut rng } = start(&agents, &targets, seed);
        let bad = NetworkSettings { kind: NetworkKind::LossyDelayed, p_loss, delay, rounds_per_step: 3 };
        let healed = Arc::new(AtomicBool::new(false));
        let network = Switchable {
            bad: SimulatedNetwork::new(&bad, ChaCha8Rng::seed_from_u64(seed ^ 1)),
            good: SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(seed ^ 2)),
            healed: healed.clone(),
        };
        let variant = if pairwise { GossipVariant::Pairwise } else { GossipVariant::PerAgent };
        let mut algo = gossip(variant, Box::new(network), 3);
        let mut settled_h: Option<f64> = None;
        let lossy_steps = 40;
        let mut healed_at = None;
        for k in 0..(lossy_steps + 30) {
            if k == lossy_steps {
                healed.store(true, Ordering::Relaxed);
            }
            let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            algo.step(&mut partition, &mut ctx);
            let cover = partition.cover_check();
            prop_assert!(cover.gap <= 1e-9, "gap at step {}: {:?}", k, cover);
            for t in &targets {
                prop_assert!(partition.containing_count(t) >= 1, "target {:?} in no region at step {}", t, k);
            }
            if algo.settled() {
                prop_assert!(cover.overlap <= 1e-9, "settled but overlapping at step {}: {:?}", k, cover);
                let h = partition.energy(&targets);
                if let Some(prev) = settled_h {
                    prop_assert!(h <= prev * (1.0 + 1e-12) + 1e-9, "settled H rose at step {}: {} -> {}", k, prev, h);
                }
                settled_h = Some(h);
                if k >= lossy_steps && healed_at.is_none() {
                    healed_at = Some(k);
                }
            }
        }
        // once messages get through, every exchange in flight finishes:
        // late messages need `delay` steps, a retry one more
        let healed_at = healed_at.expect("the partition settles once the network heals");
        prop_assert!(healed_at <= lossy_steps + delay + 4, "settled only at step {}", healed_at);
    }
}

#[test]
fn gossip_reaches_a_fixed_point_of_the_lloyd_map() {
    use rand::Rng;
    for seed in 0..6u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let agents: Vec<Vec2> =
            (0..6).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        let targets: Vec<Vec2> =
            (0..60).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
        for variant in [GossipVariant::Pairwise, GossipVariant::PerAgent] {
            let area = Area::default();
            let mut partition = Partition::voronoi(&area, &agents);
            let observations = vec![targets.clone(); agents.len()];
            let weights = vec![0.0; agents.len()];
            let net = Box::new(SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(seed)));
            let mut algo = gossip(variant, net, 3);
            let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
            for _ in 0..600 {
                let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
                algo.step(&mut partition, &mut ctx);
            }
            let ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            let centroids = ctx.centroids(&partition);
            let lloyd = Partition::voronoi(&area, &centroids);
            let diff = partition.symmetric_difference(&lloyd);
            assert!(diff <= 1e-6, "seed {seed} {variant:?}: symmetric difference {diff:e} of |Q|");
        }
    }
}

#[test]
fn power_gossip_reaches_a_fixed_point_of_the_power_lloyd_map() {
    use rand::Rng;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let agents: Vec<Vec2> =
        (0..5).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
    let targets: Vec<Vec2> =
        (0..60).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
    let weights = vec![400.0, 0.0, 100.0, 0.0, 250.0];
    let area = Area::default();
    let mut partition = Partition::power(&area, &agents, &weights);
    let observations = vec![targets.clone(); agents.len()];
    let mut algo =
        gossip(GossipVariant::Pairwise, Box::new(SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(1))), 3);
    for _ in 0..600 {
        let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
        algo.step(&mut partition, &mut ctx);
    }
    assert!(partition.check().is_valid(1e-9));
    let ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
    let centroids = ctx.centroids(&partition);
    let lloyd = Partition::power(&area, &centroids, &weights);
    let diff = partition.symmetric_difference(&lloyd);
    assert!(diff <= 1e-6, "symmetric difference {diff:e} of |Q|");
}
