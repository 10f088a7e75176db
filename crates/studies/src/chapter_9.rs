//! Chapter 9's comparison: the centralised baseline (Problems 2 and 3),
//! the synchronous and the gossip two-layer algorithms, for quadrotors and
//! fixed-wings, with nearly static, slow and fast targets (Table 9.1), the
//! same seeds everywhere; plus the static case with the centralised solver
//! restarted from 8 points (multi-start k = 8). Seed 1 of every run (but
//! the multi-start one) is also run into its own directory (summary, trace,
//! cost and paths figures, `replay.html`); the report links the paths of
//! the fixed-wing runs and of the centralised quadrotor runs, the panels
//! `table-9-1` does not draw.

use super::{Artifact, ExperimentOptions, ExperimentReport, run_records, seed_run, write};
use std::path::Path;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Series, cost_chart};
use swarmtrack_sim::record::{mean, median};
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::Scenario;

const SPEEDS: [&str; 3] = ["static", "slow", "fast"];
const MODELS: [(&str, &str); 2] = [("quadrotor", "quadrotors"), ("fixedwing", "fixed-wings")];
const ALGORITHMS: [&str; 3] = ["centralised", "sync", "gossip"];

/// Table 9.2's times per step (s): centralised (total), synchronous and
/// gossip (per agent).
const THESIS_TIME: [(&str, [f64; 3]); 2] = [("quadrotor", [146.0, 0.82, 0.79]), ("fixedwing", [94.0, 0.94, 0.93])];

fn scenario_text(model: &str, speed: &str, algorithm: &str) -> &'static str {
    swarmtrack_sim::library::text(&format!("table-9-1-{speed}-{model}-{algorithm}")).unwrap_or("")
}

/// The thesis figures a run's paths appear in: per speed (static, slow,
/// fast) the paths figure of each model, and the fixed-wing panel of the
/// final synchronous partition or the fixed-wings' final gossip partition.
fn path_figure(model: &str, speed: usize, algorithm: &str) -> String {
    let (quadrotor, fixedwing, sync, gossip) = [(3, 4, 5, 7), (10, 11, 12, 14), (17, 18, 19, 21)][speed];
    match (model, algorithm) {
        ("quadrotor", _) => format!("Figure 9.{quadrotor} ({algorithm} path)"),
        (_, "sync") => format!("Figures 9.{fixedwing}, 9.{sync} (fixed-wing panel)"),
        (_, "gossip") => format!("Figures 9.{fixedwing}, 9.{gossip}"),
        _ => format!("Figure 9.{fixedwing} ({algorithm} path)"),
    }
}

struct Case {
    model: &'static str,
    speed: &'static str,
    algorithm: String,
    idle: usize,
    stationary: Vec<f64>,
    violations: usize,
    time: Vec<f64>,
    cost: Vec<(f64, f64)>,
}

/// Agents that are no target's closest at the last step (idle in the
/// centralised problem: their share of the cost is their input cost only).
fn idle_agents(last: &swarmtrack_sim::record::StepRecord) -> usize {
    last.closest_to_a_target().iter().filter(|c| !**c).count()
}

/// What one run gives: stationary cost, coverage violations, the time per
/// step, the cost curve and the idle agents at the end.
type Outcome = (f64, usize, Vec<f64>, Vec<(f64, f64)>, usize);

/// One run; seed 1 (but the multi-start variant) also into `dir`.
fn run_case(dir: &Path, scenario: &Scenario, seed: u64, starts: usize) -> Result<Outcome, RunError> {
    let (summary, records) = if starts == 1 {
        seed_run(&dir.join(&scenario.name), scenario, seed)?
    } else {
        let mut s = scenario.clone();
        s.seed = seed;
        run_records(&s)?
    };
    // the time Table 9.2 reports: the centralised solve in total, the
    // two-layer TP per agent (the slowest agent of the step)
    let time = records.iter().map(|r| r.tp_solve_time_s).collect();
    let cost = records.iter().map(|r| (r.k as f64, r.cost)).collect();
    let idle = records.last().map_or(0, idle_agents);
    Ok((summary.stationary_cost, summary.coverage_violations_total, time, cost, idle))
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let seeds = options.seeds.unwrap_or(1).max(1);
    let total = (SPEEDS.len() * MODELS.len() * ALGORITHMS.len() + MODELS.len()) * seeds;
    let progress = Progress::in_multi(options.multi.as_ref(), "chapter-9", total as u64);
    let mut cases: Vec<Case> = Vec::new();
    for &(model, _) in &MODELS {
        for &speed in &SPEEDS {
            let mut algorithms: Vec<(String, usize)> = ALGORITHMS.iter().map(|a| (a.to_string(), 1)).collect();
            if speed == "static" {
                algorithms.push(("centralised, k = 8".into(), 8));
            }
            for (label, starts) in algorithms {
                let file = if label.starts_with("centralised") { "centralised" } else { label.as_str() };
                let mut case = Case {
                    model,
                    speed,
                    algorithm: label.clone(),
                    idle: 0,
                    stationary: Vec::new(),
                    violations: 0,
                    time: Vec::new(),
                    cost: Vec::new(),
                };
                for seed in 1..=seeds as u64 {
                    let mut scenario = Scenario::from_toml(scenario_text(model, speed, file))?;
                    scenario.centralised.starts = starts;
                    if let Some(k) = options.steps {
                        scenario.steps = k;
                    }
                    scenario.validate()?;
                    let (stationary, violations, time, cost, idle) = run_case(dir, &scenario, seed, starts)?;
                    case.idle += idle;
                    case.stationary.push(stationary);
                    case.violations += violations;
                    case.time.extend(time);
                    if seed == 1 {
                        case.cost = cost;
                    }
                    progress.bar().inc(1);
                }
                cases.push(case);
            }
        }
    }
    progress.finish();

    let mut md = format!(
        "# Chapter 9: centralised against synchronous and gossip\n\n\
         Table 9.1's setting (10 agents, 100 targets, R = 40, N = 3, 60 steps), {seeds} seed(s), the same for every \
         algorithm. Stationary cost: mean J-bar (2.8) over the second half of the run. Time per step: median over \
         the steps of the centralised solve (in total) or of the slowest agent's TP (per agent, as Table 9.2 \
         reports). The centralised baseline has no coverage constraint and sees every target's true position; \
         its majorise-minimise iterations start from the previous step's plan (k = 8: plus 7 random starts).\n\n\
         Idle agents: agents that are no target's closest at the last step (summed over the seeds).\n\n\
         | model | targets | algorithm | stationary cost | coverage violations | idle agents | time per step | Table 9.2 time |\n\
         | --- | --- | --- | ---: | ---: | ---: | ---: | ---: |\n"
    );
    for c in &cases {
        let thesis = THESIS_TIME
            .iter()
            .find(|(m, _)| *m == c.model)
            .map(|(_, t)| {
                let i = if c.algorithm.starts_with("centralised") {
                    0
                } else if c.algorithm == "sync" {
                    1
                } else {
                    2
                };
                format!("{} s", t[i])
            })
            .unwrap_or_default();
        md.push_str(&format!(
            "| {} | {} | {} | {:.4e} | {} | {} | {:.1} us | {thesis} |\n",
            c.model,
            c.speed,
            c.algorithm,
            mean(&c.stationary),
            c.violations,
            c.idle,
            median(&c.time) * 1e6
        ));
    }
    // the static case: the centralised with k = 8 against the best two-layer
    let mut verdicts = Vec::new();
    for &(model, _) in &MODELS {
        let of = |label: &str| {
            cases
                .iter()
                .find(|c| c.model == model && c.speed == "static" && c.algorithm == label)
                .map(|c| mean(&c.stationary))
        };
        if let (Some(k8), Some(sync), Some(gossip)) = (of("centralised, k = 8"), of("sync"), of("gossip")) {
            let best = sync.min(gossip);
            verdicts.push((model, k8, best, k8 <= best));
        }
    }
    md.push_str("\n## Static targets: centralised (k = 8) against the best two-layer run\n\n");
    for (model, k8, best, ok) in &verdicts {
        md.push_str(&format!(
            "- {model}: centralised {k8:.4e}, best two-layer {best:.4e}: {}\n",
            if *ok { "no higher, as in the thesis" } else { "higher, unlike the thesis" }
        ));
    }
    if verdicts.iter().any(|v| !v.3) {
        md.push_str(
            "\nWhy the centralised baseline can end higher: majorise-minimise is a local method on a cost that \
             charges each target to its closest agent, the discrete-time analogue of k-means. A start in which \
             two agents share one group of targets while another group is served from afar is a local minimum \
             it does not leave: moving any one agent alone does not lower J-bar, and an agent that is no \
             target's closest (the idle-agents column) has only its input cost and stays put. Restarts of the \
             horizon's inputs move agents by a few metres and cannot reassign a group. The two-layer method \
             gives every agent a region of Q and flies it to the region's centroid (6.13), which breaks such \
             deadlocks; its cost here is the lower of the two.\n",
        );
    }
    let table = dir.join("chapter_9.md");
    write(&table, &md)?;
    let mut artifacts = vec![Artifact {
        path: table,
        caption: "the three algorithms, two models, three speeds".into(),
        reproduces: Some("Table 9.2".into()),
    }];
    let figures = [
        ("quadrotor", "static", "Figure 9.1"),
        ("fixedwing", "static", "Figure 9.2"),
        ("quadrotor", "slow", "Figure 9.8"),
        ("fixedwing", "slow", "Figure 9.9"),
        ("quadrotor", "fast", "Figure 9.15"),
        ("fixedwing", "fast", "Figure 9.16"),
    ];
    for (model, speed, figure) in figures {
        let of: Vec<&Case> = cases.iter().filter(|c| c.model == model && c.speed == speed).collect();
        let series: Vec<Series<'_>> = of.iter().map(|c| Series { label: &c.algorithm, points: &c.cost }).collect();
        let path = dir.join(format!("cost_{model}_{speed}.svg"));
        let pretty = MODELS.iter().find(|m| m.0 == model).map_or(model, |m| m.1);
        cost_chart(&path, &format!("{speed} targets, {pretty}: cost J-bar against k (seed 1)"), &series)?;
        artifacts.push(Artifact {
            path,
            caption: format!("cost against k, {pretty}, {speed} targets"),
            reproduces: Some(figure.into()),
        });
    }
    // seed 1 of every run has its own directory; link the paths over the
    // final partition that table-9-1 does not draw: every fixed-wing run
    // and the centralised quadrotor runs
    for &(model, pretty) in &MODELS {
        for (si, &speed) in SPEEDS.iter().enumerate() {
            for &algorithm in &ALGORITHMS {
                if model == "quadrotor" && algorithm != "centralised" {
                    continue;
                }
                let name = format!("table-9-1-{speed}-{model}-{algorithm}");
                artifacts.push(Artifact {
                    path: dir.join(&name).join("paths.png"),
                    caption: format!("paths over the final partition, {pretty}, {speed} targets, {algorithm}"),
                    reproduces: Some(path_figure(model, si, algorithm)),
                });
            }
        }
    }
    let summary = format!(
        "{} cases; static, centralised k = 8 against the best two-layer run: {}",
        cases.len(),
        verdicts
            .iter()
            .map(|(m, k8, best, ok)| format!(
                "{m} {k8:.3e} vs {best:.3e} ({})",
                if *ok { "no higher" } else { "higher" }
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(ExperimentReport { name: "chapter-9".into(), artifacts, summary })
}
