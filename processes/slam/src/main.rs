//! `floe-slam`: SLAM-lite as a process.
//!
//! Subscribes `scan`, `odom` and `episode`; publishes `pose_estimate`,
//! `trajectory_occupancy` (the five Priority and Support values) and `grid` (64 KiB,
//! written in place into the loaned sample). The logic is [`floe_slam::SlamNode`]: it steps
//! once per odometry sample with the scan it pairs with and starts a fresh map each episode;
//! each step sends the trajectory values as soon as the cells they read are final, then
//! finishes the scan's far cells and sends the grid.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_runtime::{ProcessArgs, Shutdown, at_least_one};
use floe_slam::{Slam, SlamConfig, SlamNode};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{
    EpisodeStatus, FloeNode, LaserScan, OccupancyGrid, Pose2D, Topic, TrajectoryOccupancy, Waiter,
};
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[derive(Parser, Debug)]
#[command(
    name = "floe-slam",
    version,
    about = "SLAM-lite (occupancy grid + Priority/Support trajectory occupancy) as a floe process"
)]
#[command(allow_negative_numbers = true)]
struct Args {
    #[command(flatten)]
    common: ProcessArgs,
    /// Publish the grid every N steps (it is 64 KiB; the trajectory values go out every step).
    #[arg(long, default_value_t = 1, value_parser = at_least_one)]
    grid_every: u64,
    /// Pose estimate = odometry as it comes (no scan-to-map correction).
    #[arg(long)]
    no_scan_matching: bool,
}

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.common.scenario)?;
    let config = SlamConfig {
        scan_matching: !args.no_scan_matching,
        ..SlamConfig::default()
    };
    let mut slam = SlamNode::new(Slam::new(
        config,
        scenario.lidar,
        scenario.robot,
        scenario.start,
    )?);
    let node = FloeNode::builder("floe-slam")
        .namespace(args.common.namespace()?)
        .create()?;
    // One floe-slam per namespace: a second stack here is refused, not cross-wired.
    let _claim = node.claim("floe-slam")?;
    let scans = node.subscriber::<LaserScan>()?;
    let odoms = node.subscriber_on::<Pose2D>(Topic::Odom)?;
    let episodes = node.subscriber::<EpisodeStatus>()?;
    let waiter = Waiter::new(node.listener_on(Topic::Odom)?, args.common.wait_mode());
    let pose_out = node.publisher_on::<Pose2D>(Topic::PoseEstimate)?;
    let occ_out = node.publisher::<TrajectoryOccupancy>()?;
    let grid_out = node.publisher::<OccupancyGrid>()?;
    let sent = || pose_out.sent() + occ_out.sent() + grid_out.sent();
    let missed = || scans.missed() + odoms.missed() + episodes.missed();

    let mut steps = 0u64;
    while !shutdown.requested() {
        waiter.wait(Duration::from_millis(100))?;
        while let Some(odom) = odoms.receive()? {
            // The tick's scan and episode status were published before its odometry.
            while let Some(s) = scans.receive()? {
                slam.on_scan(&s);
            }
            while let Some(e) = episodes.receive()? {
                slam.on_episode(&e);
            }
            let Some(out) = slam.on_odometry(&odom) else {
                continue; // no scan at or before this odometry yet
            };
            stats.on_tick(sent(), missed());
            steps += 1;
            // The pose first: the policy wakes on the values and reads the pose of the tick.
            // The rest of the tick goes on while this process finishes the far cells and
            // sends the grid (2 cores, 4 processes).
            pose_out.publish(&out.pose_estimate)?;
            occ_out.publish(&out.occupancy)?;
            slam.finish();
            if steps.is_multiple_of(args.grid_every) {
                grid_out.publish_with(|g| slam.write_grid(g))?;
            }
        }
    }
    stats.finish(sent(), missed());
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common
        .main("floe-slam", |shutdown, stats| run(&args, shutdown, stats))
}
