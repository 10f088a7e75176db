//! The tracking path of a steady-state step allocates nothing: Table 9.1's
//! density (10 quadrotors, 100 targets, gossip), steps 11 to 20, every
//! agent's problem built and solved into buffers kept from the steps
//! before (`benches/step_allocations.rs` reports the same count for more
//! cases).

#[path = "support/alloc_count.rs"]
mod alloc_count;

use alloc_count::{Counting, measure};
use swarmtrack::assign::AssignmentKind;
use swarmtrack::studies::scaling::case_scenario;

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_steady_state_tracking_path_allocates_nothing() {
    let scenario = case_scenario(10, 100, AssignmentKind::Gossip, 1, 1_000_000);
    let (step, tracking) = measure(&scenario, 10);
    // the count is live: the rest of the step does allocate
    assert!(step > 0.0, "no allocation counted in a whole step");
    assert_eq!(tracking, 0.0, "the tracking path allocated {tracking} times per step");
}
