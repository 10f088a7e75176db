//! `swarmtrack fleet launch SCENARIO`: the world and every agent as child
//! processes on loopback.

use crate::{FleetError, FleetSettings};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// `AGENT@STEP` on the command line: `--kill` kills agent `agent`'s
/// process once the world reports step `step` done, `--late` starts it only
/// then.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AgentAt {
    /// The agent.
    pub agent: usize,
    /// The step after which it is killed.
    pub step: usize,
}

impl std::str::FromStr for AgentAt {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, k) = s.split_once('@').ok_or_else(|| format!("expected AGENT@STEP, got {s:?}"))?;
        Ok(AgentAt {
            agent: a.trim().parse().map_err(|_| format!("agent in {s:?} is not a number"))?,
            step: k.trim().parse().map_err(|_| format!("step in {s:?} is not a number"))?,
        })
    }
}

/// The host of an endpoint `proto/host:port` (`[v6]:port` too): what the
/// world's certificate must name.
pub fn endpoint_host(endpoint: &str) -> Option<String> {
    let addr = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let addr = addr.split('#').next().unwrap_or(addr);
    let (host, _port) = addr.rsplit_once(':')?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    (!host.is_empty()).then(|| host.to_string())
}

/// A port on 127.0.0.1 free for both TCP and UDP (asked of the OS; free
/// when asked): a plain run listens on TCP, a run with certificates on
/// QUIC over UDP.
pub fn free_port() -> Result<u16, FleetError> {
    let perr = |e: std::io::Error| FleetError::Process(e.to_string());
    for _ in 0..64 {
        let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(perr)?;
        let port = l.local_addr().map_err(perr)?.port();
        if std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok() {
            return Ok(port);
        }
    }
    Err(FleetError::Process("no port free for both TCP and UDP on 127.0.0.1".into()))
}

/// Zenoh's runtimes in a process `fleet launch` starts, unless the caller
/// set `ZENOH_RUNTIME` itself (then the children inherit the caller's):
/// `app`, `acc` and `tx` handed over to `net` on one worker thread, and
/// `rx` on a thread of its own (Zenoh's default: five runtimes, six
/// threads). A tick is a chain of small messages, each waiting on the one
/// before, and every message passed between Zenoh's threads wakes another
/// thread; on this two-core machine with six processes, QUIC pays most
/// for it. In one sitting of sixteen alternating launches of fleet-5
/// (docs/fleet.md, "Zenoh's threads") the QUIC tick went from 3.21 to
/// 2.60 ms with the plain tick unchanged (1.82 and 1.83 ms).
///
/// `rx` keeps its own thread: with `rx` and `tx` on one thread, the
/// fuzzing test of tests/fleet_security.rs hung, every process idle, the
/// world waiting for replies and the agents for ticks. The likely cause
/// (not traced into Zenoh) is its receiving side blocking on a full
/// sending queue (congestion control `Block`) that nothing else empties.
/// With `tx` on a thread of its own instead, the QUIC tick lost most of
/// its gain (3.17 against 2.70 ms).
///
/// A process started by hand (`fleet world`, `fleet agent`) runs with
/// Zenoh's defaults unless given the same variable. The setting is made
/// here and not by each process because Zenoh reads the variable once, at
/// its first use, and a process can only set its own environment with
/// `std::env::set_var`, unsound once other threads run (OpenBLAS starts
/// one when the library loads).
pub const FLEET_ZENOH_RUNTIME: &str = "(app: (handover: net), acc: (handover: net), tx: (handover: net), net: (worker_threads: 1), rx: (worker_threads: 1))";

fn common_args(cmd: &mut Command, settings: &FleetSettings) {
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        cmd.env("ZENOH_RUNTIME", FLEET_ZENOH_RUNTIME);
    }
    cmd.arg("--run").arg(&settings.run).arg("--endpoint").arg(&settings.endpoint);
    cmd.arg("--tick-timeout-ms").arg(settings.tick_timeout.as_millis().to_string());
    cmd.arg("--lease-ms").arg(settings.lease_ms.to_string());
    if let Some(dir) = &settings.certs {
        cmd.arg("--certs").arg(&dir.0);
    }
    if !settings.absent.is_empty() {
        let list: Vec<String> = settings.absent.iter().map(|a| a.to_string()).collect();
        cmd.arg("--absent").arg(list.join(","));
    }
}

/// Starts `exe fleet world` and `n` times `exe fleet agent --id I` for the
/// scenario file, kills an agent when `kill` says, and waits for the world
/// to finish (then for the agents, which stop when told); the `late`
/// agent is started only once the world reports its step (it must be in
/// `settings.absent`). Returns the world's summary line (`fleet: ... per
/// tick ...`).
///
/// # Errors
/// [`FleetError`] when a process cannot start, or the world fails.
pub fn launch(
    exe: &Path,
    scenario_path: &Path,
    n: usize,
    out: &Path,
    settings: &FleetSettings,
    kill: Option<AgentAt>,
    late: Option<AgentAt>,
) -> Result<String, FleetError> {
    let perr = |e: std::io::Error| FleetError::Process(e.to_string());
    let mut world = Command::new(exe);
    world.args(["fleet", "world"]).arg(scenario_path).arg("--out").arg(out);
    common_args(&mut world, settings);
    let mut world = world.stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().map_err(perr)?;
    let stdout = world.stdout.take().ok_or_else(|| FleetError::Process("no stdout of the world".into()))?;
    let lines = BufReader::new(stdout).lines();
    // the router is up once the world says it listens
    let mut agents: Vec<Option<Child>> = Vec::new();
    let spawn = |i: usize| {
        let mut a = Command::new(exe);
        a.args(["fleet", "agent", "--id", &i.to_string()]).arg(scenario_path);
        common_args(&mut a, settings);
        a.stdout(Stdio::null()).stderr(Stdio::inherit()).spawn().map_err(perr)
    };
    let mut report = String::new();
    let started = Instant::now();
    let mut result = Ok(());
    for line in lines {
        let line = line.map_err(perr)?;
        if line.starts_with("listening") {
            for i in 0..n {
                if late.is_some_and(|l| l.agent == i) {
                    agents.push(None);
                    continue;
                }
                match spawn(i) {
                    Ok(c) => agents.push(Some(c)),
                    Err(e) => {
                        result = Err(e);
                        break;
                    }
                }
            }
            if result.is_err() {
                break;
            }
        } else if let Some(k) = line.strip_prefix("tick ").and_then(|k| k.trim().parse::<usize>().ok()) {
            if let Some(kl) = kill
                && kl.step == k
                && let Some(Some(c)) = agents.get_mut(kl.agent)
            {
                let _ = c.kill();
            }
            if let Some(l) = late
                && l.step == k
                && let Some(slot) = agents.get_mut(l.agent)
                && slot.is_none()
            {
                match spawn(l.agent) {
                    Ok(c) => *slot = Some(c),
                    Err(e) => result = Err(e),
                }
            }
        } else if line.starts_with("fleet:") {
            report = line;
        }
    }
    let status = world.wait().map_err(perr)?;
    // agents stop when told; give them a moment, then make sure
    let grace = Instant::now() + Duration::from_secs(5);
    for c in agents.iter_mut().flatten() {
        while Instant::now() < grace {
            if c.try_wait().map_err(perr)?.is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = c.kill();
        let _ = c.wait();
    }
    result?;
    if !status.success() {
        return Err(FleetError::Process(format!("the world exited with {status} after {:?}", started.elapsed())));
    }
    Ok(report)
}
