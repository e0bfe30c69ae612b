//! `floe-slam`: SLAM-lite as a process.
//!
//! Subscribes `scan`, `odom` and `episode`; publishes `pose_estimate`,
//! `trajectory_occupancy` (the five Priority and Support values) and `grid` (64 KiB,
//! written in place into the loaned sample). It steps once per odometry sample, with the
//! scan of the same tick (matched by origin stamp), and starts a fresh map each episode.
//! Each step sends the trajectory values as soon as the cells they read are final
//! (`Slam::step_near`), then finishes the scan's far cells and sends the grid.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_runtime::Shutdown;
use floe_slam::{Slam, SlamConfig};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{
    EpisodeStatus, FloeNode, Header, LaserScan, Namespace, OccupancyGrid, Pose2D, Topic,
    TrajectoryOccupancy, WaitMode, Waiter, monotonic_ns,
};
use sim::geometry::Pose2;
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Steps before allocation counting starts (connections settle).
const WARMUP_TICKS: u64 = 5;

#[derive(Parser, Debug)]
#[command(
    name = "floe-slam",
    version,
    about = "SLAM-lite (occupancy grid + Priority/Support trajectory occupancy) as a floe process"
)]
struct Args {
    /// Topic namespace (default: $FLOE_NS, else "default").
    #[arg(long)]
    ns: Option<String>,
    /// The scenario whose robot and sensor parameters SLAM-lite uses.
    #[arg(long, default_value = "paper-case1")]
    scenario: String,
    /// Publish the grid every N steps (it is 64 KiB; the trajectory values go out every step).
    #[arg(long, default_value_t = 1)]
    grid_every: u64,
    /// Pose estimate = odometry as it comes (no scan-to-map correction).
    #[arg(long)]
    no_scan_matching: bool,
    /// Poll (yielding) instead of sleeping on events.
    #[arg(long)]
    busy_poll: bool,
    /// Write steady-state loop statistics (ticks, heap allocations, resident memory) as JSON here at exit.
    #[arg(long)]
    stats: Option<std::path::PathBuf>,
}

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario).map_err(anyhow::Error::msg)?;
    if args.grid_every == 0 {
        anyhow::bail!("--grid-every must be at least 1");
    }
    let config = SlamConfig {
        scan_matching: !args.no_scan_matching,
        ..SlamConfig::default()
    };
    let mut slam = Slam::new(config, scenario.lidar, scenario.robot, scenario.start)
        .map_err(anyhow::Error::msg)?;
    let ns = Namespace::from_arg_or_env(args.ns.as_deref()).map_err(anyhow::Error::msg)?;
    let node = FloeNode::builder("floe-slam").namespace(ns).create()?;
    let scans = node.subscriber::<LaserScan>()?;
    let odoms = node.subscriber_on::<Pose2D>(Topic::Odom)?;
    let episodes = node.subscriber::<EpisodeStatus>()?;
    let waiter = Waiter::new(
        node.listener_on(Topic::Odom)?,
        WaitMode::from_busy_poll(args.busy_poll),
    );
    let pose_out = node.publisher_on::<Pose2D>(Topic::PoseEstimate)?;
    let occ_out = node.publisher::<TrajectoryOccupancy>()?;
    let grid_out = node.publisher::<OccupancyGrid>()?;
    let sent = || pose_out.sent() + occ_out.sent() + grid_out.sent();

    let mut scan = Box::new([f32::INFINITY; sim::lidar::SCAN_BEAMS]);
    let mut scan_origin = 0u64;
    let mut episode: Option<u32> = None;
    let mut steps = 0u64;
    while !shutdown.requested() {
        waiter.wait(Duration::from_millis(100))?;
        while let Some(odom) = odoms.receive()? {
            let origin = odom.header.origin_stamp_ns;
            while scan_origin != origin {
                match scans.receive()? {
                    Some(s) => {
                        scan.copy_from_slice(&s.ranges);
                        scan_origin = s.header.origin_stamp_ns;
                    }
                    None => break,
                }
            }
            if scan_origin != origin {
                continue; // the scan of this tick was lost: skip the tick rather than mix ticks
            }
            let pose = Pose2::new(odom.x as f32, odom.y as f32, odom.theta as f32);
            while let Some(st) = episodes.receive()? {
                if episode != Some(st.episode) {
                    episode = Some(st.episode);
                    slam.reset(pose);
                }
            }
            steps += 1;
            if steps == WARMUP_TICKS {
                stats.start(sent());
                stats.set_missed(scans.missed() + odoms.missed() + episodes.missed());
            }
            stats.tick();
            // The trajectory values first: the policy (and the rest of the tick) goes on while
            // this process finishes the far cells and sends the grid (2 cores, 4 processes).
            let out = slam.step_near(&scan, pose);
            let caused = Header::caused_by(monotonic_ns(), &odom.header);
            // the pose first: the policy wakes on the values and reads the pose of the tick
            pose_out.publish_with(|p| {
                p.header = caused;
                p.x = out.pose.x as f64;
                p.y = out.pose.y as f64;
                p.theta = out.pose.theta as f64;
                p.v = odom.v;
                p.omega = odom.omega;
            })?;
            occ_out.publish_with(|o| {
                o.header = caused;
                out.write_into(o);
            })?;
            slam.finish_scan();
            if steps % args.grid_every == 0 {
                grid_out.publish_with(|g| {
                    g.header = caused;
                    slam.write_grid(g);
                })?;
            }
        }
    }
    stats.stop(sent());
    stats.set_missed(scans.missed() + odoms.missed() + episodes.missed());
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::process_main("floe-slam", args.stats.as_deref(), |shutdown, stats| {
        run(&args, shutdown, stats)
    })
}
