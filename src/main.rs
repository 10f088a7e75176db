//! The `swarmtrack` command line.

use clap::{Parser, Subcommand};
use std::io::Read;
use std::path::PathBuf;
use std::process::ExitCode;
use swarmtrack::sim::{Scenario, run_to_dir};
use swarmtrack::track::request::parse_request;

/// mimalloc instead of the system's allocator: the assignment's geometry
/// allocates many small vectors per exchange (pieces, rings, outlines),
/// and glibc's allocator was about a fifth of its instructions. The
/// results do not change (no arithmetic does); docs/performance.md has the
/// measurements. Built without transparent huge pages (`no_thp`): with
/// them the n = 10,000 step was slower and larger (the kernel zeroing huge
/// pages the allocator had handed back).
#[cfg(feature = "mimalloc")]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// swarmtrack: collaborative multi-UAV multi-target tracking with the
/// two-layer method (Voronoi/Lloyd assignment + receding-horizon convex
/// tracking).
///
/// Start with `swarmtrack run`: it simulates Table 9.1 of the thesis (10
/// quadrotors, 100 slow targets, 60 steps) and writes its results to
/// out/<scenario>/. Exit codes: 0 success, 2 bad input (the message names
/// the field), 1 any other failure.
#[derive(Parser)]
#[command(name = "swarmtrack", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario in closed loop and write summary.json, trace.jsonl,
    /// cost.svg and paths.svg.
    ///
    /// SCENARIO is a TOML file (see scenarios/ and the README for the
    /// format; every field is optional). Without one, the built-in
    /// scenarios/table-9-1-slow-quadrotor-sync.toml is run.
    Run {
        /// Scenario file (TOML).
        scenario: Option<PathBuf>,
        /// Output directory [default: out/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Override the scenario's number of steps.
        #[arg(long)]
        steps: Option<usize>,
        /// Print where a step's time goes: each phase's median over the
        /// run, and its share of the median step.
        #[arg(long)]
        profile: bool,
    },
    /// Reproduce a thesis table or figure (writes a markdown table and
    /// figures), or `all` of them with a linked report (DIR/README.md).
    #[cfg(feature = "plots")]
    ///
    /// Studies: table-9-1, solver-comparison, assignment-convergence,
    /// table-7-1, scp-grid, chapter-9, chapter-4, centralised-scaling, sensing-noise,
    /// actuator-noise, collision, refuelling, endurance, estimation,
    /// worst-case, recorded, scaling; `all` runs every one.
    Experiment {
        /// The study.
        name: String,
        /// Output directory [default: out/<study>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Closed-loop steps, for studies that run a closed loop.
        #[arg(long)]
        steps: Option<usize>,
        /// Number of seeds, for studies that repeat over seeds.
        #[arg(long)]
        seeds: Option<usize>,
    },
    /// Write RUN_DIR/replay.html: a self-contained page that animates a
    /// run from its trace.jsonl (step slider, play/pause, cost curve).
    #[cfg(feature = "replay")]
    View {
        /// A directory written by `swarmtrack run`.
        run_dir: PathBuf,
    },
    /// Solve one local tracking problem given as JSON (a file, or - for
    /// standard input) and print the solution as JSON.
    ///
    /// Input: {"model", "horizon", "dt", "rho", "phi", "quadrotor": {"h_min",
    /// "v_max", "f_max"}, "w_max", "range", "state": {"position": [E,N,h],
    /// "velocity": [vE,vN,vh]}, "targets": [[E,N], ...], "formulation",
    /// "backend"}; only "state" and "targets" are required.
    /// Output: {"status", "objective", "inputs", "positions", "coverage_ok",
    /// "solve_time_s", "iterations"}.
    Solve {
        /// Problem file (JSON), or - for standard input.
        problem: PathBuf,
    },
    /// Run a scenario as a fleet: the world and each agent its own process,
    /// talking over Zenoh on loopback (README, "Running as a fleet").
    #[cfg(feature = "fleet")]
    Fleet {
        #[command(subcommand)]
        role: FleetRole,
    },
}

/// Zenoh settings every fleet process shares.
#[cfg(feature = "fleet")]
#[derive(clap::Args, Clone)]
struct FleetArgs {
    /// Names the run in the key expressions (`swarmtrack/<run>/...`).
    #[arg(long, default_value = "run")]
    run: String,
    /// The world's router endpoint [default for launch: a free port on 127.0.0.1].
    #[arg(long)]
    endpoint: Option<String>,
    /// How long the world waits for the agents' replies each tick (ms).
    #[arg(long, default_value_t = 2000)]
    tick_timeout_ms: u64,
    /// Agents out of the team at the start (they may join later), e.g. 3,4.
    #[arg(long, value_delimiter = ',')]
    absent: Vec<usize>,
    /// The run's certificates (`fleet certs`): TLS with mutual
    /// authentication and access control [default for launch, with the
    /// scenario's `[fleet] tls`: made afresh in <out>/certs].
    #[arg(long)]
    certs: Option<PathBuf>,
    /// Zenoh's link lease (ms): a link silent this long is taken for lost.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
}

#[cfg(feature = "fleet")]
impl FleetArgs {
    fn settings(&self) -> swarmtrack::fleet::FleetSettings {
        let mut s = swarmtrack::fleet::FleetSettings {
            run: self.run.clone(),
            tick_timeout: std::time::Duration::from_millis(self.tick_timeout_ms),
            absent: self.absent.clone(),
            certs: self.certs.clone().map(swarmtrack::fleet::certs::CertDir),
            lease_ms: self.lease_ms,
            ..Default::default()
        };
        if let Some(e) = &self.endpoint {
            s.endpoint.clone_from(e);
        }
        s
    }
}

#[cfg(feature = "fleet")]
#[derive(Subcommand)]
enum FleetRole {
    /// The physical world: targets, dynamics, sensing; writes trace.jsonl
    /// and summary.json as `run` does.
    World {
        /// Scenario file (TOML): sync or gossip assignment.
        scenario: PathBuf,
        /// Output directory [default: out/<scenario name>-fleet].
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        net: FleetArgs,
    },
    /// One agent: its gossip exchanges and its tracking problem.
    Agent {
        /// The agent's index.
        #[arg(long)]
        id: usize,
        /// Scenario file (TOML), the world's.
        scenario: PathBuf,
        #[command(flatten)]
        net: FleetArgs,
    },
    /// A run's certificate authority and one certificate per agent and for
    /// the world (private keys owner-only), for `--certs`.
    Certs {
        /// Directory to write them into (made if missing).
        #[arg(long)]
        out: PathBuf,
        /// Agents in the team: agent-0 .. agent-(N-1).
        #[arg(long)]
        agents: usize,
        /// Names and addresses the world listens on, for its certificate.
        #[arg(long, value_delimiter = ',', default_value = "127.0.0.1,localhost")]
        hosts: Vec<String>,
    },
    /// A UDP relay that drops and delays datagrams both ways, for a fleet
    /// over failing links (its links with certificates are QUIC, over UDP).
    Relay {
        /// Where clients send, e.g. 127.0.0.1:7448.
        #[arg(long)]
        listen: std::net::SocketAddr,
        /// The server it relays to, e.g. 10.77.0.1:7447.
        #[arg(long)]
        to: std::net::SocketAddr,
        /// Probability of dropping each datagram, in [0, 1).
        #[arg(long, default_value_t = 0.0)]
        loss: f64,
        /// Time each datagram is held (ms).
        #[arg(long, default_value_t = 0)]
        delay_ms: u64,
        /// Seed of the drops.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// It stops by itself after this long (s).
        #[arg(long, default_value_t = 600)]
        for_secs: u64,
    },
    /// The world and every agent as child processes on loopback; waits
    /// for the run to end.
    Launch {
        /// Scenario file (TOML): sync or gossip assignment.
        scenario: PathBuf,
        /// Output directory [default: out/<scenario name>-fleet].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Kill an agent's process after a step: AGENT@STEP.
        #[arg(long)]
        kill: Option<swarmtrack::fleet::AgentAt>,
        /// Start an agent's process only after a step (it joins the team
        /// then, Algorithm 8): AGENT@STEP.
        #[arg(long)]
        late: Option<swarmtrack::fleet::AgentAt>,
        #[command(flatten)]
        net: FleetArgs,
    },
}

/// Prints a line on standard output; a closed pipe (`| head`) is not an
/// error worth a panic.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

fn bad_input(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run { scenario, out, seed, steps, profile } => {
            let mut s = match &scenario {
                Some(path) => match Scenario::from_file(path) {
                    Ok(s) => s,
                    Err(e) => return bad_input(e),
                },
                None => match Scenario::from_toml(swarmtrack::DEFAULT_SCENARIO) {
                    Ok(s) => s,
                    Err(e) => return bad_input(e),
                },
            };
            if let Some(seed) = seed {
                s.seed = seed;
            }
            if let Some(k) = steps {
                s.steps = k;
            }
            if let Err(e) = s.validate() {
                return bad_input(e);
            }
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&s.name));
            match run_to_dir(&s, &dir) {
                Ok((summary, files)) => {
                    say!(
                        "{}: {} steps, mean cost {:.4e}, final energy {:.4e} (from {:.4e}), {} coverage violations, {} softened",
                        summary.scenario,
                        summary.steps,
                        summary.mean_cost,
                        summary.final_energy,
                        summary.initial_energy,
                        summary.coverage_violations_total,
                        summary.softened_total
                    );
                    if let Some(r) = &summary.recorded {
                        say!(
                            "recorded targets: {} ids, {:.1} present on average ({} to {}), W_max {} m/s, \
                             {} moves over W_max dt in {} steps; coverage violations {} at those steps, {} at others",
                            summary.targets,
                            r.mean_targets_present,
                            r.min_targets_present,
                            r.max_targets_present,
                            r.w_max,
                            r.targets_over_w_max_total,
                            r.steps_with_breach,
                            r.coverage_violations_with_breach,
                            r.coverage_violations_without_breach
                        );
                    }
                    say!(
                        "median TP solve {:.1} us, median step {:.2} ms",
                        summary.tp_solve_time_median_s * 1e6,
                        summary.step_time_median_s * 1e3
                    );
                    if profile {
                        say!("{}", profile_table(&summary));
                    }
                    for f in [
                        &files.summary,
                        &files.trace,
                        &files.cost_plot,
                        &files.paths_plot,
                        &files.cost_png,
                        &files.paths_png,
                    ] {
                        // the figures only with feature `plots`
                        if f.is_file() {
                            say!("wrote {}", f.display());
                        }
                    }
                    ExitCode::SUCCESS
                }
                Err(swarmtrack::sim::RunError::Config(e)) => bad_input(e),
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        #[cfg(feature = "plots")]
        Command::Experiment { name, out, steps, seeds } if name == "all" => {
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join("report"));
            let options = swarmtrack::studies::ExperimentOptions { steps, seeds, multi: None };
            match swarmtrack::studies::run_all(&dir, &options) {
                Ok(reports) => {
                    for r in &reports {
                        say!("{}: {}", r.name, r.summary);
                    }
                    say!("wrote {}", dir.join("README.md").display());
                    ExitCode::SUCCESS
                }
                Err(swarmtrack::sim::RunError::Config(e)) => bad_input(e),
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        #[cfg(feature = "replay")]
        Command::View { run_dir } => match swarmtrack::sim::write_replay(&run_dir) {
            Ok(path) => {
                say!("wrote {}", path.display());
                ExitCode::SUCCESS
            }
            Err(e) => bad_input(e),
        },
        #[cfg(feature = "plots")]
        Command::Experiment { name, out, steps, seeds } => {
            let Some(kind) = swarmtrack::studies::ExperimentKind::from_name(&name) else {
                return bad_input(format!(
                    "experiment: unknown study `{name}` (studies: {})",
                    swarmtrack::studies::ExperimentKind::names()
                ));
            };
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join(kind.as_str()));
            let options = swarmtrack::studies::ExperimentOptions { steps, seeds, multi: None };
            match kind.run(&dir, &options) {
                Ok(report) => {
                    say!("{}: {}", report.name, report.summary);
                    for a in &report.artifacts {
                        say!("wrote {}", a.path.display());
                    }
                    ExitCode::SUCCESS
                }
                Err(swarmtrack::sim::RunError::Config(e)) => bad_input(e),
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
        #[cfg(feature = "fleet")]
        Command::Fleet { role } => fleet(role),
        Command::Solve { problem } => {
            let text = if problem.as_os_str() == "-" {
                let mut s = String::new();
                if let Err(e) = std::io::stdin().read_to_string(&mut s) {
                    return bad_input(format!("problem: cannot read standard input: {e}"));
                }
                s
            } else {
                match std::fs::read_to_string(&problem) {
                    Ok(s) => s,
                    Err(e) => return bad_input(format!("problem: cannot read {}: {e}", problem.display())),
                }
            };
            let req = match parse_request(&text) {
                Ok(r) => r,
                Err(e) => return bad_input(e),
            };
            match req.solve() {
                Ok((_, response)) => match serde_json::to_string(&response) {
                    Ok(s) => {
                        say!("{s}");
                        ExitCode::SUCCESS
                    }
                    Err(e) => {
                        eprintln!("error: {e}");
                        ExitCode::from(1)
                    }
                },
                Err(e) => bad_input(e),
            }
        }
    }
}

#[cfg(feature = "fleet")]
fn load(path: &std::path::Path) -> Result<Scenario, ExitCode> {
    Scenario::from_file(path).map_err(bad_input)
}

#[cfg(feature = "fleet")]
fn fleet(role: FleetRole) -> ExitCode {
    let failed = |e: swarmtrack::fleet::FleetError| match e {
        swarmtrack::fleet::FleetError::Config(c) => bad_input(c),
        e => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    };
    let out_of = |s: &Scenario, out: Option<PathBuf>| {
        out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}-fleet", s.name)))
    };
    match role {
        FleetRole::World { scenario, out, net } => {
            let s = match load(&scenario) {
                Ok(s) => s,
                Err(code) => return code,
            };
            match swarmtrack::fleet::run_world(&s, &out_of(&s, out), &net.settings()) {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => failed(e),
            }
        }
        FleetRole::Agent { id, scenario, net } => {
            let s = match load(&scenario) {
                Ok(s) => s,
                Err(code) => return code,
            };
            match swarmtrack::fleet::run_agent(&s, id, &net.settings()) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => failed(e),
            }
        }
        FleetRole::Certs { out, agents, hosts } => match swarmtrack::fleet::certs::write_certs(&out, agents, &hosts) {
            Ok(dir) => {
                say!("wrote the authority {} and certificates for the world and {agents} agents", dir.ca().display());
                ExitCode::SUCCESS
            }
            Err(e) => bad_input(e),
        },
        FleetRole::Relay { listen, to, loss, delay_ms, seed, for_secs } => {
            let faults =
                swarmtrack::fleet::relay::Faults { loss, delay: std::time::Duration::from_millis(delay_ms), seed };
            if let Err(e) = faults.validate() {
                return bad_input(e);
            }
            match swarmtrack::fleet::relay::relay(listen, to, faults, std::time::Duration::from_secs(for_secs)) {
                Ok(c) => {
                    say!("relayed {} datagrams, dropped {}", c.received, c.dropped);
                    ExitCode::SUCCESS
                }
                Err(e) => failed(e),
            }
        }
        FleetRole::Launch { scenario, out, kill, late, mut net } => {
            let s = match load(&scenario) {
                Ok(s) => s,
                Err(code) => return code,
            };
            if let Err(e) = swarmtrack::fleet::check_scenario(&s) {
                return failed(e);
            }
            if net.endpoint.is_none() {
                match swarmtrack::fleet::free_port() {
                    Ok(p) => net.endpoint = Some(format!("tcp/127.0.0.1:{p}")),
                    Err(e) => return failed(e),
                }
            }
            let exe = match std::env::current_exe() {
                Ok(e) => e,
                Err(e) => {
                    eprintln!("error: cannot find this executable: {e}");
                    return ExitCode::from(1);
                }
            };
            let dir = out_of(&s, out);
            if s.fleet.tls && net.certs.is_none() {
                // a fresh authority for this run, its keys beside the results
                let endpoint = net.endpoint.clone().unwrap_or_default();
                let mut hosts = vec!["localhost".to_string()];
                hosts.extend(swarmtrack::fleet::endpoint_host(&endpoint));
                match swarmtrack::fleet::certs::write_certs(&dir.join("certs"), s.agents.count(), &hosts) {
                    Ok(c) => net.certs = Some(c.0),
                    Err(e) => return failed(e),
                }
            }
            if let Some(l) = late {
                net.absent.push(l.agent);
            }
            match swarmtrack::fleet::launch(&exe, &scenario, s.agents.count(), &dir, &net.settings(), kill, late) {
                Ok(report) => {
                    say!("{report}");
                    say!("wrote {}", dir.join("trace.jsonl").display());
                    ExitCode::SUCCESS
                }
                Err(e) => failed(e),
            }
        }
    }
}

/// `run --profile`: each phase's median time and its share of the median
/// step (the medians need not add up to the step's).
fn profile_table(summary: &swarmtrack::sim::Summary) -> String {
    let step = summary.step_time_median_s;
    let mut out = format!("{:<12}{:>14}{:>10}\n", "phase", "median (us)", "of step");
    let mut total = 0.0;
    for (name, t) in summary.phase_time_medians_s.named() {
        total += t;
        let share = if step > 0.0 { 100.0 * t / step } else { 0.0 };
        out.push_str(&format!("{name:<12}{:>14.1}{:>9.1}%\n", t * 1e6, share));
    }
    let share = if step > 0.0 { 100.0 * total / step } else { 0.0 };
    out.push_str(&format!("{:<12}{:>14.1}{:>9.1}%\n", "sum", total * 1e6, share));
    out.push_str(&format!("{:<12}{:>14.1}{:>9.1}%", "step", step * 1e6, 100.0));
    out
}
