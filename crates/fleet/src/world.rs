//! `swarmtrack fleet world SCENARIO`: the physical world of a fleet run.

use crate::agent::check_scenario;
use crate::timeline::{Stage, mark};
use crate::{FleetError, FleetSettings, Reply, TeamChange, Tick, denials, id_in_key, initial_team, zerr};
use rand::Rng;
use std::io::Write;
use std::path::Path;
use std::time::Instant;
use swarmtrack_assign::{ExchangeStats, Region};
use swarmtrack_assign::{Partition, membership};
use swarmtrack_core::{AgentModel, AgentState, Observation, Vec2, Vec3};
use swarmtrack_sim::events::{Event, EventKind};
use swarmtrack_sim::manoeuvre::{self, Manoeuvre};
use swarmtrack_sim::{
    Scenario, Simulation, StepRecord, Summary, TraceEvent, TraceEventCause, TraceEventKind, TraceEventRefusal,
    run_sim_to_dir,
};
use swarmtrack_track::Plan;
use zenoh::Wait;
use zenoh::sample::SampleKind;

/// What the world keeps between ticks.
struct Ledger {
    alive: Vec<bool>,
    lost_at: Vec<Option<Instant>>,
    regions: Vec<Region>,
    centroids: Vec<Vec2>,
    plans: Vec<Plan>,
    avoiding: Vec<Vec<[usize; 2]>>,
    exchanges: Vec<u64>,
    /// Payloads each agent has dropped so far (its last reply says).
    rejected: Vec<crate::wire::Rejections>,
    sent: Vec<(u64, u64)>,
    /// Lost agents whose region no survivor has reported taking yet.
    unmerged: Vec<usize>,
    /// Arrived agents that hold no region yet.
    unsplit: Vec<usize>,
    /// Where each agent out of the team left it.
    left: Vec<Option<AgentState>>,
    /// Processes out of the team that asked to join (their token came up).
    join_requests: Vec<usize>,
    /// The scenario's event stream, drawn as the simulator draws it for
    /// each team change (the agents draw from the positions announced).
    events_rng: rand_chacha::ChaCha8Rng,
}

/// What agent `i`'s transponder reports with collision avoidance on: the
/// states of the other members within the team's largest alert radius.
fn traffic(sim: &Simulation, models: &[AgentModel], alive: &[bool], i: usize) -> Vec<(usize, AgentState)> {
    let s = &sim.scenario;
    if !s.collision.enabled {
        return Vec::new();
    }
    let r = manoeuvre::traffic_radius(&s.collision, s.tracking.dt, models, alive);
    let me = sim.agents[i].state.position();
    (0..sim.agents.len())
        .filter(|&j| j != i && alive[j] && (sim.agents[j].state.position() - me).norm() < r)
        .map(|j| (j, sim.agents[j].state))
        .collect()
}

/// The plan an agent that missed its deadline keeps: the last one, one
/// step on (its next input, then zero input).
fn shifted(plan: &Plan) -> Plan {
    let d = plan.input_dim;
    let mut next = plan.clone();
    if d > 0 && next.inputs.len() >= d {
        next.inputs.drain(..d);
        next.inputs.extend(std::iter::repeat_n(0.0, d));
    }
    if !next.positions.is_empty() {
        next.positions.remove(0);
        let last = *next.positions.last().unwrap_or(&Vec3::zeros());
        next.positions.push(last);
    }
    next
}

/// The team's changes at the start of a step, decided by the world as the
/// simulator applies them: the scenario's `depart` and `arrive` events due
/// now (in file order; refused as the simulator refuses them when the
/// agent is not, or already, in the team, or is the last one), then the
/// processes that asked to join. An arriving agent enters where the event
/// says, or where it left ([`swarmtrack_sim::arrival_state`]). Each change
/// carries the event stream's position for its draw; the world advances
/// the stream as the simulator would, choosing on its own view of the
/// partition (the regions of the last replies), and leaves the choice
/// itself to the agents. Returns the changes every tick of the step
/// carries.
fn membership_changes(sim: &mut Simulation, ledger: &mut Ledger, events: &mut Vec<TraceEvent>) -> Vec<TeamChange> {
    let k = sim.k;
    let area = sim.scenario.area;
    let mut changes = Vec::new();
    let draw = |ledger: &mut Ledger, j: usize, depart: bool| -> u64 {
        let at = u64::try_from(ledger.events_rng.get_word_pos()).unwrap_or(u64::MAX);
        let view = Partition { area, regions: ledger.regions.clone() };
        let rng = &mut ledger.events_rng;
        let mut pick = |len: usize| rng.random_range(0..len.max(1));
        if depart {
            membership::choose_receiver(&view, j, &ledger.alive, &mut pick);
        } else {
            membership::choose_host(&view, j, &ledger.alive, &mut pick);
        }
        at
    };
    let admit = |sim: &mut Simulation, ledger: &mut Ledger, j: usize, at: Option<[f64; 3]>| -> TeamChange {
        let draw = draw(ledger, j, false);
        let a = &mut sim.agents[j];
        let before = ledger.left[j].take().unwrap_or(a.state);
        let entry = at.map_or(before.position(), |p| Vec3::new(p[0], p[1], p[2]));
        a.state = swarmtrack_sim::arrival_state(a.model, before, entry, Vec2::zeros());
        ledger.alive[j] = true;
        ledger.unsplit.push(j);
        ledger.plans[j] = Plan::default();
        let p = a.state.position();
        TeamChange::Arrive { agent: j, at: [p.x, p.y, p.z], draw }
    };
    let leave = |sim: &mut Simulation, ledger: &mut Ledger, j: usize| -> TeamChange {
        let draw = draw(ledger, j, true);
        ledger.alive[j] = false;
        ledger.lost_at[j] = Some(Instant::now());
        ledger.regions[j] = Region::empty();
        ledger.unmerged.push(j);
        ledger.left[j] = Some(sim.agents[j].state);
        ledger.plans[j] = Plan::default();
        TeamChange::Depart { agent: j, draw }
    };
    let due: Vec<Event> = sim.scenario.events.iter().filter(|e| e.step == k).cloned().collect();
    for e in due {
        let j = e.agent;
        let members = ledger.alive.iter().filter(|a| **a).count();
        match e.kind {
            EventKind::Depart if ledger.alive[j] && members > 1 => {
                changes.push(leave(sim, ledger, j));
                events.push(TraceEvent::new(TraceEventKind::Depart, j));
            }
            EventKind::Depart if ledger.alive[j] => {
                events.push(TraceEvent::new(TraceEventKind::Depart, j).refused(TraceEventRefusal::NoReceiver));
            }
            EventKind::Depart => {
                events.push(TraceEvent::new(TraceEventKind::Depart, j).refused(TraceEventRefusal::NotInTeam));
            }
            EventKind::Arrive if !ledger.alive[j] => {
                changes.push(admit(sim, ledger, j, e.position));
                events.push(TraceEvent::new(TraceEventKind::Arrive, j));
            }
            EventKind::Arrive => {
                events.push(TraceEvent::new(TraceEventKind::Arrive, j).refused(TraceEventRefusal::InTeam));
            }
            // refused by `check_scenario`
            EventKind::SwapRegions => {}
        }
    }
    // the endurance model ([`swarmtrack_sim::events::Endurance`], the
    // simulator's rule): arrivals due back, then departures out of charge,
    // then a step of flight; an arrival the host cannot split is retried
    // at the next step (`Ledger::refused`)
    if sim.scenario.endurance.enabled {
        for j in sim.endurance.returning(k, &ledger.alive) {
            changes.push(admit(sim, ledger, j, None));
            sim.endurance.refuelled(j);
            events.push(TraceEvent::new(TraceEventKind::Arrive, j).cause(TraceEventCause::Refuelled));
        }
        for j in 0..ledger.alive.len() {
            if !sim.endurance.out_of_charge(j, &ledger.alive) {
                continue;
            }
            match sim.endurance.may_leave(j, &ledger.alive) {
                Err(stay) => events.push(stay),
                Ok(()) => {
                    changes.push(leave(sim, ledger, j));
                    let mut note = TraceEvent::new(TraceEventKind::Depart, j).cause(TraceEventCause::OutOfCharge);
                    note.back_at = Some(sim.endurance.left(j, k));
                    events.push(note);
                }
            }
        }
        sim.endurance.fly(&ledger.alive);
    }
    for j in std::mem::take(&mut ledger.join_requests) {
        if !ledger.alive[j] {
            changes.push(admit(sim, ledger, j, None));
            events.push(TraceEvent::new(TraceEventKind::Arrive, j).cause(TraceEventCause::Liveliness));
        }
    }
    changes
}

/// A newcomer `j` that holds nothing leaves again (its host could not
/// split, or its process went before its grant came): out of the team,
/// nothing to take; an arrival the endurance model made is retried at the
/// next step.
fn refused(sim: &mut Simulation, ledger: &mut Ledger, j: usize, events: &mut Vec<TraceEvent>) {
    ledger.alive[j] = false;
    ledger.unsplit.retain(|x| *x != j);
    ledger.regions[j] = Region::empty();
    ledger.left[j] = Some(sim.agents[j].state);
    ledger.plans[j] = Plan::default();
    events.push(TraceEvent::new(TraceEventKind::Arrive, j).refused(TraceEventRefusal::RegionTooSmall));
    if sim.scenario.endurance.enabled {
        sim.endurance.retry(j, sim.k);
    }
}

/// A reply within bounds, from the agent its key names.
fn check_reply(payload: &[u8], from: Option<usize>, n: usize) -> Result<Reply, crate::wire::Rejection> {
    let r = crate::wire::json::<Reply>(payload)?;
    crate::wire::sender(r.id, from, n)?;
    crate::wire::finite(r.inputs.iter().copied().chain(r.centroid).chain([r.solve_time_s]))?;
    crate::wire::finite(r.positions.iter().flatten().copied())?;
    crate::wire::rings(&r.region)?;
    if r.merged.iter().chain(r.avoiding.iter().flatten()).any(|&j| j >= n) {
        return Err(crate::wire::Rejection::WrongId);
    }
    crate::wire::finite(r.planned_on.iter().flat_map(|(_, p)| p.iter()).copied())?;
    Ok(r)
}

/// Runs the world of `scenario`: waits for every agent's liveliness token,
/// then for each step senses, sends each live agent its tick, collects the
/// replies (until `settings.tick_timeout`), and records and applies the
/// step as `swarmtrack run` does, into `out` (`trace.jsonl`,
/// `summary.json`, figures). Prints `tick K` on standard output after each
/// step (the launcher watches it) and the time and bytes per tick at the
/// end.
///
/// # Errors
/// [`FleetError`] for a scenario a fleet cannot run, agents that never
/// showed up, Zenoh or file failures.
pub fn run_world(scenario: &Scenario, out: &Path, settings: &FleetSettings) -> Result<Summary, FleetError> {
    check_scenario(scenario)?;
    settings.check_security(scenario)?;
    let mut sim = Simulation::new(scenario)?;
    let n = sim.agents.len();
    let models: Vec<AgentModel> = sim.agents.iter().map(|a| a.model).collect();
    let start_alive = initial_team(&mut sim.partition, sim.scenario.seed, &settings.absent);
    let counting = settings.certs.is_some() && denials::install();
    let denied_before = denials::denied();
    let session = settings.open(None, n)?;
    let replies = session.declare_subscriber(settings.key("agent/*/reply")).wait().map_err(zerr)?;
    let alive = session.liveliness().declare_subscriber(settings.key("alive/*")).history(true).wait().map_err(zerr)?;
    println!("listening {}", settings.link_endpoint());
    let _ = std::io::stdout().flush();

    // every agent up before the first tick
    let mut up: Vec<bool> = start_alive.iter().map(|a| !a).collect();
    let since = Instant::now();
    while up.iter().any(|u| !u) {
        if since.elapsed() > settings.patience {
            let missing: Vec<usize> = (0..n).filter(|&i| !up[i]).collect();
            return Err(FleetError::Timeout(format!("agents {missing:?} never declared their liveliness token")));
        }
        if let Some(s) = alive.recv_timeout(std::time::Duration::from_millis(50)).map_err(zerr)?
            && let Some(i) = id_in_key(s.key_expr().as_str(), "alive")
            && i < n
        {
            up[i] = s.kind() == SampleKind::Put || !start_alive[i];
        }
    }
    // let the agents' subscriptions reach the router
    std::thread::sleep(std::time::Duration::from_millis(200));

    let mut ledger = Ledger {
        alive: start_alive.clone(),
        lost_at: vec![None; n],
        regions: sim.partition.regions.clone(),
        centroids: vec![scenario.area.centre(); n],
        plans: vec![Plan::default(); n],
        avoiding: vec![Vec::new(); n],
        exchanges: vec![0; n],
        rejected: vec![crate::wire::Rejections::default(); n],
        sent: vec![(0, 0); n],
        unmerged: Vec::new(),
        unsplit: Vec::new(),
        left: vec![None; n],
        join_requests: Vec::new(),
        events_rng: swarmtrack_core::rng::stream_rng(scenario.seed, swarmtrack_core::rng::RngStream::Events),
    };
    sim.active.clone_from(&start_alive);
    let mut wire: Vec<(f64, usize)> = Vec::new();
    let mut replies_rejected = crate::wire::Rejections::default();
    let mut last_rejected: Vec<crate::wire::Rejections> = Vec::new();
    let summary = {
        let mut step = |sim: &mut Simulation| -> StepRecord {
            let start = Instant::now();
            let k = sim.k;
            mark(Stage::TickStart, None, k);
            let mut events = Vec::new();
            let mut bytes = 0usize;
            let changes = membership_changes(sim, &mut ledger, &mut events);
            let mut ties: Vec<(usize, usize, bool)> = Vec::new();
            sim.active.clone_from(&ledger.alive);
            if sim.scenario.collision.enabled {
                // the simulator's Algorithm 6 breaks its ties from the event
                // stream after the step's team changes; the world draws them
                // on the same states, so that the next step's changes draw
                // where the simulator's do, and announces each coin to the
                // pair (`Tick::ties`), which break the tie by it
                let states: Vec<AgentState> = sim.agents.iter().map(|a| a.state).collect();
                let mut held = sim.manoeuvres.clone();
                held.retain(|m| ledger.alive[m.climber] && ledger.alive[m.holder]);
                let rng = &mut ledger.events_rng;
                let mut out = Vec::new();
                manoeuvre::update(
                    &sim.scenario.collision,
                    sim.scenario.tracking.dt,
                    &states,
                    &models,
                    &ledger.alive,
                    &mut held,
                    &mut |i, j| {
                        let coin = rng.random::<bool>();
                        ties.push((i, j, coin));
                        coin
                    },
                    &mut out,
                );
            }
            sim.sense();
            let send_tick = |sim: &Simulation, alive: &[bool], i: usize| -> usize {
                let a = &sim.agents[i];
                let tick = Tick {
                    k,
                    state: a.state,
                    observations: a.observations().iter().map(|o| (o.target, [o.position.x, o.position.y])).collect(),
                    traffic: traffic(sim, &models, alive, i),
                    changes: changes.clone(),
                    ties: ties.iter().copied().filter(|t| t.0 == i || t.1 == i).collect(),
                };
                let payload = serde_json::to_vec(&tick).unwrap_or_default();
                let len = payload.len();
                let _ = session.put(settings.key(&format!("agent/{i}/tick")), payload).wait();
                len
            };
            for i in (0..n).filter(|&i| ledger.alive[i] || changes.iter().any(|c| c.agent() == i)) {
                bytes += send_tick(sim, &ledger.alive, i);
            }
            mark(Stage::TicksSent, None, k);
            let mut got: Vec<Option<Reply>> = vec![None; n];
            let deadline = start + settings.tick_timeout;
            loop {
                while let Ok(Some(s)) = alive.try_recv() {
                    if let Some(j) = id_in_key(s.key_expr().as_str(), "alive")
                        && j < n
                        && s.kind() == SampleKind::Delete
                        && ledger.unsplit.contains(&j)
                    {
                        // a newcomer gone before it held anything
                        refused(sim, &mut ledger, j, &mut events);
                    } else if let Some(j) = id_in_key(s.key_expr().as_str(), "alive")
                        && j < n
                        && s.kind() == SampleKind::Delete
                        && ledger.alive[j]
                    {
                        ledger.alive[j] = false;
                        ledger.lost_at[j] = Some(Instant::now());
                        ledger.regions[j] = Region::empty();
                        ledger.unmerged.push(j);
                        events.push(TraceEvent::new(TraceEventKind::Lost, j).cause(TraceEventCause::Liveliness));
                    } else if let Some(j) = id_in_key(s.key_expr().as_str(), "alive")
                        && j < n
                        && s.kind() == SampleKind::Put
                        && !ledger.alive[j]
                        && !ledger.join_requests.contains(&j)
                    {
                        // a process out of the team asks to join: it enters
                        // where it is at the next step
                        ledger.join_requests.push(j);
                    }
                }
                // complete: every live agent replied, and every lost agent's
                // region has been taken by a survivor (who re-sends its reply)
                let replied = (0..n).all(|i| !ledger.alive[i] || got[i].is_some());
                if (replied && ledger.unmerged.is_empty() && ledger.unsplit.is_empty()) || Instant::now() >= deadline {
                    break;
                }
                if let Ok(Some(s)) = replies.recv_timeout(std::time::Duration::from_millis(2)) {
                    let payload = s.payload().to_bytes();
                    // the key names the sender (only it may publish there)
                    let from = id_in_key(s.key_expr().as_str(), "agent");
                    let checked = check_reply(&payload, from, n);
                    let Some(r) = replies_rejected.pass(checked) else { continue };
                    mark(Stage::Reply, Some(r.id), r.k);
                    if r.k == k && r.refused_arrival {
                        bytes += payload.len();
                        if ledger.unsplit.contains(&r.id) {
                            refused(sim, &mut ledger, r.id, &mut events);
                        }
                        got[r.id] = None;
                    } else if r.k == k && ledger.alive[r.id] {
                        bytes += payload.len();
                        ledger.rejected[r.id] = r.rejected;
                        ledger.unmerged.retain(|j| !r.merged.contains(j));
                        if !r.region.is_empty() {
                            ledger.unsplit.retain(|j| *j != r.id);
                        }
                        let id = r.id;
                        // a later reply for the same step (after a merge) wins,
                        // keeping what the earlier one reported taking
                        let mut r = r;
                        if let Some(old) = got[id].take() {
                            r.merged.extend(old.merged);
                        }
                        got[id] = Some(r);
                    }
                }
            }
            mark(Stage::RepliesIn, None, k);
            let mut stats = ExchangeStats::default();
            let mut counts = swarmtrack_sim::estimation::EstimationStep::default();
            for i in 0..n {
                if !ledger.alive[i] {
                    sim.agents[i].plan = Plan::default();
                    continue;
                }
                match got[i].take() {
                    Some(r) => {
                        for j in &r.merged {
                            let after = ledger.lost_at.get(*j).copied().flatten().map(|t| t.elapsed().as_secs_f64());
                            let mut took = TraceEvent::new(TraceEventKind::TakeRegion, i).with(*j);
                            took.after_s = after;
                            events.push(took);
                        }
                        ledger.regions[i] = Region::from_rings(&r.region);
                        ledger.centroids[i] = Vec2::new(r.centroid[0], r.centroid[1]);
                        stats.exchanges += (r.exchanges - ledger.exchanges[i].min(r.exchanges)) as usize;
                        ledger.exchanges[i] = r.exchanges;
                        let (m, b) = (r.network.sent, r.network.bytes_sent);
                        stats.messages += (m - ledger.sent[i].0.min(m)) as usize;
                        stats.bytes += (b - ledger.sent[i].1.min(b)) as usize;
                        ledger.sent[i] = (m, b);
                        ledger.plans[i] = Plan {
                            status: r.status,
                            inputs: r.inputs,
                            input_dim: r.input_dim,
                            positions: r.positions.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect(),
                            solve_time_s: r.solve_time_s,
                            failure: r.failure.clone(),
                            ..Plan::default()
                        };
                        sim.agents[i].set_vertical(r.vertical);
                        ledger.avoiding[i] = r.avoiding;
                        if let Some(c) = &r.estimation {
                            counts.add(c);
                            // what it planned on, for the metrics
                            sim.agents[i].set_observations(
                                r.planned_on
                                    .iter()
                                    .map(|(q, p)| Observation { target: *q, position: Vec2::new(p[0], p[1]) })
                                    .collect(),
                            );
                        }
                    }
                    None => {
                        events.push(TraceEvent::new(TraceEventKind::MissedDeadline, i));
                        ledger.plans[i] = shifted(&ledger.plans[i]);
                        // its autopilot keeps heading for the altitude of
                        // its last vertical command, and stops there
                        let h = sim.agents[i].state.position().z;
                        let v = sim.agents[i].vertical().replayed(h);
                        sim.agents[i].set_vertical(v);
                    }
                }
                sim.agents[i].plan = ledger.plans[i].clone();
            }
            // the manoeuvres the live agents report, each pair once
            sim.manoeuvres.clear();
            for pair in (0..n).filter(|&i| ledger.alive[i]).flat_map(|i| &ledger.avoiding[i]) {
                let m = Manoeuvre { climber: pair[0], holder: pair[1] };
                if pair.iter().all(|&j| j < n && ledger.alive[j]) && !sim.manoeuvres.contains(&m) {
                    sim.manoeuvres.push(m);
                }
            }
            bytes += stats.bytes;
            if let Some(e) = sim.estimator.as_mut() {
                e.set_step(counts);
            }
            sim.active.clone_from(&ledger.alive);
            sim.partition.regions.clone_from(&ledger.regions);
            let index = sim.partition.index();
            let mut record = sim.conclude(start, events, stats, &ledger.centroids, &index);
            record.messages_rejected = ledger.rejected.iter().map(crate::wire::Rejections::total).collect();
            last_rejected.clone_from(&ledger.rejected);
            wire.push((record.step_time_s, bytes));
            mark(Stage::StepEnd, None, k);
            println!("tick {k}");
            let _ = std::io::stdout().flush();
            record
        };
        run_sim_to_dir(&mut sim, out, &mut step)?.0
    };
    for _ in 0..3 {
        let _ = session.put(settings.key("stop"), Vec::<u8>::new()).wait();
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let times: Vec<f64> = wire.iter().map(|w| w.0).collect();
    let sizes: Vec<f64> = wire.iter().map(|w| w.1 as f64).collect();
    let denied = denials::denied() - denied_before;
    let median_tick_ms = 1e3 * swarmtrack_sim::record::median(&times);
    let security = match (&settings.certs, counting) {
        (None, _) => "plain TCP, no access control".to_string(),
        (Some(_), true) => format!("TLS, {denied} publications denied by access control"),
        (Some(_), false) => "TLS, denials not counted (another tracing subscriber)".to_string(),
    };
    println!(
        "fleet: {} ticks, median {median_tick_ms:.2} ms per tick, median {:.0} bytes per tick (ticks, replies, beacons, gossip), {security}",
        wire.len(),
        swarmtrack_sim::record::median(&sizes)
    );
    let report = serde_json::json!({
        "ticks": wire.len(),
        "median_tick_ms": median_tick_ms,
        "tls": settings.certs.is_some(),
        "denied": if counting { Some(denied) } else { None },
        "replies_rejected": replies_rejected,
        "agents_rejected": last_rejected,
    });
    let file = out.join("fleet.json");
    std::fs::write(&file, format!("{report:#}\n"))
        .map_err(|e| FleetError::Process(format!("{}: {e}", file.display())))?;
    let _ = session.close().wait();
    Ok(summary)
}
