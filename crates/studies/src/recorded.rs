//! Beyond the thesis: the method on real motion. Windows of SkillCorner's
//! tracking of match 2417 (players and referee; credit SkillCorner, MIT
//! licence, `data/README.md`) replayed as the targets of
//! `scenarios/recorded-skillcorner-quadrotor-gossip.toml`, each beside its
//! synthetic twin (the same slots, presence and appearances, (2.14)'s
//! motion at the same `W_max`: `targets.synthetic_twin`); gossip and
//! synchronous assignment; raw, filtered and predicted estimation.

use super::{Artifact, ExperimentOptions, ExperimentReport, write};
use std::path::Path;
use swarmtrack_assign::AssignmentKind;
use swarmtrack_sim::estimation::EstimationMode;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, line_chart};
use swarmtrack_sim::record::{RecordedSummary, StepRecord, Summary, mean};
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::Scenario;

/// The file time `t` (s) at step 0 of each window: three in each half,
/// spread over it (the half-time break, about 2900 to 3900 s, has no
/// pitch on the broadcast).
pub const WINDOWS: [f64; 6] = [400.0, 1300.0, 2200.0, 4300.0, 5200.0, 6100.0];
/// Sensing noise factors of the estimation runs (std `xi d` at distance
/// `d`: 0.05 is 1 m at 20 m).
const NOISE: [f64; 2] = [0.0, 0.05];
const MODES: [(EstimationMode, &str); 3] =
    [(EstimationMode::Raw, "raw"), (EstimationMode::Filtered, "filtered"), (EstimationMode::Predicted, "predicted")];

/// One run's figures.
struct Outcome {
    rec: RecordedSummary,
    violations: usize,
    softened: usize,
    rmse: f64,
    gospa: f64,
    /// Mean of J (2.7) per present target over the steps with one: the
    /// cost at the agents' positions against the targets there.
    realised: f64,
    /// Per step: `(k, targets present, cost per present target)`.
    steps: Vec<(f64, f64, f64)>,
}

fn outcome(summary: &Summary, records: &[StepRecord]) -> Outcome {
    Outcome {
        rec: summary.recorded.clone().unwrap_or_default(),
        violations: summary.coverage_violations_total,
        softened: summary.softened_total,
        rmse: mean(&records.iter().filter_map(|r| r.estimate_rmse).collect::<Vec<_>>()),
        gospa: mean(&records.iter().filter_map(|r| r.gospa).collect::<Vec<_>>()),
        realised: mean(
            &records
                .iter()
                .filter_map(|r| r.targets_present.filter(|m| *m > 0).map(|m| r.cost_single_step / m as f64))
                .collect::<Vec<_>>(),
        ),
        steps: records
            .iter()
            .map(|r| (r.k as f64, r.targets_present.unwrap_or(0) as f64, r.cost_per_target.unwrap_or(0.0)))
            .collect(),
    }
}

/// The window's scenario.
fn window(base: &Scenario, start: f64, algorithm: AssignmentKind, twin: bool) -> Scenario {
    let mut s = base.clone();
    s.targets.start = Some(start);
    s.targets.synthetic_twin = twin;
    s.algorithm = algorithm;
    s.estimation.metrics = true;
    s
}

/// Draws `series` into `path` (a linear line chart with its title, x axis
/// and y axis labels) and lists it with `caption`.
fn chart(
    artifacts: &mut Vec<Artifact>,
    path: &Path,
    [title, x, y]: [&str; 3],
    series: &[Series<'_>],
    caption: &str,
) -> Result<(), RunError> {
    line_chart(path, title, x, y, series, Scale::Linear)?;
    artifacts.push(Artifact { path: path.to_path_buf(), caption: caption.into(), reproduces: None });
    Ok(())
}

/// Sample standard deviation (divisor `n - 1`; 0 for fewer than two values).
fn spread(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

struct Window {
    start: f64,
    recorded: Outcome,
    twin: Outcome,
    sync: Outcome,
    sync_twin: Outcome,
    /// `estimation[xi][mode]`, gossip on the recorded window.
    estimation: Vec<Vec<Outcome>>,
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let mut base = swarmtrack_sim::library::scenario("recorded-skillcorner-quadrotor-gossip")?;
    if let Some(k) = options.steps {
        base.steps = k;
    }
    let runs_per_window = 4 + NOISE.len() * MODES.len();
    let progress = Progress::in_multi(options.multi.as_ref(), "recorded", (WINDOWS.len() * runs_per_window) as u64);
    let run = |s: &Scenario, to: Option<&Path>| -> Result<Outcome, RunError> {
        s.validate()?;
        let (summary, records) = match to {
            Some(d) => super::seed_run(d, s, s.seed)?,
            None => super::run_records(s)?,
        };
        progress.bar().inc(1);
        Ok(outcome(&summary, &records))
    };
    let mut windows = Vec::new();
    for (w, &start) in WINDOWS.iter().enumerate() {
        let gossip = window(&base, start, AssignmentKind::Gossip, false);
        // the first window's recorded and twin runs are written out (trace,
        // figures, replay page)
        let recorded = run(&gossip, (w == 0).then(|| dir.join("window-1-recorded")).as_deref())?;
        let twin = run(
            &window(&base, start, AssignmentKind::Gossip, true),
            (w == 0).then(|| dir.join("window-1-twin")).as_deref(),
        )?;
        let sync = run(&window(&base, start, AssignmentKind::Sync, false), None)?;
        let sync_twin = run(&window(&base, start, AssignmentKind::Sync, true), None)?;
        let mut estimation = Vec::new();
        for &xi in &NOISE {
            let mut by_mode = Vec::new();
            for &(mode, _) in &MODES {
                let mut s = gossip.clone();
                s.sensing.noise = xi;
                s.estimation.mode = mode;
                by_mode.push(run(&s, None)?);
            }
            estimation.push(by_mode);
        }
        windows.push(Window { start, recorded, twin, sync, sync_twin, estimation });
    }
    progress.finish();

    let steps = base.steps;
    let dt = base.tracking.dt;
    let mut md = format!(
        "# recorded: real football motion against its synthetic twin\n\n\
         `scenarios/recorded-skillcorner-quadrotor-gossip.toml`: the players and referee of SkillCorner's open \
         broadcast tracking of match 2417 (FC Bayern München v Borussia Dortmund, 2019-11-09; credit \
         SkillCorner, MIT licence; `data/README.md`) on the 105 x 68 m pitch as Q, 4 quadrotors (v_max = 10 m/s, \
         f_max = 4 m/s^2, h_min = 10 m, R = 40 m, N = 3), {} windows of {steps} steps of {dt} s, each from the file \
         time in the first column. A target exists while the broadcast shows it; W_max is \"auto\" (the 99th \
         percentile of the window's per-step speeds). The synthetic twin has the same slots, the same targets \
         present at every step, each appearing where the recording has it appear, but moving by (2.14) at the same \
         W_max: the same area, team and per-step target count. Cost per target: J-bar (2.8) over the targets \
         present, divided by their number, averaged over the steps with a target. Breaches: targets that moved \
         more than W_max dt in a step; a coverage violation \"with a breach\" is one at a step with at least one. \
         Estimation (gossip): sensing noise of standard deviation xi d at distance d, raw measurements (the \
         thesis), per-agent Kalman tracks (filtered), tracks with prediction (predicted); RMSE and GOSPA (c = 10 m, \
         p = 2) of the positions the agents plan on.\n\n\
         ## The windows against their twins\n\n\
         | window (s) | targets present (mean, range) | W_max (m/s) | breaches (moves / steps) | cost per target, \
         recorded | twin | recorded / twin | violations recorded (with / without breach) | twin | softened recorded \
         | twin | sync: cost per target, recorded | twin | sync violations recorded / twin |\n\
         | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
        WINDOWS.len()
    );
    for w in &windows {
        let (r, t) = (&w.recorded, &w.twin);
        md.push_str(&format!(
            "| {:.0}-{:.0} | {:.1} ({}-{}) | {:.2} | {} / {} | {:.1} | {:.1} | {:.2} | {} ({} / {}) | {} | {} | {} | \
             {:.1} | {:.1} | {} / {} |\n",
            w.start,
            w.start + steps as f64 * dt,
            r.rec.mean_targets_present,
            r.rec.min_targets_present,
            r.rec.max_targets_present,
            r.rec.w_max,
            r.rec.targets_over_w_max_total,
            r.rec.steps_with_breach,
            r.rec.mean_cost_per_target,
            t.rec.mean_cost_per_target,
            r.rec.mean_cost_per_target / t.rec.mean_cost_per_target,
            r.violations,
            r.rec.coverage_violations_with_breach,
            r.rec.coverage_violations_without_breach,
            t.violations,
            r.softened,
            t.softened,
            w.sync.rec.mean_cost_per_target,
            w.sync_twin.rec.mean_cost_per_target,
            w.sync.violations,
            w.sync_twin.violations,
        ));
    }
    let all = |f: &dyn Fn(&Window) -> f64| windows.iter().map(f).collect::<Vec<f64>>();
    let sum = |f: &dyn Fn(&Window) -> usize| windows.iter().map(f).sum::<usize>();
    let ratio = all(&|w| w.recorded.rec.mean_cost_per_target / w.twin.rec.mean_cost_per_target);
    let (viol, with_breach) =
        (sum(&|w| w.recorded.violations), sum(&|w| w.recorded.rec.coverage_violations_with_breach));
    md.push_str(&format!(
        "| all | {:.1} | {:.2} | {} / {} | {:.1} | {:.1} | {:.2} +- {:.2} | {viol} ({with_breach} / {}) | {} | {} | {} | \
         {:.1} | {:.1} | {} / {} |\n",
        mean(&all(&|w| w.recorded.rec.mean_targets_present)),
        mean(&all(&|w| w.recorded.rec.w_max)),
        sum(&|w| w.recorded.rec.targets_over_w_max_total),
        sum(&|w| w.recorded.rec.steps_with_breach),
        mean(&all(&|w| w.recorded.rec.mean_cost_per_target)),
        mean(&all(&|w| w.twin.rec.mean_cost_per_target)),
        mean(&ratio),
        spread(&ratio),
        viol - with_breach,
        sum(&|w| w.twin.violations),
        sum(&|w| w.recorded.softened),
        sum(&|w| w.twin.softened),
        mean(&all(&|w| w.sync.rec.mean_cost_per_target)),
        mean(&all(&|w| w.sync_twin.rec.mean_cost_per_target)),
        sum(&|w| w.sync.violations),
        sum(&|w| w.sync_twin.violations),
    ));

    md.push_str(
        "\n## Estimation on real motion (gossip)\n\n\
         J-bar scores every horizon step against the targets' positions at k (as the thesis does), which charges a \
         plan for aiming where the targets will be; J (2.7) per target is the cost at the agents' positions \
         against the targets there, what the agents achieved.\n\n\
         | window (s) | xi | mode | cost per target | against raw | J (2.7) per target | against raw | RMSE (m) | \
         GOSPA (m) | violations | softened |\n\
         | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
    );
    // prediction against raw, per noise level: the difference per window
    let mut differences: Vec<Vec<f64>> = vec![Vec::new(); NOISE.len()];
    let mut realised: Vec<Vec<f64>> = vec![Vec::new(); NOISE.len()];
    for w in &windows {
        for (x, xi) in NOISE.iter().enumerate() {
            let raw = w.estimation[x][0].rec.mean_cost_per_target;
            let raw_j = w.estimation[x][0].realised;
            for (m, (_, name)) in MODES.iter().enumerate() {
                let o = &w.estimation[x][m];
                let c = o.rec.mean_cost_per_target;
                let d = 100.0 * (c / raw - 1.0);
                let dj = 100.0 * (o.realised / raw_j - 1.0);
                if m == 2 {
                    differences[x].push(d);
                    realised[x].push(dj);
                }
                md.push_str(&format!(
                    "| {:.0} | {xi} | {name} | {c:.1} | {d:+.1} % | {:.1} | {dj:+.1} % | {:.3} | {:.2} | {} | {} |\n",
                    w.start, o.realised, o.rmse, o.gospa, o.violations, o.softened
                ));
            }
        }
    }
    let mut checks = Vec::new();
    let describe = |d: &[f64]| {
        format!(
            "{:+.1} % on average over the {} windows (spread across windows {:.1} %, from {:+.1} % to {:+.1} %), \
             lower in {} of {}",
            mean(d),
            d.len(),
            spread(d),
            d.iter().copied().fold(f64::INFINITY, f64::min),
            d.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            d.iter().filter(|v| **v < 0.0).count(),
            d.len()
        )
    };
    for (x, xi) in NOISE.iter().enumerate() {
        checks.push(format!(
            "prediction against raw planning on real motion, xi = {xi}: J-bar per target {}; J (2.7) per target {}",
            describe(&differences[x]),
            describe(&realised[x])
        ));
    }
    checks.push(format!(
        "coverage violations on the recorded windows (gossip, raw): {viol}, of which {with_breach} at a step with a \
         breach of W_max and {} at a step without; the twins: {}",
        viol - with_breach,
        sum(&|w| w.twin.violations)
    ));
    checks.push(format!(
        "real motion against the model: cost per target recorded / twin {:.2} on average (spread {:.2}); softened \
         problems {} recorded, {} twin",
        mean(&ratio),
        spread(&ratio),
        sum(&|w| w.recorded.softened),
        sum(&|w| w.twin.softened)
    ));
    super::push_checks(&mut md, "Findings", &checks);
    let table = dir.join("recorded.md");
    write(&table, &md)?;
    let mut artifacts = vec![Artifact {
        path: table,
        caption: "real football motion against its synthetic twin: cost per target, coverage, breaches of W_max, \
                  estimation"
            .into(),
        reproduces: None,
    }];

    // per window: cost per target, recorded and twin, gossip and sync
    let per_window = |f: &dyn Fn(&Window) -> f64| windows.iter().map(|w| (w.start, f(w))).collect::<Vec<_>>();
    let curves = [
        ("gossip, recorded", per_window(&|w| w.recorded.rec.mean_cost_per_target)),
        ("gossip, twin", per_window(&|w| w.twin.rec.mean_cost_per_target)),
        ("sync, recorded", per_window(&|w| w.sync.rec.mean_cost_per_target)),
        ("sync, twin", per_window(&|w| w.sync_twin.rec.mean_cost_per_target)),
    ];
    let series: Vec<Series<'_>> = curves.iter().map(|(l, p)| Series { label: l, points: p }).collect();
    chart(
        &mut artifacts,
        &dir.join("recorded_cost_per_target.svg"),
        ["cost per present target, per window", "window start (s)", "cost per target (m^2)"],
        &series,
        "cost per present target per window, recorded and twin",
    )?;

    let mut predicted: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for (x, xi) in NOISE.iter().enumerate() {
        for (what, d) in [("J-bar", &differences[x]), ("J (2.7)", &realised[x])] {
            predicted.push((
                format!("{what}, xi = {xi}"),
                windows.iter().zip(d.iter()).map(|(w, d)| (w.start, *d)).collect(),
            ));
        }
    }
    let series: Vec<Series<'_>> = predicted.iter().map(|(l, p)| Series { label: l, points: p }).collect();
    chart(
        &mut artifacts,
        &dir.join("recorded_prediction.svg"),
        ["prediction against raw planning on real motion", "window start (s)", "cost per target, difference (%)"],
        &series,
        "prediction against raw planning per window",
    )?;

    let first = &windows[0];
    let present: Vec<(f64, f64)> = first.recorded.steps.iter().map(|s| (s.0, s.1)).collect();
    let cost_rec: Vec<(f64, f64)> = first.recorded.steps.iter().filter(|s| s.1 > 0.0).map(|s| (s.0, s.2)).collect();
    let cost_twin: Vec<(f64, f64)> = first.twin.steps.iter().filter(|s| s.1 > 0.0).map(|s| (s.0, s.2)).collect();
    chart(
        &mut artifacts,
        &dir.join("recorded_window_1.svg"),
        [&format!("window {:.0} s: cost per present target", first.start), "step k", "cost per target (m^2)"],
        &[Series { label: "recorded", points: &cost_rec }, Series { label: "twin", points: &cost_twin }],
        "the first window step by step, recorded and twin",
    )?;
    chart(
        &mut artifacts,
        &dir.join("recorded_presence.svg"),
        [&format!("window {:.0} s: targets present", first.start), "step k", "targets present"],
        &[Series { label: "recorded (and twin)", points: &present }],
        "targets present at each step of the first window",
    )?;
    for name in ["window-1-recorded", "window-1-twin"] {
        artifacts.push(Artifact {
            path: dir.join(name).join("replay.html"),
            caption: format!("{name}: replay (targets appear and vanish)"),
            reproduces: None,
        });
    }
    Ok(ExperimentReport { name: "recorded".into(), artifacts, summary: checks.join("; ") })
}
