//! The fleet (issue 9): the world and five agents as separate processes
//! over Zenoh on loopback, through `swarmtrack fleet launch`. The runs are
//! bounded (30 or 100 ticks, each waiting at most 2 s) and stop by
//! themselves; every endpoint is on 127.0.0.1.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use swarmtrack::assign::{Partition, Region};
use swarmtrack::fleet::timeline::{Stage, TIMELINE_VAR};
use swarmtrack::sim::{Scenario, StepRecord, TraceEventCause, TraceEventKind};

/// One fleet at a time: two cores, and each run is six processes.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn scenario_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet-5-quadrotor-gossip.toml")
}

fn launch(scenario: &Path, out: &Path, run: &str, extra: &[&str]) -> Vec<StepRecord> {
    launch_with(scenario, out, run, extra, &[])
}

/// [`launch`] with `envs` set for the launcher (and so for its processes).
fn launch_with(scenario: &Path, out: &Path, run: &str, extra: &[&str], envs: &[(&str, &Path)]) -> Vec<StepRecord> {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let _ = std::fs::remove_dir_all(out);
    let status = Command::new(env!("CARGO_BIN_EXE_swarmtrack"))
        .envs(envs.iter().copied())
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

/// A scratch directory for one test, removed when dropped (pass or fail).
fn out_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("swarmtrack-fleet-test-{name}-")).tempdir().expect("scratch directory")
}

/// Runs the scenario `text` as a fleet (`extra`: more launch options) and
/// in process, on the same seed, and checks what a fleet must keep: at
/// every step the partition is valid (the members' regions tile the area
/// without overlap, an agent out of the team holds nothing, a member holds
/// something) and no target is in no region; and the final `H` is within
/// 5 % of the in-process run's. Returns the fleet's records and the
/// in-process run's.
fn parity(text: &str, name: &str, extra: &[&str]) -> (Vec<StepRecord>, Vec<StepRecord>) {
    let scratch = out_dir(name);
    let dir = scratch.path();
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).expect("write");
    let s = Scenario::from_toml(text).expect("scenario");
    let fleet = launch(&file, &dir.join("fleet"), name, extra);
    assert_eq!(fleet.len(), s.steps, "{name}");
    for r in &fleet {
        let p = partition_of(r, &s.area);
        let check = p.check();
        assert!(check.area_error <= 1e-9 && check.max_overlap <= 1e-9, "{name}, k = {}: {check:?}", r.k);
        for (i, region) in p.regions.iter().enumerate() {
            assert_eq!(region.is_empty(), !r.is_active(i), "{name}, k = {}: agent {i}", r.k);
        }
        assert_eq!(r.targets_unassigned, 0, "{name}, k = {}: a target in no region", r.k);
    }
    let mut sim = swarmtrack::sim::Simulation::new(&s).expect("set up");
    let mut collect = swarmtrack::sim::RecordCollector::default();
    let summary = swarmtrack::sim::run(&mut sim, &mut [&mut collect]);
    let h = fleet.last().expect("records").energy;
    let rel = h / summary.final_energy - 1.0;
    println!("{name}: final H {h:.1} in the fleet, {:.1} in process ({:+.2} %)", summary.final_energy, 100.0 * rel);
    assert!(
        rel.abs() <= 0.05,
        "{name}: fleet H {h} against in-process {} ({:+.1} %)",
        summary.final_energy,
        100.0 * rel
    );
    (fleet, collect.records)
}

/// The five-agent fleet scenario with `steps` steps and `more` appended.
fn five(steps: usize, more: &str) -> String {
    let text = std::fs::read_to_string(scenario_file()).expect("scenario");
    format!("{}\n{more}", text.replace("steps = 30", &format!("steps = {steps}")))
}

#[test]
fn five_agents_on_loopback_keep_a_valid_partition_and_full_coverage() {
    let s = Scenario::from_file(&scenario_file()).expect("scenario");
    let scratch = out_dir("five");
    let out = scratch.path();
    let records = launch(&scenario_file(), out, "five", &[]);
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
fn the_timeline_marks_every_stage_of_every_tick_in_order() {
    let scratch = out_dir("timeline");
    let dir = scratch.path().join("timeline");
    std::fs::create_dir_all(&dir).expect("timeline directory");
    let records =
        launch_with(&scenario_file(), &scratch.path().join("out"), "timeline", &[], &[(TIMELINE_VAR, dir.as_path())]);
    assert_eq!(records.len(), 30);
    // (stage, agent, step) -> micros, from every process's file
    let mut marks = std::collections::HashMap::new();
    let files: Vec<_> = std::fs::read_dir(&dir).expect("read").map(|e| e.expect("entry").path()).collect();
    assert_eq!(files.len(), 6, "the world and five agents each wrote a file: {files:?}");
    for f in &files {
        for line in std::fs::read_to_string(f).expect("read").lines() {
            let v: Vec<&str> = line.split(' ').collect();
            assert_eq!(v.len(), 4, "{line}");
            let agent = (v[1] != "-").then(|| v[1].parse::<usize>().expect("agent"));
            let k: usize = v[2].parse().expect("step");
            let t: u128 = v[3].parse().expect("micros");
            marks.entry((v[0].to_string(), agent, k)).or_insert(t);
        }
    }
    let at = |stage: &str, agent: Option<usize>, k: usize| -> u128 {
        *marks.get(&(stage.to_string(), agent, k)).unwrap_or_else(|| panic!("no {stage} of {agent:?} at k = {k}"))
    };
    for k in 0..30 {
        let start = at("tick_start", None, k);
        assert!(start <= at("ticks_sent", None, k), "k = {k}");
        for i in 0..5 {
            // within a process, in the order they happen; across processes
            // only what causes what (a reply can be taken in before its
            // sender marks it put)
            let mut last = start;
            for stage in Stage::AGENT.iter().map(|s| s.name()) {
                let t = at(stage, Some(i), k);
                assert!(t >= last, "k = {k}, agent {i}: {stage} at {t} before {last}");
                last = t;
            }
            let taken = at("reply", Some(i), k);
            assert!(taken >= at("planned", Some(i), k) && taken <= at("replies_in", None, k), "k = {k}, agent {i}");
        }
        assert!(at("replies_in", None, k) <= at("step_end", None, k), "k = {k}");
    }
}

#[test]
fn a_killed_agent_s_region_is_taken_within_two_seconds() {
    let s = Scenario::from_file(&scenario_file()).expect("scenario");
    let scratch = out_dir("kill");
    let out = scratch.path();
    let records = launch(&scenario_file(), out, "kill", &["--kill", "2@15"]);
    assert_eq!(records.len(), 30);
    let lost = records.iter().position(|r| r.events.iter().any(|e| e.is(TraceEventKind::Lost, 2))).expect("loss seen");
    assert!(lost >= 15, "lost at {lost}");
    let took = records
        .iter()
        .flat_map(|r| r.events.iter())
        .find(|e| e.kind == TraceEventKind::TakeRegion && e.with == Some(2))
        .expect("a survivor took the region");
    let secs = took.after_s.expect("the time from the loss");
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
fn gossip_algorithm_5_runs_in_a_fleet_as_in_process() {
    let (fleet, _) = parity(&five(100, ""), "gossip-5", &[]);
    // the agents did talk: exchanges happened and moved the regions
    assert!(fleet.iter().map(|r| r.exchanges).sum::<usize>() > 10);
    assert!(fleet.last().expect("records").energy < fleet[0].energy);
}

#[test]
fn gossip_algorithm_2_runs_in_a_fleet_as_in_process() {
    let (fleet, _) = parity(&five(100, "[gossip]\nvariant = \"pairwise\"\n"), "gossip-2", &[]);
    // one pair a step at most (the pair every process draws alike): the
    // world counts an agent's completed exchanges from the counter its
    // reply carries, so after a missed deadline (a loaded machine) the
    // next reply brings two steps' worth; the sum never runs ahead
    let counts: Vec<usize> = fleet.iter().map(|r| r.exchanges).collect();
    let missed = |r: &StepRecord| r.events.iter().any(|e| e.kind == TraceEventKind::MissedDeadline);
    let mut sum = 0;
    for (k, r) in fleet.iter().enumerate() {
        sum += r.exchanges;
        assert!(sum <= k + 1, "more exchanges than steps by step {k}: {counts:?}");
        assert!(r.exchanges <= 1 || fleet[..k].iter().any(missed), "two pairs at step {k} unexplained: {counts:?}");
    }
    assert!(fleet.iter().map(|r| r.exchanges).sum::<usize>() > 30);
}

#[test]
fn sync_runs_in_a_fleet_as_in_process() {
    let text = five(100, "").replace("algorithm = \"gossip\"", "algorithm = \"sync\"");
    let (fleet, sim) = parity(&text, "sync", &[]);
    // every neighbour pair exchanged at every step, in process and in the
    // fleet alike (a pair counts once: its initiator's completed exchange);
    // an agent that answered an early offer of a later round out of turn
    // used to skip its own round, and its peer waited out the deadline
    assert_eq!(fleet.len(), sim.len());
    for (f, s) in fleet.iter().zip(&sim) {
        assert!(s.exchanges >= 4, "k = {}: {} in process", s.k, s.exchanges);
        assert_eq!(f.exchanges, s.exchanges, "k = {}: the fleet's exchanges and the in-process run's", f.k);
    }
}

#[test]
fn a_late_agent_joins_by_its_token_and_takes_half_a_region() {
    let s = Scenario::from_file(&scenario_file()).expect("scenario");
    let scratch = out_dir("late");
    let out = scratch.path();
    let records = launch(&scenario_file(), out, "late", &["--late", "4@10"]);
    assert_eq!(records.len(), 30);
    let arrived = records
        .iter()
        .position(|r| {
            r.events.iter().any(|e| e.is(TraceEventKind::Arrive, 4) && e.cause == Some(TraceEventCause::Liveliness))
        })
        .expect("arrival");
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

/// Launches the fleet of `text` with collision avoidance off and on; the
/// run without it must come within R_CA / 2 (so the checks on the run with
/// it can fail). Returns the run with it.
fn avoided_and_not(text: &str, name: &str) -> Vec<StepRecord> {
    let scratch = out_dir(name);
    let dir = scratch.path();
    let r_ca = Scenario::from_toml(text).expect("scenario").collision.range;
    let mut runs = Vec::new();
    for (enabled, label) in [(false, "off"), (true, "on")] {
        let file = dir.join(format!("{label}.toml"));
        std::fs::write(&file, text.replace("enabled = true", &format!("enabled = {enabled}"))).expect("write");
        runs.push(launch(&file, &dir.join(label), &format!("{name}-{label}"), &[]));
    }
    let avoided = runs.pop().expect("on");
    let unavoided = runs.pop().expect("off");
    let closest = unavoided.iter().filter_map(|r| r.min_separation).fold(f64::INFINITY, f64::min);
    assert!(closest < 0.5 * r_ca, "{name}: without the manoeuvre the two came no closer than {closest} m");
    assert!(unavoided.iter().all(|r| r.avoiding.is_empty()));
    assert_eq!(avoided.len(), 30);
    let start = avoided.iter().position(|r| !r.avoiding.is_empty()).expect("a manoeuvre");
    for r in &avoided {
        // one manoeuvre at most, reported alike by both agents: had both
        // decided to climb, the reports would be [0, 1] and [1, 0]
        assert!(r.avoiding.len() <= 1, "{name}, k = {}: {:?}", r.k, r.avoiding);
        if r.k >= start {
            let d = r.min_separation.expect("two agents");
            assert!(d >= r_ca - 1e-6, "{name}, k = {}: {d} m apart, R_CA = {r_ca}", r.k);
        }
    }
    avoided
}

#[test]
fn collision_avoidance_runs_in_a_fleet_as_in_process() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet-2-quadrotor-collision.toml");
    let text = std::fs::read_to_string(&file).expect("scenario");
    let (fleet, sim) = parity(&text, "collision-parity", &[]);
    // the same climber, reported from the same step
    let first = |rs: &[StepRecord]| rs.iter().find(|r| !r.avoiding.is_empty()).map(|r| (r.k, r.avoiding.clone()));
    assert_eq!(first(&fleet).map(|f| f.0), first(&sim).map(|s| s.0));
    assert!(first(&fleet).is_some());
}

#[test]
fn two_agents_in_a_fleet_agree_who_climbs_and_keep_r_ca_apart() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet-2-quadrotor-collision.toml");
    let text = std::fs::read_to_string(&file).expect("scenario");
    let s = Scenario::from_toml(&text).expect("scenario");
    let r_ca = s.collision.range;

    // quadrotors: in conflict from the first step (40 m apart, alert radius
    // 44 m); the climber ends R_CA above the holder, who tracks at h_min
    let records = avoided_and_not(&text, "collision-quad");
    assert!(records.iter().all(|r| r.avoiding.len() == 1), "the manoeuvre holds all run");
    let last = records.last().expect("records");
    let [climber, holder] = last.avoiding[0];
    let (hc, hh) = (last.agents[climber][2], last.agents[holder][2]);
    assert!((hh - s.quadrotor.h_min).abs() < 1e-6, "holder at {hh}");
    assert!(hc >= hh + r_ca - 1e-6, "climber at {hc}, holder at {hh}");

    // fixed-wings (the world applies the climb): they loop past each other,
    // the climber reaches h-bar + R_CA and is back at h-bar by the end
    let wings = text.replacen("[agents]\n", "[agents]\nmodel = \"fixed_wing\"\nheadings = [0.0, 3.14159]\n", 1);
    let records = avoided_and_not(&wings, "collision-wing");
    let h_bar = Scenario::from_toml(&wings).expect("scenario").fixed_wing.altitude;
    let climbers: Vec<usize> = records.iter().flat_map(|r| r.avoiding.iter().map(|m| m[0])).collect();
    let climber = climbers[0];
    assert!(climbers.iter().all(|&c| c == climber), "one climber: {climbers:?}");
    let top = records.iter().map(|r| r.agents[climber][2]).fold(f64::NEG_INFINITY, f64::max);
    assert!((top - (h_bar + r_ca)).abs() < 1e-6, "the climber rose to {top}");
    let last = records.last().expect("records");
    assert!(last.avoiding.is_empty() && last.agents.iter().all(|a| (a[2] - h_bar).abs() < 1e-6), "{:?}", last.agents);
}

#[test]
fn scripted_departures_and_arrivals_run_in_a_fleet_as_in_process() {
    // agent 2 leaves at 10 and is back at 25 (where it left); agent 4
    // leaves at 15 and comes back at 30 somewhere else
    let events = "[[events]]\nstep = 10\nkind = \"depart\"\nagent = 2\n\n\
                  [[events]]\nstep = 15\nkind = \"depart\"\nagent = 4\n\n\
                  [[events]]\nstep = 25\nkind = \"arrive\"\nagent = 2\n\n\
                  [[events]]\nstep = 30\nkind = \"arrive\"\nagent = 4\nposition = [20.0, 80.0, 10.0]\n";
    let (fleet, sim) = parity(&five(100, events), "scripted", &[]);
    // the team changed at the same steps in both
    for (f, s) in fleet.iter().zip(&sim) {
        for i in 0..5 {
            assert_eq!(f.is_active(i), s.is_active(i), "k = {}: agent {i}", f.k);
        }
    }
    assert!(!fleet[10].is_active(2) && !fleet[20].is_active(4) && fleet[99].is_active(2) && fleet[99].is_active(4));
    // each departure's region taken by one survivor in the step it left
    for (j, k) in [(2, 10), (4, 15)] {
        let r = &fleet[k];
        assert!(r.events.iter().any(|e| e.is(TraceEventKind::Depart, j) && e.took_effect()), "{:?}", r.events);
        let takers: Vec<usize> = r
            .events
            .iter()
            .filter(|e| e.kind == TraceEventKind::TakeRegion && e.with == Some(j))
            .map(|e| e.agent)
            .collect();
        assert_eq!(takers.len(), 1, "k = {k}: {:?}", r.events);
    }
    // agent 4 entered where the event put it
    let p = fleet[30].agents[4];
    assert!((p[0] - 20.0).abs() < 5.0 && (p[1] - 80.0).abs() < 5.0, "{p:?}");
}

#[test]
fn filtered_and_predicted_estimation_run_in_a_fleet_as_in_process() {
    for mode in ["filtered", "predicted"] {
        let text = five(100, &format!("[estimation]\nmode = \"{mode}\"\nmetrics = true\n"))
            .replace("range = 60.0", "range = 60.0\nnoise = 0.05");
        let (fleet, sim) = parity(&text, &format!("estimation-{mode}"), &[]);
        // tracks were handed over at region borders, in both runs, and the
        // agents planned on estimates about as good as in process
        let handovers = |rs: &[StepRecord]| rs.iter().map(|r| r.handovers).sum::<usize>();
        assert!(
            handovers(&fleet) > 10 && handovers(&sim) > 10,
            "{mode}: {} and {}",
            handovers(&fleet),
            handovers(&sim)
        );
        let rmse = |rs: &[StepRecord]| {
            let v: Vec<f64> = rs.iter().filter_map(|r| r.estimate_rmse).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let (f, s) = (rmse(&fleet), rmse(&sim));
        println!(
            "{mode}: {} hand-overs in the fleet, {} in process; mean RMSE {f:.3} and {s:.3} m",
            handovers(&fleet),
            handovers(&sim)
        );
        assert!(f > 0.0 && (f / s - 1.0).abs() < 0.25, "{mode}: RMSE {f} in the fleet, {s} in process");
    }
}

#[test]
fn recorded_targets_come_and_go_in_a_fleet_as_in_process() {
    // the football match with tracks: the world replays the recording,
    // absent targets are seen by no agent process, tracks go over Zenoh
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/recorded-skillcorner-quadrotor-gossip.toml"))
        .expect("scenario")
        .replace("steps = 300", "steps = 40")
        .replace("\"../data/", &format!("\"{}/data/", root.display()))
        .replace("noise = 0.0", "noise = 0.05")
        + "\n[estimation]\nmode = \"filtered\"\nmetrics = true\n";
    let (fleet, sim) = parity(&text, "recorded", &[]);
    let present: Vec<Option<usize>> = fleet.iter().map(|r| r.targets_present).collect();
    assert_eq!(present, sim.iter().map(|r| r.targets_present).collect::<Vec<_>>());
    assert!(present.iter().flatten().any(|m| *m == 0) && present.iter().flatten().any(|m| *m > 10), "{present:?}");
    for (a, b) in fleet.iter().zip(&sim) {
        assert_eq!(a.target_ids, b.target_ids, "k = {}", a.k);
    }
    let gospa = |rs: &[StepRecord]| rs.iter().filter_map(|r| r.gospa).sum::<f64>() / rs.len() as f64;
    let (f, s) = (gospa(&fleet), gospa(&sim));
    println!("recorded: mean GOSPA {f:.3} in the fleet, {s:.3} in process");
    assert!(f > 0.0 && (f / s - 1.0).abs() < 0.25, "GOSPA {f} in the fleet, {s} in process");
}

#[test]
fn endurance_runs_in_a_fleet_as_in_process() {
    // five quadrotors whose staggered 40-step charges run out in turn; each
    // is away 15 steps; collision avoidance on
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/emergency-endurance-quadrotor-gossip.toml");
    let text = std::fs::read_to_string(&file).expect("scenario");
    let (fleet, sim) = parity(&text, "endurance", &[]);
    // the same agents left and came back at the same steps, with the same
    // charges
    let team = |r: &StepRecord| (0..5).map(|i| r.is_active(i)).collect::<Vec<_>>();
    for (f, s) in fleet.iter().zip(&sim) {
        assert_eq!(team(f), team(s), "k = {}", f.k);
        assert_eq!(f.charge, s.charge, "k = {}", f.k);
    }
    let departures = fleet
        .iter()
        .flat_map(|r| &r.events)
        .filter(|e| {
            e.kind == TraceEventKind::Depart && e.cause == Some(TraceEventCause::OutOfCharge) && e.took_effect()
        })
        .count();
    assert!(departures >= 10, "{departures} departures out of charge");
}
