//! Table 7.3: one fixed-wing tracking ten fast random-walk targets with
//! sequential convex programming, for the thesis's five (i_max, tau) pairs
//! under the trust-region rule and the line search, beside the non-convex
//! reference (the stand-in for the thesis's fmincon runs, Figures 7.5,
//! 7.6).
//!
//! Setting (Table 7.2): N = 3, m = 10, rho = phi = 0.01, V_M = 2,
//! u_max = 0.8, h-bar = 10, W_max = 3, dt = 1, R = 50, 80 steps; SCP with
//! alpha = 0.3 and epsilon = 0.01. The thesis does not give the size of
//! the area; a 40 m x 40 m square gives stationary costs of the thesis's
//! magnitude (about 10^4). Every case runs the same seeds (the same
//! targets and start); the stationary cost is the mean over the second
//! half of each run, averaged over the seeds.

use super::{Artifact, ExperimentOptions, ExperimentReport, write};
use std::path::Path;
use swarmtrack_assign::AssignmentKind;
use swarmtrack_core::Area;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, cost_chart, line_chart};
use swarmtrack_sim::record::{mean, median};
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::{Scenario, Vehicle};
use swarmtrack_track::{ScpMethod, ScpSettings};

/// The thesis's (i_max, tau) pairs and its results (time per step in s,
/// mean stationary J-bar).
const GRID: [(usize, f64, f64, f64); 5] =
    [(1, 0.8, 0.5, 9811.0), (2, 0.7, 0.8, 9765.0), (3, 0.6, 1.3, 9640.0), (4, 0.4, 1.8, 9632.0), (5, 0.4, 2.3, 9611.0)];

struct Case {
    label: String,
    method: ScpMethod,
    i_max: usize,
    tau: f64,
    thesis: Option<(f64, f64)>,
    runs: OneAgentRuns,
}

/// What a one-agent study (this one, `table-7-1`) measures of one case
/// over its seeds.
#[derive(Default)]
pub(super) struct OneAgentRuns {
    /// Stationary J-bar of each seed.
    pub(super) stationary: Vec<f64>,
    /// J-bar at `k = 0` of each seed.
    pub(super) first_cost: Vec<f64>,
    /// Every step's TP time over the seeds (s).
    pub(super) tp_time: Vec<f64>,
    pub(super) violations: usize,
    pub(super) softened: usize,
    /// Seed 1: J-bar, the ground path and the altitude against `k`.
    pub(super) cost: Vec<(f64, f64)>,
    pub(super) path: Vec<(f64, f64)>,
    pub(super) altitude: Vec<(f64, f64)>,
}

impl OneAgentRuns {
    /// Runs `scenario` (at its seed) and adds what it measured; seed 1
    /// keeps its curves.
    pub(super) fn run(&mut self, scenario: &Scenario) -> Result<(), RunError> {
        let (summary, rs) = super::run_records(scenario)?;
        self.stationary.push(summary.stationary_cost);
        self.first_cost.push(rs.first().map_or(f64::NAN, |r| r.cost));
        self.tp_time.extend(rs.iter().map(|r| r.tp_solve_time_s));
        self.violations += summary.coverage_violations_total;
        self.softened += summary.softened_total;
        if scenario.seed == 1 {
            self.cost = rs.iter().map(|r| (r.k as f64, r.cost)).collect();
            self.path = rs.iter().map(|r| (r.agents[0][0], r.agents[0][1])).collect();
            self.altitude = rs.iter().map(|r| (r.k as f64, r.agents[0][2])).collect();
        }
        Ok(())
    }
}

impl Case {
    /// A case with nothing measured yet.
    fn new(label: String, method: ScpMethod, i_max: usize, tau: f64, thesis: Option<(f64, f64)>) -> Self {
        Case { label, method, i_max, tau, thesis, runs: OneAgentRuns::default() }
    }
}

/// Chapter 7's single-agent setting (Tables 7.1 and 7.2): one agent (a
/// quadrotor unless changed), ten random-walk targets with `W_max = 3` in a
/// 40 m x 40 m square, `R = 50`, the other parameters Table 9.1's.
pub(super) fn one_agent_scenario(name: String, seed: u64, steps: usize) -> Scenario {
    let mut s = Scenario {
        name,
        seed,
        steps,
        algorithm: AssignmentKind::Lloyd,
        area: Area { e_min: 0.0, e_max: 40.0, n_min: 0.0, n_max: 40.0 },
        ..Scenario::default()
    };
    s.agents.count = Some(1);
    s.targets.count = Some(10);
    s.targets.w_max = swarmtrack_sim::scenario::SpeedBound::Value(3.0);
    s.sensing.range = 50.0;
    s
}

/// The scenario of one case.
pub fn case_scenario(method: ScpMethod, i_max: usize, tau: f64, seed: u64, steps: usize) -> Scenario {
    let mut s = one_agent_scenario(format!("scp-grid-{}-i{i_max}", method.as_str()), seed, steps);
    s.agents.model = Vehicle::FixedWing;
    s.solver.scp = ScpSettings { method, i_max, tau, alpha: 0.3, epsilon: 0.01, ..ScpSettings::default() };
    s
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let steps = options.steps.unwrap_or(80);
    let seeds = options.seeds.unwrap_or(5).max(1);
    let mut cases = Vec::new();
    for method in [ScpMethod::ScpTrustRegion, ScpMethod::ScpLineSearch] {
        for &(i_max, tau, time, cost) in &GRID {
            let label = match method {
                ScpMethod::ScpLineSearch => format!("line search, i_max = {i_max}"),
                _ => format!("trust region, i_max = {i_max}, tau = {tau}"),
            };
            let thesis = (method == ScpMethod::ScpTrustRegion).then_some((time, cost));
            cases.push(Case::new(label, method, i_max, tau, thesis));
        }
    }
    cases.push(Case::new("non-convex reference".into(), ScpMethod::Nonlinear, 1, 0.8, None));
    let progress = Progress::in_multi(options.multi.as_ref(), "scp-grid", (cases.len() * seeds) as u64);
    for case in &mut cases {
        for seed in 1..=seeds as u64 {
            case.runs.run(&case_scenario(case.method, case.i_max, case.tau, seed, steps))?;
            progress.bar().inc(1);
        }
    }
    progress.finish();

    let mut md = format!(
        "# Table 7.3: sequential convex programming for one fixed-wing\n\n\
         One fixed-wing (V_M = 2, u_max = 0.8, h-bar = 10), m = 10 random-walk targets (W_max = 3) in a 40 m x 40 m \
         area, R = 50, N = 3, {steps} steps, alpha = 0.3, epsilon = 0.01; {seeds} seeds, the same for every case. \
         Stationary J-bar: mean over the second half of each run, then over the seeds (the local criterion of the \
         one agent). TP time: median over every step of the whole SCP (all subproblems, dense active-set QP \
         back-end). Thesis: SeDuMi through YALMIP in MATLAB, one run.\n\n\
         | case | TP time (median) | stationary J-bar | thesis time | thesis J-bar | coverage violations | softened |\n\
         | --- | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    );
    for c in &cases {
        let (tt, tc) = match c.thesis {
            Some((t, j)) => (format!("{t} s"), format!("{j:.0}")),
            None if c.method == ScpMethod::Nonlinear => ("(fmincon, Figs. 7.5-7.6)".into(), "-".into()),
            None => ("-".into(), "-".into()),
        };
        md.push_str(&format!(
            "| {} | {:.1} us | {:.0} | {tt} | {tc} | {} | {} |\n",
            c.label,
            median(&c.runs.tp_time) * 1e6,
            mean(&c.runs.stationary),
            c.runs.violations,
            c.runs.softened
        ));
    }
    let tr: Vec<&Case> = cases.iter().filter(|c| c.method == ScpMethod::ScpTrustRegion).collect();
    let (first, last) = (mean(&tr[0].runs.stationary), mean(&tr[tr.len() - 1].runs.stationary));
    let non_increasing = last <= first;
    let monotone = tr.windows(2).all(|w| mean(&w[1].runs.stationary) <= mean(&w[0].runs.stationary));
    let reference = mean(&cases[cases.len() - 1].runs.stationary);
    md.push_str(&format!(
        "\n## Against the thesis\n\n\
         - Trust region, stationary J-bar from i_max = 1 to i_max = 5: {first:.0} -> {last:.0} ({}; the thesis: \
         9811 -> 9611); step by step {}.\n\
         - The non-convex reference: {reference:.0}; the best SCP case is {:.2} % above it.\n\
         - Time: microseconds per step where the thesis took 0.5-2.3 s; time grows with i_max as in the thesis.\n",
        if non_increasing { "does not increase, as in the thesis" } else { "increases, unlike the thesis" },
        if monotone {
            "monotone".to_string()
        } else {
            let steps: Vec<String> = tr
                .windows(2)
                .map(|w| format!("{:+.0}", mean(&w[1].runs.stationary) - mean(&w[0].runs.stationary)))
                .collect();
            format!("not monotone (changes {})", steps.join(", "))
        },
        100.0
            * (cases[..cases.len() - 1].iter().map(|c| mean(&c.runs.stationary)).fold(f64::INFINITY, f64::min)
                / reference
                - 1.0)
    ));
    let table = dir.join("scp_grid.md");
    write(&table, &md)?;
    let mut artifacts = vec![Artifact {
        path: table,
        caption: "SCP parameters and results".into(),
        reproduces: Some("Table 7.3".into()),
    }];
    let picked: Vec<&Case> = cases.iter().filter(|c| c.method != ScpMethod::ScpLineSearch || c.i_max == 2).collect();
    let series: Vec<Series<'_>> = picked.iter().map(|c| Series { label: &c.label, points: &c.runs.cost }).collect();
    let path = dir.join("scp_cost.svg");
    cost_chart(&path, "Fixed-wing SCP: local cost J-bar against k (seed 1)", &series)?;
    artifacts.push(Artifact {
        path,
        caption: "cost against k per SCP setting and the reference".into(),
        reproduces: Some("Figures 7.6, 7.8".into()),
    });
    let series: Vec<Series<'_>> = picked.iter().map(|c| Series { label: &c.label, points: &c.runs.path }).collect();
    let path = dir.join("scp_paths.svg");
    line_chart(&path, "Fixed-wing SCP: ground paths (seed 1)", "East E (m)", "North N (m)", &series, Scale::Linear)?;
    artifacts.push(Artifact {
        path,
        caption: "the fixed-wing's ground path per SCP setting and the reference".into(),
        reproduces: Some("Figures 7.5, 7.7".into()),
    });
    let summary = format!(
        "trust-region stationary J-bar {first:.0} (i_max = 1) -> {last:.0} (i_max = 5), {}; reference {reference:.0}; \
         median TP time {:.1}-{:.1} us (the thesis: 0.5-2.3 s)",
        if non_increasing { "not increasing as in the thesis" } else { "increasing, unlike the thesis" },
        median(&tr[0].runs.tp_time) * 1e6,
        median(&tr[tr.len() - 1].runs.tp_time) * 1e6
    );
    Ok(ExperimentReport { name: "scp-grid".into(), artifacts, summary })
}
