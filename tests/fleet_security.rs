//! A fleet that lets no one in (issue 32): TLS with mutual authentication
//! and the router's access control, tried by intruders while a run goes
//! on. The runs are bounded (steps, and each tick at most 2 s), every
//! endpoint is on 127.0.0.1, and the scratch directories go when the test
//! ends.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Duration;
use swarmtrack::assign::{Partition, Region};
use swarmtrack::fleet::FleetSettings;
use swarmtrack::fleet::probe::{Identity, Probe};
use swarmtrack::sim::{Scenario, StepRecord};

/// One fleet at a time: two cores, and each run is six processes.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

const RUN: &str = "guarded";

fn scenario_text(steps: usize, tls: bool) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet-5-quadrotor-gossip.toml");
    let text = std::fs::read_to_string(path).expect("scenario");
    format!("{}\n[fleet]\ntls = {tls}\n", text.replace("steps = 30", &format!("steps = {steps}")))
}

/// The five-agent scenario with `steps` steps and TLS on, written as
/// `dir/<name>.toml`.
fn scenario_file(dir: &Path, name: &str, steps: usize) -> (std::path::PathBuf, Scenario) {
    let text = scenario_text(steps, true);
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, &text).expect("write");
    (file, Scenario::from_toml(&text).expect("scenario"))
}

fn swarmtrack() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swarmtrack"))
}

fn certs(dir: &Path) {
    let out =
        swarmtrack().args(["fleet", "certs", "--agents", "5", "--out"]).arg(dir).output().expect("fleet certs runs");
    assert!(out.status.success(), "fleet certs: {}", String::from_utf8_lossy(&out.stderr));
}

fn launch_command(file: &Path, out: &Path, endpoint: &str, certs: Option<&Path>) -> Command {
    let mut c = swarmtrack();
    c.args(["fleet", "launch"]).arg(file).arg("--out").arg(out).args(["--run", RUN, "--endpoint", endpoint]);
    if let Some(d) = certs {
        c.arg("--certs").arg(d);
    }
    c
}

fn records(out: &Path) -> Vec<StepRecord> {
    let text = std::fs::read_to_string(out.join("trace.jsonl")).expect("the world wrote its trace");
    text.lines().map(|l| serde_json::from_str(l).expect("a step record")).collect()
}

fn report(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("fleet.json")).expect("fleet.json")).expect("json")
}

/// At every step the members' regions tile the area without overlap and
/// no target is in no region.
fn check_partition(records: &[StepRecord], s: &Scenario, what: &str) {
    assert_eq!(records.len(), s.steps, "{what}");
    for r in records {
        let p = Partition { area: s.area, regions: r.regions.iter().map(|rings| Region::from_rings(rings)).collect() };
        let check = p.check();
        assert!(check.is_valid(1e-9), "{what}, k = {}: {check:?}", r.k);
        assert_eq!(r.targets_unassigned, 0, "{what}, k = {}: a target in no region", r.k);
    }
}

/// Connects as `identity` once the run's router is up (it listens before
/// the agents start): tries for up to 90 s.
fn insider(settings: &FleetSettings, identity: &Identity) -> Probe {
    for _ in 0..150 {
        if let Ok(p) = Probe::connect(settings, identity, Duration::from_millis(500)) {
            return p;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the certificate did not get in");
}

fn endpoint() -> String {
    format!("tcp/127.0.0.1:{}", swarmtrack::fleet::free_port().expect("a free port"))
}

#[test]
fn intruders_are_refused_or_denied_and_the_run_is_unchanged() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let scratch = tempfile::Builder::new().prefix("swarmtrack-fleet-security-").tempdir().expect("scratch");
    let dir = scratch.path();
    let (run_certs, other_certs) = (dir.join("certs"), dir.join("other"));
    certs(&run_certs);
    certs(&other_certs);
    // long enough (about 7 s in a debug build) for the intruders to act
    // while it goes on, which the test checks
    let steps = 800;
    let (file, s) = scenario_file(dir, "guarded", steps);

    // the run without intruders
    let quiet = dir.join("quiet");
    let status = launch_command(&file, &quiet, &endpoint(), Some(&run_certs)).status().expect("launch");
    assert!(status.success(), "the quiet run failed: {status}");
    let quiet_records = records(&quiet);
    check_partition(&quiet_records, &s, "quiet");
    assert_eq!(report(&quiet)["denied"], 0, "a run of members only is denied nothing");

    // the same run, tried by intruders while it goes on
    let tried = dir.join("tried");
    let ep = endpoint();
    let mut child =
        launch_command(&file, &tried, &ep, Some(&run_certs)).stdout(Stdio::piped()).spawn().expect("launch starts");
    let settings = FleetSettings { run: RUN.into(), endpoint: ep.clone(), ..Default::default() };
    let ca = run_certs.join("ca.pem");
    let member = |d: &Path, i: usize| Identity::Certificate {
        ca: ca.clone(),
        cert: d.join(format!("agent-{i}.pem")),
        key: d.join(format!("agent-{i}.key")),
    };
    // an insider first, with agent 3's certificate: the router is up once
    // it gets in (the world listens before the agents start)
    let insider = insider(&settings, &member(&run_certs, 3));
    // wait for the run to be under way: a beacon (agents may read them)
    assert!(insider.wait_for("agent/*/beacon", Duration::from_secs(20)).expect("listen"), "no beacon: no run");

    // no certificate, over plain TCP and over TLS: refused
    let plain = Probe::connect(&settings, &Identity::NoCertificate { ca: None }, Duration::from_millis(500));
    assert!(plain.is_err(), "a plain TCP client got in");
    let bare = Probe::connect(&settings, &Identity::NoCertificate { ca: Some(ca.clone()) }, Duration::from_millis(500));
    assert!(bare.is_err(), "a TLS client without a certificate got in");
    // a certificate of another authority: refused
    let foreign = Probe::connect(&settings, &member(&other_certs, 3), Duration::from_millis(500));
    assert!(foreign.is_err(), "a certificate of another authority got in");
    for (who, r) in [("plain TCP", &plain), ("no certificate", &bare), ("another authority", &foreign)] {
        println!("{who}: {}", r.as_ref().err().map(|e| e.to_string()).unwrap_or_default());
    }
    // and the same wait is enough for a member: what kept them out is
    // their identity
    let control = Probe::connect(&settings, &member(&run_certs, 2), Duration::from_millis(500));
    assert!(control.is_ok(), "a member's certificate did not get in within the same wait");
    control.expect("checked").close();

    // agent 3's certificate sending as agent 4, and as the world: denied
    let forged = [
        ("agent/0/inbox/4", b"\x00\x01forged offer".to_vec()),
        ("agent/1/handover/4", br#"{"from":4,"k":1,"tracks":[]}"#.to_vec()),
        ("agent/2/grant/4", br#"{"from":4,"region":[],"refused":false}"#.to_vec()),
        ("agent/4/reply", br#"{"id":4,"k":1}"#.to_vec()),
        ("agent/4/beacon", br#"{"id":4,"k":1}"#.to_vec()),
        ("agent/0/tick", br#"{"k":1}"#.to_vec()),
        ("stop", Vec::new()),
    ];
    let rounds = 20;
    for _ in 0..rounds {
        for (key, payload) in &forged {
            insider.put(key, payload.clone()).expect("a put is queued");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // nor may it read another agent's inbox or ticks
    assert_eq!(insider.listen("agent/0/inbox/*", Duration::from_millis(500)).expect("listen"), 0);
    assert_eq!(insider.listen("agent/0/tick", Duration::from_millis(500)).expect("listen"), 0);
    assert!(child.try_wait().expect("wait").is_none(), "the run ended before the intruders were done: no test");
    insider.close();

    let status = child.wait().expect("launch ends");
    assert!(status.success(), "the tried run failed: {status}");
    let mut line = String::new();
    std::io::Read::read_to_string(&mut child.stdout.take().expect("stdout"), &mut line).expect("read");
    println!("{line}");
    let denied = report(&tried)["denied"].as_u64().expect("denials counted");
    let sent = (forged.len() * rounds) as u64;
    println!("forged puts {sent}, denied by the router {denied}");
    assert!(denied >= sent, "denied {denied} of {sent} forged puts");
    let tried_records = records(&tried);
    check_partition(&tried_records, &s, "tried");
    let (hq, ht) = (quiet_records.last().expect("records").energy, tried_records.last().expect("records").energy);
    println!("final H: {hq} without intruders, {ht} with them");
    assert!((ht / hq - 1.0).abs() <= 1e-9, "final H {ht} with intruders against {hq} without");
}

#[test]
fn a_plain_run_still_runs_and_says_it_has_no_access_control() {
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let scratch = tempfile::Builder::new().prefix("swarmtrack-fleet-plain-").tempdir().expect("scratch");
    let dir = scratch.path();
    let text = scenario_text(30, false);
    let file = dir.join("plain.toml");
    std::fs::write(&file, &text).expect("write");
    let s = Scenario::from_toml(&text).expect("scenario");
    let out = dir.join("out");
    let status = launch_command(&file, &out, &endpoint(), None).status().expect("launch");
    assert!(status.success(), "{status}");
    check_partition(&records(&out), &s, "plain");
    let r = report(&out);
    assert_eq!(r["tls"], false);
    assert!(r["denied"].is_null(), "{r}");
    assert!(!out.join("certs").exists(), "a plain run makes no certificates");
}

/// The kinds of bad payload the fuzzing insider sends, each to the keys
/// agent 3's certificate may publish on: its inbox messages to the others
/// (`agent/<j>/inbox/3`), its grants (`agent/<j>/grant/3`) and its beacons
/// (`agent/3/beacon`, which all five agents receive).
fn bad_payload(rng: &mut rand_chacha::ChaCha8Rng, kind: usize, captured: &[Vec<u8>]) -> (String, Vec<u8>, u64) {
    use rand::Rng as _;
    let j = [0usize, 1, 2, 4][rng.random_range(0..4)];
    let junk = |rng: &mut rand_chacha::ChaCha8Rng| {
        let len = rng.random_range(0..200);
        (0..len).map(|_| rng.random::<u8>()).collect::<Vec<u8>>()
    };
    let frame = |body: &[u8]| {
        let mut f = 1u64.to_le_bytes().to_vec();
        f.extend_from_slice(body);
        f
    };
    // (key, payload, receivers)
    match kind % 10 {
        // malformed: random bytes, on every kind of key
        0 => (format!("agent/{j}/inbox/3"), junk(rng), 1),
        1 => (format!("agent/{j}/grant/3"), junk(rng), 1),
        2 => ("agent/3/beacon".into(), junk(rng), 5),
        // an exchange frame too short for its sequence number
        3 => (format!("agent/{j}/inbox/3"), vec![7u8; rng.random_range(0..8)], 1),
        // numbers that are not finite (1e999 overflows f64), in an offer,
        // a beacon and a grant
        4 => (
            format!("agent/{j}/inbox/3"),
            frame(br#"{"offer":{"id":9,"centroid":[1e999,0.0],"weight":0.0,"region":[]}}"#),
            1,
        ),
        5 => (
            "agent/3/beacon".into(),
            br#"{"id":3,"k":1,"position":[0,0,-1e999],"region":[],"centroid":[0,0]}"#.to_vec(),
            5,
        ),
        // a region past the counts
        6 => {
            let rings = vec![vec![[0.0f64, 0.0]; 1]; 300];
            let g = serde_json::json!({"from": 3, "k": 1_000_000, "region": rings, "refused": false});
            (format!("agent/{j}/grant/3"), serde_json::to_vec(&g).expect("json"), 1)
        }
        // wrong ids: a beacon and a grant claiming agent 4, an arrival of
        // an agent outside the team
        7 => {
            let b =
                serde_json::json!({"id": 4, "k": 1_000_000, "position": [0, 0, 10], "region": [], "centroid": [0, 0]});
            ("agent/3/beacon".into(), serde_json::to_vec(&b).expect("json"), 5)
        }
        8 => {
            let g = serde_json::json!({"from": 4, "k": 1_000_000, "region": [], "refused": true});
            (format!("agent/{j}/grant/3"), serde_json::to_vec(&g).expect("json"), 1)
        }
        // replayed: one of agent 3's own beacons from earlier steps
        _ => ("agent/3/beacon".into(), captured[rng.random_range(0..captured.len())].clone(), 5),
    }
}

#[test]
fn a_fuzzing_insider_is_rejected_and_changes_nothing() {
    use rand::SeedableRng as _;
    let _guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let scratch = tempfile::Builder::new().prefix("swarmtrack-fleet-fuzz-").tempdir().expect("scratch");
    let dir = scratch.path();
    let run_certs = dir.join("certs");
    certs(&run_certs);
    // long enough for the fuzzing and the twenty steps after it, which the
    // test checks, with room for a loaded machine: 1000 steps (about 10 s
    // in a debug build) ran out before them once in a clean clone's
    // `make test` (2026-12-25), the capture after the fuzzing finding no
    // beacon
    let steps = 3000;
    let (file, s) = scenario_file(dir, "fuzzed", steps);

    let out = dir.join("fuzzed");
    let ep = endpoint();
    let mut child = launch_command(&file, &out, &ep, Some(&run_certs)).stdout(Stdio::piped()).spawn().expect("launch");
    let settings = FleetSettings { run: RUN.into(), endpoint: ep, ..Default::default() };
    let insider_id = Identity::Certificate {
        ca: run_certs.join("ca.pem"),
        cert: run_certs.join("agent-3.pem"),
        key: run_certs.join("agent-3.key"),
    };
    let insider = insider(&settings, &insider_id);
    // agent 3's own beacons of the first steps, to replay once it is past them
    let captured = insider.capture("agent/3/beacon", 5, Duration::from_secs(20)).expect("capture");
    assert_eq!(captured.len(), 5, "five beacons of agent 3");
    let first_k = |b: &Vec<u8>| serde_json::from_slice::<serde_json::Value>(b).expect("a beacon")["k"].as_u64();
    let last_captured = captured.iter().filter_map(first_k).max().expect("steps");
    // wait until agent 3 has beaconed two steps past them
    loop {
        let later = insider.capture("agent/3/beacon", 1, Duration::from_secs(5)).expect("capture");
        let k = later.first().and_then(first_k).expect("agent 3 goes on beaconing");
        if k >= last_captured + 2 {
            break;
        }
    }

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(32);
    let (mut sent, mut expected) = (0u64, 0u64);
    // a few oversized ones (a MiB and a byte), to one agent's inbox each
    for j in [0usize, 1, 2, 4] {
        insider.put(&format!("agent/{j}/inbox/3"), vec![b'x'; (1 << 20) + 1]).expect("put");
        (sent, expected) = (sent + 1, expected + 1);
    }
    // and 10,000 more, paced so that the agents' channels keep up
    for kind in 0..10_000 {
        let (key, payload, receivers) = bad_payload(&mut rng, kind, &captured);
        insider.put(&key, payload).expect("put");
        sent += 1;
        expected += receivers;
        if kind % 50 == 49 {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    // let the agents take them all in and report them (each reply carries
    // its count): twenty more steps, while the run goes on
    let now_k = insider.capture("agent/3/beacon", 1, Duration::from_secs(5)).expect("capture");
    let now_k = now_k.first().and_then(first_k).expect("agent 3 goes on beaconing");
    loop {
        let later = insider.capture("agent/3/beacon", 1, Duration::from_secs(5)).expect("capture");
        if later.first().and_then(first_k).expect("agent 3 goes on beaconing") >= now_k + 20 {
            break;
        }
    }
    let reported = |records: &[StepRecord]| records.last().map_or(0, |r| r.messages_rejected.iter().sum::<u64>());
    assert!(child.try_wait().expect("wait").is_none(), "the run ended before the fuzzing was done: no test");
    insider.close();
    let status = child.wait().expect("launch ends");
    assert!(status.success(), "the fuzzed run failed: {status}");

    let records = records(&out);
    check_partition(&records, &s, "fuzzed");
    // no stall: every tick answered in time, by every agent
    for r in &records {
        assert!(
            !r.events.iter().any(|e| e.kind == swarmtrack::sim::TraceEventKind::MissedDeadline),
            "k = {}: a missed deadline",
            r.k
        );
    }
    let rejected = reported(&records);
    println!(
        "sent {sent} bad payloads ({expected} deliveries), rejected {rejected}: {:?}",
        records.last().map(|r| &r.messages_rejected)
    );
    println!("by reason: {}", report(&out)["agents_rejected"]);
    assert_eq!(rejected, expected, "every bad payload rejected where it arrived, and nothing else");
    // the run's result unchanged: the same as in process
    let mut sim = swarmtrack::sim::Simulation::new(&s).expect("set up");
    let summary = swarmtrack::sim::run(&mut sim, &mut []);
    let h = records.last().expect("records").energy;
    println!("final H: {h} fuzzed, {} in process", summary.final_energy);
    assert!((h / summary.final_energy - 1.0).abs() <= 1e-9, "final H {h} against {} in process", summary.final_energy);
}

#[test]
fn members_refuse_to_start_without_certificates_when_the_scenario_asks() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet-5-quadrotor-gossip.toml");
    for role in [&["fleet", "world"][..], &["fleet", "agent", "--id", "0"][..]] {
        let out = swarmtrack()
            .args(role)
            .arg(&file)
            .args(["--endpoint", "tcp/127.0.0.1:9", "--run", "refused"])
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{role:?} started without certificates");
        assert!(err.contains("fleet.tls"), "{role:?}: {err}");
    }
    let dir = tempfile::tempdir().expect("scratch");
    let out = swarmtrack().args(["fleet", "certs", "--agents", "0", "--out"]).arg(dir.path()).output().expect("runs");
    assert_eq!(out.status.code(), Some(2), "bad input");
    assert!(String::from_utf8_lossy(&out.stderr).contains("agents"));
}
