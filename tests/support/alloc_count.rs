//! Counting the heap allocations of closed-loop steps: a global allocator
//! that counts every allocation, and separately those made while the
//! controller plans (the tracking path), on the planning thread. Shared by
//! `benches/step_allocations.rs` and `tests/allocations.rs` (each includes
//! it with `#[path]` and installs the allocator in its own binary).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use swarmtrack::sim::Simulation;
use swarmtrack::sim::controller::{Controller, Planned, Team};
use swarmtrack::sim::scenario::Scenario;

/// Counts every allocation, and separately those of a thread that has
/// switched [`TRACKING`] on.
pub struct Counting;

static ALL: AtomicU64 = AtomicU64::new(0);
static IN_TRACKING: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static TRACKING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    ALL.fetch_add(1, Ordering::Relaxed);
    if TRACKING.with(Cell::get) {
        IN_TRACKING.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is passed to the system allocator unchanged; the
// counters are atomics and a const thread-local `Cell` (no allocation, no
// destructor), so counting cannot recurse into the allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// The scenario's own controller, its planning phase counted.
struct Counted(Box<dyn Controller>);

impl Controller for Counted {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn assign(
        &mut self,
        partition: &mut swarmtrack::assign::Partition,
        ctx: &mut swarmtrack::assign::AssignContext<'_>,
    ) -> swarmtrack::assign::ExchangeStats {
        self.0.assign(partition, ctx)
    }
    fn membership_changed(&mut self, partition: &swarmtrack::assign::Partition, changed: &[usize], active: &[bool]) {
        self.0.membership_changed(partition, changed, active);
    }
    fn plan(&mut self, team: &mut Team<'_>) -> Planned {
        TRACKING.with(|t| t.set(true));
        let planned = self.0.plan(team);
        TRACKING.with(|t| t.set(false));
        planned
    }
    fn follows_partition(&self) -> bool {
        self.0.follows_partition()
    }
    fn hand_back_trackers(&mut self) -> Vec<Box<dyn swarmtrack::track::TrackingSolver>> {
        self.0.hand_back_trackers()
    }
}

/// Allocations of the ten steps after the first `warm`: (whole steps,
/// tracking path), per step.
pub fn measure(scenario: &Scenario, warm: usize) -> (f64, f64) {
    let mut sim = Simulation::new(scenario).expect("a valid scenario");
    sim.wrap_controller(|inner| Box::new(Counted(inner)));
    for _ in 0..warm {
        sim.step();
    }
    let (all0, tr0) = (ALL.load(Ordering::Relaxed), IN_TRACKING.load(Ordering::Relaxed));
    let steps = 10;
    for _ in 0..steps {
        sim.step();
    }
    let (all1, tr1) = (ALL.load(Ordering::Relaxed), IN_TRACKING.load(Ordering::Relaxed));
    ((all1 - all0) as f64 / steps as f64, (tr1 - tr0) as f64 / steps as f64)
}
