//! Figure 4.8: time per step of the centralised solver against the number
//! of agents, n = 2..20, for quadrotors and fixed-wings (100 slow targets,
//! Table 9.1's other parameters, 10 steps, the first left out).

use super::{Artifact, ExperimentOptions, ExperimentReport, write};
use std::path::Path;
use swarmtrack_assign::AssignmentKind;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, line_chart};
use swarmtrack_sim::record::median;
use swarmtrack_sim::runner::RunError;
use swarmtrack_sim::scenario::{Scenario, Vehicle};

pub(super) fn run_study(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let steps = options.steps.unwrap_or(10).max(2);
    let fleets: Vec<usize> = (2..=20).step_by(2).collect();
    let progress = Progress::in_multi(options.multi.as_ref(), "centralised-scaling", (2 * fleets.len()) as u64);
    let mut md = String::from(
        "# Centralised solver: time per step against n\n\n\
         100 slow targets (W_max = 1), Table 9.1's parameters but R = 150 (so that a random start of two agents \
         sees every target; the centralised problem has no coverage constraint), one start; median \
         over the steps after the first of the whole joint solve. The thesis (Figure 4.8, fmincon) grows from \
         seconds to minutes per step over the same range.\n\n| n | quadrotors | fixed-wings |\n| ---: | ---: | ---: |\n",
    );
    let mut lines: Vec<(String, Vec<(f64, f64)>)> =
        vec![("quadrotors".into(), Vec::new()), ("fixed-wings".into(), Vec::new())];
    for &n in &fleets {
        let mut row = format!("| {n} |");
        for (j, vehicle) in [Vehicle::Quadrotor, Vehicle::FixedWing].into_iter().enumerate() {
            let mut s = Scenario {
                name: format!("centralised-n{n}"),
                steps,
                algorithm: AssignmentKind::Centralised,
                ..Scenario::default()
            };
            s.agents.count = Some(n);
            s.agents.model = vehicle;
            // the centralised problem has no coverage constraint; a range
            // over the whole of Q lets a random start of 2 agents be drawn
            s.sensing.range = 150.0;
            let (_, records) = super::run_records(&s)?;
            let times: Vec<f64> = records.iter().skip(1).map(|r| r.tp_solve_time_s).collect();
            let t = median(&times);
            lines[j].1.push((n as f64, t * 1e3));
            row.push_str(&format!(" {:.3} ms |", t * 1e3));
            progress.bar().inc(1);
        }
        md.push_str(&row);
        md.push('\n');
    }
    progress.finish();
    let table = dir.join("centralised_scaling.md");
    write(&table, &md)?;
    let series: Vec<Series<'_>> = lines.iter().map(|(l, p)| Series { label: l, points: p }).collect();
    let path = dir.join("centralised_scaling.svg");
    line_chart(
        &path,
        "Centralised solver: time per step against n",
        "agents n",
        "time per step (ms)",
        &series,
        Scale::Linear,
    )?;
    let last = |j: usize| lines[j].1.last().map_or(f64::NAN, |p| p.1);
    Ok(ExperimentReport {
        name: "centralised-scaling".into(),
        artifacts: vec![
            Artifact { path: table, caption: "time per step against n".into(), reproduces: Some("Figure 4.8".into()) },
            Artifact {
                path,
                caption: "time per step against n, both models".into(),
                reproduces: Some("Figure 4.8".into()),
            },
        ],
        summary: format!("n = 20: {:.2} ms (quadrotors), {:.2} ms (fixed-wings) per step", last(0), last(1)),
    })
}
