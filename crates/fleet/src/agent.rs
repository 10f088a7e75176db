//! `swarmtrack fleet agent --id I SCENARIO`: one agent as its own process.

use crate::timeline::{Stage, mark};
use crate::{
    Beacon, FleetError, FleetSettings, Grant, Reply, TeamChange, Tick, ZenohNetwork, id_in_key, initial_team,
    shared_pick, wire, zerr,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;
use swarmtrack_assign::{AssignmentKind, ExchangeMessage, Region};
use swarmtrack_core::{AgentState, Envelope, NetworkKind, Observation, Vec2, Vec3};
use swarmtrack_sim::estimation::EstimationStep;
use swarmtrack_sim::{Admission, Member, Scenario, Simulation};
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

/// What agent `me`'s links keep beside its [`Member`]: whose tokens are
/// up, the step of each agent's last beacon, and the checks' counts.
struct Links {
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

type Inbox = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Takes in beacons until `done` holds, or until `until` (blocking on the
/// subscriber between them).
fn await_beacons(
    beacons: &Inbox,
    links: &mut Links,
    member: &mut Member,
    until: Instant,
    done: impl Fn(&Links, &Member) -> bool,
) -> Result<(), FleetError> {
    take_beacons(beacons, links, member)?;
    while !done(links, member) {
        let Some(left) = until.checked_duration_since(Instant::now()) else { break };
        if let Some(s) = beacons.recv_timeout(left).map_err(zerr)? {
            take_beacon(&s, links, member);
        }
        take_beacons(beacons, links, member)?;
    }
    Ok(())
}

/// Takes in the beacons that have arrived.
fn take_beacons(beacons: &Inbox, links: &mut Links, member: &mut Member) -> Result<(), FleetError> {
    while let Some(s) = beacons.try_recv().map_err(zerr)? {
        take_beacon(&s, links, member);
    }
    Ok(())
}

/// A grant as received: decoded within bounds, from the agent its key
/// names, a member of the team, and past the last grant taken from it;
/// else counted in `links.rejected`.
fn grant_of(s: &zenoh::sample::Sample, links: &mut Links, n: usize) -> Option<Grant> {
    let checked = wire::json::<Grant>(&s.payload().to_bytes()).and_then(|g| {
        wire::sender(g.from, id_in_key(s.key_expr().as_str(), "grant"), n)?;
        wire::rings(&g.region)?;
        links.grant_replays.take(g.from, g.k as u64, true)?;
        Ok(g)
    });
    links.rejected.pass(checked)
}

/// A beacon within bounds, from the agent its key names, not older than
/// the last taken from it.
fn check_beacon(s: &zenoh::sample::Sample, links: &Links) -> Result<Beacon, wire::Rejection> {
    let b = wire::json::<Beacon>(&s.payload().to_bytes())?;
    let n = links.beacon_k.len();
    wire::sender(b.id, id_in_key(s.key_expr().as_str(), "agent"), n)?;
    wire::finite(b.position.iter().chain(&b.centroid).copied())?;
    wire::rings(&b.region)?;
    if let Some((j, rings)) = &b.granted {
        wire::agent(*j, n)?;
        wire::rings(rings)?;
    }
    if links.beacon_k[b.id].is_some_and(|last| b.k < last) {
        return Err(wire::Rejection::Replayed);
    }
    Ok(b)
}

/// Takes in one beacon: a member's region, position and centroid as it
/// last reported them.
fn take_beacon(s: &zenoh::sample::Sample, links: &mut Links, member: &mut Member) {
    let checked = check_beacon(s, links);
    let Some(b) = links.rejected.pass(checked) else { return };
    if b.id == member.id() {
        // its own, back through the router: kept only to know a replay
        links.beacon_k[b.id] = Some(b.k);
        return;
    }
    let taken = member.heard(
        b.id,
        Vec3::new(b.position[0], b.position[1], b.position[2]),
        Region::from_rings(&b.region),
        Vec2::new(b.centroid[0], b.centroid[1]),
        b.granted.map(|(j, rings)| (j, Region::from_rings(&rings))),
    );
    if taken {
        links.beacon_k[b.id] = Some(b.k);
    }
}

/// Puts `beacon` on its sender's key, counted in the network's bytes.
fn put_beacon(
    session: &zenoh::Session,
    settings: &FleetSettings,
    net: &mut ZenohNetwork,
    beacon: &Beacon,
) -> Result<(), FleetError> {
    let bytes = serde_json::to_vec(beacon).unwrap_or_default();
    net.count_other(bytes.len());
    session.put(settings.key(&format!("agent/{}/beacon", beacon.id)), bytes).wait().map_err(zerr)
}

/// Runs agent `id` of `scenario` until the world says stop, or no tick has
/// come for `settings.patience`: a [`Member`] over Zenoh, whose links and
/// clocks are this function's and whose decisions are the member's.
///
/// # Errors
/// [`FleetError`] for a scenario a fleet cannot run, Zenoh failures, or a
/// world that went quiet.
pub fn run_agent(scenario: &Scenario, id: usize, settings: &FleetSettings) -> Result<(), FleetError> {
    check_scenario(scenario)?;
    settings.check_security(scenario)?;
    // every process sets the team up from the same seed: the same start
    // and the same initial partition
    let builder = Simulation::builder(scenario);
    let mut start = builder.start()?;
    let n = start.states.len();
    if id >= n {
        return Err(swarmtrack_core::error::ConfigError::new("id", format!("no agent {id} in a team of {n}")).into());
    }
    let mut alive = initial_team(&mut start.partition, start.scenario.seed, &settings.absent);
    // in the team from the start, or out of it: a process out of the team
    // with a scripted arrival waits for it without a token; any other asks
    // to join by declaring its token (the world admits it at the next step)
    let in_team = !settings.absent.contains(&id);
    let tokens = alive.clone();
    alive[id] = in_team;
    let mut member = builder.member(&start, id, alive)?;
    // the scenario as resolved (a recording's start, `w_max = "auto"`'s
    // value)
    let scenario = start.scenario;
    let scenario = &scenario;
    let seed = scenario.seed;

    let session = settings.open(Some(id), n)?;
    let ticks = session.declare_subscriber(settings.key(&format!("agent/{id}/tick"))).wait().map_err(zerr)?;
    let beacons = session.declare_subscriber(settings.key("agent/*/beacon")).wait().map_err(zerr)?;
    let stop = session.declare_subscriber(settings.key("stop")).wait().map_err(zerr)?;
    let grants = session.declare_subscriber(settings.key(&format!("agent/{id}/grant/*"))).wait().map_err(zerr)?;
    let alive = session.liveliness().declare_subscriber(settings.key("alive/*")).history(true).wait().map_err(zerr)?;
    let mut net_rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    net_rng.set_stream(2000 + id as u64);
    let mut net = ZenohNetwork::new(session.clone(), settings, id, n, scenario.network, net_rng)?;
    let scripted_arrival =
        scenario.events.iter().any(|e| e.agent == id && e.kind == swarmtrack_sim::events::EventKind::Arrive);
    let mut token = if in_team || !scripted_arrival { Some(declare_token(&session, settings, id)?) } else { None };
    let mut links = Links {
        tokens,
        beacon_k: vec![None; n],
        rejected: wire::Rejections::default(),
        grant_replays: wire::Replays::new(n),
        batch_replays: wire::Replays::new(n),
    };
    let mut inbox: Vec<Envelope> = Vec::new();
    let mut current_k = 0;
    let mut hosts: Vec<usize> = Vec::new();
    let handovers = session.declare_subscriber(settings.key(&format!("agent/{id}/handover/*"))).wait().map_err(zerr)?;
    let mut last_tick = Instant::now();
    let mut last_reply: Option<Reply> = None;
    let mut resend = false;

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
            links.tokens[j] = s.kind() == SampleKind::Put;
            if s.kind() == SampleKind::Delete && member.view().alive[j] {
                member.depart(j, &mut shared_pick(seed, j));
            }
        }
        while let Some(g) = grants.try_recv().map_err(zerr)? {
            let Some(g) = grant_of(&g, &mut links, n) else { continue };
            if !member.take_grant(g.from, &Region::from_rings(&g.region), g.refused) {
                withdraw(&mut token, &session, settings, id, current_k)?;
                member.withdraw();
                last_reply = None;
                continue;
            }
            resend = true;
        }
        // took a region in, or split one: say so at once, for the step
        // already answered
        if (resend || member.has_merged())
            && let Some(r) = last_reply.as_mut()
        {
            resend = false;
            r.region = member.held().to_rings();
            r.merged = member.take_merged();
            // the beacon first: the members decide the next step's changes
            // on the regions the beacons carry
            let beacon = Beacon::at(id, r.k, member.view().positions[id], r.region.clone(), r.centroid);
            put_beacon(&session, settings, &mut net, &beacon)?;
            let bytes = serde_json::to_vec(&*r).unwrap_or_default();
            session.put(settings.key(&format!("agent/{id}/reply")), bytes).wait().map_err(zerr)?;
        }
        take_beacons(&beacons, &mut links, &mut member)?;
        let Some(sample) = ticks.recv_timeout(std::time::Duration::from_millis(20)).map_err(zerr)? else {
            if last_tick.elapsed() > settings.patience {
                return Err(FleetError::Timeout(format!("agent {id}: no tick for {:?}", settings.patience)));
            }
            continue;
        };
        last_tick = Instant::now();
        let checked = wire::json::<Tick>(&sample.payload().to_bytes()).and_then(|t| check_tick(t, n));
        let Some(tick) = links.rejected.pass(checked) else { continue };
        current_k = tick.k;
        mark(Stage::TickIn, Some(id), tick.k);
        // the team's changes at this step, before anything else (as the
        // simulator applies its events); they and the step's draws are
        // decided on the members' beacons of the step before, which may
        // still be on their way when the tick comes (a beacon crosses the
        // router to the other agents while the reply behind it reaches the
        // world, which is the router): every member waits for them
        let departures: Vec<usize> =
            tick.changes.iter().filter(|c| matches!(c, TeamChange::Depart { .. })).map(|c| c.agent()).collect();
        if member.is_in_team() && tick.k > 0 {
            let until = Instant::now() + settings.tick_timeout / 4;
            await_beacons(&beacons, &mut links, &mut member, until, |l, m| {
                (0..n).all(|j| j == id || !m.view().alive[j] || l.beacon_k[j].is_some_and(|b| b + 1 >= tick.k))
            })?;
        } else {
            take_beacons(&beacons, &mut links, &mut member)?;
        }
        if departures.contains(&id) {
            // a scripted departure: out of the team, token down, holding
            // nothing, until an arrival says otherwise
            if let Some(t) = token.take() {
                t.undeclare().wait().map_err(zerr)?;
            }
            member.leave();
            last_reply = None;
            continue;
        }
        for change in tick.changes.iter().filter(|c| c.agent() < n) {
            let mut pick = change.pick(seed);
            match *change {
                TeamChange::Depart { agent: j, .. } => {
                    if member.is_in_team() && member.view().alive[j] {
                        member.depart(j, &mut pick);
                    }
                }
                TeamChange::Arrive { agent: j, at, .. } if j == id => {
                    // in the team now: the others are who has a token up
                    // and is not leaving at this step; the region comes by
                    // grant
                    member.join(Vec3::new(at[0], at[1], at[2]), |x| links.tokens[x] && !departures.contains(&x));
                    if token.is_none() {
                        token = Some(declare_token(&session, settings, id)?);
                    }
                }
                TeamChange::Arrive { agent: j, at, .. } => {
                    if !member.is_in_team() || member.view().alive[j] {
                        continue;
                    }
                    let me = tick.state.position();
                    let grant = match member.admit(j, Vec3::new(at[0], at[1], at[2]), me, &mut pick) {
                        Admission::Elsewhere(host) => {
                            hosts.extend(host.filter(|&h| h != id));
                            continue;
                        }
                        Admission::Refused => Grant { from: id, k: tick.k, region: Vec::new(), refused: true },
                        Admission::Granted(r) => Grant { from: id, k: tick.k, region: r.to_rings(), refused: false },
                    };
                    // the newcomer's half, and at once the beacon of the
                    // host's own: the members assign on it
                    let bytes = serde_json::to_vec(&grant).unwrap_or_default();
                    net.count_other(bytes.len());
                    session.put(settings.key(&format!("agent/{j}/grant/{id}")), bytes).wait().map_err(zerr)?;
                    let c = member.view().centroids[id];
                    let beacon = Beacon {
                        granted: Some((j, grant.region.clone())),
                        ..Beacon::at(id, tick.k, me, member.held().to_rings(), [c.x, c.y])
                    };
                    put_beacon(&session, settings, &mut net, &beacon)?;
                    resend = true;
                }
            }
        }
        // a host's split, in this agent's view: both halves from the
        // beacon the host sends at once
        for h in hosts.drain(..) {
            let until = Instant::now() + settings.tick_timeout / 4;
            await_beacons(&beacons, &mut links, &mut member, until, |l, _| l.beacon_k[h] == Some(tick.k))?;
        }
        if !member.is_in_team() {
            continue;
        }
        // a newcomer takes part once it holds its half (an exchange before
        // would trade on an empty region)
        let until = Instant::now() + settings.tick_timeout / 4;
        let mut refused = false;
        while member.held().is_empty() && !refused && Instant::now() < until {
            if let Some(g) = grants.recv_timeout(std::time::Duration::from_millis(2)).map_err(zerr)?
                && let Some(g) = grant_of(&g, &mut links, n)
            {
                refused = !member.take_grant(g.from, &Region::from_rings(&g.region), g.refused);
            }
        }
        if refused {
            withdraw(&mut token, &session, settings, id, tick.k)?;
            member.withdraw();
            last_reply = None;
            continue;
        }
        let k = tick.k as u64;
        net.set_tick(k);
        mark(Stage::BeaconsIn, Some(id), tick.k);
        // sensing and estimation: its own tracks, the simulator's filter
        // step
        let observations = tick
            .observations
            .iter()
            .map(|(q, p)| Observation { target: *q, position: Vec2::new(p[0], p[1]) })
            .collect();
        let mut counts = member.observe(tick.k, tick.state, observations);

        // assignment: what arrived, retries, maybe a new exchange, a short
        // window for its answers (Algorithm 5)
        // Algorithm 5's first round as the simulator runs it: every agent
        // starts its exchange, then each answers the offers of the step in
        // initiator order (so an agent that offers, or answers one, declines
        // the rest); the offers that arrive before this agent has started
        // its own wait for that round
        let per_agent = member.is_per_agent();
        let sync = member.is_sync();
        // offers that came before this agent's own rounds are kept for them
        // (sync: served now, an early offer of a later round would take the
        // agent out of its first)
        let mut offers: Vec<Envelope> = Vec::new();
        first_round(&mut member, &mut net, &mut inbox, k, (per_agent || sync).then_some(&mut offers));
        member.on_step(k, &mut net);
        // this agent's exchanges start, and it learns which offers it
        // expects at this step, as its view of the team draws them (every
        // process draws alike): its windows end when these are in and its
        // own exchange is over, not on a clock. A member busy with an
        // older exchange does not offer, and a view that lags may be wrong
        // either way: those windows are bounded by their clocks as before.
        let expected: Vec<usize> = if sync {
            // Algorithm 1: every neighbour pair once, in the rounds every
            // member computes alike from the same view
            let peers = member.sync_peers();
            let deadline = Instant::now() + settings.tick_timeout / 4;
            let early = std::mem::take(&mut offers);
            sync_rounds(&mut member, &mut net, &mut inbox, k, &peers, early, deadline);
            // no one offers outside the rounds
            Vec::new()
        } else {
            member.start_gossip(k, &mut net)
        };
        mark(Stage::ExchangeStarted, Some(id), tick.k);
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
                member.handle(env, k, &mut net);
            }
        }
        mark(Stage::FirstRound, Some(id), tick.k);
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
            handle(&mut member, &mut net, &mut inbox, k, &mut offered);
            let busy = member.exchange().busy();
            if !busy && expected.iter().all(|j| offered.contains(j)) {
                break;
            }
            let now = Instant::now();
            if now >= settle || (now >= until && !busy) {
                break;
            }
            net.wait_until(if busy { settle } else { until })?;
        }

        mark(Stage::WindowClosed, Some(id), tick.k);
        // hand-overs: the tracks of its targets whose estimate left its
        // region go to their new owners; it takes in what its neighbours
        // hand it
        if member.estimating() {
            let out = HandOver {
                session: &session,
                settings,
                net: &mut net,
                until: Instant::now() + settings.tick_timeout / 4,
                rejected: &mut links.rejected,
                replays: &mut links.batch_replays,
            };
            out.run(&mut member, tick.k, &handovers, &mut counts)?;
        }

        // collision avoidance (Algorithm 6) on the traffic it senses, then
        // tracking: the simulator's own step, on what this agent knows
        member.avoid(tick.k, &tick.traffic, |i, j| tick.ties.iter().find(|t| t.0 == i && t.1 == j).map(|t| t.2));
        let (plan, centroid) = member.plan();
        mark(Stage::Planned, Some(id), tick.k);
        let (status, inputs, input_dim, solve_time_s, failure) =
            (plan.status, plan.inputs.clone(), plan.input_dim, plan.solve_time_s, plan.failure.clone());
        let positions = plan.positions.iter().map(|p| [p.x, p.y, p.z]).collect();
        let rings = member.held().to_rings();
        let beacon = Beacon::at(id, tick.k, tick.state.position(), rings.clone(), [centroid.x, centroid.y]);
        put_beacon(&session, settings, &mut net, &beacon)?;
        let reply = Reply {
            k: tick.k,
            id,
            status,
            inputs,
            input_dim,
            positions,
            solve_time_s,
            region: rings,
            centroid: [centroid.x, centroid.y],
            merged: member.take_merged(),
            exchanges: member.exchange().counters.completed,
            network: swarmtrack_core::Network::stats(&net),
            vertical: member.vertical(),
            avoiding: member.manoeuvres().iter().map(|m| [m.climber, m.holder]).collect(),
            failure,
            planned_on: member.planned_on(),
            estimation: member.estimating().then_some(counts),
            refused_arrival: false,
            rejected: links.rejected.plus(&net.rejected()),
        };
        let bytes = serde_json::to_vec(&reply).unwrap_or_default();
        session.put(settings.key(&format!("agent/{id}/reply")), bytes).wait().map_err(zerr)?;
        mark(Stage::Replied, Some(id), tick.k);
        last_reply = Some(reply);
    }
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

/// Algorithm 1's exchanges of `member` for one step: with each peer in
/// `peers` (its pairs of [`swarmtrack_assign::sync::rounds`], in round
/// order) one exchange, the lower identity offering; the next starts when
/// this one is over (as initiator: answered or declined; as responder:
/// served and confirmed), or at `deadline`. `early`: the offers that
/// arrived before the rounds. An offer from a peer of a later round waits
/// until that round, and one from an agent with no round left with this
/// one until its rounds are over: answered at once, the agent would be
/// busy when its own round comes, and its exchange of that round would not
/// happen (its peer would wait for it until `deadline`).
fn sync_rounds(
    member: &mut Member,
    net: &mut ZenohNetwork,
    inbox: &mut Vec<Envelope>,
    k: u64,
    peers: &[usize],
    early: Vec<Envelope>,
    deadline: Instant,
) {
    let me = member.id();
    let mut later: Vec<Envelope> = early;
    let mut after: Vec<Envelope> = Vec::new();
    for (r, &peer) in peers.iter().enumerate() {
        let served = member.exchange().last_served(peer);
        if me < peer {
            member.start_exchange(peer, k, net);
        }
        let mut waiting = std::mem::take(&mut later);
        loop {
            for env in waiting.drain(..) {
                if !is_offer(&env) || env.from == peer {
                    member.handle(&env, k, net);
                } else if peers[r + 1..].contains(&env.from) {
                    later.push(env);
                } else {
                    after.push(env);
                }
            }
            let done = !member.exchange().busy() && (me < peer || member.exchange().last_served(peer) != served);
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
        member.handle(&env, k, net);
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
    /// The member's hand-over of step `k` over Zenoh
    /// ([`Member::hand_over`]): a batch (maybe empty) to every neighbour;
    /// then it takes in batches until it has heard from every neighbour for
    /// step `k` (or `until`), and settles its tracks.
    fn run(self, member: &mut Member, k: usize, inbox: &Inbox, counts: &mut EstimationStep) -> Result<(), FleetError> {
        let me = member.id();
        let n = member.team_size();
        let (neighbours, batches) = member.hand_over(counts);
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
                    wire::sender(b.from, id_in_key(s.key_expr().as_str(), "handover"), n)?;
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
                    member.take_track(t);
                }
            }
            let now = Instant::now();
            if neighbours.iter().all(|j| heard.contains(j)) || now >= self.until {
                break;
            }
            first = inbox.recv_timeout(self.until - now).map_err(zerr)?;
        }
        member.settle_tracks();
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
    member: &mut Member,
    net: &mut ZenohNetwork,
    inbox: &mut Vec<Envelope>,
    k: u64,
    mut offers: Option<&mut Vec<Envelope>>,
) {
    inbox.clear();
    swarmtrack_core::Network::receive(net, member.id(), inbox);
    for env in inbox.drain(..) {
        let offer = is_offer(&env);
        match offers.as_deref_mut() {
            Some(keep) if offer => keep.push(env),
            _ => member.handle(&env, k, net),
        }
    }
}

/// Whether `env` carries an exchange offer.
fn is_offer(env: &Envelope) -> bool {
    matches!(ExchangeMessage::decode(&env.payload), Some(ExchangeMessage::Offer { .. }))
}

/// Handles every exchange message that has arrived; notes in `offered`
/// who sent an offer.
fn handle(member: &mut Member, net: &mut ZenohNetwork, inbox: &mut Vec<Envelope>, k: u64, offered: &mut Vec<usize>) {
    inbox.clear();
    swarmtrack_core::Network::receive(net, member.id(), inbox);
    for env in inbox.iter() {
        if is_offer(env) {
            offered.push(env.from);
        }
        member.handle(env, k, net);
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
