//! Heap allocations of a steady-state closed-loop step, phase by phase.
//!
//! `cargo bench --bench step_allocations` runs each case's first ten steps
//! (every workspace sized), then counts the allocations (`alloc`,
//! `alloc_zeroed` and `realloc` calls of the global allocator) of the next
//! ten: of the whole step, and of its tracking path alone (the
//! controller's planning phase: every agent's problem built from its
//! observations in its region and solved, its plan written). The tracking
//! path is counted on the thread that runs it (`threads = 1`); the whole
//! step on every thread. Prints one line per case; exits with status 1 if
//! any quadrotor case's tracking path allocated, so the figure is checked
//! whenever the bench runs; the fixed-wing case (sequential convex
//! programming) is reported beside them, and its path does allocate.
//! `tests/allocations.rs` holds the same check for the default case in
//! the test suite. The counting is in `tests/support/alloc_count.rs`.

#[path = "../tests/support/alloc_count.rs"]
mod alloc_count;

use alloc_count::{Counting, measure};
use swarmtrack::assign::AssignmentKind;
use swarmtrack::sim::scenario::Vehicle;
use swarmtrack::studies::scaling::case_scenario;

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    let mut table = case_scenario(10, 100, AssignmentKind::Gossip, 1, 1_000_000);
    table.name = "n10-m100-gossip (Table 9.1 density)".into();
    let mut sync = case_scenario(10, 100, AssignmentKind::Sync, 1, 1_000_000);
    sync.name = "n10-m100-sync".into();
    let mut large = case_scenario(100, 10_000, AssignmentKind::Gossip, 1, 1_000_000);
    large.name = "n100-m10000-gossip".into();
    let mut fixed = case_scenario(10, 100, AssignmentKind::Gossip, 1, 1_000_000);
    fixed.agents.model = Vehicle::FixedWing;
    fixed.name = "n10-m100-gossip fixed-wing (SCP)".into();
    let mut failed = Vec::new();
    println!("allocations per step, steps 11-20 (and 51-60): the whole step, and the tracking path alone");
    println!("{:<40} {:>14} {:>14} {:>14} {:>14}", "case", "step", "tracking", "step 51-60", "tracking 51-60");
    for (s, checked) in [(table, true), (sync, true), (large, true), (fixed, false)] {
        let (all, tracking) = measure(&s, 10);
        let (all50, tracking50) = measure(&s, 50);
        println!("{:<40} {:>14.1} {:>14.1} {:>14.1} {:>14.1}", s.name, all, tracking, all50, tracking50);
        if checked && tracking > 0.0 {
            failed.push(s.name.clone());
        }
    }
    if !failed.is_empty() {
        eprintln!("the tracking path allocated in: {}", failed.join(", "));
        std::process::exit(1);
    }
}
