//! Section 6.5.2: convergence of the assignment layer with static targets.
//!
//! n = 10 agents, m = 100 static targets uniform in Q (one target set), 10
//! random initial partitions (the Voronoi partitions of 10 random agent
//! placements, the same 10 for every algorithm); synchronous (Algorithm 1)
//! against gossip (Algorithm 2, Algorithm 5, and Algorithm 2 over a network
//! losing 30 % of messages). The assignment layer runs alone: every agent
//! sees every target. A run has converged at the first step after which H
//! stays within 1e-9 relative of its final value to the end of the run; a
//! run whose H still moves in the last tenth of the run has not settled and
//! is left out of the means (and counted).

use super::{Artifact, ExperimentOptions, ExperimentReport, write};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use swarmtrack_assign::{AssignContext, AssignmentKind, GossipSettings, GossipVariant, Partition, ProtocolSettings};
use swarmtrack_core::{Area, NetworkKind, NetworkSettings, RngStream, SimulatedNetwork, Vec2, stream_rng};
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, line_chart};
use swarmtrack_sim::record::mean;
use swarmtrack_sim::runner::RunError;

const AGENTS: usize = 10;
const TARGETS: usize = 100;
const RUNS: usize = 10;
const SEED: u64 = 2013;

#[derive(Clone, Copy)]
struct Algorithm {
    key: &'static str,
    label: &'static str,
    kind: AssignmentKind,
    variant: GossipVariant,
    p_loss: f64,
}

const ALGORITHMS: [Algorithm; 4] = [
    Algorithm {
        key: "sync",
        label: "synchronous (Algorithm 1)",
        kind: AssignmentKind::Sync,
        variant: GossipVariant::Pairwise,
        p_loss: 0.0,
    },
    Algorithm {
        key: "gossip_alg2",
        label: "gossip (Algorithm 2)",
        kind: AssignmentKind::Gossip,
        variant: GossipVariant::Pairwise,
        p_loss: 0.0,
    },
    Algorithm {
        key: "gossip_alg5",
        label: "gossip (Algorithm 5, p = 1/n)",
        kind: AssignmentKind::Gossip,
        variant: GossipVariant::PerAgent,
        p_loss: 0.0,
    },
    Algorithm {
        key: "gossip_alg2_loss30",
        label: "gossip (Algorithm 2, 30 % loss)",
        kind: AssignmentKind::Gossip,
        variant: GossipVariant::Pairwise,
        p_loss: 0.3,
    },
];

struct Run {
    energy: Vec<f64>,
    exchanges: Vec<usize>,
    messages: Vec<usize>,
    bytes: Vec<usize>,
}

impl Run {
    /// First step after which H stays within 1e-9 relative of its final
    /// value; `None` when it moves in the last tenth of the run.
    fn converged_at(&self) -> Option<usize> {
        self.converged_within(1e-9)
    }

    /// [`Run::converged_at`] with relative tolerance `rel`.
    fn converged_within(&self, rel: f64) -> Option<usize> {
        let last = *self.energy.last()?;
        let tol = rel * last.abs().max(1e-300);
        let mut k = self.energy.len();
        while k > 0 && (self.energy[k - 1] - last).abs() <= tol {
            k -= 1;
        }
        // energy[k..] all within tolerance; energy[0] is the initial state
        let settled_for = self.energy.len() - k;
        (settled_for * 10 >= self.energy.len()).then_some(k)
    }
}

fn run_one(alg: &Algorithm, area: &Area, agents: &[Vec2], targets: &[Vec2], steps: usize, seed: u64) -> Run {
    let mut partition = Partition::voronoi(area, agents);
    let observations = vec![targets.to_vec(); agents.len()];
    let weights = vec![0.0; agents.len()];
    let net_settings = NetworkSettings {
        kind: if alg.p_loss > 0.0 { NetworkKind::Lossy } else { NetworkKind::Perfect },
        p_loss: alg.p_loss,
        ..NetworkSettings::default()
    };
    let network = SimulatedNetwork::new(&net_settings, stream_rng(seed, RngStream::Network));
    let gossip = GossipSettings { variant: alg.variant, p_gossip: None, protocol: ProtocolSettings::default() };
    let algo = alg.kind.create(gossip, Box::new(network), net_settings.rounds_per_step);
    let mut rng = stream_rng(seed, RngStream::Assignment);
    let mut run =
        Run { energy: vec![partition.energy(targets)], exchanges: Vec::new(), messages: Vec::new(), bytes: Vec::new() };
    // (`centralised` names no assignment layer: the partition never moves)
    let Some(mut algo) = algo else { return run };
    for _ in 0..steps {
        let mut ctx = AssignContext { observations: &observations, weights: &weights, rng: &mut rng };
        let stats = algo.step(&mut partition, &mut ctx);
        run.energy.push(partition.energy(targets));
        run.exchanges.push(stats.exchanges);
        run.messages.push(stats.messages);
        run.bytes.push(stats.bytes);
    }
    run
}

struct Row {
    alg: Algorithm,
    settled: usize,
    steps_to_converge: f64,
    exchanges_per_step: f64,
    exchanges_to_converge: f64,
    messages_to_converge: f64,
    bytes_to_converge: f64,
    final_h_mean: f64,
    final_h_best: f64,
}

pub(super) fn run(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let steps = options.steps.unwrap_or(200).max(10);
    let runs = options.seeds.unwrap_or(RUNS).max(1);
    let area = Area::default();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let draw = |n: usize, rng: &mut ChaCha8Rng| -> Vec<Vec2> {
        (0..n).map(|_| Vec2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0))).collect()
    };
    let targets = draw(TARGETS, &mut rng);
    let starts: Vec<Vec<Vec2>> = (0..runs).map(|_| draw(AGENTS, &mut rng)).collect();

    let progress =
        Progress::in_multi(options.multi.as_ref(), "assignment-convergence", (ALGORITHMS.len() * runs) as u64);
    let mut all: Vec<(Algorithm, Vec<Run>)> = Vec::new();
    for alg in ALGORITHMS {
        let runs: Vec<Run> = starts
            .iter()
            .enumerate()
            .map(|(r, agents)| {
                let out = run_one(&alg, &area, agents, &targets, steps, SEED + 1 + r as u64);
                progress.bar().inc(1);
                out
            })
            .collect();
        all.push((alg, runs));
    }
    progress.finish();

    let rows: Vec<Row> = all
        .iter()
        .map(|(alg, runs)| {
            let conv: Vec<(usize, &Run)> = runs.iter().filter_map(|r| r.converged_at().map(|k| (k, r))).collect();
            let per = |f: &dyn Fn(usize, &Run) -> f64| mean(&conv.iter().map(|(k, r)| f(*k, r)).collect::<Vec<_>>());
            let finals: Vec<f64> = runs.iter().map(|r| *r.energy.last().unwrap_or(&f64::NAN)).collect();
            Row {
                alg: *alg,
                settled: conv.len(),
                steps_to_converge: per(&|k, _| k as f64),
                exchanges_per_step: per(&|k, r| {
                    if k == 0 { 0.0 } else { r.exchanges[..k].iter().sum::<usize>() as f64 / k as f64 }
                }),
                exchanges_to_converge: per(&|k, r| r.exchanges[..k].iter().sum::<usize>() as f64),
                messages_to_converge: per(&|k, r| r.messages[..k].iter().sum::<usize>() as f64),
                bytes_to_converge: per(&|k, r| r.bytes[..k].iter().sum::<usize>() as f64),
                final_h_mean: mean(&finals),
                final_h_best: finals.iter().copied().fold(f64::INFINITY, f64::min),
            }
        })
        .collect();

    let sync = &rows[0];
    let alg2 = &rows[1];
    let saving = 1.0 - alg2.exchanges_to_converge / sync.exchanges_to_converge;
    let matches = (saving - 0.75).abs() <= 0.10;

    let mut md = String::new();
    md.push_str("# Assignment convergence (Section 6.5.2, Figures 6.4 and 6.5)\n\n");
    md.push_str(&format!(
        "n = {AGENTS} agents, m = {TARGETS} static targets uniform in Q = [0, 100]^2 (one set), {runs} random initial \
         partitions (the same for every algorithm), {steps} steps; the assignment layer alone, every agent seeing every \
         target. Converged: the first step after which H stays within 1e-9 relative of its final value; a run whose H \
         still moves in the last tenth of the run has not settled and is left out of the means. An exchange is one \
         applied pairwise update (6.14); a message is one transmission (an exchange costs two for the synchronous \
         algorithm and three, offer, answer, confirm, for gossip, plus retries and declines); bytes are the serde \
         (JSON) encodings of centroid and region.\n\n"
    ));
    md.push_str("| algorithm | settled runs | steps to converge | exchanges per step | exchanges to converge | messages to converge | bytes to converge | final H (mean) | final H (best) |\n");
    md.push_str("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n");
    for r in &rows {
        md.push_str(&format!(
            "| {} | {}/{} | {:.1} | {:.2} | {:.1} | {:.1} | {:.0} | {:.2} | {:.2} |\n",
            r.alg.label,
            r.settled,
            runs,
            r.steps_to_converge,
            r.exchanges_per_step,
            r.exchanges_to_converge,
            r.messages_to_converge,
            r.bytes_to_converge,
            r.final_h_mean,
            r.final_h_best
        ));
    }
    md.push_str(
        "\n## With looser convergence tests\n\nThe same runs, converged at the first step after which H stays within \
         a looser relative tolerance of its final value (mean over the runs that settle by that test):\n\n\
         | algorithm | tolerance | steps to converge | exchanges to converge |\n| --- | --- | ---: | ---: |\n",
    );
    let mut loose_saving = Vec::new();
    for tol in [1e-3, 1e-2, 5e-2] {
        let mut ex = Vec::new();
        for (alg, runs) in &all {
            let conv: Vec<(usize, &Run)> =
                runs.iter().filter_map(|r| r.converged_within(tol).map(|k| (k, r))).collect();
            let st = mean(&conv.iter().map(|(k, _)| *k as f64).collect::<Vec<_>>());
            let e = mean(&conv.iter().map(|(k, r)| r.exchanges[..*k].iter().sum::<usize>() as f64).collect::<Vec<_>>());
            ex.push(e);
            md.push_str(&format!("| {} | {:.0e} | {:.1} | {:.1} |\n", alg.label, tol, st, e));
        }
        loose_saving.push((tol, 1.0 - ex[1] / ex[0]));
    }
    md.push_str("\nGossip (Algorithm 2)'s saving in exchanges by tolerance: ");
    md.push_str(
        &loose_saving.iter().map(|(t, s)| format!("{:.0e}: {:.0} %", t, 100.0 * s)).collect::<Vec<_>>().join(", "),
    );
    md.push_str(".\n");
    md.push_str("\n## Beside the thesis\n\n| | thesis | here |\n| --- | ---: | ---: |\n");
    md.push_str(&format!("| synchronous: steps to converge | 6.6 | {:.1} |\n", sync.steps_to_converge));
    md.push_str(&format!("| synchronous: exchanges per step | about 20 | {:.1} |\n", sync.exchanges_per_step));
    md.push_str(&format!("| synchronous: exchanges to converge | 132 | {:.1} |\n", sync.exchanges_to_converge));
    md.push_str(&format!("| gossip (Algorithm 2): steps to converge | 32.5 | {:.1} |\n", alg2.steps_to_converge));
    md.push_str(&format!("| gossip (Algorithm 2): exchanges per step | 1 | {:.2} |\n", alg2.exchanges_per_step));
    md.push_str(&format!(
        "| gossip (Algorithm 2): exchanges to converge | 32.5 | {:.1} |\n",
        alg2.exchanges_to_converge
    ));
    md.push_str(&format!("| gossip's saving in exchanges to converge | 75 % | {:.0} % |\n\n", 100.0 * saving));
    md.push_str(&format!(
        "Gossip's saving in exchanges {} the thesis's 75 % (within 10 percentage points: {:.0} % here).\n\n",
        if matches { "matches" } else { "does not match" },
        100.0 * saving
    ));
    md.push_str(&format!(
        "Where and why the figures differ. The thesis does not say how it detects convergence nor how its initial \
         partitions and targets were drawn. H (6.9) changes only when a target changes region, so convergence to 1e-9 \
         means the last target has found its final region. The synchronous algorithm gets there in about the thesis's \
         number of steps. Gossip updates one random neighbour pair per step, so the last pairs whose border still \
         holds a misplaced target are reached late (a coupon-collector wait over the neighbour pairs): most of the \
         decrease of H happens early (see the looser tests above and the figures), the last 0.1 % takes most of the \
         exchanges. Even at 5 % the saving is small: the synchronous algorithm here is Gauss-Seidel (DESIGN.md), \
         each pair using the centroids and regions the pairs before it left in the same step, so its exchanges are as \
         informed as gossip's and it wastes few of them; the thesis's count (6.6 steps x 20 exchanges against 32.5) is \
         not reproduced by either reading. The synchronous algorithm here exchanges every neighbour pair of the \
         step's neighbour graph once, {:.1} pairs per step on average for 10 agents (the thesis: about 20, so its \
         neighbour graphs were denser or it counted each direction). Gossip (Algorithm 2) completes exactly one exchange \
         per step on a perfect network; it needs more steps than the synchronous algorithm but fewer exchanges, \
         {:.0} % fewer here. Under 30 % loss an exchange needs three messages to get through, so exchanges are retried \
         and some are declined while a peer is still busy: it takes {:.1} steps and {:.1} messages (against {:.1} on a \
         perfect network). Final energies: gossip's mean {:.2} against synchronous {:.2}; the thesis found gossip's \
         slower, random moves reach better local minima in 2 of 10 runs.\n",
        sync.exchanges_per_step,
        100.0 * saving,
        rows[3].steps_to_converge,
        rows[3].messages_to_converge,
        alg2.messages_to_converge,
        alg2.final_h_mean,
        sync.final_h_mean
    ));
    let table = dir.join("assignment_convergence.md");
    write(&table, &md)?;
    let mut artifacts = vec![Artifact {
        path: table,
        caption: "steps, exchanges and bytes to converge, final H, for synchronous and gossip assignment".into(),
        reproduces: Some("Section 6.5.2 (6.6 vs 32.5 steps, 132 vs 32.5 exchanges)".into()),
    }];
    let n_runs = runs;
    for (alg, runs) in &all {
        let lines: Vec<(String, Vec<(f64, f64)>)> = runs
            .iter()
            .enumerate()
            .map(|(i, r)| (format!("run {i}"), r.energy.iter().enumerate().map(|(k, h)| (k as f64, *h)).collect()))
            .collect();
        let series: Vec<Series<'_>> = lines.iter().map(|(l, p)| Series { label: l, points: p }).collect();
        let svg = dir.join(format!("energy_{}.svg", alg.key));
        line_chart(
            &svg,
            &format!("Energy H (6.9) against k, {} ({n_runs} initial partitions)", alg.label),
            "time step k",
            "energy H (m^2)",
            &series,
            Scale::Linear,
        )?;
        artifacts.push(Artifact {
            path: svg,
            caption: format!("H against k for the {n_runs} runs, {}", alg.label),
            reproduces: Some(if alg.kind == AssignmentKind::Sync { "Figure 6.4".into() } else { "Figure 6.5".into() }),
        });
    }
    let summary = format!(
        "synchronous {:.1} steps / {:.1} exchanges, gossip (Algorithm 2) {:.1} steps / {:.1} exchanges to converge: \
         {:.0} % fewer exchanges ({} the thesis's 75 %)",
        sync.steps_to_converge,
        sync.exchanges_to_converge,
        alg2.steps_to_converge,
        alg2.exchanges_to_converge,
        100.0 * saving,
        if matches { "matches" } else { "differs from" }
    );
    Ok(ExperimentReport { name: "assignment-convergence".into(), artifacts, summary })
}
