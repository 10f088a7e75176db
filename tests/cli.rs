//! The command line: bad input exits with code 2 and a message naming the
//! problem; `run` writes its files; `solve` prints the solution.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swarmtrack"))
}

/// A scratch directory for one test, removed when dropped (pass or fail).
fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new().prefix("swarmtrack-cli-").tempdir().expect("scratch directory")
}

/// `root`/`name`, made.
fn tmp(root: &tempfile::TempDir, name: &str) -> PathBuf {
    let dir = root.path().join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run_scenario(root: &tempfile::TempDir, text: &str, name: &str) -> std::process::Output {
    let dir = tmp(root, name);
    let file = dir.join("scenario.toml");
    std::fs::write(&file, text).unwrap();
    bin().arg("run").arg(&file).arg("--out").arg(dir.join("out")).output().unwrap()
}

#[test]
fn the_experiment_help_names_every_study() {
    let out = bin().args(["experiment", "--help"]).output().unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for kind in swarmtrack::studies::ExperimentKind::ALL {
        assert!(help.contains(kind.as_str()), "`experiment --help` should name `{kind}`: {help}");
    }
}

#[test]
fn bad_scenarios_exit_2_naming_the_problem() {
    let root = scratch();
    let cases = [
        ("unknown", "steps = 5\nbogus_field = 3\n", "bogus_field"),
        ("zero-agents", "[agents]\ncount = 0\n", "agents.count"),
        ("zero-range", "[sensing]\nrange = 0.0\n", "sensing.range"),
        ("negative-range", "[sensing]\nrange = -1.0\n", "sensing.range"),
        ("short-horizon", "[tracking]\nhorizon = 1\n", "tracking.horizon"),
        ("outside", "[targets]\npositions = [[50.0, 50.0], [120.0, 5.0]]\n", "targets.positions[1]"),
        ("nan", "[quadrotor]\nf_max = nan\n", "quadrotor.f_max"),
        ("syntax", "steps = = 3\n", "scenario"),
    ];
    for (name, text, field) in cases {
        let out = run_scenario(&root, text, name);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(field), "{name}: message should name `{field}`: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: one line: {err}");
    }
    let out = bin().args(["run", "/nonexistent/scenario.toml"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
}

#[test]
fn a_bad_recording_exits_2_naming_file_line_and_column() {
    let root = scratch();
    let recorded = "steps = 5\n[targets]\nmotion = \"recorded\"\nfile = \"track.csv\"\nw_max = \"auto\"\n";
    let cases = [
        ("rec-nan", "t,id,x,y\n0,a,1,2\n1,a,NaN,2\n", "track.csv, line 3, column x"),
        ("rec-column", "t,id,x\n0,a,1\n", "track.csv, line 1, column y"),
        ("rec-time", "t,id,x,y\n1,a,1,2\n0,a,1,2\n", "track.csv, line 3, column t"),
        ("rec-window", "t,id,x,y\n0,a,1,2\n", "track.csv, line 2, column t"),
    ];
    for (name, csv, expected) in cases {
        let dir = tmp(&root, name);
        std::fs::write(dir.join("track.csv"), csv).unwrap();
        let text = if name == "rec-window" { format!("{recorded}start = 100.0\n") } else { recorded.to_string() };
        let out = run_scenario(&root, &text, name);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(expected) && err.contains("targets.file"), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: one line: {err}");
    }
}

#[test]
fn run_writes_summary_trace_and_plots() {
    let root = scratch();
    let out = run_scenario(&root, "name = \"tiny\"\nsteps = 6\n[agents]\ncount = 4\n[targets]\ncount = 20\n", "tiny");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let dir = tmp(&root, "tiny").join("out");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "scenario",
        "seed",
        "steps",
        "agents",
        "targets",
        "mean_cost",
        "final_cost",
        "initial_energy",
        "final_energy",
        "coverage_violations_total",
        "softened_total",
        "messages_total",
        "tp_solve_time_median_s",
        "step_time_median_s",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["steps"], 6);
    let trace = std::fs::read_to_string(dir.join("trace.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = trace.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 6);
    for key in [
        "k",
        "cost",
        "cost_single_step",
        "energy",
        "covered_fraction",
        "coverage_violations",
        "softened",
        "messages",
        "tp_solve_time_s",
        "step_time_s",
        "agents",
        "targets",
        "centroids",
        "assignment",
    ] {
        assert!(lines[0].get(key).is_some(), "trace lacks {key}");
    }
    assert_eq!(lines[0]["agents"].as_array().unwrap().len(), 4);
    assert_eq!(lines[0]["assignment"].as_array().unwrap().len(), 20);
    for svg in ["cost.svg", "paths.svg"] {
        let text = std::fs::read_to_string(dir.join(svg)).unwrap();
        assert!(text.starts_with("<svg") && text.contains("</svg>"), "{svg} is an SVG");
        assert!(text.contains("tiny"), "{svg} names the scenario");
    }
}

#[test]
fn every_formulation_and_backend_pair_solves_from_the_cli() {
    let root = scratch();
    let dir = tmp(&root, "pairs");
    for (f, b) in [("socp", "clarabel"), ("sdp", "clarabel"), ("qp", "clarabel"), ("qp", "osqp")] {
        let file = dir.join(format!("{f}-{b}.json"));
        std::fs::write(
            &file,
            format!(
                r#"{{"state": {{"position": [50.0, 50.0, 15.0]}}, "targets": [[40.1, 52.3], [61.0, 47.5]],
                    "formulation": "{f}", "backend": "{b}"}}"#
            ),
        )
        .unwrap();
        let out = bin().arg("solve").arg(&file).output().unwrap();
        assert!(out.status.success(), "{f}+{b}: {}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["status"], "solved", "{f}+{b}");
        assert_eq!(v["coverage_ok"], true, "{f}+{b}");
    }
}

#[test]
fn solve_prints_json_and_refuses_bad_requests() {
    let root = scratch();
    let dir = tmp(&root, "solve");
    let good = dir.join("good.json");
    std::fs::write(
        &good,
        r#"{"model": "quadrotor", "horizon": 3, "dt": 1.0, "rho": 0.01, "phi": 0.01,
 "quadrotor": {"h_min": 10.0, "v_max": 2.0, "f_max": 2.0},
 "w_max": 3.0, "range": 50.0,
 "state": {"position": [50.0, 50.0, 15.0], "velocity": [0.5, -0.3, 0.0]},
 "targets": [[40.1, 52.3], [61.0, 47.5]],
 "formulation": "socp", "backend": "clarabel"}"#,
    )
    .unwrap();
    let out = bin().arg("solve").arg(&good).output().unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "solved");
    assert_eq!(v["inputs"].as_array().unwrap().len(), 3);
    assert_eq!(v["positions"].as_array().unwrap().len(), 3);
    assert_eq!(v["coverage_ok"], true);
    assert!(v["objective"].as_f64().unwrap() > 0.0);
    assert!(v["iterations"].as_u64().unwrap() > 0);

    let text = std::fs::read_to_string(&good).unwrap();
    let cases = [
        (text.replace("\"range\": 50.0", "\"range\": 50.0, \"colour\": 1"), "colour"),
        (text.replace("[50.0, 50.0, 15.0]", "[50.0, 50.0]"), "state.position"),
        (text.replace("\"horizon\": 3", "\"horizon\": 1"), "horizon"),
        (text.replace("\"range\": 50.0", "\"range\": -2.0"), "range"),
        ("{not json".to_string(), "request"),
        (text.replace("\"backend\": \"clarabel\"", "\"backend\": \"osqp\""), "qp+osqp"),
        (
            text.replace("\"socp\"", "\"sdp\"").replace("\"backend\": \"clarabel\"", "\"backend\": \"osqp\""),
            "sdp+clarabel",
        ),
    ];
    for (i, (body, field)) in cases.iter().enumerate() {
        let f = dir.join(format!("bad{i}.json"));
        std::fs::write(&f, body).unwrap();
        let out = bin().arg("solve").arg(&f).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{field}: {err}");
        assert!(err.contains(field), "message should name `{field}`: {err}");
    }
}

#[test]
fn fleet_refuses_what_it_cannot_run_naming_the_field() {
    let root = scratch();
    let cases = [
        ("algorithm = \"lloyd\"\n", "algorithm"),
        ("algorithm = \"centralised\"\n", "algorithm"),
        ("algorithm = \"gossip\"\n[[events]]\nstep = 3\nkind = \"swap_regions\"\nagent = 1\nwith = 0\n", "events"),
    ];
    for (i, (text, field)) in cases.iter().enumerate() {
        let path = tmp(&root, &format!("fleet-bad-{i}")).join("scenario.toml");
        std::fs::write(&path, text).expect("write");
        let out = bin().args(["fleet", "launch"]).arg(&path).output().expect("runs");
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(&format!("error: {field}")), "{text}: {err}");
    }
}

#[test]
fn run_profile_prints_every_phase_with_its_median_and_share() {
    let root = scratch();
    let dir = tmp(&root, "profile");
    let out = bin().args(["run", "--steps", "5", "--profile", "--out"]).arg(&dir).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for phase in
        ["events", "sensing", "estimation", "assignment", "collision", "tracking", "metrics", "recording", "actuation"]
    {
        let line = text.lines().find(|l| l.split_whitespace().next() == Some(phase)).unwrap_or_else(|| {
            panic!("no line for {phase} in:\n{text}");
        });
        let us: f64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        let median = summary["phase_time_medians_s"][phase].as_f64().unwrap();
        assert!((us - median * 1e6).abs() <= 0.05 + 1e-9, "{phase}: {us} vs {median}");
        assert!(line.trim_end().ends_with('%'));
    }
    assert!(text.lines().any(|l| l.starts_with("step")));
}
