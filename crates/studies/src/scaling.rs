//! Scale and speed: time per closed-loop step and peak memory from 10 to
//! 1000 quadrotors and from 100 to 10^5 targets, and the largest case,
//! 10,000 quadrotors and 10^6 targets (gossip); with the time per
//! agent-step (the step's median over the number of agents) of each.
//!
//! Every case keeps the density of Table 9.1's fleet: `Q` is a square of
//! side `100 sqrt(n / 10)` m (10 agents per 100 m x 100 m), so an agent's
//! region has the same size at every n and a larger fleet covers more
//! ground; targets are uniform slow random walks (more targets per agent as
//! m grows). Agents start on a jittered grid (`agents.placement = "grid"`),
//! the only kind of start that covers every target for 1000 agents. A case
//! runs `steps` closed-loop steps with `record = "metrics"`; the first step
//! (allocation of every workspace) is left out of the median. Peak memory
//! is the process's peak resident set while the case ran (Linux
//! `/proc/self/status` VmHWM, reset through `/proc/self/clear_refs` before
//! each case), so it includes the few MiB the process holds anyway.

use super::{Artifact, ExperimentOptions, ExperimentReport, push_checks, write};
use std::path::Path;
use swarmtrack_assign::AssignmentKind;
use swarmtrack_core::Area;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, line_chart};
use swarmtrack_sim::record::median;
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::{Placement, RecordDetail, Scenario};
use swarmtrack_sim::simulation::Simulation;

const FLEETS: [usize; 3] = [10, 100, 1000];
const TARGET_COUNTS: [usize; 3] = [100, 10_000, 100_000];
const SEED: u64 = 10;
/// The largest case: (n, m), gossip only.
const LARGEST: (usize, usize) = (10_000, 1_000_000);

/// One measured case.
struct Case {
    n: usize,
    m: usize,
    algorithm: AssignmentKind,
    threads: usize,
    step_median_s: f64,
    step_max_s: f64,
    tp_total_median_s: f64,
    tp_agent_median_s: f64,
    peak_rss: Option<u64>,
    violations: usize,
    softened: usize,
    failed: usize,
}

/// The scenario of case (n, m, algorithm, threads).
pub fn case_scenario(n: usize, m: usize, algorithm: AssignmentKind, threads: usize, steps: usize) -> Scenario {
    let side = 100.0 * (n as f64 / 10.0).sqrt();
    let mut s = Scenario {
        name: format!("scaling-n{n}-m{m}-{}-t{threads}", algorithm.as_str()),
        seed: SEED,
        steps,
        algorithm,
        area: Area { e_min: 0.0, e_max: side, n_min: 0.0, n_max: side },
        record: RecordDetail::Metrics,
        threads,
        ..Scenario::default()
    };
    s.agents.count = Some(n);
    s.agents.placement = Placement::Grid;
    s.targets.count = Some(m);
    s
}

/// Resets the peak resident set of this process (Linux); whether it could.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The peak resident set of this process in bytes (Linux).
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn mib(b: Option<u64>) -> String {
    b.map_or_else(|| "n/a".into(), |b| format!("{:.1}", b as f64 / (1024.0 * 1024.0)))
}

fn fmt_s(s: f64) -> String {
    if s < 1e-3 { format!("{:.1} us", s * 1e6) } else { format!("{:.2} ms", s * 1e3) }
}

/// Runs one case; `tp` collects `(tracked targets, solve time)` of every
/// agent and step after the first.
fn run_case(scenario: &Scenario, tp: &mut Vec<(usize, f64)>) -> Result<Case, RunError> {
    let measured_rss = reset_peak_rss();
    let mut sim = Simulation::new(scenario)?;
    let (mut steps, mut tp_totals, mut tp_agents) = (Vec::new(), Vec::new(), Vec::new());
    let (mut violations, mut softened, mut failed) = (0, 0, 0);
    for k in 0..scenario.steps {
        let r = sim.step();
        violations += r.coverage_violations;
        softened += r.softened;
        failed += r.failed;
        if k == 0 && scenario.steps > 1 {
            continue;
        }
        steps.push(r.step_time_s);
        tp_totals.push(r.tp_solve_time_total_s);
        for a in &sim.agents {
            tp_agents.push(a.plan.solve_time_s);
            tp.push((a.tracked(), a.plan.solve_time_s));
        }
    }
    Ok(Case {
        n: scenario.agents.count(),
        m: scenario.targets.count(),
        algorithm: scenario.algorithm,
        threads: scenario.threads,
        step_median_s: median(&steps),
        step_max_s: steps.iter().copied().fold(0.0, f64::max),
        tp_total_median_s: median(&tp_totals),
        tp_agent_median_s: median(&tp_agents),
        peak_rss: if measured_rss { peak_rss() } else { None },
        violations,
        softened,
        failed,
    })
}

pub(super) fn run(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let steps = options.steps.unwrap_or(11).max(2);
    let threads_all = std::thread::available_parallelism().map_or(2, |n| n.get());
    let mut plan: Vec<(usize, usize, AssignmentKind, usize)> = Vec::new();
    for &n in &FLEETS {
        for &m in &TARGET_COUNTS {
            for alg in [AssignmentKind::Sync, AssignmentKind::Gossip] {
                plan.push((n, m, alg, 1));
                if n == 1000 && threads_all > 1 {
                    plan.push((n, m, alg, 0));
                }
            }
        }
    }
    plan.push((LARGEST.0, LARGEST.1, AssignmentKind::Gossip, 1));
    if threads_all > 1 {
        plan.push((LARGEST.0, LARGEST.1, AssignmentKind::Gossip, 0));
    }
    let progress = Progress::in_multi(options.multi.as_ref(), "scaling", plan.len() as u64);
    let mut cases = Vec::new();
    let mut tp_points: Vec<(usize, f64)> = Vec::new();
    for &(n, m, alg, threads) in &plan {
        let scenario = case_scenario(n, m, alg, threads, steps);
        let mut sink = Vec::new();
        let case = run_case(&scenario, &mut sink)?;
        if threads == 1 {
            tp_points.extend(sink);
        }
        cases.push(case);
        progress.bar().inc(1);
    }
    progress.finish();

    // per-agent TP time against tracked targets, in logarithmic bins
    let edges: [usize; 9] = [0, 1, 4, 10, 32, 100, 316, 1000, 3162];
    let mut bins: Vec<(String, f64, Vec<f64>)> = Vec::new();
    for (b, &lo) in edges.iter().enumerate() {
        let hi = edges.get(b + 1).copied().unwrap_or(usize::MAX);
        let times: Vec<f64> = tp_points.iter().filter(|(c, _)| *c >= lo && *c < hi).map(|(_, t)| *t).collect();
        let counts: Vec<f64> = tp_points.iter().filter(|(c, _)| *c >= lo && *c < hi).map(|(c, _)| *c as f64).collect();
        if times.is_empty() {
            continue;
        }
        let label = if hi == usize::MAX { format!(">= {lo}") } else { format!("{lo}..{}", hi - 1) };
        bins.push((label, median(&counts), times));
    }

    let mut md = String::new();
    md.push_str("# Scaling: time per closed-loop step and peak memory\n\n");
    md.push_str(&format!(
        "Quadrotors, Table 9.1 parameters, slow random-walk targets; Q a square of side 100 sqrt(n/10) m (the \
         density of Table 9.1's fleet at every n), agents on a jittered grid, seed {SEED}, {steps} steps per case, \
         the first left out of the medians. threads = 1: every tracking problem on one thread; threads = 0: one \
         per core ({threads_all} here). Peak memory: the process's peak resident set during the case. TP per agent: \
         median over agents and steps of one agent's solve; TP total: median over steps of the sum over agents.\n\n"
    ));
    md.push_str("| n | m | algorithm | threads | step median | per agent-step | step max | TP total (median) | TP per agent (median) | peak memory (MiB) | coverage violations | softened | failed |\n");
    md.push_str("|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for c in &cases {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            c.n,
            c.m,
            c.algorithm.as_str(),
            c.threads,
            fmt_s(c.step_median_s),
            fmt_s(c.step_median_s / c.n as f64),
            fmt_s(c.step_max_s),
            fmt_s(c.tp_total_median_s),
            fmt_s(c.tp_agent_median_s),
            mib(c.peak_rss),
            c.violations,
            c.softened,
            c.failed
        ));
    }
    md.push_str("\n## One agent's tracking problem against the targets it tracks\n\n");
    md.push_str("Every agent and step of the threads = 1 cases, binned by the number of targets in its problem.\n\n");
    md.push_str(
        "| tracked targets | median count | solves | median TP time | 90th percentile |\n|---|---:|---:|---:|---:|\n",
    );
    for (label, count, times) in &bins {
        let mut t = times.clone();
        t.sort_by(f64::total_cmp);
        let p90 = t[((t.len() - 1) as f64 * 0.9).round() as usize];
        md.push_str(&format!("| {label} | {count:.0} | {} | {} | {} |\n", t.len(), fmt_s(median(&t)), fmt_s(p90)));
    }

    // the headline checks, from the measured cases
    let find = |n: usize, m: usize, alg: AssignmentKind, threads: usize| {
        cases.iter().find(|c| c.n == n && c.m == m && c.algorithm == alg && c.threads == threads)
    };
    let mut checks = Vec::new();
    if let Some(c) = find(10, 100, AssignmentKind::Gossip, 1) {
        checks.push(format!(
            "n = 10, m = 100, gossip, one thread: median step {} ({} the 1 ms goal)",
            fmt_s(c.step_median_s),
            if c.step_median_s <= 1e-3 { "within" } else { "OVER" }
        ));
    }
    for alg in [AssignmentKind::Sync, AssignmentKind::Gossip] {
        let best = [1, 0]
            .iter()
            .filter_map(|&t| find(1000, 100_000, alg, t))
            .min_by(|a, b| a.step_median_s.total_cmp(&b.step_median_s));
        if let Some(c) = best {
            let mem_ok = c.peak_rss.is_some_and(|b| b <= 2 << 30);
            checks.push(format!(
                "n = 1000, m = 10^5, {} (threads = {}): median step {} ({} 1 s), peak memory {} MiB ({} 2 GiB)",
                alg.as_str(),
                c.threads,
                fmt_s(c.step_median_s),
                if c.step_median_s <= 1.0 { "within" } else { "OVER" },
                mib(c.peak_rss),
                if mem_ok { "within" } else { "OVER or unmeasured" }
            ));
        }
    }
    let largest = [1, 0]
        .iter()
        .filter_map(|&t| find(LARGEST.0, LARGEST.1, AssignmentKind::Gossip, t))
        .min_by(|a, b| a.step_median_s.total_cmp(&b.step_median_s));
    if let Some(c) = largest {
        checks.push(format!(
            "n = 10,000, m = 10^6, gossip (threads = {}): median step {}, {} per agent-step, peak memory {} MiB, {} \
             coverage violations",
            c.threads,
            fmt_s(c.step_median_s),
            fmt_s(c.step_median_s / c.n as f64),
            mib(c.peak_rss),
            c.violations
        ));
    }
    push_checks(&mut md, "Against the goals", &checks);
    let md_path = dir.join("scaling.md");
    write(&md_path, &md)?;

    // log-log: step time against m, one line per (n, algorithm), one thread
    let mut series_data: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for &n in &FLEETS {
        for alg in [AssignmentKind::Sync, AssignmentKind::Gossip] {
            let pts: Vec<(f64, f64)> = cases
                .iter()
                .filter(|c| c.n == n && c.algorithm == alg && c.threads == 1)
                .map(|c| (c.m as f64, c.step_median_s * 1e3))
                .collect();
            series_data.push((format!("n = {n}, {}", alg.as_str()), pts));
        }
    }
    let series: Vec<Series<'_>> = series_data.iter().map(|(l, p)| Series { label: l, points: p }).collect();
    let step_svg = dir.join("scaling_step.svg");
    line_chart(
        &step_svg,
        "Median closed-loop step against targets (one thread)",
        "targets m",
        "step time (ms)",
        &series,
        Scale::LogLog,
    )?;
    let tp_pts: Vec<(f64, f64)> = bins.iter().filter(|b| b.1 > 0.0).map(|b| (b.1, median(&b.2) * 1e6)).collect();
    let tp_svg = dir.join("scaling_tp.svg");
    line_chart(
        &tp_svg,
        "One agent's tracking problem against the targets it tracks",
        "tracked targets (bin median)",
        "median TP time (us)",
        &[Series { label: "socp, default back-ends", points: &tp_pts }],
        Scale::LogLog,
    )?;

    Ok(ExperimentReport {
        name: "scaling".into(),
        artifacts: vec![
            Artifact { path: md_path, caption: "time per step and peak memory, every case".into(), reproduces: None },
            Artifact { path: step_svg, caption: "median step time against m, log-log".into(), reproduces: None },
            Artifact { path: tp_svg, caption: "per-agent TP time against tracked targets".into(), reproduces: None },
        ],
        summary: checks.join("; "),
    })
}
