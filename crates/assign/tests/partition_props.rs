//! Property tests of the assignment layer (Definition 10, Proposition 3):
//! after every Lloyd or synchronous update the regions cover `Q` (areas sum
//! to |Q| within 1e-9 relative) with disjoint interiors, every target lies
//! in exactly one region, and H never increases with static targets.

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swarmtrack_assign::{AssignContext, AssignmentKind, Partition};
use swarmtrack_core::{Area, Vec2};

fn points(n: std::ops::Range<usize>) -> impl Strategy<Value = Vec<(f64, f64)>> {
    prop::collection::vec((0.0f64..100.0, 0.0f64..100.0), n)
}

fn to_vec2(p: &[(f64, f64)]) -> Vec<Vec2> {
    p.iter().map(|&(x, y)| Vec2::new(x, y)).collect()
}

fn assert_partition(p: &Partition, targets: &[Vec2], what: &str) {
    let c = p.check();
    assert!(c.is_valid(1e-9), "{what}: {c:?}");
    for t in targets {
        assert_eq!(p.containing_count(t), 1, "{what}: target {t:?} in {} regions", p.containing_count(t));
    }
}

fn run(kind: AssignmentKind, agents: &[Vec2], targets: &[Vec2], steps: usize) -> Vec<f64> {
    let area = Area::default();
    let mut partition = Partition::voronoi(&area, agents);
    assert_partition(&partition, targets, "initial Voronoi");
    // every agent observes every target (the assignment layer alone)
    let observations = vec![targets.to_vec(); agents.len()];
    let weights = vec![0.0; agents.len()];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut algo = kind
        .create(
            Default::default(),
            Box::new(swarmtrack_core::SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(0))),
            3,
        )
        .expect("sync is an algorithm");
    let mut energies = vec![partition.energy(targets)];
    for k in 0..steps {
        let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
        algo.step(&mut partition, &mut ctx);
        assert_partition(&partition, targets, &format!("{kind} step {k}"));
        energies.push(partition.energy(targets));
    }
    energies
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, .. ProptestConfig::default() })]

    #[test]
    fn lloyd_keeps_partition_and_lowers_energy(agents in points(2..12), targets in points(1..120)) {
        let (agents, targets) = (to_vec2(&agents), to_vec2(&targets));
        let e = run(AssignmentKind::Lloyd, &agents, &targets, 8);
        for w in e.windows(2) {
            prop_assert!(w[1] <= w[0] * (1.0 + 1e-12) + 1e-9, "H rose: {} -> {}", w[0], w[1]);
        }
    }

    #[test]
    fn sync_keeps_partition_and_lowers_energy(agents in points(2..12), targets in points(1..120)) {
        let (agents, targets) = (to_vec2(&agents), to_vec2(&targets));
        let e = run(AssignmentKind::Sync, &agents, &targets, 8);
        for w in e.windows(2) {
            prop_assert!(w[1] <= w[0] * (1.0 + 1e-12) + 1e-9, "H rose: {} -> {}", w[0], w[1]);
        }
    }
}

#[test]
fn long_sync_runs_do_not_fragment_regions() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    use rand::Rng;
    let agents: Vec<Vec2> =
        (0..10).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
    let targets: Vec<Vec2> =
        (0..100).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect();
    let area = Area::default();
    let mut partition = Partition::voronoi(&area, &agents);
    let observations = vec![targets.clone(); agents.len()];
    let weights = vec![0.0; agents.len()];
    let mut algo = AssignmentKind::Sync
        .create(
            Default::default(),
            Box::new(swarmtrack_core::SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(0))),
            3,
        )
        .expect("sync is an algorithm");
    for _ in 0..200 {
        let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
        algo.step(&mut partition, &mut ctx);
    }
    let pieces: usize = partition.regions.iter().map(|r| r.piece_count()).sum();
    let vertices: usize = partition.regions.iter().map(|r| r.vertex_count()).sum();
    assert!(partition.check().is_valid(1e-9));
    assert!(pieces <= 40, "{pieces} pieces, {vertices} vertices after 200 steps");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, .. ProptestConfig::default() })]

    /// The grid index and the sweep over bounding boxes answer exactly what
    /// the full scans answer.
    #[test]
    fn indexed_queries_match_full_scans(agents in points(2..30), probes in points(50..200), steps in 0usize..4) {
        let agents = to_vec2(&agents);
        let probes = to_vec2(&probes);
        let area = Area::default();
        let mut partition = Partition::voronoi(&area, &agents);
        let observations = vec![probes.clone(); agents.len()];
        let weights = vec![0.0; agents.len()];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut algo = AssignmentKind::Sync.create(Default::default(), Box::new(swarmtrack_core::SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(0))), 3).expect("sync is an algorithm");
        for _ in 0..steps {
            let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            algo.step(&mut partition, &mut ctx);
        }
        let index = partition.index();
        for p in &probes {
            prop_assert_eq!(index.owner_of(&partition, p), partition.owner_of(p));
            prop_assert_eq!(index.containing_count(&partition, p), partition.containing_count(p));
            prop_assert_eq!(index.owner_and_count(&partition, p), (partition.owner_of(p), partition.containing_count(p)));
        }
        // the batched query, on the probes, the pieces' corners and edge
        // midpoints (on shared borders, in two or more regions) and a NaN
        // point; as they come, and cell by cell (long runs in one cell)
        let mut asked = probes.clone();
        for r in &partition.regions {
            for piece in r.pieces() {
                let c: Vec<Vec2> = piece.exterior().0.iter().map(|c| Vec2::new(c.x, c.y)).collect();
                asked.extend(c.windows(2).flat_map(|w| [w[0], (w[0] + w[1]) * 0.5]));
            }
        }
        asked.push(Vec2::new(f64::NAN, 50.0));
        let mut by_cell = asked.clone();
        by_cell.sort_by_key(|p| index.frame().cell_of(p));
        for points in [&asked, &by_cell] {
            let mut got = Vec::new();
            index.owners_and_counts(&partition, points, |k, owner, count| got.push((k, owner, count)));
            let want: Vec<_> = points.iter().enumerate().map(|(k, p)| { let (o, c) = index.owner_and_count(&partition, p); (k, o, c) }).collect();
            prop_assert!(want.iter().any(|w| w.2 > 1) && want.iter().any(|w| w.2 == 0));
            prop_assert_eq!(got, want);
        }
        let tol = partition.touch_tolerance();
        let mut brute = Vec::new();
        for i in 0..partition.len() {
            for j in (i + 1)..partition.len() {
                if partition.regions[i].touches(&partition.regions[j], tol) {
                    brute.push((i, j));
                }
            }
        }
        prop_assert_eq!(partition.neighbours(), brute);
    }
}

/// The public suite ([`swarmtrack_assign::testing`]) on the built-in
/// algorithms, as a user runs it on theirs.
#[test]
fn the_built_in_algorithms_pass_the_public_partition_suite() {
    use swarmtrack_assign::testing::{PartitionSuite, check_partition_properties};
    for (kind, overlap_allowed, energy_monotone) in [
        (AssignmentKind::Lloyd, false, true),
        (AssignmentKind::Sync, false, true),
        (AssignmentKind::Gossip, true, false),
    ] {
        let mut make = || {
            let net = swarmtrack_core::SimulatedNetwork::perfect(ChaCha8Rng::seed_from_u64(0));
            kind.create(Default::default(), Box::new(net), 3).expect("an assignment algorithm")
        };
        let suite = PartitionSuite { cases: 12, overlap_allowed, energy_monotone, ..PartitionSuite::default() };
        check_partition_properties(&mut make, &suite);
    }
}

/// An algorithm that drops agent 0's region: the suite must catch it.
struct DropsARegion;

impl swarmtrack_assign::AssignmentAlgorithm for DropsARegion {
    fn name(&self) -> &'static str {
        "drops-a-region"
    }

    fn step(&mut self, partition: &mut Partition, _: &mut AssignContext<'_>) -> swarmtrack_assign::ExchangeStats {
        partition.regions[0] = swarmtrack_assign::Region::empty();
        swarmtrack_assign::ExchangeStats::default()
    }
}

#[test]
#[should_panic(expected = "drops-a-region, case 0")]
fn the_public_suite_fails_an_algorithm_that_leaves_a_gap() {
    use swarmtrack_assign::testing::{PartitionSuite, check_partition_properties};
    check_partition_properties(&mut || Box::new(DropsARegion), &PartitionSuite::default());
}
