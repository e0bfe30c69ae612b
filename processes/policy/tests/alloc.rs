//! A tick's `decide` allocates nothing, for every policy, shield on or off.
//!
//! floe's counting global allocator (`shared_types::alloc_count`) also counts per thread:
//! only the measuring thread's allocations count, so the other tests' threads
//! do not disturb the count.

use shared_types::alloc_count::{CountingAlloc, allocations_during as allocations};

use floe_policy::dwa::DwaParams;
use floe_policy::mlp::Mlp;
use floe_policy::qtable::QTable;
use floe_policy::shield::ShieldParams;
use floe_policy::{Policy, decide};
use sim::geometry::{Pose2, Vec2};
use sim::lidar::LidarParams;
use sim::observation::observation;

#[global_allocator]
static ALLOCATOR: CountingAlloc = CountingAlloc;

#[test]
fn decide_allocates_nothing() {
    let policies = [
        Policy::Dqn(Mlp::new_seeded(5)),
        Policy::QTable(QTable::new(0.25)),
        Policy::Dwa(DwaParams::default()),
    ];
    let lidar = LidarParams::default();
    let goal = Vec2::new(11.0, 11.0);
    for policy in &policies {
        for shield in [None, Some(ShieldParams::default())] {
            let (n, checksum) = allocations(|| {
                let mut sum = 0usize;
                for k in 0..200 {
                    let pose = Pose2::new(1.0 + k as f32 * 0.01, 1.0, k as f32 * 0.03);
                    let beams = [2.0 + (k % 7) as f32; 24];
                    let obs = observation(&beams, pose, goal, &lidar);
                    let prio = [0.1, 0.7, (k % 3) as f32 * 0.4, 0.0, f32::NAN];
                    let sup = [0.2; 5];
                    let d = decide(policy, &obs, pose, goal, (&prio, &sup), shield);
                    sum += d.index;
                }
                sum
            });
            assert_eq!(
                n,
                0,
                "{} shield {:?}: {n} allocations",
                policy.name(),
                shield
            );
            assert!(checksum <= 200 * 4);
        }
    }
}
