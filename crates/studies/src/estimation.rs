//! Beyond the thesis: raw measurements (the thesis) against per-agent
//! Kalman tracks, and tracks with prediction in the tracking problem, on
//! Table 9.3's setting (gossip, 10 quadrotors, 100 slow targets, R = 40,
//! 60 steps), with fast targets (W_max = 3), and with fast targets whose
//! velocity persists (`targets.motion = "persistent"`, beyond the thesis),
//! over sensing noise levels and seeds ([`swarmtrack_sim::estimation`]).

use super::{Artifact, ExperimentOptions, ExperimentReport, write};
use std::path::Path;
use swarmtrack_core::TargetMotion;
use swarmtrack_sim::estimation::{Association, EstimationMode};
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, line_chart};
use swarmtrack_sim::record::{StepRecord, mean};
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::Scenario;

const TABLE_9_3: &str = swarmtrack_sim::library::TABLE_9_1_SLOW_QUADROTOR_GOSSIP;
const NOISE: [f64; 5] = [0.0, 0.5, 1.0, 2.0, 5.0];
const MODES: [(EstimationMode, Association, &str); 5] = [
    (EstimationMode::Raw, Association::Identity, "raw"),
    (EstimationMode::Filtered, Association::Identity, "filtered"),
    (EstimationMode::Predicted, Association::Identity, "predicted"),
    (EstimationMode::Predicted, Association::Nearest, "predicted, gated NN"),
    (EstimationMode::Predicted, Association::Global, "predicted, gated GNN"),
];

/// The mean J-bar per seed.
fn j_bar(c: &Cell) -> &[f64] {
    &c.stationary
}

/// The mean J (2.7) per seed.
fn j_now(c: &Cell) -> &[f64] {
    &c.realised
}

#[derive(Default)]
struct Cell {
    stationary: Vec<f64>,
    /// Mean J (2.7) at the agents' positions over the second half.
    realised: Vec<f64>,
    rmse: Vec<f64>,
    ospa: Vec<f64>,
    /// Per-seed means over the second half of `targets_off_plan` and
    /// `targets_planned_elsewhere`.
    off_plan: Vec<f64>,
    elsewhere: Vec<f64>,
    handovers: usize,
    lost: usize,
    associations: usize,
    association_errors: usize,
    softened: usize,
    violations: usize,
    steps: usize,
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let seeds = options.seeds.unwrap_or(5).max(1);
    let settings: [(&str, f64, TargetMotion); 3] = [
        ("slow (W_max = 1)", 1.0, TargetMotion::RandomWalk),
        ("fast (W_max = 3)", 3.0, TargetMotion::RandomWalk),
        ("fast persistent (W_max = 3, a = 0.9)", 3.0, TargetMotion::Persistent),
    ];
    let progress = Progress::in_multi(
        options.multi.as_ref(),
        "estimation",
        (settings.len() * NOISE.len() * MODES.len() * seeds) as u64,
    );
    // cells[setting][xi][mode]
    let mut cells: Vec<Vec<Vec<Cell>>> = Vec::new();
    for &(_, w_max, motion) in &settings {
        let mut by_xi = Vec::new();
        for &xi in &NOISE {
            let mut by_mode = Vec::new();
            for &(mode, association, _) in &MODES {
                let mut cell = Cell::default();
                for seed in 1..=seeds as u64 {
                    let mut s = Scenario::from_toml(TABLE_9_3)?;
                    s.seed = seed;
                    if let Some(k) = options.steps {
                        s.steps = k;
                    }
                    s.targets.w_max = swarmtrack_sim::scenario::SpeedBound::Value(w_max);
                    s.targets.motion = motion;
                    s.targets.persistence = 0.9;
                    s.sensing.noise = xi;
                    s.estimation.mode = mode;
                    s.estimation.association = association;
                    s.estimation.metrics = true;
                    s.validate()?;
                    let (summary, records) = super::run_records(&s)?;
                    let half = &records[records.len() / 2..];
                    cell.stationary.push(summary.stationary_cost);
                    cell.realised.push(mean(&half.iter().map(|r| r.cost_single_step).collect::<Vec<_>>()));
                    cell.rmse.push(mean(&half.iter().filter_map(|r| r.estimate_rmse).collect::<Vec<_>>()));
                    cell.ospa.push(mean(&half.iter().filter_map(|r| r.ospa).collect::<Vec<_>>()));
                    let per_step = |f: fn(&StepRecord) -> Option<usize>| {
                        mean(&half.iter().filter_map(|r| f(r).map(|v| v as f64)).collect::<Vec<_>>())
                    };
                    cell.off_plan.push(per_step(|r| r.targets_off_plan));
                    cell.elsewhere.push(per_step(|r| r.targets_planned_elsewhere));
                    cell.handovers += records.iter().map(|r| r.handovers).sum::<usize>();
                    cell.lost += records.iter().map(|r| r.tracks_lost).sum::<usize>();
                    cell.associations += records.iter().map(|r| r.associations).sum::<usize>();
                    cell.association_errors += records.iter().map(|r| r.association_errors).sum::<usize>();
                    cell.softened += summary.softened_total;
                    cell.violations += summary.coverage_violations_total;
                    cell.steps += records.len();
                    progress.bar().inc(1);
                }
                by_mode.push(cell);
            }
            by_xi.push(by_mode);
        }
        cells.push(by_xi);
    }
    progress.finish();

    let mut md = format!(
        "# estimation: raw measurements, Kalman tracks, and prediction ({seeds} seeds per cell)\n\n\
         Table 9.3's setting (`scenarios/table-9-1-slow-quadrotor-gossip.toml`: gossip, 10 quadrotors, 100 targets, \
         R = 40, N = 3, 60 steps) with slow and fast targets, and fast targets whose velocity persists \
         (beyond the thesis: `targets.motion = \"persistent\"`, step-to-step correlation a = 0.9, the same spread \
         as (2.14)'s, the tracks on the matching Gauss-Markov model). raw: the thesis, planning on (2.15)'s measurements \
         (moved into the sensed disc, `sensing.clip`); filtered: each agent's constant-velocity Kalman track per \
         target it senses (estimates kept in the sensed disc), a target's track handed over when its estimate \
         leaves its owner's region; predicted: filtered, each horizon step aiming at the tracks' predictions and the \
         worst case (7.8) widened by one standard deviation of each estimate (at most to the sensed disc's edge); \
         gated NN: the measurements carry no identities, each track takes the nearest measurement inside its \
         99 % gate, nearest pairs first; gated GNN: the one-to-one pairing of least total distance inside the gates \
         (association errors: identity switches, measurements taken into a track whose previous measurement was of \
         another target, per measurement taken in). \
         Stationary cost: mean J-bar (2.8) over the second half, every horizon step scored against the targets' \
         positions at k as the thesis does; J (2.7): mean of the cost at the agents' positions at each step \
         against the targets there, over the second half (what the agents achieved; it does not charge a plan for \
         aiming where the targets will be). RMSE and OSPA (c = 10 m, p = 2) of the positions the \
         agents plan on, over the second half; off plan / elsewhere: targets per step in no tracking problem of \
         the agent whose region holds them / in the tracking problem of an agent whose region does not, over the \
         second half; tracks lost: tracks of own targets dropped unmeasured. A check is \
         met when the mean per-seed difference is below zero by more than twice its standard error (the same \
         seeds in every cell).\n\n\
         | targets | xi | mode | stationary cost | against raw | J (2.7) | against raw | RMSE (m) | OSPA (m) | off plan / elsewhere | \
         hand-overs per step | tracks lost | association errors | softened TPs | coverage violations |\n\
         | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    );
    for (si, (label, _, _)) in settings.iter().enumerate() {
        for (xi_i, xi) in NOISE.iter().enumerate() {
            let raw = mean(&cells[si][xi_i][0].stationary);
            let raw_realised = mean(&cells[si][xi_i][0].realised);
            for (mi, (_, _, name)) in MODES.iter().enumerate() {
                let c = &cells[si][xi_i][mi];
                let cost = mean(&c.stationary);
                let realised = mean(&c.realised);
                md.push_str(&format!(
                    "| {label} | {xi} | {name} | {cost:.4e} | {:+.1} % | {realised:.4e} | {:+.1} % | {:.2} | {:.2} | \
                     {:.1} / {:.1} | {:.1} | {} | {} | {} | {} |\n",
                    100.0 * (cost / raw - 1.0),
                    100.0 * (realised / raw_realised - 1.0),
                    mean(&c.rmse),
                    mean(&c.ospa),
                    mean(&c.off_plan),
                    mean(&c.elsewhere),
                    c.handovers as f64 / c.steps.max(1) as f64,
                    c.lost,
                    if c.associations == 0 {
                        "-".to_string()
                    } else {
                        format!("{:.2} %", 100.0 * c.association_errors as f64 / c.associations as f64)
                    },
                    c.softened,
                    c.violations
                ));
            }
        }
    }
    // paired over the seeds: lower when the mean difference is below zero
    // by more than two standard errors
    let lower = |si: usize, xi: f64, mi: usize, metric: fn(&Cell) -> &[f64]| {
        let x = NOISE.iter().position(|v| *v == xi).unwrap_or(0);
        let (a, b) = (metric(&cells[si][x][mi]), metric(&cells[si][x][0]));
        let (m, se) = swarmtrack_sim::record::paired_difference(a, b);
        (m < -2.0 * se, m, se, mean(a), mean(b))
    };
    let versus = |si: usize, xi: f64, metric: fn(&Cell) -> &[f64]| {
        let (yes, m, se, pred, raw) = lower(si, xi, 2, metric);
        format!(
            "{} ({:.4e} against {raw:.4e}, {:+.2} %; per-seed difference {m:.3e} +- {se:.1e})",
            if yes {
                "yes"
            } else if pred < raw {
                "no, lower by less than the seeds' noise"
            } else {
                "no"
            },
            pred,
            100.0 * (pred / raw - 1.0)
        )
    };
    let checks = [
        format!("prediction beats raw measurements, slow targets, xi = 2: {}", versus(0, 2.0, j_bar)),
        format!("prediction beats raw measurements, slow targets, xi = 5: {}", versus(0, 5.0, j_bar)),
        format!("prediction beats raw measurements, fast targets, xi = 0: {}", versus(1, 0.0, j_bar)),
        format!(
            "filtering (no prediction) beats raw, slow targets, xi = 2 and 5: {} and {}",
            if lower(0, 2.0, 1, j_bar).0 { "yes" } else { "no" },
            if lower(0, 5.0, 1, j_bar).0 { "yes" } else { "no" }
        ),
        format!(
            "beyond the issue, fast persistent targets, xi = 0: prediction beats raw in J-bar: {}; in J (2.7): {}",
            versus(2, 0.0, j_bar),
            versus(2, 0.0, j_now)
        ),
    ];
    md.push_str(
        "\n## Against the issue\n\nThe targets' velocity is redrawn every step (2.14), so a constant-velocity \
         prediction has no persistent motion to follow: with exact measurements (xi = 0) the current position is \
         already the best guess of the next, the tracks learn a velocity of about zero, and prediction plans as the \
         raw measurements do. Its gain is at xi > 0, where the tracks average the noise out. Targets that keep \
         their heading (the persistent rows) give prediction something to follow at every noise level.\n\n",
    );
    for c in &checks {
        md.push_str(&format!("- {c}\n"));
    }
    let table = dir.join("estimation.md");
    write(&table, &md)?;
    let mut artifacts = vec![Artifact {
        path: table,
        caption: "stationary cost, RMSE, OSPA, hand-overs per noise level and mode".into(),
        reproduces: None,
    }];
    for (si, (label, _, _)) in settings.iter().enumerate() {
        let curves: Vec<Vec<(f64, f64)>> = (0..MODES.len())
            .map(|mi| NOISE.iter().enumerate().map(|(x, xi)| (*xi, mean(&cells[si][x][mi].stationary))).collect())
            .collect();
        let series: Vec<Series<'_>> =
            MODES.iter().zip(&curves).map(|((_, _, name), c)| Series { label: name, points: c }).collect();
        let path = dir.join(format!("estimation_{}.svg", ["slow", "fast", "persistent"][si]));
        line_chart(
            &path,
            &format!("estimation, {label}: mean stationary cost against xi"),
            "sensing noise xi",
            "stationary cost J-bar (m^2)",
            &series,
            Scale::Linear,
        )?;
        artifacts.push(Artifact { path, caption: format!("stationary cost against xi, {label}"), reproduces: None });
    }
    Ok(ExperimentReport { name: "estimation".into(), artifacts, summary: checks.join("; ") })
}
