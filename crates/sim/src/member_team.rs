//! The simulator's team as a set of [`Member`]s: the controller a
//! scenario's `sync` or `gossip` runs on.
//!
//! Each agent of the team is a [`Member`], the type a fleet process runs:
//! it holds its exchange-protocol state, its region, its tracker and its
//! plan. The world ([`crate::Simulation`]) keeps the truth and what the
//! agents sense and estimate; each step this controller gives every member
//! what the world found for it and lets the members decide:
//!
//! 1. **assignment**: with gossip (Algorithms 2 and 5) the members' own
//!    protocol states exchange over the scenario's simulated network
//!    ([`gossip::step_agents`], the step a [`GossipAssignment`] runs on
//!    states it keeps itself), and the regions they hold are the step's
//!    partition. With Algorithm 1, which assumes perfect synchronous links,
//!    a pair's exchange is a function of the two regions and centroids
//!    that both members of the pair compute alike: it is computed once on
//!    the team's partition ([`SyncAssignment`], in parallel levels where
//!    the scenario's pool allows), and each member takes its half.
//! 2. **tracking**: each member plans with its own tracker from its state,
//!    observations, estimates and collision-avoidance command, on the
//!    team's regions, positions and centroids (in one process every member
//!    knows them as they are, so they are kept once, not once per member).
//!    What the agent sensed and the plan live in one set of buffers, the
//!    world's, lent to the member for its tracking step
//!    ([`crate::AgentRuntime`]'s `plan_for`): nothing is copied.
//!
//! The draws (Algorithm 2's pair, Algorithm 5's choices) come from the
//! scenario's assignment stream in the order [`GossipAssignment`] makes
//! them, and the network is the same simulated one, so a scenario's
//! results are those of the two-layer team on its assignment algorithm:
//! the test `members_give_the_two_layer_teams_results` checks this, record
//! by record. A fleet runs the same [`Member`]s one per process over Zenoh
//! (crate `swarmtrack-fleet`), where each draws for itself.
//!
//! [`GossipAssignment`]: swarmtrack_assign::GossipAssignment

use crate::controller::{Controller, Planned, Team};
use crate::member::Member;
use crate::simulation::TeamStart;
use rayon::prelude::*;
use swarmtrack_assign::exchange::ExchangeAgent;
use swarmtrack_assign::{
    AssignContext, AssignmentAlgorithm, AssignmentKind, ExchangeStats, GossipSettings, NeighbourCache, Partition,
    SyncAssignment, gossip,
};
use swarmtrack_core::error::ConfigError;
use swarmtrack_core::{Envelope, Network};
use swarmtrack_track::TrackingSolver;

/// Which rule of the assignment layer the members follow.
enum Rule {
    Sync,
    Gossip { settings: GossipSettings, network: Box<dyn Network>, rounds_per_step: usize },
}

/// A member seen by [`gossip::step_agents`]: its protocol state.
struct Seat(Member);

impl AsRef<ExchangeAgent> for Seat {
    fn as_ref(&self) -> &ExchangeAgent {
        self.0.exchange()
    }
}

impl AsMut<ExchangeAgent> for Seat {
    fn as_mut(&mut self) -> &mut ExchangeAgent {
        self.0.exchange_mut()
    }
}

/// The team of members (module docs).
pub struct MemberTeam {
    seats: Vec<Seat>,
    rule: Rule,
    active: Vec<bool>,
    neighbours: NeighbourCache,
    step: u64,
    inbox: Vec<Envelope>,
}

impl MemberTeam {
    /// The team of `start` by the assignment rule its scenario names
    /// (`sync` or `gossip`), exchanging over `network` (gossip), each agent
    /// `i` planned by `tracker(i)`.
    ///
    /// # Errors
    /// A [`ConfigError`] naming `algorithm` for a rule the members do not
    /// run themselves (Lloyd's is computed centrally; the centralised
    /// baseline has no assignment layer), or the tracker's.
    pub fn new(
        start: &TeamStart,
        network: Box<dyn Network>,
        mut tracker: impl FnMut(usize) -> Result<Box<dyn TrackingSolver>, ConfigError>,
    ) -> Result<Self, ConfigError> {
        let s = &start.scenario;
        let rule = match s.algorithm {
            AssignmentKind::Sync => Rule::Sync,
            AssignmentKind::Gossip => {
                Rule::Gossip { settings: s.gossip, network, rounds_per_step: s.network.rounds_per_step.max(1) }
            }
            other => {
                return Err(ConfigError::new(
                    "algorithm",
                    format!("a team of members runs sync or gossip; `{other}` is computed for the team as a whole"),
                ));
            }
        };
        let n = start.states.len();
        let seats = (0..n)
            .map(|i| Ok(Seat(Member::in_world(start, i, tracker(i)?)?)))
            .collect::<Result<Vec<_>, ConfigError>>()?;
        Ok(Self {
            seats,
            rule,
            active: vec![true; n],
            neighbours: NeighbourCache::default(),
            step: 0,
            inbox: Vec::new(),
        })
    }

    /// The members, in agent order (each as `Member::in_world` keeps it).
    #[cfg(test)]
    fn members(&self) -> impl ExactSizeIterator<Item = &Member> {
        self.seats.iter().map(|s| &s.0)
    }
}

impl Controller for MemberTeam {
    fn name(&self) -> &'static str {
        match &self.rule {
            Rule::Sync => SyncAssignment.name(),
            Rule::Gossip { settings, .. } => settings.variant.algorithm_name(),
        }
    }

    fn assign(&mut self, partition: &mut Partition, ctx: &mut AssignContext<'_>) -> ExchangeStats {
        let stats = match &mut self.rule {
            Rule::Sync => {
                let stats = SyncAssignment.step(partition, ctx);
                for (seat, region) in self.seats.iter_mut().zip(&partition.regions) {
                    if seat.0.held() != region {
                        seat.0.take_region(region.clone());
                    }
                }
                stats
            }
            Rule::Gossip { settings, network, rounds_per_step } => {
                // the neighbour sets of the regions the members hold (the
                // partition is those regions), an input of Algorithms 2 and 5
                let pairs = self.neighbours.neighbours(partition).to_vec();
                let stats = gossip::step_agents(
                    settings,
                    network.as_mut(),
                    *rounds_per_step,
                    &mut self.seats,
                    &self.active,
                    &pairs,
                    ctx,
                    self.step,
                    &mut self.inbox,
                );
                for (r, seat) in partition.regions.iter_mut().zip(&self.seats) {
                    if r != seat.0.held() {
                        r.clone_from(seat.0.held());
                    }
                }
                stats
            }
        };
        self.step += 1;
        stats
    }

    /// The members whose region the world replaced (a departure, an
    /// arrival, a swap) take it up, and so does every member in an exchange
    /// with one of them, and every member out of the team
    /// ([`gossip::restart_changed`]).
    fn membership_changed(&mut self, partition: &Partition, changed: &[usize], active: &[bool]) {
        self.active.clear();
        self.active.extend((0..self.seats.len()).map(|i| active.get(i).copied().unwrap_or(true)));
        gossip::restart_changed(&mut self.seats, partition, changed, &self.active);
    }

    /// The members' trackers, each replaced by
    /// [`crate::simulation::HeldByMember`]: the team plans no more.
    fn hand_back_trackers(&mut self) -> Vec<Box<dyn TrackingSolver>> {
        self.seats.iter_mut().map(|s| crate::simulation::take_tracker(s.0.agent_mut())).collect()
    }

    fn plan(&mut self, team: &mut Team<'_>) -> Planned {
        let inputs = &team.inputs;
        let each = |(i, (seat, world)): (usize, (&mut Seat, &mut crate::AgentRuntime))| {
            seat.0.agent_mut().plan_for(i, inputs, world);
        };
        match team.pool {
            Some(pool) => pool.install(|| {
                self.seats.par_iter_mut().zip(team.agents.par_iter_mut()).enumerate().for_each(each);
            }),
            None => self.seats.iter_mut().zip(team.agents.iter_mut()).enumerate().for_each(each),
        }
        Planned::default()
    }
}

#[cfg(test)]
mod tests {
    use crate::{Scenario, Simulation};
    use swarmtrack_core::rng::{RngStream, stream_rng};

    /// What a step decided, without its timing: the regions, the agents'
    /// states and plans, and the record's scores and counts.
    fn decided(sim: &Simulation, r: &crate::StepRecord) -> String {
        let mut v = serde_json::to_value(r).expect("a record");
        if let Some(o) = v.as_object_mut() {
            o.retain(|k, _| !k.contains("time"));
        }
        let plans: Vec<&Vec<swarmtrack_core::Vec3>> = sim.agents.iter().map(|a| &a.plan.positions).collect();
        let states: Vec<_> = sim.agents.iter().map(|a| a.state).collect();
        format!("{v}\n{:?}\n{states:?}\n{plans:?}", sim.partition.regions)
    }

    #[test]
    fn members_give_the_two_layer_teams_results() {
        const BASE: &str = "seed = 3\nsteps = 25\n[agents]\ncount = 5\n[targets]\ncount = 60\nmotion = \"random_walk\"";
        let cases = [
            ("sync", ""),
            ("gossip", "[gossip]\nvariant = \"pairwise\""),
            ("gossip", "[gossip]\nvariant = \"per_agent\"\np_gossip = 0.5\n[network]\nkind = \"lossy\"\np_loss = 0.3"),
            ("gossip", "[network]\nkind = \"lossy_delayed\"\np_loss = 0.2\ndelay = 1"),
            ("gossip", "[estimation]\nmode = \"predicted\"\n[sensing]\nnoise = 0.5"),
            ("sync", "[estimation]\nmode = \"filtered\"\n[sensing]\nnoise = 0.5"),
            (
                "gossip",
                "[collision]\nenabled = true\nrange = 10.0\n[[events]]\nstep = 8\nkind = \"depart\"\nagent = 2\n\
                 [[events]]\nstep = 16\nkind = \"arrive\"\nagent = 2",
            ),
        ];
        for (algorithm, extra) in cases {
            let text = format!("algorithm = \"{algorithm}\"\n{BASE}\n{extra}");
            let s = Scenario::from_toml(&text).unwrap_or_else(|e| panic!("{text}: {e}"));
            let network = || swarmtrack_core::SimulatedNetwork::new(&s.network, stream_rng(s.seed, RngStream::Network));
            let start = Simulation::builder(&s).start().expect("a start");
            let mut parts = crate::builder::Parts::default();
            let team =
                super::MemberTeam::new(&start, Box::new(network()), |i| parts.tracker(i, &start.models[i], &s.solver))
                    .expect("a team of members");
            assert_eq!(team.members().len(), s.agents.count());
            let mut members = Simulation::builder(&s).controller(Box::new(team)).build().expect("members");
            assert!(members.controller().name().starts_with(algorithm));
            let algo =
                s.algorithm.create(s.gossip, Box::new(network()), s.network.rounds_per_step).expect("an algorithm");
            let mut two_layer = Simulation::builder(&s).assignment(algo).build().expect("two-layer");
            let mut exchanges = 0;
            for k in 0..s.steps {
                let (a, b) = (members.step(), two_layer.step());
                exchanges += a.exchanges;
                assert_eq!(decided(&members, &a), decided(&two_layer, &b), "{text}\nstep {k}");
            }
            assert!(exchanges > 0, "{text}: nothing exchanged");
        }
    }

    #[test]
    fn a_new_assignment_plans_with_the_trackers_the_members_held() {
        let s = crate::library::scenario("table-9-1-slow-quadrotor-gossip").expect("scenario");
        let mut sim = Simulation::new(&s).expect("set up");
        for _ in 0..3 {
            assert!(sim.step().tracking_failures.is_empty());
        }
        sim.set_assignment(Box::new(swarmtrack_assign::SyncAssignment));
        assert_eq!(sim.assignment_name(), "sync");
        for _ in 0..3 {
            let r = sim.step();
            assert!(r.tracking_failures.is_empty(), "{:?}", r.tracking_failures);
            assert_eq!(r.failed, 0);
        }
    }
}
