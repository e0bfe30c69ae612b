//! After construction, `Slam::step` (scrolling included), `Slam::write_grid` and
//! `SlamOutput::write_into` allocate nothing.
//!
//! floe's counting global allocator (`shared_types::alloc_count`) also counts per thread:
//! only the measuring thread's allocations count, so the test harness's other threads
//! do not disturb the count.

use shared_types::alloc_count::{CountingAlloc, allocations_during as allocations};

use floe_slam::{Slam, SlamConfig};
use shared_types::{OccupancyGrid, TrajectoryOccupancy};
use sim::geometry::Pose2;
use sim::lidar::SCAN_BEAMS;
use sim::robot::WheelSpeeds;
use sim::scenario::Scenario;
use sim::world::World;

#[global_allocator]
static ALLOCATOR: CountingAlloc = CountingAlloc;

#[test]
fn the_counter_counts() {
    let (n, v) = allocations(|| vec![1u8; 10]);
    assert_eq!((n, v.len()), (1, 10));
}

#[test]
fn step_and_exports_allocate_nothing() {
    // a drive through paper-case1, recorded beforehand (the world itself is not measured)
    let s = Scenario::load("paper-case1").unwrap();
    let mut world = World::new(&s, 5);
    let mut ticks: Vec<([f32; SCAN_BEAMS], Pose2)> = Vec::new();
    for k in 0..400 {
        let mut scan = [0.0; SCAN_BEAMS];
        world.scan(&mut scan);
        ticks.push((scan, world.pose()));
        let omega = [0.0, 0.4, 0.0, -0.4][(k / 50) % 4];
        let (l, r) = s.robot.wheel_speeds(0.15, omega);
        world.advance(WheelSpeeds { left: l, right: r });
    }
    // then teleports, hostile ranges and rejected poses: scrolling, far jumps, skipped beams
    let hostile: [f32; SCAN_BEAMS] =
        std::array::from_fn(|i| [f32::NAN, -1.0, f32::INFINITY, 1e30, 0.0, 2.5][i % 6]);
    for k in 0..100 {
        let p = Pose2::new(1.0 + 0.37 * k as f32, 1.0 - 0.21 * k as f32, 0.1 * k as f32);
        ticks.push((if k % 2 == 0 { hostile } else { ticks[k].0 }, p));
    }
    ticks.push((hostile, Pose2::new(f32::NAN, 0.0, 0.0)));
    ticks.push((hostile, Pose2::new(5e4, -5e4, 1.0)));

    let mut slam = Slam::new(SlamConfig::default(), s.lidar, s.robot, s.start).unwrap();
    let mut grid = OccupancyGrid::new_boxed();
    let mut occupancy = TrajectoryOccupancy::default();
    let start_origin = slam.grid().origin_cell();

    let (n, checksum) = allocations(|| {
        let mut checksum = 0.0f32;
        for (scan, pose) in &ticks {
            let out = slam.step(scan, *pose);
            out.write_into(&mut occupancy);
            slam.write_grid(&mut grid);
            checksum += out.priority.iter().chain(&out.support).sum::<f32>();
        }
        checksum
    });
    assert_eq!(n, 0, "{n} allocations in {} steps", ticks.len());
    assert!(checksum.is_finite() && checksum > 0.0);
    assert_ne!(slam.grid().origin_cell(), start_origin, "the grid scrolled");
    assert_eq!(slam.steps(), ticks.len() as u64);
}
