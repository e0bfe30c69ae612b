//! The hot path allocates nothing beyond what iceoryx2's loan needs: waiting, receiving and
//! notifying allocate nothing at all.
//!
//! floe's counting global allocator (`shared_types::alloc_count`) also counts per thread:
//! only the measuring thread's allocations count, so the other tests' threads
//! do not disturb the count.

use shared_types::alloc_count::{CountingAlloc, allocations_during as allocations};
use std::time::Duration;

use shared_types::*;

#[global_allocator]
static ALLOCATOR: CountingAlloc = CountingAlloc;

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
