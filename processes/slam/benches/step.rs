//! `Slam::step` on recorded `paper-case1` scans, and its two halves.
//!
//! Run: `cargo bench -p floe-slam --bench step`.

use divan::{Bencher, black_box};
use floe_slam::{ScrollingGrid, Slam, SlamConfig};
use shared_types::OccupancyGrid;
use sim::geometry::Pose2;
use sim::lidar::SCAN_BEAMS;
use sim::robot::WheelSpeeds;
use sim::scenario::Scenario;
use sim::world::World;

fn main() {
    divan::main();
}

/// Scans and poses of a drive from the start towards the goal.
fn recorded() -> (Scenario, Vec<([f32; SCAN_BEAMS], Pose2)>) {
    let s = Scenario::load("paper-case1").unwrap();
    let mut world = World::new(&s, 1);
    let (l, r) = s.robot.wheel_speeds(0.15, 0.0);
    let ticks = (0..256)
        .map(|_| {
            let mut scan = [0.0; SCAN_BEAMS];
            world.scan(&mut scan);
            let pose = world.pose();
            world.advance(WheelSpeeds { left: l, right: r });
            (scan, pose)
        })
        .collect();
    (s, ticks)
}

fn slam(s: &Scenario) -> Slam {
    Slam::new(SlamConfig::default(), s.lidar, s.robot, s.start).unwrap()
}

/// A full tick: grid update and trajectory values.
#[divan::bench]
fn step(bencher: Bencher) {
    let (s, ticks) = recorded();
    let mut slam = slam(&s);
    let mut k = 0;
    bencher.bench_local(|| {
        k = (k + 1) % ticks.len();
        let (scan, pose) = &ticks[k];
        slam.step(black_box(scan), black_box(*pose))
    });
}

/// The part of a tick before the trajectory values can be sent (`Slam::step_near`: hits,
/// the beams within the labels' reach, the values); the rest of the scan is finished
/// untimed.
#[divan::bench]
fn step_near(bencher: Bencher) {
    let (s, ticks) = recorded();
    let slam = std::cell::RefCell::new(slam(&s));
    let mut k = 0;
    bencher
        .with_inputs(|| {
            slam.borrow_mut().finish_scan();
            k = (k + 1) % ticks.len();
            k
        })
        .bench_local_values(|k| {
            let (scan, pose) = &ticks[k];
            slam.borrow_mut()
                .step_near(black_box(scan), black_box(*pose))
        });
}

/// The grid's part of `step_near` alone: the hits, the polar sweep near the robot and the
/// far traversals set up (`ScrollingGrid::integrate_scan_near`); the far cells are traced
/// untimed.
#[divan::bench]
fn integrate_near(bencher: Bencher) {
    let (s, ticks) = recorded();
    let params = *slam(&s).grid().params();
    let grid = std::cell::RefCell::new(ScrollingGrid::new(params, s.start.x, s.start.y));
    let mut k = 0;
    bencher
        .with_inputs(|| {
            grid.borrow_mut().finish_scan();
            k = (k + 1) % ticks.len();
            k
        })
        .bench_local_values(|k| {
            let (scan, pose) = &ticks[k];
            grid.borrow_mut()
                .integrate_scan_near(black_box(scan), black_box(*pose), &s.lidar)
        });
}

/// The scan matcher alone: the pose of a tick refined against the map of the ticks before.
#[divan::bench]
fn scan_match(bencher: Bencher) {
    let (s, ticks) = recorded();
    let mut slam = slam(&s);
    for (scan, pose) in &ticks[..40] {
        slam.step(scan, *pose);
    }
    let matcher = floe_slam::ScanMatcher::new(floe_slam::MatchParams::default());
    let (scan, pose) = &ticks[40];
    bencher
        .bench_local(|| matcher.refine(slam.grid(), black_box(scan), &s.lidar, black_box(*pose)));
}

/// The trajectory values alone (the online labelling stage).
#[divan::bench]
fn evaluate(bencher: Bencher) {
    let (s, ticks) = recorded();
    let mut slam = slam(&s);
    for (scan, pose) in &ticks[..20] {
        slam.step(scan, *pose);
    }
    bencher.bench_local(|| black_box(&slam).evaluate());
}

/// Copying the grid into a (loaned) sample.
#[divan::bench]
fn write_grid(bencher: Bencher) {
    let (s, ticks) = recorded();
    let mut slam = slam(&s);
    slam.step(&ticks[0].0, ticks[0].1);
    let mut out = OccupancyGrid::new_boxed();
    bencher.bench_local(|| slam.write_grid(black_box(&mut out)));
}

/// The offline stage: labelling the lattice (once, at start-up).
#[divan::bench(sample_count = 20)]
fn construct(bencher: Bencher) {
    let s = Scenario::load("paper-case1").unwrap();
    bencher.bench_local(|| slam(&s));
}

/// A whole scan into the grid (`ScrollingGrid::integrate_scan`) with the polar sweep out to
/// each radius (metres), the beams traced beyond it.
#[divan::bench(args = [1.25, 1.75, 2.25, 2.75])]
fn integrate_radius(bencher: Bencher, radius: f32) {
    let (s, ticks) = recorded();
    let mut params = *slam(&s).grid().params();
    params.near_radius_m = radius;
    let mut grid = ScrollingGrid::new(params, s.start.x, s.start.y);
    let mut k = 0;
    bencher.bench_local(|| {
        k = (k + 1) % ticks.len();
        let (scan, pose) = &ticks[k];
        grid.integrate_scan(black_box(scan), black_box(*pose), &s.lidar)
    });
}
