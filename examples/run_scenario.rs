//! Running a scenario from code: load a scenario, change it, run it with
//! observers, and read the records.
//!
//! `cargo run --release --example run_scenario`

use swarmtrack::sim::{RecordCollector, Scenario, Simulation, run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // the built-in Table 9.1 scenario (slow targets, synchronous), made
    // into the gossip variant over a lossy network
    let mut scenario = Scenario::from_toml(swarmtrack::DEFAULT_SCENARIO)?;
    scenario.name = "example-lossy-gossip".into();
    scenario.algorithm = swarmtrack::assign::AssignmentKind::Gossip;
    scenario.network.kind = swarmtrack::core::NetworkKind::Lossy;
    scenario.network.p_loss = 0.3;
    scenario.steps = 40;
    scenario.validate()?;

    let mut sim = Simulation::new(&scenario)?;
    let mut records = RecordCollector::default();
    let summary = run(&mut sim, &mut [&mut records]);

    println!("{}: {} agents, {} targets, {} steps", summary.scenario, summary.agents, summary.targets, summary.steps);
    println!("  k   cost J-bar   energy H   violations  messages");
    for r in records.records.iter().step_by(5) {
        println!(
            "{:>3}  {:>10.4e}  {:>10.4e}  {:>10}  {:>8}",
            r.k, r.cost, r.energy, r.coverage_violations, r.messages
        );
    }
    println!(
        "stationary cost {:.4e}, H {:.4e} -> {:.4e}, {} coverage violations, {} messages ({} bytes)",
        summary.stationary_cost,
        summary.initial_energy,
        summary.final_energy,
        summary.coverage_violations_total,
        summary.messages_total,
        summary.bytes_total
    );
    Ok(())
}
