//! Emergency manoeuvres (Section 8.4): scenario events that change the team
//! (departure, Algorithm 7; arrival, Algorithm 8; a forced swap of two
//! regions, the set-up of Figure 9.24) and collision avoidance
//! (Algorithm 6).
//!
//! ```toml
//! [collision]
//! enabled = true
//! range = 10.0        # R_CA (m)
//! climb_rate = 2.0    # vertical speed of the manoeuvre (m/s)
//!
//! [[events]]
//! step = 40
//! kind = "depart"     # depart | arrive | swap_regions
//! agent = 2
//!
//! [[events]]
//! step = 70
//! kind = "arrive"
//! agent = 2
//! # position = [50.0, 0.0, 10.0]   # where it enters; default where it left
//! ```
//!
//! ## Endurance
//!
//! Instead of scripted departures and arrivals, an `[endurance]` table lets
//! the agents' flight time trigger them (the optional model of the issue;
//! the thesis scripts its refuelling):
//!
//! ```toml
//! [endurance]
//! enabled = true
//! flight_steps = 40      # steps an agent flies on a full charge
//! turnaround_steps = 20  # steps away: to base, refuel, back
//! stagger = true         # agent i starts with (i + 1) / n of a charge
//! # max_away = 1         # at most this many away at once (default: no limit)
//! ```
//!
//! An agent in the team uses one step of charge per step. At the start of
//! the step after its charge runs out it departs (Algorithm 7); it arrives
//! again (Algorithm 8, where it left) `turnaround_steps` later with a full
//! charge. Arrivals are applied before departures, in agent order, after
//! the step's scripted events. An agent whose departure would leave the
//! team empty, or take one more away than `max_away` allows, or whose
//! region no agent can take, stays on (the trace says so) and departs at
//! the first step it can, agents out of charge leaving in agent order as
//! places free up; one whose arrival fails (the region it should split is
//! too small) tries again the next step. Without `stagger` every agent
//! starts full, so the whole team runs out together and, without
//! `max_away`, all but one leave at once. A scenario with the table enabled takes
//! no scripted `depart` or `arrive` events (a `swap_regions` is fine).
//!
//! ## Collision avoidance as built
//!
//! (8.8) calls two agents in danger when they are closer than `R_CA`; taken
//! literally, the manoeuvre would start once the separation is already
//! below `R_CA`. Here a pair is in conflict when its 3-D distance falls
//! below the alert radius
//! `R_CA + (s_i + s_j) (R_CA / c + dt)`, with `s` each agent's ground-speed
//! bound (`V_M` for a fixed-wing, `sqrt(2) v_max` for a quadrotor) and `c`
//! the climb rate: while the climber gains `R_CA` of height over the other
//! (at most `R_CA / c` seconds, plus one step of reaction), their ground
//! distance closes by at most `(s_i + s_j)` per second, so it cannot drop
//! below `R_CA` before the vertical gap has reached it. `alert` overrides
//! the radius. The pair's climber is the higher agent (a tie is broken
//! from the scenario's event stream); it keeps the role until the pair is
//! farther apart than the alert radius ("until `||x^i - x^j|| >= R_CA`"),
//! and the other holds its altitude meanwhile.
//!
//! A fixed-wing's altitude is moved by a vertical command outside its
//! Dubins plane model: the ground motion (speed `V_M`, turn rate) is
//! unchanged, the altitude changes by at most `c dt` per step, climbing
//! towards `h_j + R_CA` while in conflict and back to `h-bar` afterwards.
//! Its tracking problem sees the highest altitude the command can reach
//! at `k + 2` (the coverage reach on the ground shrinks with altitude, so
//! this is the conservative side). A climbing quadrotor instead gets a
//! floor on its altitude over the horizon (its `h_min` for that step),
//! rising towards `h_j + R_CA` no faster than its dynamics allow; when the
//! conflict ends the floor is dropped and its own tracking problem brings
//! it back down to `h_min`, as Section 8.4.1 notes.

use crate::trace_event::{TraceEvent, TraceEventCause, TraceEventKind, TraceEventRefusal};
use serde::{Deserialize, Serialize};
use swarmtrack_core::error::{ConfigError, non_negative, positive};

/// The `[collision]` table: Algorithm 6.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollisionSettings {
    /// Run the manoeuvre.
    pub enabled: bool,
    /// `R_CA` (m), the separation to keep.
    pub range: f64,
    /// Vertical speed of the manoeuvre `c` (m/s).
    pub climb_rate: f64,
    /// Alert radius (m); default from the speeds (module docs).
    pub alert: Option<f64>,
}

impl Default for CollisionSettings {
    fn default() -> Self {
        Self { enabled: false, range: 10.0, climb_rate: 2.0, alert: None }
    }
}

impl CollisionSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("range", self.range)?;
        positive("climb_rate", self.climb_rate)?;
        if let Some(a) = self.alert {
            non_negative("alert", a)?;
            if a < self.range {
                return Err(ConfigError::new("alert", format!("must be at least range = {}, got {a}", self.range)));
            }
        }
        Ok(())
    }

    /// The alert radius of a pair with ground-speed bounds `si`, `sj` whose
    /// climber gains height at `climb` (m/s), with time step `dt`.
    pub fn alert_radius(&self, si: f64, sj: f64, climb: f64, dt: f64) -> f64 {
        self.alert.unwrap_or(self.range + (si + sj) * (self.range / climb + dt))
    }
}

/// The `[endurance]` table: flight time triggers departures and arrivals
/// (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnduranceSettings {
    /// Let flight time trigger departures and arrivals.
    pub enabled: bool,
    /// Steps an agent flies on a full charge (at least 1).
    pub flight_steps: usize,
    /// Steps between a departure and the arrival after it (at least 1).
    pub turnaround_steps: usize,
    /// Agent `i` of `n` starts with `ceil((i + 1) flight_steps / n)` steps
    /// of charge rather than a full one, so the team's departures spread
    /// over one flight.
    pub stagger: bool,
    /// At most this many agents away refuelling at once (at least 1); an
    /// agent out of charge while as many are away stays on until one is
    /// back. `None` (default): no limit.
    pub max_away: Option<usize>,
}

impl Default for EnduranceSettings {
    fn default() -> Self {
        Self { enabled: false, flight_steps: 40, turnaround_steps: 20, stagger: true, max_away: None }
    }
}

impl EnduranceSettings {
    /// # Errors
    /// A [`ConfigError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [("flight_steps", self.flight_steps), ("turnaround_steps", self.turnaround_steps)] {
            if v == 0 {
                return Err(ConfigError::new(name, "must be at least 1 step"));
            }
        }
        if self.max_away == Some(0) {
            return Err(ConfigError::new(
                "max_away",
                "must be at least 1 agent (with none away no one refuels: disable endurance instead)",
            ));
        }
        Ok(())
    }

    /// Steps of charge agent `i` of a team of `n` starts with.
    pub fn initial_charge(&self, i: usize, n: usize) -> usize {
        if self.stagger && n > 0 { ((i + 1) * self.flight_steps).div_ceil(n) } else { self.flight_steps }
    }
}

/// The endurance model's state: each agent's charge (steps of flight
/// left) and, for an agent away refuelling, the step it is due back. The
/// rule of the module docs, one place for the simulator and a fleet's
/// world alike: at the start of a step the agents due back arrive
/// ([`Endurance::returning`], then [`Endurance::refuelled`] for each that
/// did), then the agents out of charge leave ([`Endurance::out_of_charge`],
/// [`Endurance::may_leave`], [`Endurance::left`] for each that did), then
/// every member flies one step ([`Endurance::fly`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Endurance {
    settings: EnduranceSettings,
    charge: Vec<usize>,
    due_back: Vec<Option<usize>>,
}

impl Endurance {
    /// A team of `n` at the start (charges staggered or full).
    pub fn new(settings: EnduranceSettings, n: usize) -> Self {
        Self { settings, charge: (0..n).map(|i| settings.initial_charge(i, n)).collect(), due_back: vec![None; n] }
    }

    /// Each agent's charge.
    pub fn charge(&self) -> &[usize] {
        &self.charge
    }

    /// The agents out of the team whose return is due at step `k`.
    pub fn returning(&self, k: usize, active: &[bool]) -> Vec<usize> {
        (0..self.charge.len()).filter(|&j| !active[j] && self.due_back[j].is_some_and(|b| b <= k)).collect()
    }

    /// Agent `j` is back in the team with a full charge.
    pub fn refuelled(&mut self, j: usize) {
        self.charge[j] = self.settings.flight_steps;
        self.due_back[j] = None;
    }

    /// Whether member `j` is out of charge.
    pub fn out_of_charge(&self, j: usize, active: &[bool]) -> bool {
        active[j] && self.charge[j] == 0
    }

    /// Whether a member out of charge may leave a team of `active`: not
    /// the last one, nor one more away than `max_away` allows. `Err` is the
    /// trace's note of why it stays.
    pub fn may_leave(&self, j: usize, active: &[bool]) -> Result<(), TraceEvent> {
        let members = active.iter().filter(|a| **a).count();
        let away = active.len() - members;
        let out = TraceEvent::new(TraceEventKind::Depart, j).cause(TraceEventCause::OutOfCharge);
        if members == 1 {
            return Err(out.refused(TraceEventRefusal::LastInTeam));
        }
        if let Some(m) = self.settings.max_away.filter(|&m| away >= m) {
            let mut stay = out.refused(TraceEventRefusal::MaxAway);
            stay.away = Some([away, m]);
            return Err(stay);
        }
        Ok(())
    }

    /// Agent `j` left at step `k`; returns the step it is due back.
    pub fn left(&mut self, j: usize, k: usize) -> usize {
        let back = k + self.settings.turnaround_steps;
        self.due_back[j] = Some(back);
        back
    }

    /// Agent `j`'s arrival at step `k` did not take effect after all (a
    /// fleet learns it from the host): it stays away, out of charge, and
    /// tries again at the next step, as the simulator's refused arrival.
    pub fn retry(&mut self, j: usize, k: usize) {
        self.charge[j] = 0;
        self.due_back[j] = Some(k);
    }

    /// Every member uses one step of charge.
    pub fn fly(&mut self, active: &[bool]) {
        for (c, _) in self.charge.iter_mut().zip(active).filter(|(_, a)| **a) {
            *c = c.saturating_sub(1);
        }
    }
}

/// What an event does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Algorithm 7: `agent` leaves; its region goes to a random neighbour.
    Depart,
    /// Algorithm 8: `agent` (departed earlier) returns and takes half of a
    /// random agent's region.
    Arrive,
    /// `agent` and `with` exchange their regions (Figure 9.24's forced
    /// crossing).
    SwapRegions,
}

/// One `[[events]]` entry, applied at the start of step `step`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// Step at whose start it happens.
    pub step: usize,
    /// What happens.
    pub kind: EventKind,
    /// The agent concerned.
    pub agent: usize,
    /// The other agent of a swap.
    #[serde(default)]
    pub with: Option<usize>,
    /// Where an arriving agent enters `[E, N, h]` (a fixed-wing's `h` is
    /// its `h-bar`); default: where it departed.
    #[serde(default)]
    pub position: Option<[f64; 3]>,
}

/// Checks a list of events against a team of `n` agents over `steps`
/// steps, replaying who is in the team: an unknown agent, a departure of an
/// agent already out (or of the last agent in the team), an arrival of an
/// agent in the team, a swap with an absent agent or itself, a step past
/// the run, or a bad position are refused, naming `events[i].field`.
///
/// # Errors
/// A [`ConfigError`] naming the offending event's field.
pub fn validate_events(
    events: &[Event],
    n: usize,
    steps: usize,
    area: &swarmtrack_core::Area,
) -> Result<(), ConfigError> {
    let mut order: Vec<usize> = (0..events.len()).collect();
    order.sort_by_key(|&i| (events[i].step, i));
    let mut active = vec![true; n];
    for i in order {
        let e = &events[i];
        let field = |f: &str| format!("events[{i}].{f}");
        if e.step >= steps {
            return Err(ConfigError::new(
                field("step"),
                format!("{} is past the run's last step {}", e.step, steps - 1),
            ));
        }
        if e.agent >= n {
            return Err(ConfigError::new(field("agent"), format!("no agent {} in a team of {n}", e.agent)));
        }
        if e.kind != EventKind::SwapRegions && e.with.is_some() {
            return Err(ConfigError::new(field("with"), "only a swap_regions event names a second agent"));
        }
        if e.kind != EventKind::Arrive && e.position.is_some() {
            return Err(ConfigError::new(field("position"), "only an arrive event has an entry position"));
        }
        match e.kind {
            EventKind::Depart => {
                if !active[e.agent] {
                    return Err(ConfigError::new(field("agent"), format!("agent {} is not in the team then", e.agent)));
                }
                if active.iter().filter(|a| **a).count() == 1 {
                    return Err(ConfigError::new(
                        field("agent"),
                        format!("agent {} is the last agent in the team; it cannot depart", e.agent),
                    ));
                }
                active[e.agent] = false;
            }
            EventKind::Arrive => {
                if active[e.agent] {
                    return Err(ConfigError::new(
                        field("agent"),
                        format!("agent {} is in the team then; only a departed agent arrives", e.agent),
                    ));
                }
                if let Some(p) = e.position {
                    for (a, v) in p.iter().enumerate() {
                        swarmtrack_core::error::finite(&field(&format!("position[{a}]")), *v)?;
                    }
                    if !area.contains(&swarmtrack_core::Vec2::new(p[0], p[1])) {
                        return Err(ConfigError::new(field("position"), "lies outside the area Q"));
                    }
                }
                active[e.agent] = true;
            }
            EventKind::SwapRegions => {
                let Some(w) = e.with else {
                    return Err(ConfigError::new(field("with"), "a swap_regions event needs the other agent"));
                };
                if w >= n {
                    return Err(ConfigError::new(field("with"), format!("no agent {w} in a team of {n}")));
                }
                if w == e.agent {
                    return Err(ConfigError::new(field("with"), "an agent cannot swap with itself"));
                }
                for (f, a) in [("agent", e.agent), ("with", w)] {
                    if !active[a] {
                        return Err(ConfigError::new(field(f), format!("agent {a} is not in the team then")));
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmtrack_core::Area;

    fn ev(step: usize, kind: EventKind, agent: usize) -> Event {
        Event { step, kind, agent, with: None, position: None }
    }

    #[test]
    fn staggered_charges_spread_over_one_flight() {
        let e =
            EnduranceSettings { enabled: true, flight_steps: 40, turnaround_steps: 20, stagger: true, max_away: None };
        let charges: Vec<usize> = (0..3).map(|i| e.initial_charge(i, 3)).collect();
        assert_eq!(charges, [14, 27, 40]);
        assert_eq!(e.initial_charge(0, 1), 40);
        let full = EnduranceSettings { stagger: false, ..e };
        assert!((0..3).all(|i| full.initial_charge(i, 3) == 40));
        assert!(e.validate().is_ok());
        assert_eq!(EnduranceSettings { flight_steps: 0, ..e }.validate().unwrap_err().field, "flight_steps");
        assert_eq!(EnduranceSettings { turnaround_steps: 0, ..e }.validate().unwrap_err().field, "turnaround_steps");
        assert_eq!(EnduranceSettings { max_away: Some(0), ..e }.validate().unwrap_err().field, "max_away");
        assert!(EnduranceSettings { max_away: Some(1), ..e }.validate().is_ok());
    }

    #[test]
    fn the_team_is_replayed_in_step_order() {
        let area = Area::default();
        let ok = [ev(70, EventKind::Arrive, 2), ev(40, EventKind::Depart, 2)];
        assert!(validate_events(&ok, 3, 100, &area).is_ok());
        let cases: Vec<(Vec<Event>, &str)> = vec![
            (vec![ev(5, EventKind::Depart, 3)], "events[0].agent"),
            (vec![ev(5, EventKind::Arrive, 1)], "events[0].agent"),
            (vec![ev(5, EventKind::Depart, 0), ev(6, EventKind::Depart, 0)], "events[1].agent"),
            (vec![ev(5, EventKind::Depart, 0), ev(6, EventKind::Depart, 1)], "events[1].agent"),
            (vec![ev(100, EventKind::Depart, 0)], "events[0].step"),
            (vec![ev(1, EventKind::SwapRegions, 0)], "events[0].with"),
            (vec![Event { with: Some(0), ..ev(1, EventKind::SwapRegions, 0) }], "events[0].with"),
            (vec![Event { with: Some(1), ..ev(1, EventKind::Depart, 0) }], "events[0].with"),
            (
                vec![
                    ev(1, EventKind::Depart, 0),
                    Event { position: Some([f64::NAN, 0.0, 10.0]), ..ev(2, EventKind::Arrive, 0) },
                ],
                "events[1].position[0]",
            ),
            (
                vec![
                    ev(1, EventKind::Depart, 0),
                    Event { position: Some([500.0, 0.0, 10.0]), ..ev(2, EventKind::Arrive, 0) },
                ],
                "events[1].position",
            ),
        ];
        for (events, field) in cases {
            let e = validate_events(&events, 2, 100, &area).unwrap_err();
            assert_eq!(e.field, field, "{events:?}: {e}");
        }
    }
}
