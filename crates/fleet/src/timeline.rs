//! Where a tick's time goes: with `SWARMTRACK_FLEET_TIMELINE=DIR` in its
//! environment, every fleet process appends a line per stage of each tick
//! to `DIR/<pid>.txt`: the stage, the agent (the world's own stages say
//! `-`), the step and the wall clock in microseconds since the Unix epoch.
//! The processes of a run share the machine's clock, so the lines of all
//! of them line up; `scripts/fleet-timeline.py DIR` prints each stage's
//! median offset from the tick's start.
//!
//! Unset (the default), a stage costs one look at a value read once per
//! process. Set, each line is one unbuffered write (a few microseconds),
//! so the timeline perturbs the tick it measures a little.

use std::io::Write;
use std::sync::{Mutex, OnceLock};

/// The environment variable naming the directory of the timeline.
pub const TIMELINE_VAR: &str = "SWARMTRACK_FLEET_TIMELINE";

/// The stages of a tick, in the order they happen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// World: the step begins (its team changes, then sensing).
    TickStart,
    /// World: every tick of the step is put.
    TicksSent,
    /// World: an agent's reply taken in (checked), under the step it
    /// answers (a late one under its own, not the step in progress).
    Reply,
    /// World: the step's replies are in (or the deadline passed).
    RepliesIn,
    /// World: the step recorded.
    StepEnd,
    /// Agent: its tick taken in (checked).
    TickIn,
    /// Agent: the beacons of the step before are in, the team's changes
    /// applied.
    BeaconsIn,
    /// Agent: its exchanges of the step started (gossip); with sync,
    /// Algorithm 1's rounds are over.
    ExchangeStarted,
    /// Agent: Algorithm 5's first round is over, the offers its view
    /// expects in (other assignments: right after `ExchangeStarted`).
    FirstRound,
    /// Agent: the exchange window closed.
    WindowClosed,
    /// Agent: its hand-overs (estimation on), collision avoidance and
    /// tracking problem done.
    Planned,
    /// Agent: its reply put.
    Replied,
}

impl Stage {
    /// Every stage, the world's then an agent's, each in the order it
    /// happens within its process.
    pub const ALL: [Stage; 12] = [
        Self::TickStart,
        Self::TicksSent,
        Self::Reply,
        Self::RepliesIn,
        Self::StepEnd,
        Self::TickIn,
        Self::BeaconsIn,
        Self::ExchangeStarted,
        Self::FirstRound,
        Self::WindowClosed,
        Self::Planned,
        Self::Replied,
    ];

    /// An agent's stages, in the order it reaches them in a tick: those of
    /// [`Stage::ALL`] after the world's five.
    pub const AGENT: &'static [Stage] = Self::ALL.as_slice().split_at(5).1;

    /// The name the timeline's lines carry.
    pub fn name(self) -> &'static str {
        match self {
            Self::TickStart => "tick_start",
            Self::TicksSent => "ticks_sent",
            Self::Reply => "reply",
            Self::RepliesIn => "replies_in",
            Self::StepEnd => "step_end",
            Self::TickIn => "tick_in",
            Self::BeaconsIn => "beacons_in",
            Self::ExchangeStarted => "exchange_started",
            Self::FirstRound => "first_round",
            Self::WindowClosed => "window_closed",
            Self::Planned => "planned",
            Self::Replied => "replied",
        }
    }
}

/// This process's timeline file, opened on first use; `None` when the
/// variable is unset or the file cannot be opened (a timeline is a
/// measurement: it never stops a run).
fn file() -> Option<&'static Mutex<std::fs::File>> {
    static FILE: OnceLock<Option<Mutex<std::fs::File>>> = OnceLock::new();
    FILE.get_or_init(|| {
        let dir = std::env::var_os(TIMELINE_VAR)?;
        let path = std::path::Path::new(&dir).join(format!("{}.txt", std::process::id()));
        std::fs::OpenOptions::new().create(true).append(true).open(path).ok().map(Mutex::new)
    })
    .as_ref()
}

/// Marks `stage` of step `k` for `agent` (`None`: the world's own).
pub fn mark(stage: Stage, agent: Option<usize>, k: usize) {
    let Some(file) = file() else { return };
    let micros = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros());
    let who = agent.map_or_else(|| "-".to_string(), |a| a.to_string());
    let line = format!("{} {who} {k} {micros}\n", stage.name());
    if let Ok(mut f) = file.lock() {
        let _ = f.write_all(line.as_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stage_has_its_own_name() {
        let mut names: Vec<&str> = Stage::ALL.iter().map(|s| s.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Stage::ALL.len());
        // the split falls between the world's last stage and an agent's first
        assert_eq!((Stage::ALL[4], Stage::AGENT[0]), (Stage::StepEnd, Stage::TickIn));
        assert_eq!(Stage::AGENT.len(), 7);
        assert!(names.iter().all(|n| !n.contains(' ')));
    }
}
