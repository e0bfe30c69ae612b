//! The composed nodes allocate nothing per tick: an episode costs the same allocations
//! however many ticks it runs (the nodes, buffers and result vectors are made up front).
//!
//! floe's counting global allocator counts per thread, so the harness's other threads do
//! not disturb the count.

use floe_pipeline::{InProcessStack, StackOptions};
use shared_types::alloc_count::{CountingAlloc, allocations_during};
use sim::scenario::Scenario;

#[global_allocator]
static ALLOCATOR: CountingAlloc = CountingAlloc;

#[test]
fn allocations_do_not_grow_with_the_ticks() {
    let stack = InProcessStack::new(
        Scenario::load("club-room").unwrap(),
        floe_policy::load_policy("dwa").unwrap(),
        StackOptions::default(),
    )
    .unwrap();
    let mut runs: Vec<(u64, u64)> = (0..4)
        .map(|seed| {
            let (n, run) = allocations_during(|| stack.run_episode(seed, 0));
            (run.summary.ticks, n)
        })
        .collect();
    runs.sort();
    runs.dedup_by_key(|r| r.0);
    assert!(runs.len() >= 2, "episodes of different lengths: {runs:?}");
    assert!(
        runs.iter().all(|r| r.1 == runs[0].1),
        "allocations per episode (ticks, allocations): {runs:?}"
    );
}
