//! Bounded memory for runs of hours: once running, the rig's nodes under the executor allocate nothing per
//! tick (every queue, histogram and buffer is allocated up front). Checked with a counting allocator over ten
//! simulated minutes of SMART on the stiff-obstacle scenario, after the first second.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

use softsmart_nodes::{Executor, SimClock, nanos};
use softsmart_sim::{LoadedScenario, RunOptions, SimGraph};

struct Counting;

// Counted per thread: the test harness's own threads may allocate meanwhile (its timeout watch, output capture).
// A const-initialised Cell needs no allocation and no destructor, so the allocator may touch it.
thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    ALLOCATIONS.with(|c| c.set(c.get() + 1));
}

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

// SAFETY: forwards to the system allocator, counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` came from `alloc` with this layout.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        // SAFETY: as `alloc`.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn ten_simulated_minutes_allocate_nothing_per_tick() {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/stiff-smart.toml");
    let ls = LoadedScenario::load(&p).unwrap();
    let mut g = SimGraph::build(&ls, 0, &RunOptions::default(), Some(b"0123456789abcdef".to_vec())).unwrap();
    let mut ex = Executor::new(SimClock::new(0));
    ex.run(&mut g, nanos(1.0), &mut (), &|| false);
    let before = allocations();
    assert!(before > 0, "the counter counts: building the graph allocates");
    ex.run(&mut g, nanos(600.0), &mut (), &|| false);
    let during = allocations() - before;
    let ticks: u64 = ex.timing.iter().map(|t| t.ticks).sum();
    assert!(ticks > 200_000, "{ticks} ticks");
    assert_eq!(during, 0, "{during} allocations over {ticks} ticks");
}
