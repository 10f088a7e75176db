//! The middleware's own round trip on this machine, the floor under a
//! fleet's tick: a router and two clients configured as `fleet launch`
//! configures the world and its agents (TCP on 127.0.0.1, no scouting),
//! each in its own thread, and a ping from one client answered by the
//! other through the router, as an agent's message reaches another.
//!
//! `cargo run --release -p swarmtrack-fleet --example roundtrip [-- PAYLOAD_BYTES]`

use std::time::{Duration, Instant};
use zenoh::Wait;

fn config(mode: &str, endpoint: &str) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).expect("a valid setting");
    set(&mut c, "mode", &format!("\"{mode}\""));
    let endpoints = format!("[\"{endpoint}\"]");
    if mode == "router" {
        set(&mut c, "listen/endpoints", &endpoints);
    } else {
        set(&mut c, "connect/endpoints", &endpoints);
        set(&mut c, "listen/endpoints", "[]");
    }
    set(&mut c, "scouting/multicast/enabled", "false");
    set(&mut c, "scouting/gossip/enabled", "false");
    c
}

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let bytes: usize = std::env::args().nth(1).map(|a| a.parse()).transpose()?.unwrap_or(64);
    let endpoint = format!("tcp/127.0.0.1:{}", 20000 + std::process::id() % 20000);
    let _router = zenoh::open(config("router", &endpoint)).wait()?;
    let ping = zenoh::open(config("client", &endpoint)).wait()?;
    let pong = zenoh::open(config("client", &endpoint)).wait()?;
    let pings = pong.declare_subscriber("roundtrip/ping").wait()?;
    let pongs = ping.declare_subscriber("roundtrip/pong").wait()?;
    let answerer = std::thread::spawn(move || -> Result<(), zenoh::Error> {
        while let Ok(s) = pings.recv_timeout(Duration::from_secs(2)) {
            let Some(s) = s else { break };
            pong.put("roundtrip/pong", s.payload().to_bytes().to_vec()).wait()?;
        }
        Ok(())
    });
    // let the subscriptions reach the router
    std::thread::sleep(Duration::from_millis(300));
    let payload = vec![7u8; bytes];
    let mut times = Vec::new();
    for i in 0..2100 {
        let start = Instant::now();
        ping.put("roundtrip/ping", payload.clone()).wait()?;
        let got = pongs.recv_timeout(Duration::from_secs(1))?;
        if got.is_none() {
            return Err(format!("ping {i} had no answer within 1 s").into());
        }
        if i >= 100 {
            times.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((times.len() - 1) as f64 * p) as usize];
    println!(
        "round trip client -> router -> client -> router -> client, {bytes} B, {} pings: median {:.0} us (10 % {:.0}, 90 % {:.0})",
        times.len(),
        q(0.5),
        q(0.1),
        q(0.9)
    );
    drop(ping);
    answerer.join().map_err(|_| "the answering thread panicked")??;
    Ok(())
}
