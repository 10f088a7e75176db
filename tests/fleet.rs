//! The fleet (issue 9): the world and five agents as separate processes
//! over Zenoh on loopback, through `swarmtrack fleet launch`. The runs are
//! bounded (30 or 100 ticks, each waiting at most 2 s) and stop by
//! themselves; every endpoint is on 127.0.0.1.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use swarmtrack::assign::{Partition, Region};
use swarmtrack::sim::{Scenario, StepRecord};

/// One fleet at a time: two cores, and each run is six processes.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn scenario_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet-5-quadrotor-gossip.toml")
}

fn launch(scenario: &Path, out: &Path, run: &str, extra: &[&str]) -> Vec<StepRecord> {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let _ = std::fs::remove_dir_all(out);
    let status = Command::new(env!("CARGO_BIN_EXE_swarmtrack"))
        .args(["fleet", "launch"])
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(["--run", run])
        .args(extra)
        .status()
        .expect("launch runs");
    assert!(status.success(), "fleet launch failed: {status}");
    let text = std::fs::read_to_string(out.join("trace.jsonl")).expect("the world wrote its trace");
    text.lines().map(|l| serde_json::from_str(l).expect("a step record")).collect()
}

fn partition_of(r: &StepRecord, area: &swarmtrack::core::Area) -> Partition {
    Partition { area: *area, regions: r.regions.iter().map(|rings| Region::from_rings(rings)).collect() }
}

fn out_dir(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("swarmtrack-fleet-test-{}-{name}", std::process::id()))
}

#[test]
fn five_agents_on_loopback_keep_a_valid_partition_and_full_coverage() {
    let s = Scenario::from_file(&scenario_file()).expect("scenario");
    let out = out_dir("five");
    let records = launch(&scenario_file(), &out, "five", &[]);
    assert_eq!(records.len(), 30);
    assert!(out.join("summary.json").is_file());
    for r in &records {
        let check = partition_of(r, &s.area).check();
        assert!(check.is_valid(1e-9), "k = {}: {check:?}", r.k);
        assert_eq!(r.targets_unassigned, 0, "k = {}", r.k);
        assert_eq!(r.coverage_violations, 0, "k = {}", r.k);
    }
    // the agents did talk: exchanges happened and moved the regions
    assert!(records.iter().map(|r| r.exchanges).sum::<usize>() > 5);
    assert!(records.last().unwrap().energy < records[0].energy);
}

#[test]
fn a_killed_agent_s_region_is_taken_within_two_seconds() {
    let s = Scenario::from_file(&scenario_file()).expect("scenario");
    let out = out_dir("kill");
    let records = launch(&scenario_file(), &out, "kill", &["--kill", "2@15"]);
    assert_eq!(records.len(), 30);
    let lost = records.iter().position(|r| r.events.iter().any(|e| e.contains("agent 2 lost"))).expect("loss seen");
    assert!(lost >= 15, "lost at {lost}");
    let took = records
        .iter()
        .flat_map(|r| r.events.iter())
        .find(|e| e.contains("took agent 2's region"))
        .expect("a survivor took the region");
    let secs: f64 =
        took.split(", ").nth(1).and_then(|t| t.split(' ').next()).and_then(|v| v.parse().ok()).expect("time");
    assert!(secs < 2.0, "{took}");
    for r in &records[lost..] {
        assert!(!r.is_active(2), "k = {}", r.k);
        assert_eq!(r.targets_unassigned, 0, "k = {}: a target in no region", r.k);
        let p = partition_of(r, &s.area);
        assert!(p.regions[2].is_empty());
        assert!(p.cover_check().gap <= 1e-9, "k = {}", r.k);
    }
}

#[test]
fn fleet_and_in_process_runs_reach_the_same_energy() {
    let text = std::fs::read_to_string(scenario_file()).expect("scenario").replace("steps = 30", "steps = 100");
    let dir = out_dir("energy");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("fleet-100.toml");
    std::fs::write(&file, &text).expect("write");
    let records = launch(&file, &dir.join("fleet"), "energy", &[]);
    let s = Scenario::from_toml(&text).expect("scenario");
    let mut sim = swarmtrack::sim::Simulation::new(&s).expect("set up");
    let summary = swarmtrack::sim::run(&mut sim, &mut []);
    let fleet = records.last().expect("records").energy;
    let rel = fleet / summary.final_energy - 1.0;
    assert!(rel.abs() <= 0.05, "fleet H {fleet} against in-process {} ({:+.1} %)", summary.final_energy, 100.0 * rel);
}

#[test]
fn a_late_agent_joins_by_its_token_and_takes_half_a_region() {
    let s = Scenario::from_file(&scenario_file()).expect("scenario");
    let out = out_dir("late");
    let records = launch(&scenario_file(), &out, "late", &["--late", "4@10"]);
    assert_eq!(records.len(), 30);
    let arrived = records.iter().position(|r| r.events.iter().any(|e| e.contains("agent 4 arrived"))).expect("arrival");
    assert!(arrived > 10, "arrived at {arrived}");
    for r in &records {
        let p = partition_of(r, &s.area);
        let check = p.check();
        let away = usize::from(!r.is_active(4));
        assert_eq!(away, usize::from(r.k < arrived), "k = {}", r.k);
        assert!(check.area_error <= 1e-9 && check.max_overlap <= 1e-9, "k = {}: {check:?}", r.k);
        assert_eq!(check.empty_regions, away, "k = {}: only an absent agent holds nothing", r.k);
        assert_eq!(r.targets_unassigned, 0, "k = {}", r.k);
    }
}
