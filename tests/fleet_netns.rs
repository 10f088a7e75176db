//! A fleet over links that fail below the middleware (issue 32): the
//! world in one network namespace, the five agents in another, joined by a
//! veth pair, and between them `swarmtrack fleet relay`, which drops 20 %
//! of the datagrams each way and holds every other one 50 ms. The fleet's
//! links are QUIC (certificates on), so every packet of the run crosses
//! the relay. The namespaces, their addresses (10.77.x.0/24) and the veth
//! pair are made by the test and removed when it ends, pass or fail; the
//! run is bounded in steps and each process in time.
//!
//! Needs root (network namespaces); without it the test says so and passes
//! nothing else.

use std::io::{BufRead as _, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use swarmtrack::assign::{Partition, Region};
use swarmtrack::sim::{Scenario, StepRecord};

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_swarmtrack")
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip").args(args).output().map_err(|e| format!("ip {args:?}: {e}"))?;
    if out.status.success() { Ok(()) } else { Err(format!("ip {args:?}: {}", String::from_utf8_lossy(&out.stderr))) }
}

/// Two namespaces joined by a veth pair; removed on drop.
struct Net {
    world: String,
    agents: String,
}

impl Net {
    fn make(tag: &str, subnet: u8) -> Result<Self, String> {
        let net = Net { world: format!("{tag}w"), agents: format!("{tag}a") };
        let (vw, va) = (format!("{tag}w0"), format!("{tag}a0"));
        ip(&["netns", "add", &net.world])?;
        ip(&["netns", "add", &net.agents])?;
        ip(&["link", "add", &vw, "type", "veth", "peer", "name", &va])?;
        ip(&["link", "set", &vw, "netns", &net.world])?;
        ip(&["link", "set", &va, "netns", &net.agents])?;
        ip(&["-n", &net.world, "addr", "add", &format!("10.77.{subnet}.1/24"), "dev", &vw])?;
        ip(&["-n", &net.agents, "addr", "add", &format!("10.77.{subnet}.2/24"), "dev", &va])?;
        for (ns, dev) in [(&net.world, &vw), (&net.agents, &va)] {
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(net)
    }

    fn run(&self, world: bool) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", if world { &self.world } else { &self.agents }, exe()]);
        c
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        // the veth pair goes with its namespaces
        let _ = ip(&["netns", "del", &self.world]);
        let _ = ip(&["netns", "del", &self.agents]);
    }
}

/// Children killed on drop (a failed test leaves no process behind).
struct Kids(Vec<Child>);

impl Drop for Kids {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn is_root() -> bool {
    Command::new("id").arg("-u").output().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

fn records(out: &Path) -> Vec<StepRecord> {
    let text = std::fs::read_to_string(out.join("trace.jsonl")).expect("the world wrote its trace");
    text.lines().map(|l| serde_json::from_str(l).expect("a step record")).collect()
}

fn median_tick_ms(out: &Path) -> f64 {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fleet.json")).expect("fleet.json")).expect("json");
    v["median_tick_ms"].as_f64().expect("a median")
}

/// Waits for a line starting with `prefix` on the child's standard output
/// (at most `within`), then keeps draining it in a thread.
fn wait_for_line(child: &mut Child, prefix: &str, within: Duration) {
    let stdout = child.stdout.take().expect("piped");
    let (tx, rx) = std::sync::mpsc::channel();
    let prefix = prefix.to_string();
    std::thread::spawn(move || {
        let mut said = false;
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            println!("  | {line}");
            if !said && line.starts_with(&prefix) {
                said = true;
                let _ = tx.send(());
            }
        }
    });
    rx.recv_timeout(within).expect("the process said it is up");
}

#[test]
fn a_fleet_over_lossy_delaying_links_keeps_its_guarantees() {
    if !is_root() {
        println!("skipped: network namespaces need root");
        return;
    }
    let scratch = tempfile::Builder::new().prefix("swarmtrack-fleet-netns-").tempdir().expect("scratch");
    let dir = scratch.path();
    let steps = 30;
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/fleet-5-quadrotor-gossip.toml"))
            .expect("scenario");
    let text = base.replace("steps = 30", &format!("steps = {steps}"));
    let file = dir.join("lossy.toml");
    std::fs::write(&file, &text).expect("write");
    let s = Scenario::from_toml(&text).expect("scenario");

    // the same run on loopback, for its final H and time per tick
    let loop_out = dir.join("loopback");
    let status = Command::new(exe())
        .args(["fleet", "launch"])
        .arg(&file)
        .arg("--out")
        .arg(&loop_out)
        .args(["--run", "loopback"])
        .stdout(Stdio::null())
        .status()
        .expect("launch");
    assert!(status.success(), "the loopback run failed: {status}");
    let loopback = records(&loop_out);

    // one subnet per process id, so that two runs of the test do not meet
    let pid = std::process::id();
    let subnet = (pid % 200 + 20) as u8;
    let net = Net::make(&format!("swt{}", pid % 100_000), subnet).expect("namespaces and a veth pair");
    let world_addr = format!("10.77.{subnet}.1:7447");
    let certs: PathBuf = dir.join("certs");
    let status = Command::new(exe())
        .args(["fleet", "certs", "--agents", "5", "--out"])
        .arg(&certs)
        .args(["--hosts", &format!("10.77.{subnet}.1,127.0.0.1,localhost")])
        .stdout(Stdio::null())
        .status()
        .expect("certs");
    assert!(status.success());
    // patient settings for links with 100 ms round trips and 20 % loss:
    // ticks wait up to 20 s, leases last 10 s
    let common = |c: &mut Command| {
        c.arg(&file)
            .args(["--run", "lossy", "--tick-timeout-ms", "20000", "--lease-ms", "10000", "--certs"])
            .arg(&certs);
    };
    let mut kids = Kids(Vec::new());
    let out = dir.join("lossy");
    let mut world = net.run(true);
    world.args(["fleet", "world"]).arg("--out").arg(&out).args(["--endpoint", &format!("tcp/{world_addr}")]);
    common(&mut world);
    let mut world = world.stdout(Stdio::piped()).spawn().expect("world");
    wait_for_line(&mut world, "listening", Duration::from_secs(30));
    kids.0.push(world);
    let mut relay = net.run(false);
    relay.args(["fleet", "relay", "--listen", "127.0.0.1:7448", "--to", &world_addr]);
    relay.args(["--loss", "0.2", "--delay-ms", "50", "--seed", "7", "--for-secs", "400"]);
    let mut relay = relay.stdout(Stdio::piped()).spawn().expect("relay");
    wait_for_line(&mut relay, "relaying", Duration::from_secs(10));
    kids.0.push(relay);
    for i in 0..5 {
        let mut a = net.run(false);
        a.args(["fleet", "agent", "--id", &i.to_string(), "--endpoint", "tcp/127.0.0.1:7448"]);
        common(&mut a);
        kids.0.push(a.stdout(Stdio::null()).spawn().expect("agent"));
    }
    // the world ends the run; bounded in time
    let since = Instant::now();
    let status = loop {
        if let Some(st) = kids.0[0].try_wait().expect("wait") {
            break st;
        }
        assert!(since.elapsed() < Duration::from_secs(360), "the lossy run did not end within 6 minutes");
        std::thread::sleep(Duration::from_millis(200));
    };
    assert!(status.success(), "the lossy world failed: {status}");
    let lossy = records(&out);
    assert_eq!(lossy.len(), steps);
    for r in &lossy {
        let p = Partition { area: s.area, regions: r.regions.iter().map(|rings| Region::from_rings(rings)).collect() };
        let check = p.check();
        assert!(check.is_valid(1e-9), "k = {}: {check:?}", r.k);
        assert_eq!(r.targets_unassigned, 0, "k = {}: a target in no region", r.k);
    }
    let (hl, hq) = (loopback.last().expect("records").energy, lossy.last().expect("records").energy);
    let rel = hq / hl - 1.0;
    println!(
        "final H {hq:.1} over the lossy links, {hl:.1} on loopback ({:+.2} %); median tick {:.1} ms against {:.2} ms",
        100.0 * rel,
        median_tick_ms(&out),
        median_tick_ms(&loop_out)
    );
    assert!(rel.abs() <= 0.10, "final H {hq} over the lossy links against {hl} on loopback");
    drop(kids);
    drop(net);
}
