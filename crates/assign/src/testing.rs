//! The partition properties every assignment algorithm must keep (feature
//! `testing`), runnable on an algorithm written outside this crate:
//! Definition 10's partition after every step (the regions cover `Q`, areas
//! summing to `|Q|` within `1e-9` relative, pairwise intersections of zero
//! area), every target in exactly one region, and, with static targets,
//! an energy H (6.9) that never rises (Proposition 3).
//!
//! ```
//! use swarmtrack_assign::testing::{PartitionSuite, check_partition_properties};
//! use swarmtrack_assign::AssignmentKind;
//! use rand::SeedableRng;
//! let mut make = || {
//!     let net = swarmtrack_core::SimulatedNetwork::perfect(rand_chacha::ChaCha8Rng::seed_from_u64(0));
//!     AssignmentKind::Lloyd.create(Default::default(), Box::new(net), 1).expect("lloyd is an algorithm")
//! };
//! check_partition_properties(&mut make, &PartitionSuite { cases: 4, ..PartitionSuite::default() });
//! ```
//!
//! The instances are drawn from `seed` alone, so a failure names the case
//! and replays exactly. A property that breaks panics with the algorithm's
//! name, the case and the step: call it from a test.

use crate::{AssignContext, AssignmentAlgorithm, Partition};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swarmtrack_core::{Area, Vec2};

/// What [`check_partition_properties`] runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartitionSuite {
    /// Random instances (agent and target positions).
    pub cases: usize,
    /// Algorithm steps per instance, each followed by the checks.
    pub steps: usize,
    /// Agents per instance: uniform in `agents.0..=agents.1`.
    pub agents: (usize, usize),
    /// Targets per instance: uniform in `targets.0..=targets.1`.
    pub targets: (usize, usize),
    /// Whether a target may lie in two regions for a while (gossip's
    /// unfinished exchanges); never in none.
    pub overlap_allowed: bool,
    /// Whether H (6.9) must not rise from step to step (static targets,
    /// every agent observing every target).
    pub energy_monotone: bool,
    /// Seed of the instances.
    pub seed: u64,
}

impl Default for PartitionSuite {
    fn default() -> Self {
        Self {
            cases: 32,
            steps: 8,
            agents: (2, 12),
            targets: (1, 120),
            overlap_allowed: false,
            energy_monotone: true,
            seed: 1,
        }
    }
}

/// Runs `suite` on fresh algorithms from `make` (one per instance), in the
/// area `[0, 100]^2` starting from the Voronoi partition of the agents.
///
/// # Panics
/// On the first property the algorithm breaks, naming the case and step.
pub fn check_partition_properties(make: &mut dyn FnMut() -> Box<dyn AssignmentAlgorithm>, suite: &PartitionSuite) {
    let area = Area::default();
    let mut draw = ChaCha8Rng::seed_from_u64(suite.seed);
    for case in 0..suite.cases {
        let n = draw.random_range(suite.agents.0.max(1)..=suite.agents.1.max(suite.agents.0.max(1)));
        let m = draw.random_range(suite.targets.0..=suite.targets.1.max(suite.targets.0));
        let point = |rng: &mut ChaCha8Rng| {
            Vec2::new(rng.random_range(area.e_min..area.e_max), rng.random_range(area.n_min..area.n_max))
        };
        let agents: Vec<Vec2> = (0..n).map(|_| point(&mut draw)).collect();
        let targets: Vec<Vec2> = (0..m).map(|_| point(&mut draw)).collect();
        let mut partition = Partition::voronoi(&area, &agents);
        let mut algorithm = make();
        let name = algorithm.name();
        let observations = vec![targets.clone(); n];
        let weights = vec![0.0; n];
        let mut rng = ChaCha8Rng::seed_from_u64(suite.seed ^ case as u64);
        let mut energy = partition.energy(&targets);
        for k in 0..suite.steps {
            let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
            algorithm.step(&mut partition, &mut ctx);
            let at = || format!("{name}, case {case} (n = {n}, m = {m}, seed {}), step {k}", suite.seed);
            assert_eq!(partition.len(), n, "{}: the partition lost or gained regions", at());
            let c = partition.check();
            if suite.overlap_allowed {
                let cover = partition.cover_check();
                assert!(cover.gap <= 1e-9, "{}: a gap in the partition: {cover:?}", at());
            } else {
                assert!(c.is_valid(1e-9), "{}: not a partition of Q: {c:?}", at());
            }
            for t in &targets {
                let held = partition.containing_count(t);
                assert!(held >= 1, "{}: target {t:?} is in no region", at());
                assert!(suite.overlap_allowed || held == 1, "{}: target {t:?} is in {held} regions", at());
            }
            let now = partition.energy(&targets);
            if suite.energy_monotone {
                assert!(now <= energy * (1.0 + 1e-12) + 1e-9, "{}: H rose from {energy} to {now}", at());
            }
            energy = now;
        }
    }
}
