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

#[test]
fn allocations_are_attributed_to_the_side_of_the_iceoryx2_boundary_they_happen_on() {
    use shared_types::alloc_count::{AllocCounts, counts_during, inside_iceoryx2};

    let ns = Namespace::new(&format!("t-alloc-side-{}", std::process::id())).unwrap();
    let node = FloeNode::builder("floe-test")
        .namespace(ns)
        .create()
        .unwrap();
    let sub = node.subscriber::<WheelCommand>().unwrap();
    let publisher = node.publisher::<WheelCommand>().unwrap();
    for _ in 0..3 {
        publisher.publish_with(|_| ()).unwrap();
        while sub.receive().unwrap().is_some() {}
    }

    // a deliberate allocation of floe's own, outside any port call
    let (n, v) = counts_during(|| std::hint::black_box(Vec::<u64>::with_capacity(16)));
    assert_eq!(
        n,
        AllocCounts {
            inside: 0,
            outside: 1
        }
    );
    drop(v);

    // one made while inside an iceoryx2 call counts as iceoryx2's
    let (n, b) = counts_during(|| inside_iceoryx2(|| std::hint::black_box(Box::new(7u64))));
    assert_eq!(
        n,
        AllocCounts {
            inside: 1,
            outside: 0
        }
    );
    drop(b);

    // a send: iceoryx2's loan allocates inside; the fill closure is floe's code, outside
    let (n, _) = counts_during(|| publisher.publish_with(|_| ()).unwrap());
    assert_eq!(
        n.outside, 0,
        "a send allocates nothing of floe's own: {n:?}"
    );
    assert!(n.inside >= 1, "iceoryx2 0.10's loan allocates: {n:?}");
    let (n, _) = counts_during(|| {
        publisher
            .publish_with(|c| {
                let scratch = std::hint::black_box(vec![1.0f32; 4]);
                c.left_rad_s = scratch[0];
            })
            .unwrap()
    });
    assert_eq!(
        n.outside, 1,
        "the closure's allocation is floe's own: {n:?}"
    );
    assert!(n.inside >= 1, "{n:?}");

    // receiving allocates nothing on either side
    let (n, got) = counts_during(|| sub.latest().unwrap().map(|c| c.left_rad_s));
    assert_eq!(got, Some(1.0));
    assert_eq!(n, AllocCounts::default());
}
