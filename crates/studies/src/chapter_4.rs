//! Chapter 4's centralised simulations (Problems 2 and 3, solved jointly
//! for the whole team, no coverage constraint):
//!
//! - Table 4.1: two quadrotors and eight static targets in two square
//!   groups of four. The global optimum can be read off the set-up: each
//!   quadrotor above the centre of one group, at `h_min`, at rest (Figures
//!   4.2, 4.3). Each seed draws other start positions; the study counts the
//!   seeds that reach it, with one start per step and with eight.
//! - Table 4.2: ten quadrotors or ten fixed-wings and 100 random-walk
//!   targets with `W_max = 3` (Table 9.1's fast setting): stationary cost,
//!   the fixed-wing/quadrotor ratio, the quadrotors' descent to `h_min`
//!   (Figure 4.4), the paths (Figures 4.5, 4.6, seed 1's run directories)
//!   and the cost against `k` (Figure 4.7).

use super::{Artifact, ExperimentOptions, ExperimentReport, push_checks, seed_run, study_scenario, write};
use std::path::Path;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, cost_chart, line_chart};
use swarmtrack_sim::record::{StepRecord, mean, median};
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::{Scenario, Vehicle};

const TABLE_4_1: &str = swarmtrack_sim::library::TABLE_4_1_STATIC_QUADROTOR_CENTRALISED;
/// Table 4.2's parameters are Table 9.1's fast ones.
const TABLE_4_2: [(&str, &str, &str); 2] = [
    ("quadrotors", "Figure 4.5", swarmtrack_sim::library::TABLE_9_1_FAST_QUADROTOR_CENTRALISED),
    ("fixed-wings", "Figure 4.6", swarmtrack_sim::library::TABLE_9_1_FAST_FIXEDWING_CENTRALISED),
];
/// The thesis's stationary J-bar after the transient (Section 4.2) and its
/// time per step (fmincon), quadrotors then fixed-wings.
const THESIS: [(f64, f64); 2] = [(0.73e5, 678.0), (0.81e5, 117.0)];

/// How close to the optimum counts as reaching it: ground distance to the
/// group's centre and height above `h_min` (m), speed (m/s).
const REACHED: f64 = 1e-2;

/// One Table 4.2 team over the seeds.
struct MovingRuns {
    /// "quadrotors" or "fixed-wings".
    label: &'static str,
    /// The thesis figure of its paths.
    figure: &'static str,
    scenario: Scenario,
    /// Stationary J-bar of each seed.
    stationary: Vec<f64>,
    /// Every step's joint solve time over the seeds (s).
    times: Vec<f64>,
    /// Seed 1's records.
    first: Vec<StepRecord>,
}

/// One Table 4.1 run: where each agent ended against the optimum.
struct StaticRun {
    seed: u64,
    starts: usize,
    /// Per agent: the group whose centre it ended nearest, the ground
    /// distance to that centre, the height above `h_min`.
    ends: Vec<(usize, f64, f64)>,
    /// Largest speed over the team at the last step (m/s).
    speed: f64,
    final_cost: f64,
    curve: Vec<(f64, f64)>,
}

impl StaticRun {
    /// Each agent above a different group's centre at `h_min`, at rest.
    fn optimal(&self) -> bool {
        let mut groups: Vec<usize> = self.ends.iter().map(|e| e.0).collect();
        groups.sort_unstable();
        groups.dedup();
        groups.len() == self.ends.len()
            && self.ends.iter().all(|&(_, d, h)| d <= REACHED && h.abs() <= REACHED)
            && self.speed <= REACHED
    }
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let (seeds, base) = study_scenario(TABLE_4_1, options)?;
    let progress =
        Progress::in_multi(options.multi.as_ref(), "chapter-4", (2 * seeds + TABLE_4_2.len() * seeds) as u64);
    let targets = base.targets.positions.clone().unwrap_or_default();
    // the two groups of four: the first four targets and the last four
    let centres: Vec<[f64; 2]> = targets
        .chunks(4)
        .map(|g| {
            let n = g.len().max(1) as f64;
            [g.iter().map(|t| t[0]).sum::<f64>() / n, g.iter().map(|t| t[1]).sum::<f64>() / n]
        })
        .collect();
    let h_min = base.quadrotor.h_min;
    // the optimum of (2.8): every horizon step and the terminal term at the
    // optimum placement, no input
    let optimum_single: f64 = targets
        .iter()
        .map(|t| {
            centres.iter().map(|c| (c[0] - t[0]).powi(2) + (c[1] - t[1]).powi(2)).fold(f64::INFINITY, f64::min)
                + h_min * h_min
        })
        .sum();
    let optimum = (base.tracking.horizon as f64 + base.tracking.phi) * optimum_single;

    let mut statics = Vec::new();
    for starts in [1, 8] {
        for seed in 1..=seeds as u64 {
            let mut s = base.clone();
            s.centralised.starts = starts;
            s.name = format!("{}-k{starts}", base.name);
            let (_, rs) = seed_run(&dir.join(&s.name), &s, seed)?;
            progress.bar().inc(1);
            let Some(last) = rs.last() else { continue };
            let ends = last
                .agents
                .iter()
                .map(|a| {
                    let (g, d) = centres
                        .iter()
                        .map(|c| ((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2)).sqrt())
                        .enumerate()
                        .min_by(|x, y| x.1.total_cmp(&y.1))
                        .unwrap_or((0, f64::INFINITY));
                    (g, d, a[2] - h_min)
                })
                .collect();
            statics.push(StaticRun {
                seed,
                starts,
                ends,
                speed: last_speed(&rs, s.tracking.dt),
                final_cost: last.cost,
                curve: rs.iter().map(|r| (r.k as f64, r.cost)).collect(),
            });
        }
    }

    let mut moving = Vec::new();
    for &(label, figure, text) in &TABLE_4_2 {
        let (_, s) = study_scenario(text, options)?;
        let mut stationary = Vec::new();
        let mut times = Vec::new();
        let mut first: Vec<StepRecord> = Vec::new();
        for seed in 1..=seeds as u64 {
            let (summary, rs) = seed_run(&dir.join(&s.name), &s, seed)?;
            progress.bar().inc(1);
            stationary.push(summary.stationary_cost);
            times.extend(rs.iter().map(|r| r.tp_solve_time_s));
            if seed == 1 {
                first = rs;
            }
        }
        moving.push(MovingRuns { label, figure, scenario: s, stationary, times, first });
    }
    progress.finish();

    let mut md = format!(
        "# Chapter 4: the centralised baseline (Problems 2 and 3)\n\n\
         ## Table 4.1: two quadrotors, eight static targets\n\n\
         `scenarios/table-4-1-static-quadrotor-centralised.toml`: two groups of four targets on 10 m squares \
         centred at ({:.0}, {:.0}) and ({:.0}, {:.0}) (the thesis does not give them), {} steps, random starts \
         (each seed its own), one start per step (k = 1, the previous step's plan) or eight (k = 8: seven more \
         random ones). The optimum: each quadrotor above one group's centre at h_min = {h_min}, at rest, J-bar \
         (2.8) = {optimum:.1}. Reached: both agents within {REACHED} m of different centres and of h_min, \
         slower than {REACHED} m/s.\n\n\
         | k | seed | agent 0: group, off centre (m), above h_min (m) | agent 1 | speed (m/s) | final J-bar | \
         reached |\n| ---: | ---: | --- | --- | ---: | ---: | --- |\n",
        centres.first().map_or(0.0, |c| c[0]),
        centres.first().map_or(0.0, |c| c[1]),
        centres.get(1).map_or(0.0, |c| c[0]),
        centres.get(1).map_or(0.0, |c| c[1]),
        base.steps,
    );
    for r in &statics {
        let end = |i: usize| {
            r.ends.get(i).map_or("-".to_string(), |(g, d, h)| format!("{g}, {:.3}, {:.3}", tidy(*d), tidy(*h)))
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.4} | {:.1} | {} |\n",
            r.starts,
            r.seed,
            end(0),
            end(1),
            tidy(r.speed),
            r.final_cost,
            if r.optimal() { "yes" } else { "no" }
        ));
    }
    let reached = |k: usize| statics.iter().filter(|r| r.starts == k && r.optimal()).count();
    md.push_str(
        "\nA run that misses the optimum ends with one agent above the middle of both groups and the other \
         idle near its start: no target is its closest, so (2.8) gives it only its input cost and it stays. \
         Majorise-minimise (each target to its closest agent, then the convex problem) is a local method, the \
         discrete analogue of k-means; the eight starts of k = 8 reach the optimum from these starts.\n",
    );

    md.push_str(&format!(
        "\n## Table 4.2: ten agents, 100 random-walk targets (W_max = 3)\n\n\
         Table 9.1's fast setting (`scenarios/table-9-1-fast-{{quadrotor,fixedwing}}-centralised.toml`, the same \
         parameters as Table 4.2), {seeds} seeds. Stationary cost: mean J-bar (2.8) over the second half of the \
         run; time per step: median over the steps of the joint solve.\n\n\
         | agents | stationary cost | the thesis | time per step | the thesis (fmincon) | quadrotors at h_min at the end |\n\
         | --- | ---: | ---: | ---: | ---: | --- |\n"
    ));
    let mut descended = None;
    for (i, MovingRuns { label, scenario: s, stationary, times, first, .. }) in moving.iter().enumerate() {
        let at_floor = if s.agents.model == Vehicle::FixedWing {
            "-".to_string()
        } else {
            // an idle agent (no target's closest) has only its input cost
            // in (2.8): nothing draws it down
            let (mut low, mut tracking, mut idle) = (0, 0, 0);
            if let Some(r) = first.last() {
                for (a, c) in r.agents.iter().zip(&r.closest_to_a_target()) {
                    if *c {
                        tracking += 1;
                        low += usize::from((a[2] - s.quadrotor.h_min).abs() <= REACHED);
                    } else {
                        idle += 1;
                    }
                }
            }
            descended = Some((low, tracking, idle));
            format!("{low} of the {tracking} tracking a target, {idle} idle (seed 1)")
        };
        md.push_str(&format!(
            "| {label} | {:.4e} | {:.2e} | {:.1} us | {} s | {at_floor} |\n",
            mean(stationary),
            THESIS[i].0,
            median(times) * 1e6,
            THESIS[i].1
        ));
    }
    let (quad, wing) = (mean(&moving[0].stationary), mean(&moving[1].stationary));
    let ratio = wing / quad;
    let thesis_ratio = THESIS[1].0 / THESIS[0].0;

    let checks = vec![
        format!(
            "Table 4.1: the optimum reached (the thesis: reached) with k = 1 in {} of {seeds} seeds, with k = 8 in {} \
             of {seeds}",
            reached(1),
            reached(8)
        ),
        match descended {
            Some((low, tracking, idle)) => format!(
                "Table 4.2: the quadrotors tracking a target descend to h_min (Figure 4.4): {} ({low} of {tracking}; \
                 {idle} idle, no target's closest, stay put)",
                if low == tracking && tracking > 0 { "yes" } else { "no" }
            ),
            None => "Table 4.2: no quadrotor run".into(),
        },
        format!(
            "Table 4.2: fixed-wing / quadrotor stationary cost {ratio:.3} ({wing:.3e} / {quad:.3e}; the thesis: \
             {thesis_ratio:.2}, fixed-wings about 11 % dearer for their smooth turns)"
        ),
    ];
    push_checks(&mut md, "Against the thesis", &checks);
    let table = dir.join("chapter_4.md");
    write(&table, &md)?;

    let mut artifacts = vec![Artifact {
        path: table,
        caption: "Table 4.1's runs against the optimum, Table 4.2's stationary costs and times".into(),
        reproduces: Some("Tables 4.1, 4.2".into()),
    }];
    // Table 4.1: the cost of every seed (k = 1), and seed 1's paths
    let labels: Vec<String> = statics.iter().filter(|r| r.starts == 1).map(|r| format!("seed {}", r.seed)).collect();
    let series: Vec<Series<'_>> = statics
        .iter()
        .filter(|r| r.starts == 1)
        .zip(&labels)
        .map(|(r, l)| Series { label: l, points: &r.curve })
        .collect();
    let path = dir.join("cost_static.svg");
    line_chart(
        &path,
        "Table 4.1: cost J-bar against k (k = 1)",
        "time step k",
        "cost J-bar (m^2)",
        &series,
        Scale::LogY,
    )?;
    artifacts.push(Artifact {
        path,
        caption: "Table 4.1: cost against k, every seed, one start".into(),
        reproduces: Some("Figure 4.3".into()),
    });
    artifacts.push(Artifact {
        path: dir.join(format!("{}-k1", base.name)).join("paths.png"),
        caption: "Table 4.1: the two quadrotors' paths, seed 1".into(),
        reproduces: Some("Figure 4.2".into()),
    });
    // Table 4.2: the quadrotors' altitudes, both models' costs, the paths
    if let Some(MovingRuns { first, .. }) = moving.first() {
        let n = first.first().map_or(0, |r| r.agents.len());
        let heights: Vec<Vec<(f64, f64)>> =
            (0..n).map(|i| first.iter().map(|r| (r.k as f64, r.agents[i][2])).collect()).collect();
        let labels: Vec<String> = (0..n).map(|i| format!("agent {i}")).collect();
        let series: Vec<Series<'_>> =
            heights.iter().zip(&labels).map(|(h, l)| Series { label: l, points: h }).collect();
        let path = dir.join("altitude_quadrotors.svg");
        line_chart(
            &path,
            "Table 4.2: the quadrotors' altitude against k (seed 1)",
            "time step k",
            "h (m)",
            &series,
            Scale::Linear,
        )?;
        artifacts.push(Artifact {
            path,
            caption: "Table 4.2: the quadrotors' descent to h_min, seed 1".into(),
            reproduces: Some("Figure 4.4".into()),
        });
    }
    let curves: Vec<Vec<(f64, f64)>> =
        moving.iter().map(|m| m.first.iter().map(|r| (r.k as f64, r.cost)).collect()).collect();
    let series: Vec<Series<'_>> =
        moving.iter().zip(&curves).map(|(m, c)| Series { label: m.label, points: c }).collect();
    let path = dir.join("cost_moving.svg");
    cost_chart(&path, "Table 4.2: cost J-bar against k (seed 1)", &series)?;
    artifacts.push(Artifact {
        path,
        caption: "Table 4.2: cost against k, quadrotors and fixed-wings, seed 1".into(),
        reproduces: Some("Figure 4.7".into()),
    });
    for m in &moving {
        artifacts.push(Artifact {
            path: dir.join(&m.scenario.name).join("paths.png"),
            caption: format!("Table 4.2: the {}' paths, seed 1", m.label),
            reproduces: Some(m.figure.into()),
        });
    }
    Ok(ExperimentReport { name: "chapter-4".into(), artifacts, summary: checks.join("; ") })
}

/// The largest speed over the team between the last two records (m/s); 0
/// with fewer than two.
fn last_speed(records: &[StepRecord], dt: f64) -> f64 {
    let [.., a, b] = records else { return 0.0 };
    a.agents
        .iter()
        .zip(&b.agents)
        .map(|(p, q)| ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt() / dt)
        .fold(0.0, f64::max)
}

/// `v`, or 0 when it prints as zero at three decimals (no "-0.000").
fn tidy(v: f64) -> f64 {
    if v.abs() < 5e-4 { 0.0 } else { v }
}
