//! The middleware's own round trip on this machine, the floor under a
//! fleet's tick: a router and two clients configured exactly as `fleet
//! launch` configures the world and agents 0 and 1 (`FleetSettings::config`:
//! TCP on 127.0.0.1 without certificates; with `--tls`, QUIC with mutual
//! authentication and the router's access control), each in a process of
//! its own with the fleet's Zenoh threads (`FLEET_ZENOH_RUNTIME`, unless
//! the caller set `ZENOH_RUNTIME`). Agent 0 puts a ping into agent 1's
//! inbox and agent 1 answers into agent 0's, both through the router, as
//! an agent's message reaches another.
//!
//! `cargo run --release -p swarmtrack-fleet --example roundtrip -- [--tls [--no-acl]] [PAYLOAD_BYTES] [PINGS]`
//!
//! `--no-acl` leaves the router's access control off, for comparison
//! (the fleet always has it with certificates).
//!
//! It prints the median round trip and its 10 % and 90 % quantiles. With
//! `--tls` the certificates are made in a temporary folder, removed at the
//! end.

use std::process::{Child, Command};
use std::time::{Duration, Instant};
use swarmtrack_fleet::{FLEET_ZENOH_RUNTIME, FleetSettings, certs};
use zenoh::Wait;

type Error = Box<dyn std::error::Error + Send + Sync>;

/// The keys: agent `to`'s inbox for messages from `from` (what the access
/// control lets `from` put and `to` read).
fn inbox(run: &str, to: usize, from: usize) -> String {
    format!("swarmtrack/{run}/agent/{to}/inbox/{from}")
}

/// What is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Link {
    /// Certificates: QUIC with mutual TLS.
    tls: bool,
    /// With `tls`, the router's access control left off.
    no_acl: bool,
}

impl Link {
    fn from_flags(args: &[String]) -> Self {
        let has = |f: &str| args.iter().any(|a| a == f);
        Link { tls: has("--tls"), no_acl: has("--no-acl") }
    }

    fn flags(&self) -> Vec<&'static str> {
        let mut f = Vec::new();
        if self.tls {
            f.push("--tls");
        }
        if self.no_acl {
            f.push("--no-acl");
        }
        f
    }

    fn name(&self) -> String {
        if !self.tls {
            return "TCP".into();
        }
        format!("QUIC, mutual TLS{}", if self.no_acl { "" } else { ", access control" })
    }
}

fn settings(port: &str, certs: Option<&str>) -> FleetSettings {
    FleetSettings {
        run: "roundtrip".into(),
        endpoint: format!("tcp/127.0.0.1:{port}"),
        certs: certs.map(|d| certs::CertDir(d.into())),
        ..FleetSettings::default()
    }
}

/// One side, in its own process: `router`, `pong` (agent 1) or `ping`
/// (agent 0, which measures and prints).
fn side(role: &str, port: &str, certs: Option<&str>, link: Link, bytes: usize, pings: usize) -> Result<(), Error> {
    let s = settings(port, certs);
    let open = |who| -> Result<zenoh::Session, Error> {
        let mut c = s.config(who, 2)?;
        if who.is_none() && link.no_acl {
            c.insert_json5("access_control/enabled", "false")?;
        }
        zenoh::open(c).wait()
    };
    match role {
        "router" => {
            let _router = open(None)?;
            // the parent kills it when the ping is done; stop by itself
            // in any case
            std::thread::sleep(Duration::from_secs(120));
        }
        "pong" => {
            let pong = open(Some(1))?;
            let pings = pong.declare_subscriber(inbox(&s.run, 1, 0)).wait()?;
            while let Ok(Some(p)) = pings.recv_timeout(Duration::from_secs(5)) {
                pong.put(inbox(&s.run, 0, 1), p.payload().to_bytes().to_vec()).wait()?;
            }
        }
        "ping" => {
            let ping = open(Some(0))?;
            let pongs = ping.declare_subscriber(inbox(&s.run, 0, 1)).wait()?;
            // wait until the answerer is there: its first answer
            let payload = vec![7u8; bytes];
            let ready = Instant::now();
            loop {
                ping.put(inbox(&s.run, 1, 0), payload.clone()).wait()?;
                if pongs.recv_timeout(Duration::from_millis(200))?.is_some() {
                    break;
                }
                if ready.elapsed() > Duration::from_secs(30) {
                    return Err("no answer within 30 s".into());
                }
            }
            while pongs.try_recv()?.is_some() {}
            let mut times = Vec::with_capacity(pings);
            for i in 0..pings + 100 {
                let start = Instant::now();
                ping.put(inbox(&s.run, 1, 0), payload.clone()).wait()?;
                if pongs.recv_timeout(Duration::from_secs(1))?.is_none() {
                    return Err(format!("ping {i} had no answer within 1 s").into());
                }
                if i >= 100 {
                    times.push(start.elapsed().as_secs_f64() * 1e6);
                }
            }
            times.sort_by(f64::total_cmp);
            let q = |p: f64| times[((times.len() - 1) as f64 * p) as usize];
            println!(
                "{}: round trip agent 0 -> router -> agent 1 -> router -> agent 0, {bytes} B, {} pings: median {:.0} \
                 us (10 % {:.0}, 90 % {:.0})",
                link.name(),
                times.len(),
                q(0.5),
                q(0.1),
                q(0.9)
            );
        }
        other => return Err(format!("unknown role {other:?}").into()),
    }
    Ok(())
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(role) = args.iter().position(|a| a == "--role") {
        let get = |i: usize| args.get(role + i).cloned().unwrap_or_default();
        let certs = get(3);
        let certs = (!certs.is_empty()).then_some(certs.as_str());
        return side(&get(1), &get(2), certs, Link::from_flags(&args), get(4).parse()?, get(5).parse()?);
    }
    let link = Link::from_flags(&args);
    let tls = link.tls;
    let mut numbers = args.iter().filter(|a| !a.starts_with("--")).map(|a| a.parse::<usize>());
    let bytes = numbers.next().transpose()?.unwrap_or(64);
    let pings = numbers.next().transpose()?.unwrap_or(2000);
    let port = swarmtrack_fleet::free_port()?.to_string();
    let dir = std::env::temp_dir().join(format!("swarmtrack-roundtrip-{}", std::process::id()));
    let certs = if tls {
        certs::write_certs(&dir, 2, &["127.0.0.1".to_string()])?;
        dir.display().to_string()
    } else {
        String::new()
    };
    let me = std::env::current_exe()?;
    let spawn = |role: &str| -> Result<Child, Error> {
        let mut c = Command::new(&me);
        c.args(["--role", role, &port, &certs, &bytes.to_string(), &pings.to_string()]).args(link.flags());
        if std::env::var_os("ZENOH_RUNTIME").is_none() {
            c.env("ZENOH_RUNTIME", FLEET_ZENOH_RUNTIME);
        }
        Ok(c.spawn()?)
    };
    let mut router = spawn("router")?;
    std::thread::sleep(Duration::from_millis(300));
    let mut pong = spawn("pong")?;
    let status = spawn("ping")?.wait();
    let _ = router.kill();
    let _ = router.wait();
    let _ = pong.wait();
    if tls {
        let _ = std::fs::remove_dir_all(&dir);
    }
    if !status?.success() {
        return Err("the pinging process failed".into());
    }
    Ok(())
}
