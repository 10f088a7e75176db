//! Section 9's noise simulations (Table 9.3: gossip, quadrotors, slow
//! targets, 10 agents, 100 targets, R = 40, 60 steps): the sensing noise
//! `xi` of (2.15) (Figure 9.22) and the actuator noise `mu` added to the
//! applied input (Figure 9.23), each level over the same seeds. The
//! sensing study runs every level a second time with (2.15) as printed
//! (`sensing.clip = false`) to hold the thesis's "feasibility is
//! accomplished during the entire simulation" against it.

use super::{Artifact, ExperimentOptions, ExperimentReport, push_checks, study_scenario, write};
use std::path::Path;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Series, cost_chart};
use swarmtrack_sim::record::{OwnerCost, mean};
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::Scenario;

/// `sensing.noise_bound` (in standard deviations) at which the sensing
/// study also runs xi = 1; 3 is the default, 10 is unbounded in effect.
const BOUNDS: &[f64] = &[0.5, 1.0, 2.0, 3.0, 10.0];

/// How far (in %) xi = 1 may cost from xi = 0 for the thesis's "not
/// compromised up to xi = 1" (the issue's line), in the check and in the
/// bounds table alike.
const NOT_COMPROMISED_PCT: f64 = 15.0;

const TABLE_9_3: &str = swarmtrack_sim::library::TABLE_9_1_SLOW_QUADROTOR_GOSSIP;

/// How a run changes the study's scenario after setting its level.
#[derive(Debug, Clone, Copy)]
enum Variant {
    /// The scenario as it is.
    Default,
    /// (2.15) as printed: `sensing.clip = false`.
    AsPrinted,
    /// Another `sensing.noise_bound`.
    Bound(f64),
}

impl Variant {
    fn apply(self, s: &mut Scenario) {
        match self {
            Variant::Default => {}
            Variant::AsPrinted => s.sensing.clip = false,
            Variant::Bound(b) => s.sensing.noise_bound = b,
        }
    }
}

/// One run of a study over its seeds: the level and its variant.
type Run = (f64, Variant);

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
    /// Tracking problems over the seeds (agents times steps).
    problems: usize,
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
    /// This level's mean stationary cost against `base`'s, in % of
    /// `base`'s mean: the change of the means, and the mean of each seed's
    /// change against itself with its standard error (the same seeds at
    /// every level).
    fn against(&self, base: &Level) -> (f64, f64, f64) {
        let b = mean(&base.stationary);
        let (d, se) = swarmtrack_sim::record::paired_difference(&self.stationary, &base.stationary);
        (100.0 * (mean(&self.stationary) / b - 1.0), 100.0 * d / b, 100.0 * se / b)
    }

    /// The owner split per stationary step (mean over steps and seeds).
    fn split_per_step(&self) -> [f64; 4] {
        let d = self.split_steps.max(1) as f64;
        let s = &self.split;
        [s.total() / d, s.altitude / d, s.offset / d, s.spread / d]
    }
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions, noise: Noise) -> Result<ExperimentReport, RunError> {
    let (seeds, table_9_3) = study_scenario(TABLE_9_3, options)?;
    let (name, symbol, values, figure): (&str, &str, &[f64], &str) = match noise {
        Noise::Sensing => ("sensing-noise", "xi", &[0.0, 0.1, 0.5, 1.0, 2.0, 5.0], "Figure 9.22"),
        Noise::Actuator => ("actuator-noise", "mu", &[0.0, 0.02, 0.1, 0.3], "Figure 9.23"),
    };
    // every run of the study, in the order they run: the levels; for the
    // sensing study also every level with (2.15) as printed, to hold the
    // thesis's feasibility claim against it, and xi = 1 with other bounds
    // of the bounded Gaussian, which the thesis does not give
    let plain: Vec<Run> = values.iter().map(|&v| (v, Variant::Default)).collect();
    let sensing_runs: Option<(Vec<Run>, Vec<Run>)> = (noise == Noise::Sensing).then(|| {
        (
            values.iter().map(|&v| (v, Variant::AsPrinted)).collect(),
            BOUNDS.iter().map(|&b| (1.0, Variant::Bound(b))).collect(),
        )
    });
    let runs = plain.len() + sensing_runs.as_ref().map_or(0, |(printed, bounds)| printed.len() + bounds.len());
    let progress = Progress::in_multi(options.multi.as_ref(), name, (runs * seeds) as u64);
    let run_all = |group: &[Run]| -> Result<Vec<Level>, RunError> {
        group.iter().map(|&(v, variant)| run_level(&table_9_3, noise, v, seeds, &progress, variant)).collect()
    };
    let levels = run_all(&plain)?;
    // (as printed, other bounds), for the sensing study only
    let sensing = match &sensing_runs {
        Some((printed, bounds)) => Some((run_all(printed)?, run_all(bounds)?)),
        None => None,
    };
    progress.finish();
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
            Noise::Sensing => format!(
                "Sensing (2.15): z = t + zeta ||x - t||, each component of zeta a Gaussian of std xi clipped at {} xi; \
                 each measurement then moved into the sensed disc and Q (`sensing.clip`, docs/DECISIONS.md).",
                table_9_3.sensing.noise_bound
            ),
            Noise::Actuator => format!(
                "Actuation: u + sigma, each component of sigma a Gaussian of std mu clipped at {} mu, then the actuator's \
                 own limit.",
                table_9_3.actuation.noise_bound
            ),
        }
    );
    for l in &levels {
        let (change, d, se) = l.against(&levels[0]);
        md.push_str(&format!(
            "| {} | {:.4e} | {change:+.1} % | {d:+.1} +- {se:.1} % | {} | {} | {} |\n",
            l.value,
            mean(&l.stationary),
            l.softened,
            l.failed,
            l.violations
        ));
    }
    push_split(&mut md, &levels, symbol);
    let mut checks = Vec::new();
    if let Some((printed, bounded)) = &sensing {
        checks.push(push_as_printed(&mut md, &levels, printed));
        push_bounds(&mut md, &levels[0], bounded);
        if let Some(one) = levels.iter().find(|l| l.value == 1.0) {
            let (change, _, se) = one.against(&levels[0]);
            checks.push(format!(
                "xi = 1 against xi = 0: {change:+.1} % (per-seed standard error {se:.1} %; {} the {NOT_COMPROMISED_PCT} % the thesis's \
                 'not compromised up to xi = 1' allows)",
                if change.abs() <= NOT_COMPROMISED_PCT { "within" } else { "outside" }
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
                .map(|l| format!("{symbol} = {}: {:+.1} %", l.value, l.against(&levels[0]).0))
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

/// One noise level over `seeds` seeds of `table_9_3` (the study's
/// scenario, with the options' steps), the scenario then changed by
/// `variant` (the sensing study's variants; nothing otherwise).
fn run_level(
    table_9_3: &Scenario,
    noise: Noise,
    value: f64,
    seeds: usize,
    progress: &Progress,
    variant: Variant,
) -> Result<Level, RunError> {
    let mut level = Level {
        value,
        stationary: Vec::new(),
        softened: 0,
        failed: 0,
        violations: 0,
        problems: 0,
        curve: Vec::new(),
        split: OwnerCost::default(),
        split_steps: 0,
        off_plan: 0,
        elsewhere: 0,
    };
    let mut sums: Vec<f64> = Vec::new();
    for seed in 1..=seeds as u64 {
        let mut s = table_9_3.clone();
        s.seed = seed;
        match noise {
            Noise::Sensing => s.sensing.noise = value,
            Noise::Actuator => s.actuation.noise = value,
        }
        variant.apply(&mut s);
        // what the agents planned on against the partition (metrics
        // only: the run is the same without them)
        s.estimation.metrics = true;
        s.validate()?;
        let (summary, records) = super::run_records(&s)?;
        level.stationary.push(summary.stationary_cost);
        level.softened += summary.softened_total;
        level.failed += summary.failed_total;
        level.violations += summary.coverage_violations_total;
        level.problems += summary.agents * summary.steps;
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
    Ok(level)
}

/// The table of the sensing levels run with (2.15) as printed (no
/// `sensing.clip`) beside the default, and the check of the thesis's
/// "feasibility is accomplished during the entire simulation for the
/// different observing noises" against it. `levels` and `printed` are the
/// same (non-empty) list of levels, by default and as printed.
fn push_as_printed(md: &mut String, levels: &[Level], printed: &[Level]) -> String {
    let (first, raw_first) = (&levels[0], &printed[0]);
    md.push_str(&format!(
        "\n## (2.15) as printed\n\n\
         The same levels and seeds with raw measurements (`sensing.clip = false`): a measurement beyond the \
         sensing range makes the worst-case constraint (7.8) on it infeasible, and the problem is softened. \
         The thesis reports every tracking problem feasible at every xi. Costs against xi = {} as printed.\n\n\
         | xi | softened TPs, moved into the disc | softened TPs, as printed | coverage violations, as printed | \
         mean stationary cost, as printed | against xi = {} |\n\
         | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        raw_first.value, raw_first.value
    ));
    for (l, r) in levels.iter().zip(printed) {
        md.push_str(&format!(
            "| {} | {} of {} | {} of {} | {} | {:.4e} | {:+.1} % |\n",
            r.value,
            l.softened,
            l.problems,
            r.softened,
            r.problems,
            r.violations,
            mean(&r.stationary),
            r.against(raw_first).0
        ));
    }
    // the levels at which (2.15) as printed softens no more problems than
    // the noise-free run does (which has its own, see `worst-case`)
    let feasible: Vec<String> =
        printed.iter().skip(1).filter(|r| r.softened <= first.softened).map(|r| r.value.to_string()).collect();
    let counts: Vec<String> = printed.iter().map(|r| format!("{} at {}", r.softened, r.value)).collect();
    format!(
        "every TP feasible at every xi (the thesis): with (2.15) as printed, softened TPs {} (of {} per level); {}",
        counts.join(", "),
        raw_first.problems,
        if feasible.is_empty() {
            "every level with noise softens more than the noise-free run".to_string()
        } else {
            format!("as few as the noise-free run at xi = {}", feasible.join(", "))
        }
    )
}

/// The table of xi = 1 at each of [`BOUNDS`] (`bounded`, in that order)
/// against `first`, the noise-free level.
fn push_bounds(md: &mut String, first: &Level, bounded: &[Level]) {
    md.push_str(&format!(
        "\n## The bound of the bounded Gaussian at xi = 1\n\n\
         (2.15) calls each component of zeta a bounded Gaussian without giving the bound (Section 9 writes a \
         Gaussian of standard deviation xi); here it is clipped at b xi, b = 3 by default. The same seeds at \
         xi = 1 with other b (measurements moved into the disc and Q), against xi = {} above; b = 10 is \
         unbounded in effect.\n\n\
         | b | mean stationary cost | against xi = {} | per seed (+- SE) | softened TPs | coverage violations |\n\
         | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        first.value, first.value
    ));
    let (mut within, mut outside) = (Vec::new(), Vec::new());
    for (b, l) in BOUNDS.iter().zip(bounded) {
        let (change, d, se) = l.against(first);
        md.push_str(&format!(
            "| {b} | {:.4e} | {change:+.1} % | {d:+.1} +- {se:.1} % | {} | {} |\n",
            mean(&l.stationary),
            l.softened,
            l.violations
        ));
        if change.abs() <= NOT_COMPROMISED_PCT { &mut within } else { &mut outside }.push(b.to_string());
    }
    let list = |v: &[String]| if v.is_empty() { "none".to_string() } else { v.join(", ") };
    md.push_str(&format!(
        "\nxi = 1 within {NOT_COMPROMISED_PCT} % of xi = {} with b = {}; outside with b = {}.\n",
        first.value,
        list(&within),
        list(&outside)
    ));
}

/// The table of where the stationary cost goes ([`OwnerCost`]), each part
/// per step with its change against the first level (`levels` is not
/// empty: the study's own list of levels).
fn push_split(md: &mut String, levels: &[Level], symbol: &str) {
    let first = &levels[0];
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
