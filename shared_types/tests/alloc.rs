//! The hot path allocates nothing beyond what iceoryx2's loan needs: waiting, receiving and
//! notifying allocate nothing at all.
//!
//! A counting global allocator counts the allocations of the measuring thread only, so the
//! other tests' threads do not disturb the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

use shared_types::*;

struct Counting;

thread_local! {
    static MEASURING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator unchanged; the thread-locals are const-initialised
// and allocate nothing.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if MEASURING.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations<R>(f: impl FnOnce() -> R) -> (u64, R) {
    COUNT.with(|c| c.set(0));
    MEASURING.with(|m| m.set(true));
    let r = f();
    MEASURING.with(|m| m.set(false));
    (COUNT.with(Cell::get), r)
}

#[test]
fn steady_state_publish_wait_receive() {
    let ns = Namespace::new(&format!("t-alloc-{}", std::process::id())).unwrap();
    let node = FloeNode::builder("floe-test")
        .namespace(ns)
        .create()
        .unwrap();
    let sub = node.subscriber::<OccupancyGrid>().unwrap();
    let woken = node.listener::<OccupancyGrid>().unwrap();
    let publisher = node.publisher::<OccupancyGrid>().unwrap();

    // warm up: connections are established on first use
    for _ in 0..3 {
        publisher
            .publish_with(|g| g.set_geometry(0.05, 0.0, 0.0))
            .unwrap();
        woken.timed_wait(Duration::from_secs(20)).unwrap();
        while sub.receive().unwrap().is_some() {}
    }

    for round in 0..5 {
        let (n, reached) = allocations(|| publisher.publish_with(|g| g.cells[round] = 1).unwrap());
        assert_eq!(reached, 1);
        assert!(
            n <= 1,
            "publish_with: {n} allocations (iceoryx2's loan needs one)"
        );

        let (n, woke) = allocations(|| woken.timed_wait(Duration::from_secs(20)).unwrap());
        assert!(woke > 0);
        assert_eq!(n, 0, "timed_wait allocated");

        let (n, grid) = allocations(|| sub.latest().unwrap());
        assert_eq!(grid.unwrap().cells[round], 1);
        assert_eq!(n, 0, "latest allocated");

        let (n, nothing) = allocations(|| (woken.try_wait().unwrap(), sub.receive().unwrap()));
        assert!(nothing.0 == 0 && nothing.1.is_none());
        assert_eq!(n, 0, "try_wait/receive allocated");
    }
}
