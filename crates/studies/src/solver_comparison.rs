//! Every (formulation, back-end) pair on the quadrotor tracking problem for
//! m = 10, 100, 1000: median solve time, objective (7.2) and iterations, on
//! a steady-state problem and on one where coverage binds.

use super::{Artifact, ExperimentOptions, ExperimentReport, write};
use std::path::Path;
use std::time::Instant;
use swarmtrack_sim::observer::Progress;
use swarmtrack_sim::plot::{Scale, Series, line_chart};
use swarmtrack_sim::record::median;
use swarmtrack_sim::runner::RunError;
use swarmtrack_solvers::BackendKind;
use swarmtrack_track::fixtures::{binding_coverage_quadrotor, steady_state_quadrotor};
use swarmtrack_track::{FormulationKind, LocalProblem, TrackerSettings, make_tracker};

const SIZES: [usize; 3] = [10, 100, 1000];
const REPEATS: usize = 200;
const WARM_UP: usize = 20;

struct Row {
    formulation: FormulationKind,
    backend: BackendKind,
    instance: &'static str,
    m: usize,
    median_us: f64,
    objective: f64,
    iterations: u32,
    status: &'static str,
    constraints: usize,
}

fn measure(
    problem: &LocalProblem,
    formulation: FormulationKind,
    backend: BackendKind,
    repeats: usize,
) -> Option<(f64, f64, u32, &'static str, usize)> {
    let settings = TrackerSettings { formulation, backend, qp_backend: None, ..TrackerSettings::default() };
    let mut tracker = make_tracker(&settings).ok()?;
    let mut plan = tracker.solve(problem).ok()?;
    for _ in 0..WARM_UP.min(repeats) {
        plan = tracker.solve(problem).ok()?;
    }
    let mut times = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        plan = tracker.solve(problem).ok()?;
        times.push(t.elapsed().as_secs_f64());
    }
    Some((median(&times) * 1e6, plan.objective, plan.iterations, plan.status.as_str(), plan.coverage_constraints))
}

pub(super) fn run(dir: &Path, options: &ExperimentOptions) -> Result<ExperimentReport, RunError> {
    let pairs: Vec<(FormulationKind, BackendKind)> = FormulationKind::ALL
        .iter()
        .flat_map(|f| BackendKind::ALL.iter().map(move |b| (*f, *b)))
        .filter(|(f, b)| f.works_with(*b))
        .collect();
    let progress =
        Progress::in_multi(options.multi.as_ref(), "solver-comparison", (pairs.len() * SIZES.len() * 2) as u64);
    let mut rows = Vec::new();
    for &(f, b) in &pairs {
        for (instance, make) in [
            ("steady", steady_state_quadrotor as fn(usize, u64) -> LocalProblem),
            ("binding", binding_coverage_quadrotor as fn(usize, u64) -> LocalProblem),
        ] {
            for m in SIZES {
                let problem = make(m, 7);
                // the SDP is slower by two orders of magnitude: fewer repeats
                let repeats = if f == FormulationKind::Sdp { REPEATS / 10 } else { REPEATS };
                if let Some((median_us, objective, iterations, status, constraints)) = measure(&problem, f, b, repeats)
                {
                    rows.push(Row {
                        formulation: f,
                        backend: b,
                        instance,
                        m,
                        median_us,
                        objective,
                        iterations,
                        status,
                        constraints,
                    });
                }
                progress.bar().inc(1);
            }
        }
    }
    progress.finish();

    // growth exponent d log t / d log m from m = 10 to 1000, per pair
    let exponent = |f: FormulationKind, b: BackendKind, instance: &str| -> f64 {
        let t = |m: usize| {
            rows.iter()
                .find(|r| r.formulation == f && r.backend == b && r.instance == instance && r.m == m)
                .map(|r| r.median_us)
        };
        match (t(SIZES[0]), t(SIZES[2])) {
            (Some(a), Some(c)) => (c / a).ln() / ((SIZES[2] as f64) / (SIZES[0] as f64)).ln(),
            _ => f64::NAN,
        }
    };

    let mut md = String::new();
    md.push_str("# Solver comparison: formulation x back-end on the quadrotor tracking problem\n\n");
    md.push_str(
        "One tracker per pair re-solves the same problem (so structure reuse and warm starts act as in the \
         simulator); the time is the median over the repeats of the whole tracking problem (pruning, building, \
         solving, rolling out), measured by this command on this machine. The objective is (7.2) with its \
         constants, evaluated on the plan's inputs rolled out through the exact dynamics, the same for every \
         formulation. `steady`: targets in a 30 m square around the agent (`track::fixtures::steady_state_quadrotor`); \
         `binding`: a tight group on one side and a group near the edge of the range on the other, so coverage \
         binds (`binding_coverage_quadrotor`). `constraints`: coverage constraints passed to the back-end after \
         exact pruning (cones for socp/sdp, rows for qp).\n\n",
    );
    md.push_str("| formulation | back-end | instance | m | median time (us) | objective (7.2) | iterations | status | constraints |\n");
    md.push_str("| --- | --- | --- | ---: | ---: | ---: | ---: | --- | ---: |\n");
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.1} | {:.6} | {} | {} | {} |\n",
            r.formulation, r.backend, r.instance, r.m, r.median_us, r.objective, r.iterations, r.status, r.constraints
        ));
    }
    md.push_str(
        "\n## Growth with m\n\nExponent `log(t(1000) / t(10)) / log(100)`: 1 is linear growth, 0 no growth.\n\n",
    );
    md.push_str("| formulation | back-end | steady | binding | at most linear |\n| --- | --- | ---: | ---: | --- |\n");
    let mut all_linear = true;
    for &(f, b) in &pairs {
        let (es, eb) = (exponent(f, b, "steady"), exponent(f, b, "binding"));
        let linear = es <= 1.0 && eb <= 1.0;
        all_linear &= linear;
        md.push_str(&format!("| {f} | {b} | {es:.2} | {eb:.2} | {} |\n", if linear { "yes" } else { "no" }));
    }
    // objectives agree across pairs that solve the same program exactly
    md.push_str("\n## Agreement\n\nRelative difference of each pair's objective from socp+clarabel on the same instance (qp is a \
                 conservative relaxation, so it may only be higher):\n\n| formulation | back-end | instance | m | relative difference |\n| --- | --- | --- | ---: | ---: |\n");
    for r in &rows {
        if let Some(reference) =
            rows.iter().find(|x| x.formulation == FormulationKind::Socp && x.instance == r.instance && x.m == r.m)
        {
            md.push_str(&format!(
                "| {} | {} | {} | {} | {:+.2e} |\n",
                r.formulation,
                r.backend,
                r.instance,
                r.m,
                (r.objective - reference.objective) / reference.objective.abs()
            ));
        }
    }
    let table = dir.join("solver_comparison.md");
    write(&table, &md)?;

    let mut artifacts = vec![Artifact {
        path: table,
        caption: "median solve time, objective and iterations of every formulation x back-end pair".into(),
        reproduces: None,
    }];
    for instance in ["steady", "binding"] {
        let lines: Vec<(String, Vec<(f64, f64)>)> = pairs
            .iter()
            .map(|&(f, b)| {
                let pts = rows
                    .iter()
                    .filter(|r| r.formulation == f && r.backend == b && r.instance == instance)
                    .map(|r| (r.m as f64, r.median_us))
                    .collect();
                (format!("{f}+{b}"), pts)
            })
            .collect();
        let series: Vec<Series<'_>> = lines.iter().map(|(l, p)| Series { label: l, points: p }).collect();
        let svg = dir.join(format!("solver_comparison_{instance}.svg"));
        line_chart(
            &svg,
            &format!("Quadrotor TP ({instance} instance): solve time against number of targets"),
            "number of targets m (log scale)",
            "median time per problem (us, log scale)",
            &series,
            Scale::LogLog,
        )?;
        artifacts.push(Artifact {
            path: svg,
            caption: format!("solve time against m, log-log, one line per pair ({instance} instance)"),
            reproduces: None,
        });
    }
    let t100 = |f: FormulationKind, b: BackendKind| {
        rows.iter()
            .find(|r| r.formulation == f && r.backend == b && r.instance == "steady" && r.m == 100)
            .map_or(f64::NAN, |r| r.median_us)
    };
    let mut summary = format!(
        "m = 100 (steady): socp+clarabel {:.1} us, sdp+clarabel {:.1} us, qp+clarabel {:.1} us",
        t100(FormulationKind::Socp, BackendKind::Clarabel),
        t100(FormulationKind::Sdp, BackendKind::Clarabel),
        t100(FormulationKind::Qp, BackendKind::Clarabel),
    );
    if BackendKind::ALL.len() > 1 {
        summary.push_str(&format!(
            ", qp+{} {:.1} us",
            BackendKind::ALL[1],
            t100(FormulationKind::Qp, BackendKind::ALL[1])
        ));
    }
    summary.push_str(&format!(
        "; time grows at most linearly in m for every pair: {}",
        if all_linear { "yes" } else { "no" }
    ));
    Ok(ExperimentReport { name: "solver-comparison".into(), artifacts, summary })
}
