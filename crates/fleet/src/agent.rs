//! `swarmtrack fleet agent --id I SCENARIO`: one agent as its own process.

use crate::{
    Beacon, FleetError, FleetSettings, Grant, Reply, TeamChange, Tick, ZenohNetwork, id_in_key, initial_team,
    shared_pick, wire, zerr,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;
use swarmtrack_assign::gossip;
use swarmtrack_assign::partition::region_centroid;
use swarmtrack_assign::{
    AssignmentKind, ExchangeAgent, ExchangeMessage, GossipVariant, Partition, Region, membership, sync,
};
use swarmtrack_core::rng::{RngStream, stream_rng};
use swarmtrack_core::{AgentModel, AgentState, Envelope, NetworkKind, Observation, Vec2, Vec3};
use swarmtrack_sim::estimation::{AgentTracks, EstimationMode, EstimationStep, TrackFilter};
use swarmtrack_sim::manoeuvre::{self, Manoeuvre, Vertical};
use swarmtrack_sim::{Scenario, Simulation, TrackingInputs};
use zenoh::Wait;
use zenoh::sample::SampleKind;

/// The scenarios a fleet runs: the distributed assignments (sync,
/// gossip in both variants), not Lloyd's central one or the centralised
/// baseline; scripted departures and arrivals, not a scripted swap of
/// regions.
///
/// # Errors
/// [`FleetError::Config`] naming the field.
pub fn check_scenario(s: &Scenario) -> Result<(), FleetError> {
    s.validate()?;
    if !matches!(s.algorithm, AssignmentKind::Gossip | AssignmentKind::Sync) {
        return Err(swarmtrack_core::error::ConfigError::new(
            "algorithm",
            format!(
                "a fleet's agents assign among themselves: gossip (Algorithms 2 and 5) or sync (Algorithm 1); got {}",
                s.algorithm
            ),
        )
        .into());
    }
    if let Some(e) = s.events.iter().find(|e| e.kind == swarmtrack_sim::events::EventKind::SwapRegions) {
        return Err(swarmtrack_core::error::ConfigError::new(
            "events",
            format!(
                "a fleet's regions are its agents' own: the swap_regions event at step {} has no process to run it",
                e.step
            ),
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
    /// Whose liveliness token is up (a process that is up may not be in
    /// the team yet: it asked to join).
    tokens: Vec<bool>,
    /// The step of each agent's last beacon taken in.
    beacon_k: Vec<Option<usize>>,
    /// Payloads dropped by the checks of [`crate::wire`] (beacons, grants,
    /// hand-overs and ticks; the exchange messages' are the network's).
    rejected: wire::Rejections,
    /// The last step of a grant and of a hand-over batch taken from each
    /// agent.
    grant_replays: wire::Replays,
    batch_replays: wire::Replays,
}

/// Takes in beacons until `done` holds of the view, or until `until`
/// (blocking on the subscriber between them).
fn await_beacons(
    beacons: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    team: &mut Team,
    me: usize,
    until: Instant,
    done: impl Fn(&Team) -> bool,
) -> Result<(), FleetError> {
    take_beacons(beacons, team, me)?;
    while !done(team) {
        let Some(left) = until.checked_duration_since(Instant::now()) else { break };
        if let Some(s) = beacons.recv_timeout(left).map_err(zerr)? {
            take_beacon(&s, team, me);
        }
        take_beacons(beacons, team, me)?;
    }
    Ok(())
}

/// Takes in the beacons that have arrived.
fn take_beacons(
    beacons: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    team: &mut Team,
    me: usize,
) -> Result<(), FleetError> {
    while let Some(s) = beacons.try_recv().map_err(zerr)? {
        take_beacon(&s, team, me);
    }
    Ok(())
}

/// A grant as received: decoded within bounds, from the agent its key
/// names, a member of the team, and past the last grant taken from it;
/// else counted in `team.rejected`.
fn grant_of(s: &zenoh::sample::Sample, team: &mut Team) -> Option<Grant> {
    let n = team.alive.len();
    let checked = wire::json::<Grant>(&s.payload().to_bytes()).and_then(|g| {
        wire::sender(g.from, id_in_key(s.key_expr().as_str(), "grant"), n)?;
        wire::rings(&g.region)?;
        team.grant_replays.take(g.from, g.k as u64, true)?;
        Ok(g)
    });
    team.rejected.pass(checked)
}

/// A beacon within bounds, from the agent its key names, not older than
/// the last taken from it.
fn check_beacon(s: &zenoh::sample::Sample, team: &Team) -> Result<Beacon, wire::Rejection> {
    let b = wire::json::<Beacon>(&s.payload().to_bytes())?;
    let n = team.alive.len();
    wire::sender(b.id, id_in_key(s.key_expr().as_str(), "agent"), n)?;
    wire::finite(b.position.iter().chain(&b.centroid).copied())?;
    wire::rings(&b.region)?;
    if let Some((j, rings)) = &b.granted {
        wire::agent(*j, n)?;
        wire::rings(rings)?;
    }
    if team.beacon_k[b.id].is_some_and(|last| b.k < last) {
        return Err(wire::Rejection::Replayed);
    }
    Ok(b)
}

/// Takes in one beacon: a member's region, position and centroid as it
/// last reported them.
fn take_beacon(s: &zenoh::sample::Sample, team: &mut Team, me: usize) {
    let checked = check_beacon(s, team);
    let Some(b) = team.rejected.pass(checked) else { return };
    if b.id == me {
        // its own, back through the router: kept only to know a replay
        team.beacon_k[me] = Some(b.k);
        return;
    }
    // a member listens to the members it knows; an agent out of the
    // team to everyone (it sees no arrivals, only beacons)
    if team.alive[b.id] || !team.alive[me] {
        team.regions[b.id] = Region::from_rings(&b.region);
        team.positions[b.id] = Vec3::new(b.position[0], b.position[1], b.position[2]);
        team.centroids[b.id] = Vec2::new(b.centroid[0], b.centroid[1]);
        team.beacon_k[b.id] = Some(b.k);
        if let Some((j, rings)) = b.granted.filter(|(j, _)| *j != me) {
            team.regions[j] = Region::from_rings(&rings);
        }
    }
}

/// Runs agent `id` of `scenario` until the world says stop, or no tick has
/// come for `settings.patience`.
///
/// # Errors
/// [`FleetError`] for a scenario a fleet cannot run, Zenoh failures, or a
/// world that went quiet.
pub fn run_agent(scenario: &Scenario, id: usize, settings: &FleetSettings) -> Result<(), FleetError> {
    check_scenario(scenario)?;
    settings.check_security(scenario)?;
    // every process sets the world up from the same seed: the same start
    // and the same initial partition
    let mut sim = Simulation::new(scenario)?;
    // the scenario as the simulation resolved it (a recording's start,
    // `w_max = "auto"`'s value)
    let resolved = sim.scenario.clone();
    let scenario = &resolved;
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

    let session = settings.open(Some(id), n)?;
    let ticks = session.declare_subscriber(settings.key(&format!("agent/{id}/tick"))).wait().map_err(zerr)?;
    let beacons = session.declare_subscriber(settings.key("agent/*/beacon")).wait().map_err(zerr)?;
    let stop = session.declare_subscriber(settings.key("stop")).wait().map_err(zerr)?;
    let grants = session.declare_subscriber(settings.key(&format!("agent/{id}/grant/*"))).wait().map_err(zerr)?;
    let alive = session.liveliness().declare_subscriber(settings.key("alive/*")).history(true).wait().map_err(zerr)?;
    let mut net_rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    net_rng.set_stream(2000 + id as u64);
    let mut net = ZenohNetwork::new(session.clone(), settings, id, n, scenario.network, net_rng)?;
    // in the team from the start, or out of it: a process out of the team
    // with a scripted arrival waits for it without a token; any other asks
    // to join by declaring its token (the world admits it at the next step)
    let mut member = !settings.absent.contains(&id);
    let scripted_arrival =
        scenario.events.iter().any(|e| e.agent == id && e.kind == swarmtrack_sim::events::EventKind::Arrive);
    let mut token = if member || !scripted_arrival { Some(declare_token(&session, settings, id)?) } else { None };
    let weight = scenario.power.weight(sim.agents[id].range);
    let mut exchange =
        ExchangeAgent::new(id, sim.partition.regions[id].clone(), weight, area, scenario.gossip.protocol);
    let mut team = Team {
        regions: sim.partition.regions.clone(),
        positions: sim.agents.iter().map(|a| a.state.position()).collect(),
        centroids: sim.partition.regions.iter().map(|r| r.area_centroid().unwrap_or(area.centre())).collect(),
        tokens: start_alive.clone(),
        beacon_k: vec![None; n],
        alive: start_alive,
        rejected: wire::Rejections::default(),
        grant_replays: wire::Replays::new(n),
        batch_replays: wire::Replays::new(n),
    };
    team.alive[id] = member;
    let reach: Vec<f64> = sim.agents.iter().map(|a| a.reach(dt)).collect();
    let mut merged_since: Vec<usize> = Vec::new();
    let mut inbox: Vec<Envelope> = Vec::new();
    let mut observed: Vec<Vec2> = Vec::new();
    let mut current_k = 0;
    let mut hosts: Vec<usize> = Vec::new();
    // its tracks (estimation on): the simulator's filter, its own labels
    let filter = (scenario.estimation.mode != EstimationMode::Raw).then(|| {
        TrackFilter::new(scenario.estimation, &scenario.targets.params(), dt, scenario.sensing.noise)
            .clip_to((scenario.sensing.clip && scenario.sensing.noise > 0.0).then_some(area))
    });
    let mut tracks = AgentTracks::default();
    let mut labels = id << 40;
    let handovers = session.declare_subscriber(settings.key(&format!("agent/{id}/handover/*"))).wait().map_err(zerr)?;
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
            if j >= n || j == id {
                continue;
            }
            team.tokens[j] = s.kind() == SampleKind::Put;
            if s.kind() == SampleKind::Delete && team.alive[j] {
                if member {
                    depart(&mut team, &mut exchange, id, j, area, eps, &mut shared_pick(seed, j), &mut merged_since);
                } else {
                    team.alive[j] = false;
                    team.regions[j] = Region::empty();
                }
            }
        }
        while let Some(g) = grants.try_recv().map_err(zerr)? {
            let Some(g) = grant_of(&g, &mut team) else { continue };
            if !take_grant(&g, &mut exchange, &mut team, id, eps) {
                withdraw(&mut token, &session, settings, id, current_k)?;
                (member, team.alive[id], last_reply) = (false, false, None);
                tracks.clear();
                continue;
            }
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
            // the beacon first: the members decide the next step's changes
            // on the regions the beacons carry
            let x = team.positions[id];
            let beacon = Beacon {
                id,
                k: r.k,
                position: [x.x, x.y, x.z],
                region: r.region.clone(),
                centroid: r.centroid,
                granted: None,
            };
            let bytes = serde_json::to_vec(&beacon).unwrap_or_default();
            net.count_other(bytes.len());
            session.put(settings.key(&format!("agent/{id}/beacon")), bytes).wait().map_err(zerr)?;
            let bytes = serde_json::to_vec(&*r).unwrap_or_default();
            session.put(settings.key(&format!("agent/{id}/reply")), bytes).wait().map_err(zerr)?;
        }
        take_beacons(&beacons, &mut team, id)?;
        let Some(sample) = ticks.recv_timeout(std::time::Duration::from_millis(20)).map_err(zerr)? else {
            if last_tick.elapsed() > settings.patience {
                return Err(FleetError::Timeout(format!("agent {id}: no tick for {:?}", settings.patience)));
            }
            continue;
        };
        last_tick = Instant::now();
        let checked = wire::json::<Tick>(&sample.payload().to_bytes()).and_then(|t| check_tick(t, n));
        let Some(tick) = team.rejected.pass(checked) else { continue };
        current_k = tick.k;
        // the team's changes at this step, before anything else (as the
        // simulator applies its events); they and the step's draws are
        // decided on the members' beacons of the step before, which may
        // still be on their way when the tick comes (a beacon crosses the
        // router to the other agents while the reply behind it reaches the
        // world, which is the router): every member waits for them
        let departures: Vec<usize> =
            tick.changes.iter().filter(|c| matches!(c, TeamChange::Depart { .. })).map(|c| c.agent()).collect();
        if member && tick.k > 0 {
            let until = Instant::now() + settings.tick_timeout / 4;
            await_beacons(&beacons, &mut team, id, until, |t| {
                (0..n).all(|j| j == id || !t.alive[j] || t.beacon_k[j].is_some_and(|b| b + 1 >= tick.k))
            })?;
        } else {
            take_beacons(&beacons, &mut team, id)?;
        }
        if departures.contains(&id) {
            // a scripted departure: out of the team, token down, holding
            // nothing, until an arrival says otherwise
            if let Some(t) = token.take() {
                t.undeclare().wait().map_err(zerr)?;
            }
            member = false;
            team.alive[id] = false;
            team.regions[id] = Region::empty();
            exchange.reset_region(Region::empty());
            merged_since.clear();
            manoeuvres.clear();
            tracks.clear();
            last_reply = None;
            continue;
        }
        for change in tick.changes.iter().filter(|c| c.agent() < n) {
            let mut pick = change.pick(seed);
            match *change {
                TeamChange::Depart { agent: j, .. } => {
                    if member && team.alive[j] {
                        depart(&mut team, &mut exchange, id, j, area, eps, &mut pick, &mut merged_since);
                    }
                }
                TeamChange::Arrive { agent: j, at, .. } if j == id => {
                    // in the team now: the others are who has a token up
                    // and is not leaving at this step; the region comes by
                    // grant
                    member = true;
                    for (x, a) in team.alive.iter_mut().enumerate() {
                        *a = x == id || (team.tokens[x] && !departures.contains(&x));
                        if !*a {
                            team.regions[x] = Region::empty();
                        }
                    }
                    team.positions[id] = Vec3::new(at[0], at[1], at[2]);
                    if token.is_none() {
                        token = Some(declare_token(&session, settings, id)?);
                    }
                }
                TeamChange::Arrive { agent: j, at, .. } => {
                    if !member || team.alive[j] {
                        continue;
                    }
                    team.positions[j] = Vec3::new(at[0], at[1], at[2]);
                    let me = tick.state.position();
                    let (host, grant) = admit(&mut team, &mut exchange, id, j, area, &mut pick, &observed, me);
                    if let Some(mut grant) = grant {
                        grant.k = tick.k;
                        // the newcomer's half, and at once the beacon of the
                        // host's own: the members assign on it
                        let bytes = serde_json::to_vec(&grant).unwrap_or_default();
                        net.count_other(bytes.len());
                        session.put(settings.key(&format!("agent/{j}/grant/{id}")), bytes).wait().map_err(zerr)?;
                        let c = team.centroids[id];
                        let beacon = Beacon {
                            id,
                            k: tick.k,
                            position: [me.x, me.y, me.z],
                            region: exchange.held().to_rings(),
                            centroid: [c.x, c.y],
                            granted: Some((j, grant.region.clone())),
                        };
                        let bytes = serde_json::to_vec(&beacon).unwrap_or_default();
                        net.count_other(bytes.len());
                        session.put(settings.key(&format!("agent/{id}/beacon")), bytes).wait().map_err(zerr)?;
                        resend = true;
                    } else if let Some(h) = host.filter(|&h| h != id) {
                        hosts.push(h);
                    }
                }
            }
        }
        // a host's split, in this agent's view: both halves from the
        // beacon the host sends at once
        for h in hosts.drain(..) {
            let until = Instant::now() + settings.tick_timeout / 4;
            await_beacons(&beacons, &mut team, id, until, |t| t.beacon_k[h] == Some(tick.k))?;
        }
        if !member {
            continue;
        }
        // a newcomer takes part once it holds its half (an exchange before
        // would trade on an empty region)
        let until = Instant::now() + settings.tick_timeout / 4;
        let mut refused = false;
        while exchange.held().is_empty() && !refused && Instant::now() < until {
            if let Some(g) = grants.recv_timeout(std::time::Duration::from_millis(2)).map_err(zerr)?
                && let Some(g) = grant_of(&g, &mut team)
            {
                refused = !take_grant(&g, &mut exchange, &mut team, id, eps);
            }
        }
        if refused {
            withdraw(&mut token, &session, settings, id, tick.k)?;
            (member, team.alive[id], last_reply) = (false, false, None);
            tracks.clear();
            continue;
        }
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
        // estimation: its own tracks, the simulator's filter step
        let mut counts = EstimationStep::default();
        if let Some(f) = &filter {
            tracks.update(f, tick.k, &mut sim.agents[id], &mut observed, &mut labels, &mut counts);
        }

        // assignment: what arrived, retries, maybe a new exchange, a short
        // window for its answers (Algorithm 5)
        // Algorithm 5's first round as the simulator runs it: every agent
        // starts its exchange, then each answers the offers of the step in
        // initiator order (so an agent that offers, or answers one, declines
        // the rest); the offers that arrive before this agent has started
        // its own wait for that round
        let per_agent =
            scenario.algorithm == AssignmentKind::Gossip && scenario.gossip.variant == GossipVariant::PerAgent;
        let sync = scenario.algorithm == AssignmentKind::Sync;
        // offers that came before this agent's own rounds are kept for them
        // (sync: served now, an early offer of a later round would take the
        // agent out of its first)
        let mut offers: Vec<Envelope> = Vec::new();
        first_round(&mut exchange, &mut net, &mut inbox, &observed, k, (per_agent || sync).then_some(&mut offers));
        exchange.on_step(k, &mut net);
        team.regions[id] = exchange.held().clone();
        // each arm starts this agent's exchanges and says which offers it
        // expects at this step, as its view of the team draws them (every
        // process draws alike): its windows end when these are in and its
        // own exchange is over, not on a clock. A member busy with an
        // older exchange does not offer, and a view that lags may be wrong
        // either way: those windows are bounded by their clocks as before.
        let expected: Vec<usize> = match (scenario.algorithm, scenario.gossip.variant) {
            (AssignmentKind::Sync, _) => {
                // Algorithm 1: every neighbour pair once, in the rounds
                // every member computes alike from the same view
                let view = Partition { area, regions: team.regions.clone() };
                let peers: Vec<usize> = sync::rounds(&view.neighbours())
                    .iter()
                    .filter_map(|r| r.iter().find(|p| p.0 == id || p.1 == id).map(|p| p.0 + p.1 - id))
                    .collect();
                let deadline = Instant::now() + settings.tick_timeout / 4;
                let early = std::mem::take(&mut offers);
                sync_rounds(&mut exchange, &mut net, &mut inbox, &observed, k, &peers, early, deadline);
                // no one offers outside the rounds
                Vec::new()
            }
            (_, GossipVariant::Pairwise) => {
                // Algorithm 2: one neighbour pair of the team, the same
                // draw in every process
                let pair = pairwise_pair(seed, k, &team, area);
                if let Some((from, to)) = pair
                    && from == id
                    && !exchange.busy()
                {
                    exchange.start(to, &observed, k, &mut net);
                }
                pair.filter(|p| p.1 == id).map(|p| p.0).into_iter().collect()
            }
            (_, GossipVariant::PerAgent) => {
                if let Some(j) = per_agent_choice(scenario, &team, id, k, tol)
                    && !exchange.busy()
                {
                    exchange.start(j, &observed, k, &mut net);
                }
                (0..n)
                    .filter(|&i| i != id && team.alive[i] && per_agent_choice(scenario, &team, i, k, tol) == Some(id))
                    .collect()
            }
        };
        let mut offered: Vec<usize> = Vec::new();
        // Over a network that loses nothing and delays nothing, an offer
        // this agent's view expects comes unless its sender is still in an
        // exchange of an earlier step (whose windows are bounded): the
        // waits for them may be long, a late offer on a loaded machine
        // would be answered out of turn (the run would part from the
        // in-process one). Over a faulty one an expected offer may never
        // come, and the windows stay short.
        let reliable = scenario.network.kind == NetworkKind::Perfect;
        let patience = if reliable { settings.tick_timeout / 4 } else { FIRST_ROUND };
        if per_agent {
            // the offers first, in initiator order; then what else came
            // (an answer to its own offer is the second round's). The
            // round lasts until the offers expected are in, at most
            // `patience`.
            let until = Instant::now() + patience;
            let mut rest: Vec<Envelope> = Vec::new();
            loop {
                inbox.clear();
                swarmtrack_core::Network::receive(&mut net, id, &mut inbox);
                for env in inbox.drain(..) {
                    if is_offer(&env) {
                        offers.push(env);
                    } else {
                        rest.push(env);
                    }
                }
                if expected.iter().all(|j| offers.iter().any(|e| e.from == *j)) || !net.wait_until(until)? {
                    break;
                }
            }
            offers.sort_by_key(|e| e.from);
            offered.extend(offers.iter().map(|e| e.from));
            for env in offers.iter().chain(&rest) {
                exchange.handle(env, &observed, k, &mut net);
            }
        }
        // an exchange still in flight when the window closes holds an
        // overlap (the responder has taken in, not yet given up): it gets
        // up to a quarter of the tick's deadline more, so that the replies
        // carry a partition rather than the middle of an exchange
        // The window closes early once this agent's own exchange is over
        // and every offer its view expects has come (what else may come is
        // a retry or a stray offer, which the protocol takes at the next
        // step as it would a late one).
        let until = Instant::now() + if reliable { patience } else { settings.exchange_window };
        let settle = Instant::now() + settings.exchange_window + settings.tick_timeout / 4;
        loop {
            handle(&mut exchange, &mut net, &mut inbox, &observed, k, &mut offered);
            let busy = exchange.busy();
            if !busy && expected.iter().all(|j| offered.contains(j)) {
                break;
            }
            let now = Instant::now();
            if now >= settle || (now >= until && !busy) {
                break;
            }
            net.wait_until(if busy { settle } else { until })?;
        }

        // hand-overs: the tracks of its targets whose estimate left its
        // region go to their new owners; it takes in what its neighbours
        // hand it
        if let Some(f) = &filter {
            team.regions[id] = exchange.held().clone();
            let view = Partition { area, regions: team.regions.clone() };
            let out = HandOver {
                session: &session,
                settings,
                net: &mut net,
                until: Instant::now() + settings.tick_timeout / 4,
                rejected: &mut team.rejected,
                replays: &mut team.batch_replays,
            };
            out.run(id, tick.k, &view, team.alive.as_slice(), f, &mut tracks, &handovers, &mut labels, &mut counts)?;
            tracks.refresh(f, &mut sim.agents[id], &mut observed);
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
            prediction: (scenario.estimation.mode == EstimationMode::Predicted)
                .then_some(scenario.estimation.margin_sigmas),
            velocity_decay: filter.as_ref().map_or(1.0, |f| f.model().decay),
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
            granted: None,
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
            planned_on: match filter {
                Some(_) => {
                    sim.agents[id].observations().iter().map(|o| (o.target, [o.position.x, o.position.y])).collect()
                }
                None => Vec::new(),
            },
            estimation: filter.as_ref().map(|_| counts),
            refused_arrival: false,
            rejected: team.rejected.plus(&net.rejected()),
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
        &mut |i, j| {
            tick.ties
                .iter()
                .find(|t| t.0 == i && t.1 == j)
                .map_or_else(|| manoeuvre::shared_coin(seed, k, i, j), |t| t.2)
        },
        &mut out,
    );
    manoeuvres.retain(|m| m.climber == me || m.holder == me);
    out[me]
}

/// A newcomer takes in its grant (Algorithm 8's half of the host's
/// region); `false` when the host could not split and it stays out.
fn take_grant(g: &Grant, exchange: &mut ExchangeAgent, team: &mut Team, me: usize, eps: f64) -> bool {
    if g.refused && exchange.held().is_empty() {
        return false;
    }
    let granted = Region::from_rings(&g.region);
    let mine = membership::merged(exchange.held(), &granted, eps);
    exchange.reset_region(mine);
    team.regions[me] = exchange.held().clone();
    if let Some(host) = team.regions.get_mut(g.from) {
        let mut left = host.difference(&granted, eps);
        left.merge_pieces(eps);
        *host = left;
    }
    true
}

/// A newcomer whose host could not split goes out of the team again: its
/// token down, and the world told so for step `k`.
fn withdraw(
    token: &mut Option<zenoh::liveliness::LivelinessToken>,
    session: &zenoh::Session,
    settings: &FleetSettings,
    me: usize,
    k: usize,
) -> Result<(), FleetError> {
    if let Some(t) = token.take() {
        t.undeclare().wait().map_err(zerr)?;
    }
    let refused = Reply { k, id: me, refused_arrival: true, ..Reply::default() };
    let bytes = serde_json::to_vec(&refused).unwrap_or_default();
    session.put(settings.key(&format!("agent/{me}/reply")), bytes).wait().map_err(zerr)
}

/// Declares agent `id`'s liveliness token.
fn declare_token(
    session: &zenoh::Session,
    settings: &FleetSettings,
    id: usize,
) -> Result<zenoh::liveliness::LivelinessToken, FleetError> {
    session.liveliness().declare_token(settings.key(&format!("alive/{id}"))).wait().map_err(zerr)
}

/// Algorithm 8 without a coordinator: every member applies the
/// simulator's rule ([`membership::choose_host`]) to its view of the team
/// with the pick all of them compute alike ([`TeamChange::pick`]); the host
/// chosen splits its region with the newcomer `j`, entering at `at`
/// ([`membership::arrive`]). Returns the host, and for the host the
/// newcomer's half to send (or the refusal).
#[allow(clippy::too_many_arguments)]
fn admit(
    team: &mut Team,
    exchange: &mut ExchangeAgent,
    me: usize,
    j: usize,
    area: swarmtrack_core::Area,
    pick: &mut dyn FnMut(usize) -> usize,
    observed: &[Vec2],
    position: Vec3,
) -> (Option<usize>, Option<Grant>) {
    team.regions[me] = exchange.held().clone();
    let mut local = Partition { area, regions: team.regions.clone() };
    let host = membership::choose_host(&local, j, &team.alive, pick);
    team.alive[j] = true;
    let at = Vec2::new(team.positions[j].x, team.positions[j].y);
    if host != Some(me) {
        return (host, None);
    }
    if !membership::arrive(&mut local, me, j, observed, Vec2::new(position.x, position.y), at) {
        // too small to split: the newcomer stays out
        team.alive[j] = false;
        return (host, Some(Grant { from: me, k: 0, region: Vec::new(), refused: true }));
    }
    exchange.reset_region(local.regions[me].clone());
    team.regions[me] = local.regions[me].clone();
    team.regions[j] = local.regions[j].clone();
    (host, Some(Grant { from: me, k: 0, region: local.regions[j].to_rings(), refused: false }))
}

/// Algorithm 1's exchanges of agent `me` for one step: with each peer in
/// `peers` (its pairs of [`sync::rounds`], in round order) one exchange,
/// the lower identity offering; the next starts when this one is over (as
/// initiator: answered or declined; as responder: served and confirmed),
/// or at `deadline`. `early`: the offers that arrived before the rounds.
/// An offer from a peer of a later round waits until that round, and one
/// from an agent with no round left with this one until its rounds are
/// over: answered at once, the agent would be busy when its own round
/// comes, and its exchange of that round would not happen (its peer would
/// wait for it until `deadline`).
#[allow(clippy::too_many_arguments)]
fn sync_rounds(
    exchange: &mut ExchangeAgent,
    net: &mut ZenohNetwork,
    inbox: &mut Vec<Envelope>,
    observed: &[Vec2],
    k: u64,
    peers: &[usize],
    early: Vec<Envelope>,
    deadline: Instant,
) {
    let me = exchange.id;
    let mut later: Vec<Envelope> = early;
    let mut after: Vec<Envelope> = Vec::new();
    for (r, &peer) in peers.iter().enumerate() {
        let served = exchange.last_served(peer);
        if me < peer {
            exchange.start(peer, observed, k, net);
        }
        let mut waiting = std::mem::take(&mut later);
        loop {
            for env in waiting.drain(..) {
                if !is_offer(&env) || env.from == peer {
                    exchange.handle(&env, observed, k, net);
                } else if peers[r + 1..].contains(&env.from) {
                    later.push(env);
                } else {
                    after.push(env);
                }
            }
            let done = !exchange.busy() && (me < peer || exchange.last_served(peer) != served);
            if done || Instant::now() >= deadline {
                break;
            }
            // a closed inbox ends the run at the next tick's receive
            let _ = net.wait_until(deadline);
            inbox.clear();
            swarmtrack_core::Network::receive(net, me, inbox);
            waiting.append(inbox);
        }
    }
    for env in later.into_iter().chain(after) {
        exchange.handle(&env, observed, k, net);
    }
}

/// A track hand-over batch: agent `from`'s tracks for the receiver at step
/// `k` (possibly none: a neighbour hears from each of its neighbours every
/// step, so it knows when it has heard all).
#[derive(serde::Serialize, serde::Deserialize)]
struct Batch {
    from: usize,
    k: usize,
    tracks: Vec<swarmtrack_core::estimation::Track>,
}

/// One agent's hand-over phase of a step.
struct HandOver<'a> {
    session: &'a zenoh::Session,
    settings: &'a FleetSettings,
    net: &'a mut ZenohNetwork,
    until: Instant,
    /// Where dropped batches are counted, and the last step taken from
    /// each sender.
    rejected: &'a mut wire::Rejections,
    replays: &'a mut wire::Replays,
}

impl HandOver<'_> {
    /// The simulator's hand-over ([`swarmtrack_sim::estimation::Estimator::hand_over`])
    /// for agent `me` over Zenoh: each own target whose estimate left its
    /// region, its track to the member whose region (in `view`) holds the
    /// estimate; a batch (maybe empty) to every neighbour; then it takes in
    /// batches until it has heard from every neighbour for step `k` (or
    /// `until`), and owns the targets whose estimate lies in its region.
    #[allow(clippy::too_many_arguments)]
    fn run(
        self,
        me: usize,
        k: usize,
        view: &Partition,
        alive: &[bool],
        f: &TrackFilter,
        tracks: &mut AgentTracks,
        inbox: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
        labels: &mut usize,
        counts: &mut EstimationStep,
    ) -> Result<(), FleetError> {
        let eps = view.eps();
        let index = view.index();
        let region = &view.regions[me];
        let neighbours: Vec<usize> =
            (0..view.len()).filter(|&j| j != me && alive[j] && view.are_neighbours(me, j)).collect();
        let mut batches: std::collections::BTreeMap<usize, Vec<swarmtrack_core::estimation::Track>> =
            neighbours.iter().map(|&j| (j, Vec::new())).collect();
        for q in tracks.leaving(region, eps) {
            let t = &tracks.tracks[&q];
            if let Some(j) = index.owner_of(view, &t.position())
                && j != me
                && alive.get(j).copied().unwrap_or(false)
            {
                batches.entry(j).or_default().push(t.clone());
                counts.handovers += 1;
            }
        }
        for (j, list) in batches {
            let bytes = serde_json::to_vec(&Batch { from: me, k, tracks: list }).unwrap_or_default();
            counts.handover_bytes += bytes.len();
            self.net.count_other(bytes.len());
            self.session.put(self.settings.key(&format!("agent/{j}/handover/{me}")), bytes).wait().map_err(zerr)?;
        }
        let mut heard: Vec<usize> = Vec::new();
        // the batch a blocking wait took off the channel, taken in first
        let mut first: Option<zenoh::sample::Sample> = None;
        loop {
            let arrived = first.take().into_iter().chain(std::iter::from_fn(|| inbox.try_recv().ok().flatten()));
            for s in arrived {
                let checked = wire::json::<Batch>(&s.payload().to_bytes()).and_then(|b| {
                    wire::sender(b.from, id_in_key(s.key_expr().as_str(), "handover"), alive.len())?;
                    if b.tracks.len() > wire::MAX_TRACKS {
                        return Err(wire::Rejection::OutOfBounds);
                    }
                    wire::finite(b.tracks.iter().flat_map(|t| t.state.iter().chain(&t.covariance)).copied())?;
                    self.replays.take(b.from, b.k as u64, true)?;
                    Ok(b)
                });
                let Some(b) = self.rejected.pass(checked) else { continue };
                if b.k == k {
                    heard.push(b.from);
                }
                for t in b.tracks {
                    tracks.take_in(f, t, labels);
                }
            }
            let now = Instant::now();
            if neighbours.iter().all(|j| heard.contains(j)) || now >= self.until {
                break;
            }
            first = inbox.recv_timeout(self.until - now).map_err(zerr)?;
        }
        tracks.own(region, eps);
        Ok(())
    }
}

/// Whether a state's numbers are all finite.
fn finite_state(s: &AgentState) -> Result<(), wire::Rejection> {
    match s {
        AgentState::Quadrotor(q) => wire::finite(q.position.iter().chain(q.velocity.iter()).copied()),
        AgentState::FixedWing { state, altitude } => {
            wire::finite(state.position.iter().copied().chain([state.heading, *altitude]))
        }
        AgentState::Custom(_) => wire::finite(s.position().iter().copied()),
    }
}

/// A tick within bounds: finite numbers, the agents it names in the team.
fn check_tick(t: Tick, n: usize) -> Result<Tick, wire::Rejection> {
    finite_state(&t.state)?;
    wire::finite(t.observations.iter().flat_map(|(_, p)| p.iter()).copied())?;
    for (j, s) in &t.traffic {
        wire::agent(*j, n)?;
        finite_state(s)?;
    }
    for c in &t.changes {
        wire::agent(c.agent(), n)?;
        if let TeamChange::Arrive { at, .. } = c {
            wire::finite(at.iter().copied())?;
        }
    }
    for (i, j, _) in &t.ties {
        wire::agent(*i, n)?;
        wire::agent(*j, n)?;
    }
    Ok(t)
}

/// How long an agent waits after starting its own exchange for the other
/// offers of the step (Algorithm 5's first round).
const FIRST_ROUND: std::time::Duration = std::time::Duration::from_millis(5);

/// Handles the exchange messages that have arrived, except the offers when
/// `offers` is given: those it keeps there for the step's first round.
fn first_round(
    exchange: &mut ExchangeAgent,
    net: &mut ZenohNetwork,
    inbox: &mut Vec<Envelope>,
    observed: &[Vec2],
    k: u64,
    mut offers: Option<&mut Vec<Envelope>>,
) {
    inbox.clear();
    swarmtrack_core::Network::receive(net, exchange.id, inbox);
    for env in inbox.drain(..) {
        let offer = is_offer(&env);
        match offers.as_deref_mut() {
            Some(keep) if offer => keep.push(env),
            _ => exchange.handle(&env, observed, k, net),
        }
    }
}

/// Whether `env` carries an exchange offer.
fn is_offer(env: &Envelope) -> bool {
    matches!(ExchangeMessage::decode(&env.payload), Some(ExchangeMessage::Offer { .. }))
}

/// Handles every exchange message that has arrived; notes in `offered`
/// who sent an offer.
fn handle(
    exchange: &mut ExchangeAgent,
    net: &mut ZenohNetwork,
    inbox: &mut Vec<Envelope>,
    observed: &[Vec2],
    k: u64,
    offered: &mut Vec<usize>,
) {
    inbox.clear();
    swarmtrack_core::Network::receive(net, exchange.id, inbox);
    for env in inbox.iter() {
        if is_offer(env) {
            offered.push(env.from);
        }
        exchange.handle(env, observed, k, net);
    }
}

/// Algorithm 2's pair at step `k` in this view of the team, (initiator,
/// responder): one neighbour pair, drawn alike by every process.
fn pairwise_pair(seed: u64, k: u64, team: &Team, area: swarmtrack_core::Area) -> Option<(usize, usize)> {
    let pairs = Partition { area, regions: team.regions.clone() }.neighbours();
    if pairs.is_empty() {
        return None;
    }
    let h = swarmtrack_core::rng::shared_hash(seed, &[k, 2]);
    let (a, b) = pairs[(h % pairs.len() as u64) as usize];
    Some(if h >> 63 == 1 { (b, a) } else { (a, b) })
}

/// Algorithm 5's choice of member `i` at step `k` in this view of the
/// team: the neighbour it offers an exchange, if any, by the simulator's
/// draw for that agent and step ([`gossip::per_agent_draw_position`]),
/// which every process makes alike.
fn per_agent_choice(scenario: &Scenario, team: &Team, i: usize, k: u64, tol: f64) -> Option<usize> {
    let n = team.alive.len();
    let members = team.alive.iter().filter(|a| **a).count();
    let p = scenario.gossip.start_probability(members);
    let neighbours: Vec<usize> =
        (0..n).filter(|&j| j != i && team.alive[j] && team.regions[j].touches(&team.regions[i], tol)).collect();
    let mut rng = stream_rng(scenario.seed, RngStream::Assignment);
    rng.set_word_pos(gossip::per_agent_draw_position(k, n, i));
    gossip::pick_peer(&mut rng, p, &neighbours)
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
    eps: f64,
    pick: &mut dyn FnMut(usize) -> usize,
    merged_since: &mut Vec<usize>,
) {
    team.alive[j] = false;
    let lost = std::mem::take(&mut team.regions[j]);
    if lost.is_empty() {
        return; // it held nothing (a newcomer before its grant): nothing to take
    }
    if exchange.peer() == Some(j) {
        let held = exchange.held().clone();
        exchange.reset_region(held);
    }
    team.regions[me] = exchange.held().clone();
    let mut view = Partition { area, regions: team.regions.clone() };
    view.regions[j] = lost.clone();
    let taker = membership::choose_receiver(&view, j, &team.alive, pick);
    if taker == Some(me) {
        let merged = membership::merged(exchange.held(), &lost, eps);
        exchange.reset_region(merged.clone());
        team.regions[me] = merged;
        merged_since.push(j);
    } else if let Some(t) = taker {
        // the taker's region as it is now, in this agent's view too
        team.regions[t] = membership::merged(&team.regions[t], &lost, eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_refuses_what_only_the_simulator_can_script() {
        for text in
            ["algorithm = \"gossip\"", "algorithm = \"gossip\"\n[[events]]\nstep = 3\nkind = \"depart\"\nagent = 1"]
        {
            assert!(check_scenario(&Scenario::from_toml(text).expect("valid")).is_ok(), "{text}");
        }
        for (text, field) in [
            ("algorithm = \"lloyd\"", "algorithm"),
            ("algorithm = \"centralised\"", "algorithm"),
            ("algorithm = \"gossip\"\n[[events]]\nstep = 3\nkind = \"swap_regions\"\nagent = 1\nwith = 0", "events"),
        ] {
            let s = Scenario::from_toml(text).expect("valid");
            match check_scenario(&s) {
                Err(FleetError::Config(e)) => assert_eq!(e.field, field, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
