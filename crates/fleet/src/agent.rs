//! `swarmtrack fleet agent --id I SCENARIO`: one agent as its own process.

use crate::{
    Beacon, FleetError, FleetSettings, Grant, Reply, Tick, ZenohNetwork, id_in_key, initial_team, shared_pick, zerr,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;
use swarmtrack_assign::partition::region_centroid;
use swarmtrack_assign::{ExchangeAgent, Partition, Region, membership};
use swarmtrack_core::{AgentModel, AgentState, Envelope, Observation, Vec2, Vec3};
use swarmtrack_sim::manoeuvre::{self, Manoeuvre, Vertical};
use swarmtrack_sim::{Scenario, Simulation, TrackingInputs};
use zenoh::Wait;
use zenoh::sample::SampleKind;

/// The scenarios a fleet runs: gossip assignment (Algorithm 5, the one
/// that needs no synchronous rounds), no scripted events (membership comes
/// from the processes themselves).
///
/// # Errors
/// [`FleetError::Config`] naming the field.
pub fn check_scenario(s: &Scenario) -> Result<(), FleetError> {
    s.validate()?;
    if s.algorithm != swarmtrack_assign::AssignmentKind::Gossip {
        return Err(swarmtrack_core::error::ConfigError::new(
            "algorithm",
            format!("a fleet runs the gossip layer (Algorithm 5); got {}", s.algorithm),
        )
        .into());
    }
    if s.estimation.mode != swarmtrack_sim::estimation::EstimationMode::Raw {
        return Err(swarmtrack_core::error::ConfigError::new(
            "estimation.mode",
            "a fleet plans on raw measurements (its agents keep no tracks)",
        )
        .into());
    }
    if !s.events.is_empty() {
        return Err(swarmtrack_core::error::ConfigError::new(
            "events",
            "a fleet takes departures from its processes (liveliness), not from scripted events",
        )
        .into());
    }
    if s.endurance.enabled {
        return Err(swarmtrack_core::error::ConfigError::new(
            "endurance.enabled",
            "a fleet takes departures from its processes (liveliness), not from an endurance model",
        )
        .into());
    }
    Ok(())
}

/// What agent `me` knows of the team.
struct Team {
    regions: Vec<Region>,
    positions: Vec<Vec3>,
    centroids: Vec<Vec2>,
    alive: Vec<bool>,
}

/// Runs agent `id` of `scenario` until the world says stop, or no tick has
/// come for `settings.patience`.
///
/// # Errors
/// [`FleetError`] for a scenario a fleet cannot run, Zenoh failures, or a
/// world that went quiet.
pub fn run_agent(scenario: &Scenario, id: usize, settings: &FleetSettings) -> Result<(), FleetError> {
    check_scenario(scenario)?;
    // every process sets the world up from the same seed: the same start
    // and the same initial partition
    let mut sim = Simulation::new(scenario)?;
    let n = sim.agents.len();
    if id >= n {
        return Err(swarmtrack_core::error::ConfigError::new("id", format!("no agent {id} in a team of {n}")).into());
    }
    let start_alive = initial_team(&mut sim, &settings.absent);
    let area = scenario.area;
    let eps = sim.partition.eps();
    let tol = sim.partition.touch_tolerance();
    let seed = scenario.seed;
    let dt = scenario.tracking.dt;

    let session = settings.open(false)?;
    let ticks = session.declare_subscriber(settings.key(&format!("agent/{id}/tick"))).wait().map_err(zerr)?;
    let beacons = session.declare_subscriber(settings.key("agent/*/beacon")).wait().map_err(zerr)?;
    let stop = session.declare_subscriber(settings.key("stop")).wait().map_err(zerr)?;
    let grants = session.declare_subscriber(settings.key(&format!("agent/{id}/grant"))).wait().map_err(zerr)?;
    let alive = session.liveliness().declare_subscriber(settings.key("alive/*")).history(true).wait().map_err(zerr)?;
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    rng.set_stream(1000 + id as u64);
    let mut net_rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    net_rng.set_stream(2000 + id as u64);
    let mut net = ZenohNetwork::new(session.clone(), settings, id, scenario.network, net_rng)?;
    let _token = session.liveliness().declare_token(settings.key(&format!("alive/{id}"))).wait().map_err(zerr)?;

    let weight = scenario.power.weight(sim.agents[id].range);
    let mut exchange =
        ExchangeAgent::new(id, sim.partition.regions[id].clone(), weight, area, scenario.gossip.protocol);
    let mut team = Team {
        regions: sim.partition.regions.clone(),
        positions: sim.agents.iter().map(|a| a.state.position()).collect(),
        centroids: sim.partition.regions.iter().map(|r| r.area_centroid().unwrap_or(area.centre())).collect(),
        alive: start_alive,
    };
    // a newcomer is in the team as far as it knows; it holds nothing until
    // its grant comes
    team.alive[id] = true;
    let reach: Vec<f64> = sim.agents.iter().map(|a| a.reach(dt)).collect();
    let mut merged_since: Vec<usize> = Vec::new();
    let mut inbox: Vec<Envelope> = Vec::new();
    let mut observed: Vec<Vec2> = Vec::new();
    let mut last_tick = Instant::now();
    let mut last_reply: Option<Reply> = None;
    let mut resend = false;
    let models: Vec<AgentModel> = sim.agents.iter().map(|a| a.model).collect();
    let mut manoeuvres: Vec<Manoeuvre> = Vec::new();

    loop {
        if stop.try_recv().map_err(zerr)?.is_some() {
            return Ok(());
        }
        // membership: a token gone is a departure (Algorithm 7)
        while let Some(s) = alive.try_recv().map_err(zerr)? {
            let Some(j) = id_in_key(s.key_expr().as_str(), "alive") else { continue };
            if j < n && j != id && s.kind() == SampleKind::Delete && team.alive[j] {
                depart(&mut team, &mut exchange, id, j, area, seed, eps, &mut merged_since);
            }
            if j < n && j != id && s.kind() == SampleKind::Put && !team.alive[j] {
                // an arrival (Algorithm 8): the agent whose region holds the
                // newcomer's position splits it
                let p = sim.agents[j].state.position();
                let at = Vec2::new(p.x, p.y);
                team.regions[id] = exchange.held().clone();
                let mut local = Partition { area, regions: team.regions.clone() };
                let host = membership::choose_host(&local, j, &team.alive, &mut shared_pick(seed, j));
                team.alive[j] = true;
                if host == Some(id) {
                    let me = team.positions[id];
                    if membership::arrive(&mut local, id, j, &observed, Vec2::new(me.x, me.y), at) {
                        exchange.reset_region(local.regions[id].clone());
                        team.regions[id] = local.regions[id].clone();
                        team.regions[j] = local.regions[j].clone();
                        let grant = Grant { from: id, region: local.regions[j].to_rings() };
                        let bytes = serde_json::to_vec(&grant).unwrap_or_default();
                        net.count_other(bytes.len());
                        session.put(settings.key(&format!("agent/{j}/grant")), bytes).wait().map_err(zerr)?;
                        resend = true;
                    }
                }
            }
        }
        while let Some(g) = grants.try_recv().map_err(zerr)? {
            let Ok(g) = serde_json::from_slice::<Grant>(&g.payload().to_bytes()) else { continue };
            let mine = membership::merged(exchange.held(), &Region::from_rings(&g.region), eps);
            exchange.reset_region(mine);
            team.regions[id] = exchange.held().clone();
            resend = true;
        }
        // took a region in, or split one: say so at once, for the step
        // already answered
        if (resend || !merged_since.is_empty())
            && let Some(r) = last_reply.as_mut()
        {
            resend = false;
            r.region = exchange.held().to_rings();
            r.merged = std::mem::take(&mut merged_since);
            let bytes = serde_json::to_vec(&*r).unwrap_or_default();
            session.put(settings.key(&format!("agent/{id}/reply")), bytes).wait().map_err(zerr)?;
        }
        while let Some(s) = beacons.try_recv().map_err(zerr)? {
            let Ok(b) = serde_json::from_slice::<Beacon>(&s.payload().to_bytes()) else { continue };
            if b.id < n && b.id != id && team.alive[b.id] {
                team.regions[b.id] = Region::from_rings(&b.region);
                team.positions[b.id] = Vec3::new(b.position[0], b.position[1], b.position[2]);
                team.centroids[b.id] = Vec2::new(b.centroid[0], b.centroid[1]);
            }
        }
        let Some(sample) = ticks.recv_timeout(std::time::Duration::from_millis(20)).map_err(zerr)? else {
            if last_tick.elapsed() > settings.patience {
                return Err(FleetError::Timeout(format!("agent {id}: no tick for {:?}", settings.patience)));
            }
            continue;
        };
        last_tick = Instant::now();
        let Ok(tick) = serde_json::from_slice::<Tick>(&sample.payload().to_bytes()) else { continue };
        let k = tick.k as u64;
        net.set_tick(k);
        let a = &mut sim.agents[id];
        a.state = tick.state;
        a.set_observations(
            tick.observations
                .iter()
                .map(|(q, p)| Observation { target: *q, position: Vec2::new(p[0], p[1]) })
                .collect(),
        );
        observed.clear();
        observed.extend(a.observations().iter().map(|o| o.position));

        // assignment: what arrived, retries, maybe a new exchange, a short
        // window for its answers (Algorithm 5)
        handle(&mut exchange, &mut net, &mut inbox, &observed, k);
        exchange.on_step(k, &mut net);
        let members = team.alive.iter().filter(|a| **a).count();
        let p = scenario.gossip.start_probability(members);
        let neighbours: Vec<usize> =
            (0..n).filter(|&j| j != id && team.alive[j] && team.regions[j].touches(exchange.held(), tol)).collect();
        if let Some(j) = swarmtrack_assign::gossip::pick_peer(&mut rng, p, &neighbours)
            && !exchange.busy()
        {
            exchange.start(j, &observed, k, &mut net);
        }
        // an exchange still in flight when the window closes holds an
        // overlap (the responder has taken in, not yet given up): it gets
        // up to a quarter of the tick's deadline more, so that the replies
        // carry a partition rather than the middle of an exchange
        let until = Instant::now() + settings.exchange_window;
        let settle = until + settings.tick_timeout / 4;
        while Instant::now() < until || (exchange.busy() && Instant::now() < settle) {
            std::thread::sleep(std::time::Duration::from_millis(1));
            handle(&mut exchange, &mut net, &mut inbox, &observed, k);
        }

        // collision avoidance (Algorithm 6) on the traffic it senses, then
        // tracking: the simulator's own step, on what this agent knows
        if scenario.collision.enabled {
            let states: Vec<AgentState> = sim.agents.iter().map(|a| a.state).collect();
            let vertical = avoid(scenario, id, &tick, states, &models, &mut manoeuvres);
            sim.agents[id].set_vertical(vertical);
        }
        let region = exchange.held().clone();
        let centroid = region_centroid(&region, &observed, eps).unwrap_or(area.centre());
        team.regions[id] = region.clone();
        team.positions[id] = tick.state.position();
        team.centroids[id] = centroid;
        let partition = Partition { area, regions: team.regions.clone() };
        let index = partition.index();
        let inputs = TrackingInputs {
            partition: &partition,
            index: &index,
            positions: &team.positions,
            reach: &reach,
            centroids: &team.centroids,
            escort: scenario.escort,
            params: &scenario.tracking,
            active: &team.alive,
            prediction: None,
            velocity_decay: 1.0,
        };
        sim.agents[id].plan_step(id, &inputs);
        let plan = &sim.agents[id].plan;

        let rings = region.to_rings();
        let x = tick.state.position();
        let beacon = Beacon {
            id,
            k: tick.k,
            position: [x.x, x.y, x.z],
            region: rings.clone(),
            centroid: [centroid.x, centroid.y],
        };
        let bytes = serde_json::to_vec(&beacon).unwrap_or_default();
        net.count_other(bytes.len());
        session.put(settings.key(&format!("agent/{id}/beacon")), bytes).wait().map_err(zerr)?;
        let reply = Reply {
            k: tick.k,
            id,
            status: plan.status,
            inputs: plan.inputs.clone(),
            input_dim: plan.input_dim,
            positions: plan.positions.iter().map(|p| [p.x, p.y, p.z]).collect(),
            solve_time_s: plan.solve_time_s,
            region: rings,
            centroid: [centroid.x, centroid.y],
            merged: std::mem::take(&mut merged_since),
            exchanges: exchange.counters.completed,
            network: swarmtrack_core::Network::stats(&net),
            vertical: sim.agents[id].vertical(),
            avoiding: manoeuvres.iter().map(|m| [m.climber, m.holder]).collect(),
            failure: plan.failure.clone(),
        };
        let bytes = serde_json::to_vec(&reply).unwrap_or_default();
        session.put(settings.key(&format!("agent/{id}/reply")), bytes).wait().map_err(zerr)?;
        last_reply = Some(reply);
    }
}

/// Algorithm 6 for agent `me` at its tick: the simulator's rule over itself
/// and the traffic the tick reports (everyone else counts as out of reach;
/// `states` fills their places), a tie in altitude broken by the coin both
/// agents of the pair toss alike. Keeps only the manoeuvres `me` is in, and
/// returns its command.
fn avoid(
    scenario: &Scenario,
    me: usize,
    tick: &Tick,
    mut states: Vec<AgentState>,
    models: &[AgentModel],
    manoeuvres: &mut Vec<Manoeuvre>,
) -> Vertical {
    let n = models.len();
    let mut sensed = vec![false; n];
    states[me] = tick.state;
    sensed[me] = true;
    for (j, state) in tick.traffic.iter().filter(|(j, _)| *j < n && *j != me) {
        states[*j] = *state;
        sensed[*j] = true;
    }
    let (seed, k) = (scenario.seed, tick.k as u64);
    let mut out = Vec::new();
    manoeuvre::update(
        &scenario.collision,
        scenario.tracking.dt,
        &states,
        models,
        &sensed,
        manoeuvres,
        &mut |i, j| manoeuvre::shared_coin(seed, k, i, j),
        &mut out,
    );
    manoeuvres.retain(|m| m.climber == me || m.holder == me);
    out[me]
}

/// Handles every exchange message that has arrived.
fn handle(exchange: &mut ExchangeAgent, net: &mut ZenohNetwork, inbox: &mut Vec<Envelope>, observed: &[Vec2], k: u64) {
    inbox.clear();
    swarmtrack_core::Network::receive(net, exchange.id, inbox);
    for env in inbox.iter() {
        exchange.handle(env, observed, k, net);
    }
}

/// Algorithm 7 without a coordinator: every live agent applies the
/// simulator's rule ([`membership::choose_receiver`]) to its view of the
/// team with the pick all of them compute alike ([`shared_pick`]); the one
/// chosen takes the region whole. An exchange in progress with it is
/// dropped.
#[allow(clippy::too_many_arguments)]
fn depart(
    team: &mut Team,
    exchange: &mut ExchangeAgent,
    me: usize,
    j: usize,
    area: swarmtrack_core::Area,
    seed: u64,
    eps: f64,
    merged_since: &mut Vec<usize>,
) {
    team.alive[j] = false;
    let lost = std::mem::take(&mut team.regions[j]);
    if exchange.peer() == Some(j) {
        let held = exchange.held().clone();
        exchange.reset_region(held);
    }
    team.regions[me] = exchange.held().clone();
    let mut view = Partition { area, regions: team.regions.clone() };
    view.regions[j] = lost.clone();
    let taker = membership::choose_receiver(&view, j, &team.alive, &mut shared_pick(seed, j));
    if taker == Some(me) {
        let merged = membership::merged(exchange.held(), &lost, eps);
        exchange.reset_region(merged.clone());
        team.regions[me] = merged;
        merged_since.push(j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_refuses_what_only_the_simulator_can_script() {
        let ok = Scenario::from_toml("algorithm = \"gossip\"").expect("valid");
        assert!(check_scenario(&ok).is_ok());
        for (text, field) in [
            ("algorithm = \"sync\"", "algorithm"),
            ("algorithm = \"gossip\"\n[estimation]\nmode = \"filtered\"", "estimation.mode"),
            ("algorithm = \"gossip\"\n[[events]]\nstep = 3\nkind = \"depart\"\nagent = 1", "events"),
            ("algorithm = \"gossip\"\n[endurance]\nenabled = true", "endurance.enabled"),
        ] {
            let s = Scenario::from_toml(text).expect("valid");
            match check_scenario(&s) {
                Err(FleetError::Config(e)) => assert_eq!(e.field, field, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
