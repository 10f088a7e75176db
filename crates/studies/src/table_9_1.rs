//! Table 9.1's quadrotor runs: the three target speeds (static, slow, fast)
//! under the three assignment algorithms (central Lloyd, synchronous,
//! gossip), each from the scenario file of `scenarios/`, the same seed for
//! every algorithm.
//!
//! Writes, per speed, the cost of the three algorithms against k on one
//! axis (the quadrotor curves of Figures 9.1, 9.8, 9.15), the agents' paths
//! over the final synchronous and gossip partitions (Figures 9.3/9.5,
//! 9.10/9.12, 9.17/9.19 and 9.6, 9.13, 9.20), H against k for the nine runs,
//! the slow gossip partition at chosen steps, a bar chart of the stationary
//! costs, and every run's own directory (summary, trace, figures,
//! `replay.html`). The thesis's centralised curves and paths and its
//! fixed-wing panels are drawn by the `chapter-9` study.

use super::{Artifact, ExperimentOptions, ExperimentReport, write};
use std::path::Path;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{
    BarGroup, PartitionFigure, Scale, Series, bar_chart, cost_chart, line_chart, partition_figure,
};
use swarmtrack_sim::record::{StepRecord, Summary};
use swarmtrack_sim::replay::{read_trace, write_replay};
use swarmtrack_sim::runner::{RunError, run_to_dir};
use swarmtrack_sim::scenario::Scenario;

/// `(speed, algorithm, scenario file)`, in table order.
const RUNS: [(&str, &str, &str); 9] = [
    ("static", "lloyd", swarmtrack_sim::library::TABLE_9_1_STATIC_QUADROTOR_LLOYD),
    ("static", "sync", swarmtrack_sim::library::TABLE_9_1_STATIC_QUADROTOR_SYNC),
    ("static", "gossip", swarmtrack_sim::library::TABLE_9_1_STATIC_QUADROTOR_GOSSIP),
    ("slow", "lloyd", swarmtrack_sim::library::TABLE_9_1_SLOW_QUADROTOR_LLOYD),
    ("slow", "sync", swarmtrack_sim::library::TABLE_9_1_SLOW_QUADROTOR_SYNC),
    ("slow", "gossip", swarmtrack_sim::library::TABLE_9_1_SLOW_QUADROTOR_GOSSIP),
    ("fast", "lloyd", swarmtrack_sim::library::TABLE_9_1_FAST_QUADROTOR_LLOYD),
    ("fast", "sync", swarmtrack_sim::library::TABLE_9_1_FAST_QUADROTOR_SYNC),
    ("fast", "gossip", swarmtrack_sim::library::TABLE_9_1_FAST_QUADROTOR_GOSSIP),
];

const SPEEDS: [(&str, &str, &str); 3] = [
    ("static", "Figure 9.1", "Figures 9.3, 9.5, 9.6"),
    ("slow", "Figure 9.8", "Figures 9.10, 9.12, 9.13"),
    ("fast", "Figure 9.15", "Figures 9.17, 9.19, 9.20"),
];

const ALGORITHMS: [&str; 3] = ["lloyd", "sync", "gossip"];

struct Run {
    speed: &'static str,
    algorithm: &'static str,
    scenario: Scenario,
    summary: Summary,
    records: Vec<StepRecord>,
}

fn one_run(dir: &Path, scenario: &Scenario) -> Result<(Summary, Vec<StepRecord>), RunError> {
    let (summary, files) = run_to_dir(scenario, dir)?;
    write_replay(dir)?;
    let records = read_trace(&files.trace)?;
    Ok((summary, records))
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let progress = Progress::in_multi(options.multi.as_ref(), "table-9-1", RUNS.len() as u64);
    let mut runs = Vec::new();
    for &(speed, algorithm, toml) in &RUNS {
        let mut scenario = Scenario::from_toml(toml)?;
        if let Some(k) = options.steps {
            scenario.steps = k;
        }
        scenario.validate()?;
        let (summary, records) = one_run(&dir.join(&scenario.name), &scenario)?;
        progress.bar().inc(1);
        runs.push(Run { speed, algorithm, scenario, summary, records });
    }
    progress.finish();

    let mut artifacts = Vec::new();
    let mut md = String::from(
        "# Table 9.1: quadrotors, three target speeds, three assignment algorithms\n\n\
         10 quadrotors, 100 targets, R = 40 m, horizon 3, the scenario files of `scenarios/` (seed 1, the same \
         targets and starts for every algorithm of a speed). Stationary cost: mean J-bar (2.8) over the second \
         half of the run. TP time: median over steps of the slowest agent's tracking problem (the per-agent time \
         Table 9.2 reports).\n\n\
         | speed | algorithm | steps | mean cost | stationary cost | final H / initial H | coverage violations | \
         softened | messages | TP time (ms) | step time (ms) |\n| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | \
         ---: | ---: | ---: |\n",
    );
    for r in &runs {
        let s = &r.summary;
        md.push_str(&format!(
            "| {} | {} | {} | {:.4e} | {:.4e} | {:.3} | {} | {} | {} | {:.3} | {:.3} |\n",
            r.speed,
            r.algorithm,
            s.steps,
            s.mean_cost,
            s.stationary_cost,
            s.final_energy / s.initial_energy,
            s.coverage_violations_total,
            s.softened_total,
            s.messages_total,
            s.tp_solve_time_median_s * 1e3,
            s.step_time_median_s * 1e3
        ));
    }
    md.push_str(
        "\nThe thesis's Table 9.2 reports 0.82 s (synchronous) and 0.79 s (gossip) per agent and step for \
         quadrotors with SeDuMi; its centralised column (146 s) and the fixed-wing rows are in the `chapter-9` \
         study, with the centralised curves and the fixed-wing panels.\n\nEach run's directory holds its \
         `summary.json`, `trace.jsonl`, `cost.svg/png`, `paths.svg/png` and `replay.html` (open it in a browser).\n",
    );
    let table = dir.join("table_9_1.md");
    write(&table, &md)?;
    artifacts.push(Artifact {
        path: table,
        caption: "stationary cost, coverage, communication and time of the nine runs".into(),
        reproduces: Some("Table 9.2 (quadrotor rows, two-layer columns)".into()),
    });

    for &(speed, cost_fig, path_figs) in &SPEEDS {
        let of_speed: Vec<&Run> = runs.iter().filter(|r| r.speed == speed).collect();
        let lines: Vec<(String, Vec<(f64, f64)>)> = of_speed
            .iter()
            .map(|r| (r.algorithm.to_string(), r.records.iter().map(|x| (x.k as f64, x.cost)).collect()))
            .collect();
        let series: Vec<Series<'_>> = lines.iter().map(|(l, p)| Series { label: l, points: p }).collect();
        for ext in ["svg", "png"] {
            let path = dir.join(format!("cost_{speed}.{ext}"));
            cost_chart(&path, &format!("{speed} targets, quadrotors: cost J-bar (2.8) against k"), &series)?;
            artifacts.push(Artifact {
                path,
                caption: format!("cost against k, {speed} targets, Lloyd / synchronous / gossip"),
                reproduces: Some(format!("{cost_fig} (quadrotor curves; the centralised one in chapter-9)")),
            });
        }
        for r in of_speed.iter().filter(|r| r.algorithm != "lloyd") {
            let path = dir.join(&r.scenario.name).join("paths.png");
            artifacts.push(Artifact {
                path,
                caption: format!("paths over the final partition, {speed} targets, {}", r.algorithm),
                reproduces: Some(path_figs.to_string()),
            });
        }
    }

    // H against k for every run
    let lines: Vec<(String, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|r| (format!("{} {}", r.speed, r.algorithm), r.records.iter().map(|x| (x.k as f64, x.energy)).collect()))
        .collect();
    let series: Vec<Series<'_>> = lines.iter().map(|(l, p)| Series { label: l, points: p }).collect();
    let path = dir.join("energy.svg");
    line_chart(
        &path,
        "Energy H (6.9) against k, the nine runs",
        "time step k",
        "energy H (m^2)",
        &series,
        Scale::LogY,
    )?;
    artifacts.push(Artifact { path, caption: "H against k for the nine runs".into(), reproduces: None });

    // the slow gossip partition at chosen steps
    if let Some(r) = runs.iter().find(|r| r.speed == "slow" && r.algorithm == "gossip") {
        let last = r.records.len().saturating_sub(1);
        let mut chosen = vec![0, 10.min(last), last];
        chosen.dedup();
        for k in chosen {
            let rec = &r.records[k];
            let paths: Vec<Vec<[f64; 3]>> =
                (0..rec.agents.len()).map(|i| r.records[..=k].iter().map(|x| x.agents[i]).collect()).collect();
            let path = dir.join(format!("partition_slow_gossip_k{k}.png"));
            partition_figure(
                &path,
                &PartitionFigure {
                    title: &format!("{}: partition and paths at k = {k}", r.scenario.name),
                    area: r.scenario.area,
                    regions: &rec.regions,
                    paths: &paths,
                    targets: &rec.targets,
                    assignment: Some(&rec.assignment),
                    away: &rec.active.iter().map(|on| !on).collect::<Vec<_>>(),
                },
            )?;
            artifacts.push(Artifact {
                path,
                caption: format!("slow targets, gossip: the partition at k = {k}"),
                reproduces: Some("Figure 9.13 (at the final step)".into()),
            });
        }
    }

    // stationary cost per speed and algorithm
    let speeds: Vec<&str> = SPEEDS.iter().map(|s| s.0).collect();
    let values: Vec<Vec<f64>> = ALGORITHMS
        .iter()
        .map(|a| {
            speeds
                .iter()
                .map(|s| {
                    runs.iter()
                        .find(|r| r.speed == *s && r.algorithm == *a)
                        .map_or(f64::NAN, |r| r.summary.stationary_cost)
                })
                .collect()
        })
        .collect();
    let groups: Vec<BarGroup<'_>> =
        ALGORITHMS.iter().zip(&values).map(|(a, v)| BarGroup { label: a, values: v }).collect();
    for ext in ["svg", "png"] {
        let path = dir.join(format!("stationary_cost.{ext}"));
        bar_chart(
            &path,
            "Stationary cost J-bar by target speed and algorithm",
            "stationary cost (m^2)",
            &speeds,
            &groups,
        )?;
        artifacts.push(Artifact {
            path,
            caption: "stationary cost by target speed and assignment algorithm".into(),
            reproduces: Some("Table 9.2 (cost, quadrotors)".into()),
        });
    }

    let violations: usize = runs.iter().map(|r| r.summary.coverage_violations_total).sum();
    let slowest = runs.iter().map(|r| r.summary.tp_solve_time_median_s).fold(0.0, f64::max);
    let summary = format!(
        "nine quadrotor runs, {violations} coverage violations in all, median TP time at most {:.3} ms per agent \
         and step (the thesis: 0.79-0.82 s)",
        slowest * 1e3
    );
    Ok(ExperimentReport { name: "table-9-1".into(), artifacts, summary })
}
