//! Table 7.1: one quadrotor's local tracking problem in closed loop, ten
//! fast random-walk targets, Problem 6 as an SDP (the thesis's SeDuMi
//! formulation, Figures 7.3 and 7.4) beside the SOCP it is equivalent to.
//!
//! Setting (Table 7.1): N = 3, m = 10, rho = phi = 0.01, h_min = 10,
//! v_max = f_max = 2, W_max = 3, dt = 1, R = 50, 80 steps. The area is the
//! 40 m x 40 m square of `scp-grid` (the thesis gives none). Both
//! formulations run the same seeds (the same targets and start).

use super::scp_grid::OneAgentRuns;
use super::{Artifact, ExperimentOptions, ExperimentReport, push_checks, write};
use std::path::Path;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, cost_chart, line_chart};
use swarmtrack_sim::record::{mean, median};
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::Scenario;
use swarmtrack_track::FormulationKind;

/// The thesis's time per step (SeDuMi 1.3, MATLAB R2012a).
const THESIS_TIME_S: f64 = 0.6;

/// The scenario of one run.
pub fn case_scenario(formulation: FormulationKind, seed: u64, steps: usize) -> Scenario {
    let mut s = super::scp_grid::one_agent_scenario(format!("table-7-1-{}", formulation.as_str()), seed, steps);
    s.solver.formulation = formulation;
    s
}

struct Case {
    formulation: FormulationKind,
    runs: OneAgentRuns,
}

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let steps = options.steps.unwrap_or(80);
    let seeds = options.seeds.unwrap_or(5).max(1);
    let formulations = [FormulationKind::Sdp, FormulationKind::Socp];
    let progress = Progress::in_multi(options.multi.as_ref(), "table-7-1", (formulations.len() * seeds) as u64);
    let mut cases = Vec::new();
    for formulation in formulations {
        let mut case = Case { formulation, runs: OneAgentRuns::default() };
        for seed in 1..=seeds as u64 {
            let scenario = case_scenario(formulation, seed, steps);
            scenario.validate()?;
            case.runs.run(&scenario)?;
            progress.bar().inc(1);
        }
        cases.push(case);
    }
    progress.finish();

    let mut md = format!(
        "# Table 7.1: one quadrotor's local tracking problem\n\n\
         One quadrotor (h_min = 10, v_max = f_max = 2), m = 10 random-walk targets (W_max = 3) in a 40 m x 40 m \
         area, R = 50, N = 3, rho = phi = 0.01, {steps} steps, {seeds} seeds, the same for both formulations. sdp: \
         Problem 6 as the thesis solves it, its LMIs as PSD cones (Clarabel); socp: the second-order cone program \
         it is equivalent to. Stationary J-bar: mean over the second half of each run, then over the seeds. TP \
         time: median over every step of the whole tracking problem. Thesis: SeDuMi through YALMIP, \
         {THESIS_TIME_S} s per step.\n\n\
         | formulation | J-bar at k = 0 | stationary J-bar | TP time (median) | thesis time | coverage violations | \
         softened |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    );
    for c in &cases {
        md.push_str(&format!(
            "| {} | {:.0} | {:.1} | {:.1} us | {THESIS_TIME_S} s | {} | {} |\n",
            c.formulation.as_str(),
            mean(&c.runs.first_cost),
            mean(&c.runs.stationary),
            median(&c.runs.tp_time) * 1e6,
            c.runs.violations,
            c.runs.softened
        ));
    }
    let (sdp, socp) = (mean(&cases[0].runs.stationary), mean(&cases[1].runs.stationary));
    let agree = (sdp - socp).abs() / socp.abs().max(1.0);
    let falls = cases.iter().all(|c| mean(&c.runs.stationary) < mean(&c.runs.first_cost));
    let checks = vec![
        format!(
            "the agent closes on its targets and the cost falls, then settles (Figures 7.3, 7.4): stationary J-bar \
             below the first step's in both formulations: {}",
            if falls { "yes" } else { "no" }
        ),
        format!(
            "sdp and socp, the same problem: stationary J-bar {sdp:.1} and {socp:.1}, relative difference {agree:.1e} \
             ({})",
            if agree <= 1e-3 { "agree" } else { "differ" }
        ),
        format!(
            "time per step: {:.0} us (sdp), {:.1} us (socp) where the thesis took {THESIS_TIME_S} s",
            median(&cases[0].runs.tp_time) * 1e6,
            median(&cases[1].runs.tp_time) * 1e6
        ),
        format!("coverage violations over all runs: {}", cases.iter().map(|c| c.runs.violations).sum::<usize>()),
    ];
    push_checks(&mut md, "Against the thesis", &checks);
    let table = dir.join("table_7_1.md");
    write(&table, &md)?;

    let sdp = &cases[0];
    let mut artifacts = vec![Artifact {
        path: table,
        caption: "the quadrotor's local tracking problem, SDP and SOCP".into(),
        reproduces: Some("Table 7.1".into()),
    }];
    let path = dir.join("table_7_1_path.svg");
    line_chart(
        &path,
        "Table 7.1: the quadrotor's ground path (sdp, seed 1)",
        "East E (m)",
        "North N (m)",
        &[Series { label: "quadrotor", points: &sdp.runs.path }],
        Scale::Linear,
    )?;
    artifacts.push(Artifact {
        path,
        caption: "the quadrotor's ground path, seed 1".into(),
        reproduces: Some("Figure 7.3".into()),
    });
    let path = dir.join("table_7_1_altitude.svg");
    line_chart(
        &path,
        "Table 7.1: the quadrotor's altitude against k (sdp, seed 1)",
        "time step k",
        "h (m)",
        &[Series { label: "quadrotor", points: &sdp.runs.altitude }],
        Scale::Linear,
    )?;
    artifacts.push(Artifact {
        path,
        caption: "the quadrotor's altitude, seed 1".into(),
        reproduces: Some("Figure 7.3 (its vertical axis)".into()),
    });
    let labels: Vec<&str> = cases.iter().map(|c| c.formulation.as_str()).collect();
    let series: Vec<Series<'_>> =
        cases.iter().zip(&labels).map(|(c, l)| Series { label: l, points: &c.runs.cost }).collect();
    let path = dir.join("table_7_1_cost.svg");
    cost_chart(&path, "Table 7.1: local cost J-bar against k (seed 1)", &series)?;
    artifacts.push(Artifact {
        path,
        caption: "the local cost against k, both formulations, seed 1".into(),
        reproduces: Some("Figure 7.4".into()),
    });
    Ok(ExperimentReport { name: "table-7-1".into(), artifacts, summary: checks.join("; ") })
}
