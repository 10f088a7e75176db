//! Section 9's noise simulations (Table 9.3: gossip, quadrotors, slow
//! targets, 10 agents, 100 targets, R = 40, 60 steps): the sensing noise
//! `xi` of (2.15) (Figure 9.22) and the actuator noise `mu` added to the
//! applied input (Figure 9.23), each level over the same seeds.

use super::{Artifact, ExperimentOptions, ExperimentReport, push_checks, write};
use crate::observer::Progress;
use crate::plot::{Series, cost_chart};
use crate::record::{OwnerCost, mean};
use crate::runner::RunError;
use crate::scenario::Scenario;
use std::path::Path;

const TABLE_9_3: &str = include_str!("../../../../scenarios/table-9-1-slow-quadrotor-gossip.toml");

/// Which noise a study varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Noise {
    /// `xi` in (2.15).
    Sensing,
    /// `mu` on the applied input.
    Actuator,
}

struct Level {
    value: f64,
    stationary: Vec<f64>,
    softened: usize,
    failed: usize,
    violations: usize,
    curve: Vec<(f64, f64)>,
    /// Sum of the owner split over the stationary steps of every seed.
    split: OwnerCost,
    /// Number of records in `split`.
    split_steps: usize,
    /// Sums over the same steps of `targets_off_plan` and
    /// `targets_planned_elsewhere`.
    off_plan: usize,
    elsewhere: usize,
}

impl Level {
    /// The owner split per stationary step (mean over steps and seeds).
    fn split_per_step(&self) -> [f64; 4] {
        let d = self.split_steps.max(1) as f64;
        let s = &self.split;
        [s.total() / d, s.altitude / d, s.offset / d, s.spread / d]
    }
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions, noise: Noise) -> Result<ExperimentReport, RunError> {
    let seeds = options.seeds.unwrap_or(5).max(1);
    let (name, symbol, values, figure): (&str, &str, &[f64], &str) = match noise {
        Noise::Sensing => ("sensing-noise", "xi", &[0.0, 0.1, 0.5, 1.0, 2.0, 5.0], "Figure 9.22"),
        Noise::Actuator => ("actuator-noise", "mu", &[0.0, 0.02, 0.1, 0.3], "Figure 9.23"),
    };
    let progress = Progress::for_study(options, name, (values.len() * seeds) as u64);
    let mut levels = Vec::new();
    for &value in values {
        let mut level = Level {
            value,
            stationary: Vec::new(),
            softened: 0,
            failed: 0,
            violations: 0,
            curve: Vec::new(),
            split: OwnerCost::default(),
            split_steps: 0,
            off_plan: 0,
            elsewhere: 0,
        };
        let mut sums: Vec<f64> = Vec::new();
        for seed in 1..=seeds as u64 {
            let mut s = Scenario::from_toml(TABLE_9_3)?;
            s.seed = seed;
            if let Some(k) = options.steps {
                s.steps = k;
            }
            match noise {
                Noise::Sensing => s.sensing.noise = value,
                Noise::Actuator => s.actuation.noise = value,
            }
            // what the agents planned on against the partition (metrics
            // only: the run is the same without them)
            s.estimation.metrics = true;
            s.validate()?;
            let (summary, records) = super::run_records(&s)?;
            level.stationary.push(summary.stationary_cost);
            level.softened += summary.softened_total;
            level.failed += summary.failed_total;
            level.violations += summary.coverage_violations_total;
            // the same stationary half as `stationary_cost`
            for r in &records[records.len() / 2..] {
                level.split.add(&OwnerCost::of(r));
                level.split_steps += 1;
                level.off_plan += r.targets_off_plan.unwrap_or(0);
                level.elsewhere += r.targets_planned_elsewhere.unwrap_or(0);
            }
            sums.resize(records.len(), 0.0);
            for (acc, r) in sums.iter_mut().zip(&records) {
                *acc += r.cost / seeds as f64;
            }
            progress.bar().inc(1);
        }
        level.curve = sums.iter().enumerate().map(|(k, c)| (k as f64, *c)).collect();
        levels.push(level);
    }
    progress.finish();
    let base = mean(&levels[0].stationary);
    let mut md = format!(
        "# {name}: Table 9.3, {seeds} seeds per level\n\n\
         Gossip (Algorithm 5), 10 quadrotors, 100 slow targets (W_max = 1), R = 40, N = 3, 60 steps \
         (`scenarios/table-9-1-slow-quadrotor-gossip.toml`), the same seeds at every level. {}\n\n\
         The per-seed column is the mean of each seed's stationary cost less its own at {symbol} = 0, with its \
         standard error, in % of the mean at {symbol} = 0.\n\n\
         | {symbol} | mean stationary cost | against {symbol} = 0 | per seed (+- SE) | softened TPs | failed TPs | \
         coverage violations |\n\
         | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        match noise {
            Noise::Sensing =>
                "Sensing (2.15): z = t + zeta ||x - t||, each component of zeta a Gaussian of std xi clipped at 3 xi; \
                 each measurement then moved into the sensed disc and Q (`sensing.clip`, docs/DECISIONS.md).",
            Noise::Actuator =>
                "Actuation: u + sigma, each component of sigma a Gaussian of std mu clipped at 3 mu, then the actuator's own limit.",
        }
    );
    // each seed against itself without noise (the same seeds at every level)
    let paired = |l: &Level| {
        let (d, se) = crate::record::paired_difference(&l.stationary, &levels[0].stationary);
        (100.0 * d / base, 100.0 * se / base)
    };
    for l in &levels {
        let m = mean(&l.stationary);
        let (d, se) = paired(l);
        md.push_str(&format!(
            "| {} | {m:.4e} | {:+.1} % | {d:+.1} +- {se:.1} % | {} | {} | {} |\n",
            l.value,
            100.0 * (m / base - 1.0),
            l.softened,
            l.failed,
            l.violations
        ));
    }
    push_split(&mut md, &levels, symbol);
    let mut checks = Vec::new();
    if noise == Noise::Sensing {
        if let Some(one) = levels.iter().find(|l| l.value == 1.0) {
            let rel = mean(&one.stationary) / base - 1.0;
            let (_, se) = paired(one);
            checks.push(format!(
                "xi = 1 against xi = 0: {:+.1} % (per-seed standard error {se:.1} %; {} the 15 % the thesis's \
                 'not compromised up to xi = 1' allows)",
                100.0 * rel,
                if rel.abs() <= 0.15 { "within" } else { "outside" }
            ));
        }
        let above: Vec<&Level> = levels.iter().filter(|l| l.value >= 1.0).collect();
        let increasing = above.windows(2).all(|w| mean(&w[1].stationary) > mean(&w[0].stationary));
        checks.push(format!("from xi = 1 up, larger xi costs more: {}", if increasing { "yes" } else { "no" }));
    }
    if !checks.is_empty() {
        push_checks(&mut md, "Against the thesis", &checks);
    }
    let table = dir.join(format!("{}.md", name.replace('-', "_")));
    write(&table, &md)?;
    let labels: Vec<String> = levels.iter().map(|l| format!("{symbol} = {}", l.value)).collect();
    let series: Vec<Series<'_>> =
        levels.iter().zip(&labels).map(|(l, s)| Series { label: s, points: &l.curve }).collect();
    let path = dir.join(format!("{}.svg", name.replace('-', "_")));
    cost_chart(&path, &format!("{name}: mean cost J-bar against k over {seeds} seeds"), &series)?;
    let summary = if checks.is_empty() {
        format!(
            "stationary cost {}",
            levels
                .iter()
                .map(|l| format!("{symbol} = {}: {:+.1} %", l.value, 100.0 * (mean(&l.stationary) / base - 1.0)))
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        checks.join("; ")
    };
    Ok(ExperimentReport {
        name: name.into(),
        artifacts: vec![
            Artifact {
                path: table,
                caption: format!("stationary cost and feasibility against {symbol}"),
                reproduces: Some(figure.into()),
            },
            Artifact { path, caption: format!("mean cost against k per {symbol}"), reproduces: Some(figure.into()) },
        ],
        summary,
    })
}

/// The table of where the stationary cost goes ([`OwnerCost`]), each part
/// per step with its change against the first level.
fn push_split(md: &mut String, levels: &[Level], symbol: &str) {
    let Some(first) = levels.first() else { return };
    let base = first.split_per_step();
    md.push_str(&format!(
        "\n## Where the cost goes\n\n\
         J (2.7)'s distance term at the stationary steps with every target charged to its owner, \
         split by the parallel-axis theorem (`OwnerCost`, per step, mean over the seeds; m^2, change against \
         {symbol} = {}): agents' altitude, agents off their targets' centroid (the tracking layer), targets \
         about their owner's centroid (the assignment layer). The last two columns count, per step, targets \
         in no tracking problem of an agent whose region holds them, and targets in the tracking problem of an \
         agent whose region does not (a measurement across a border moves them); these and the targets in no \
         region are per step.\n\n\
         | {symbol} | owner distance term | altitude | agents off their targets' centroid | RMS off (m) | \
         targets about their owner's centroid | targets in no region | off their owner's plan | in another's plan |\n\
         | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        first.value
    ));
    for l in levels {
        let p = l.split_per_step();
        let steps = l.split_steps.max(1) as f64;
        // changes below half a square metre (rounding of equal sums) print as +0
        let cell = |j: usize| {
            let d = p[j] - base[j];
            format!("{:.0} ({:+.0})", p[j], if d.abs() < 0.5 { 0.0 } else { d })
        };
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {} | {:.2} | {:.2} | {:.2} |\n",
            l.value,
            cell(0),
            cell(1),
            cell(2),
            l.split.rms_offset(),
            cell(3),
            l.split.unowned as f64 / steps,
            l.off_plan as f64 / steps,
            l.elsewhere as f64 / steps
        ));
    }
    if let Some(one) = levels.iter().find(|l| l.value == 1.0) {
        let p = one.split_per_step();
        let rise = p[0] - base[0];
        if rise > 0.0 {
            md.push_str(&format!(
                "\nAt {symbol} = 1 the owner distance term is {:+.1} % above {symbol} = {}: {:.0} % of the rise is \
                 agents off their targets' centroid, {:.0} % targets about their owner's centroid.\n",
                100.0 * rise / base[0],
                first.value,
                100.0 * (p[2] - base[2]) / rise,
                100.0 * (p[3] - base[3]) / rise
            ));
        }
    }
}
