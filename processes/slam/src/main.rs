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
use floe_slam::{Slam, SlamConfig, SlamNode, SlamStep};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{
    EpisodeStatus, FloeNode, LaserScan, OccupancyGrid, Pose2D, Topic, TrajectoryOccupancy,
    WaitMode, Waiter,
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
    /// Sensors on clocks of their own (a robot's LIDAR and motor controller): step once per
    /// scan, with the odometry pose interpolated at the scan's stamp.
    #[arg(long)]
    async_sensors: bool,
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
    if args.async_sensors {
        slam = slam.asynchronous();
    }
    let node = FloeNode::builder("floe-slam")
        .namespace(args.common.namespace()?)
        .create()?;
    // One floe-slam per namespace: a second stack here is refused, not cross-wired.
    let _claim = node.claim("floe-slam")?;
    let scans = node.subscriber::<LaserScan>()?;
    let odoms = node.subscriber_on::<Pose2D>(Topic::Odom)?;
    let episodes = node.subscriber::<EpisodeStatus>()?;
    // Lockstep steps on odometry (it comes after the tick's scan); asynchronous sensors
    // step on whichever of the two completes a scan's pair, so they wake on both.
    let mode = args.common.wait_mode();
    let waiter = Waiter::new(node.listener_on(Topic::Odom)?, mode);
    // Two more listener ports only where they are used.
    let wake_on = if args.async_sensors {
        vec![
            node.listener_on(Topic::Odom)?,
            node.listener_on(Topic::Scan)?,
        ]
    } else {
        Vec::new()
    };
    let waitset = node.waitset()?;
    let _attached = match (args.async_sensors, mode) {
        (true, WaitMode::Event) => Some(waitset.attach_all(&wake_on)?),
        _ => None,
    };
    let pose_out = node.publisher_on::<Pose2D>(Topic::PoseEstimate)?;
    let occ_out = node.publisher::<TrajectoryOccupancy>()?;
    let grid_out = node.publisher::<OccupancyGrid>()?;
    let sent = || pose_out.sent() + occ_out.sent() + grid_out.sent();
    let missed = || scans.missed() + odoms.missed() + episodes.missed();

    let mut steps = 0u64;
    let mut publish = |slam: &mut SlamNode, out: SlamStep| -> anyhow::Result<()> {
        stats.on_tick(sent(), missed());
        steps += 1;
        // The pose first: the policy wakes on the values and reads the pose of the tick.
        // The rest of the tick goes on while this process finishes the far cells and sends
        // the grid (2 cores, 4 processes).
        pose_out.publish(&out.pose_estimate)?;
        occ_out.publish(&out.occupancy)?;
        slam.finish();
        if steps.is_multiple_of(args.grid_every) {
            grid_out.publish_overwrite(|g| slam.write_grid(g))?;
        }
        Ok(())
    };
    while !shutdown.requested() {
        if args.async_sensors {
            match mode {
                WaitMode::Event => {
                    waitset.wait_and_consume(&wake_on, Duration::from_millis(100))?
                }
                WaitMode::BusyPoll => std::thread::yield_now(),
            }
            while let Some(e) = episodes.receive()? {
                slam.on_episode(&e);
            }
            // Odometry first: a scan that came with the reading covering it steps at once
            // instead of being replaced by the next scan of the same batch.
            while let Some(odom) = odoms.receive()? {
                if let Some(out) = slam.on_odometry(&odom) {
                    publish(&mut slam, out)?;
                }
            }
            while let Some(s) = scans.receive()? {
                if let Some(out) = slam.on_scan(&s) {
                    publish(&mut slam, out)?;
                }
            }
            continue;
        }
        waiter.wait(Duration::from_millis(100))?;
        while let Some(odom) = odoms.receive()? {
            // The tick's scan and episode status were published before its odometry.
            while let Some(s) = scans.receive()? {
                slam.on_scan(&s);
            }
            while let Some(e) = episodes.receive()? {
                slam.on_episode(&e);
            }
            if let Some(out) = slam.on_odometry(&odom) {
                publish(&mut slam, out)?;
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
