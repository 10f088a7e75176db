//! What happened to the team at the start of a step, as data: one
//! [`TraceEvent`] per departure, arrival, swap, loss or missed deadline, in
//! the `events` field of a step record. Tests and tools match on the fields;
//! [`std::fmt::Display`] gives the same event in words for people.
//!
//! In `trace.jsonl` an event is an object such as
//! `{"kind":"depart","agent":2,"with":5}` (agent 2 left, agent 5 took its
//! region) or `{"kind":"depart","agent":2,"refused":"no_receiver"}`; fields
//! that do not apply are left out.

use serde::{Deserialize, Serialize};

/// What kind of change to the team an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TraceEventKind {
    /// Algorithm 7: `agent` leaves; `with` takes its region.
    Depart,
    /// Algorithm 8: `agent` enters; `with`'s region is split with it.
    Arrive,
    /// `agent` and `with` exchange regions (a scripted conflict).
    SwapRegions,
    /// The fleet: `agent`'s process is gone (its liveliness token was
    /// deleted); a survivor takes its region later (a `take_region` event).
    Lost,
    /// The fleet: `agent` took the region of the lost agent `with`.
    TakeRegion,
    /// The fleet: `agent` sent no reply before the tick's deadline and keeps
    /// its last plan, shifted by one step.
    MissedDeadline,
}

/// Why an event happened, when it was not a scripted `[[events]]` entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TraceEventCause {
    /// The endurance model: the agent ran out of charge (it departs).
    OutOfCharge,
    /// The endurance model: the agent is back with a full charge (arrives).
    Refuelled,
    /// The fleet: the agent's liveliness token appeared or vanished.
    Liveliness,
}

/// Why an event did not take effect (the team is unchanged by it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TraceEventRefusal {
    /// A departure or swap named an agent that is not in the team.
    NotInTeam,
    /// An arrival named an agent that is in the team.
    InTeam,
    /// A swap named the same agent twice.
    SameAgent,
    /// Algorithm 7 found no agent in the team to take the region.
    NoReceiver,
    /// Algorithm 8: the host's region is too small to split.
    RegionTooSmall,
    /// Algorithm 8: no other agent is in the team to split a region with.
    NoHost,
    /// Out of charge, but the last agent in the team stays.
    LastInTeam,
    /// Out of charge, but `endurance.max_away` agents are away already.
    MaxAway,
}

/// One change to the team at the start of a step (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceEvent {
    /// What happened.
    pub kind: TraceEventKind,
    /// The agent it happened to.
    pub agent: usize,
    /// The other agent: who takes a departing agent's region, whose region
    /// an arriving agent splits, the swap partner, or the lost agent whose
    /// region was taken.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub with: Option<usize>,
    /// Why it happened, when not scripted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cause: Option<TraceEventCause>,
    /// Why it did not take effect; `None` when it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refused: Option<TraceEventRefusal>,
    /// Endurance: the step at which a departing agent is due back.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back_at: Option<usize>,
    /// Endurance, refused for `max_away`: agents away then, and the bound.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub away: Option<[usize; 2]>,
    /// The fleet's `take_region`: seconds from the loss of the token to the
    /// survivor's reply that took the region.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub after_s: Option<f64>,
}

impl TraceEvent {
    /// An event of `kind` for `agent`, every other field empty.
    pub fn new(kind: TraceEventKind, agent: usize) -> Self {
        Self { kind, agent, with: None, cause: None, refused: None, back_at: None, away: None, after_s: None }
    }

    /// The same event with the other agent set.
    #[must_use]
    pub fn with(mut self, other: usize) -> Self {
        self.with = Some(other);
        self
    }

    /// The same event with its cause set.
    #[must_use]
    pub fn cause(mut self, cause: TraceEventCause) -> Self {
        self.cause = Some(cause);
        self
    }

    /// The same event, refused for `why`.
    #[must_use]
    pub fn refused(mut self, why: TraceEventRefusal) -> Self {
        self.refused = Some(why);
        self
    }

    /// Whether the event changed the team (it was not refused).
    pub fn took_effect(&self) -> bool {
        self.refused.is_none()
    }

    /// Whether this is a `kind` event of `agent` that took effect.
    pub fn is(&self, kind: TraceEventKind, agent: usize) -> bool {
        self.kind == kind && self.agent == agent && self.took_effect()
    }
}

impl std::fmt::Display for TraceEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use TraceEventKind as K;
        let j = self.agent;
        let w = self.with.map_or_else(|| "?".to_string(), |w| w.to_string());
        if let Some(why) = self.refused {
            let what = match self.kind {
                K::Depart => "cannot depart",
                K::Arrive => "cannot arrive",
                K::SwapRegions => "cannot swap regions",
                K::Lost | K::TakeRegion | K::MissedDeadline => "cannot change",
            };
            let reason = match why {
                TraceEventRefusal::NotInTeam => "it is not in the team".to_string(),
                TraceEventRefusal::InTeam => "it is in the team".to_string(),
                TraceEventRefusal::SameAgent => "it is named twice".to_string(),
                TraceEventRefusal::NoReceiver => "no agent can take its region".to_string(),
                TraceEventRefusal::RegionTooSmall => format!("agent {w}'s region is too small to split"),
                TraceEventRefusal::NoHost => "no agent in the team to split a region with".to_string(),
                TraceEventRefusal::LastInTeam => "it is the last agent in the team".to_string(),
                TraceEventRefusal::MaxAway => match self.away {
                    Some([a, m]) => format!("{a} away already (endurance.max_away = {m})"),
                    None => "too many away already".to_string(),
                },
            };
            return if self.cause == Some(TraceEventCause::OutOfCharge) {
                write!(f, "agent {j} is out of charge but stays: {reason}")
            } else {
                write!(f, "agent {j} {what}: {reason}")
            };
        }
        match self.kind {
            K::Depart => write!(f, "agent {j} departs; agent {w} takes its region")?,
            K::Arrive => write!(f, "agent {j} arrives; it takes half of agent {w}'s region")?,
            K::SwapRegions => write!(f, "agents {j} and {w} swap regions")?,
            K::Lost => write!(f, "agent {j} lost: its liveliness token is gone")?,
            K::TakeRegion => match self.after_s {
                Some(s) => write!(f, "agent {j} took agent {w}'s region, {s:.3} s after its token was lost")?,
                None => write!(f, "agent {j} took agent {w}'s region")?,
            },
            K::MissedDeadline => write!(f, "agent {j} missed the deadline; it keeps its last plan")?,
        }
        match (self.cause, self.back_at) {
            (Some(TraceEventCause::OutOfCharge), Some(b)) => write!(f, " (out of charge; back at k = {b})"),
            (Some(TraceEventCause::OutOfCharge), None) => write!(f, " (out of charge)"),
            (Some(TraceEventCause::Refuelled), _) => write!(f, " (refuelled)"),
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serialises_only_the_fields_that_apply() {
        let e = TraceEvent::new(TraceEventKind::Depart, 2).with(5);
        assert_eq!(serde_json::to_string(&e).unwrap(), r#"{"kind":"depart","agent":2,"with":5}"#);
        let r = TraceEvent::new(TraceEventKind::Depart, 2).refused(TraceEventRefusal::NoReceiver);
        assert_eq!(serde_json::to_string(&r).unwrap(), r#"{"kind":"depart","agent":2,"refused":"no_receiver"}"#);
        let back: TraceEvent = serde_json::from_str(r#"{"kind":"depart","agent":2,"with":5}"#).unwrap();
        assert_eq!(back, e);
        assert!(e.is(TraceEventKind::Depart, 2) && !r.is(TraceEventKind::Depart, 2));
    }

    #[test]
    fn reads_as_the_sentences_of_older_traces() {
        let mut e = TraceEvent::new(TraceEventKind::Depart, 1).with(3).cause(TraceEventCause::OutOfCharge);
        e.back_at = Some(40);
        assert_eq!(e.to_string(), "agent 1 departs; agent 3 takes its region (out of charge; back at k = 40)");
        let mut stay = TraceEvent::new(TraceEventKind::Depart, 1)
            .cause(TraceEventCause::OutOfCharge)
            .refused(TraceEventRefusal::MaxAway);
        stay.away = Some([2, 2]);
        assert_eq!(stay.to_string(), "agent 1 is out of charge but stays: 2 away already (endurance.max_away = 2)");
        let small = TraceEvent::new(TraceEventKind::Arrive, 4).with(0).refused(TraceEventRefusal::RegionTooSmall);
        assert_eq!(small.to_string(), "agent 4 cannot arrive: agent 0's region is too small to split");
    }
}
