//! `floe-policy`: observation -> action, with the safety shield.
//!
//! Subscribes `scan`, `pose_estimate`, `trajectory_occupancy` and `goal`; publishes
//! `action`. It decides once per `trajectory_occupancy` sample (SLAM-lite publishes one
//! per scan), using the scan and pose estimate of the same tick (matched by origin stamp).

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_policy::shield::ShieldParams;
use floe_runtime::Shutdown;
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{
    Action, FloeNode, Goal, Header, LaserScan, Namespace, Pose2D, Topic, TrajectoryOccupancy,
    WaitMode, Waiter, monotonic_ns,
};
use sim::geometry::{Pose2, Vec2};
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Decisions before allocation counting starts (connections settle).
const WARMUP_TICKS: u64 = 5;

#[derive(Parser, Debug)]
#[command(
    name = "floe-policy",
    version,
    about = "The policy (DQN, Q-learning or DWA, with a safety shield) as a floe process"
)]
struct Args {
    /// Topic namespace (default: $FLOE_NS, else "default").
    #[arg(long)]
    ns: Option<String>,
    /// `dqn` (the shipped DQN, embedded), `ql` (the shipped Q table), `dwa` (the classical
    /// baseline) or a policy file (DQN or Q table).
    #[arg(long, default_value = "dqn")]
    policy: String,
    /// The scenario whose sensor parameters the observation uses.
    #[arg(long, default_value = "paper-case1")]
    scenario: String,
    /// Do not mask actions whose Priority occupancy is above the threshold.
    #[arg(long)]
    no_shield: bool,
    /// The shield's Priority occupancy threshold.
    #[arg(long, default_value_t = floe_policy::shield::DEFAULT_PRIORITY_THRESHOLD)]
    shield_threshold: f32,
    /// Poll (yielding) instead of sleeping on events.
    #[arg(long)]
    busy_poll: bool,
    /// Write steady-state loop statistics (ticks, heap allocations, resident memory) as JSON here at exit.
    #[arg(long)]
    stats: Option<std::path::PathBuf>,
}

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario).map_err(anyhow::Error::msg)?;
    let policy = floe_policy::load_policy(&args.policy).map_err(anyhow::Error::msg)?;
    if !(args.shield_threshold.is_finite() && (0.0..=1.0).contains(&args.shield_threshold)) {
        anyhow::bail!(
            "--shield-threshold must be in [0, 1], got {}",
            args.shield_threshold
        );
    }
    let shield = (!args.no_shield).then_some(ShieldParams {
        priority_threshold: args.shield_threshold,
    });
    let ns = Namespace::from_arg_or_env(args.ns.as_deref()).map_err(anyhow::Error::msg)?;
    let node = FloeNode::builder("floe-policy").namespace(ns).create()?;
    let scans = node.subscriber::<LaserScan>()?;
    let poses = node.subscriber_on::<Pose2D>(Topic::PoseEstimate)?;
    let occupancy = node.subscriber::<TrajectoryOccupancy>()?;
    let goals = node.subscriber::<Goal>()?;
    let waiter = Waiter::new(
        node.listener::<TrajectoryOccupancy>()?,
        WaitMode::from_busy_poll(args.busy_poll),
    );
    let actions = node.publisher::<Action>()?;

    let lidar = scenario.lidar;
    let mut goal: Option<Vec2> = None;
    let mut scan = Box::new([f32::INFINITY; sim::lidar::SCAN_BEAMS]);
    let mut scan_origin = 0u64;
    let mut pose: Option<(u64, Pose2)> = None;
    let mut decisions = 0u64;
    while !shutdown.requested() {
        waiter.wait(Duration::from_millis(100))?;
        while let Some(g) = goals.receive()? {
            if g.x.is_finite() && g.y.is_finite() {
                goal = Some(Vec2::new(g.x as f32, g.y as f32));
            }
        }
        while let Some(occ) = occupancy.receive()? {
            let origin = occ.header.origin_stamp_ns;
            // The scan and pose estimate of the same tick arrived before the occupancy.
            while scan_origin != origin {
                match scans.receive()? {
                    Some(s) => {
                        scan.copy_from_slice(&s.ranges);
                        scan_origin = s.header.origin_stamp_ns;
                    }
                    None => break,
                }
            }
            while pose.is_none_or(|(o, _)| o != origin) {
                match poses.receive()? {
                    Some(p) => {
                        pose = Some((
                            p.header.origin_stamp_ns,
                            Pose2::new(p.x as f32, p.y as f32, p.theta as f32),
                        ))
                    }
                    None => break,
                }
            }
            let (Some(goal), Some((_, pose))) = (goal, pose) else {
                continue;
            };
            if scan_origin != origin {
                continue;
            }
            decisions += 1;
            if decisions == WARMUP_TICKS {
                stats.start(actions.sent());
                stats.set_missed(
                    scans.missed() + poses.missed() + occupancy.missed() + goals.missed(),
                );
            }
            stats.tick();
            let d = floe_policy::decide_from_scan(
                &policy,
                &scan,
                pose,
                goal,
                &lidar,
                (&occ.priority, &occ.support),
                shield,
            );
            actions.publish_with(|a| {
                *a = d.to_action(Header::caused_by(monotonic_ns(), &occ.header))
            })?;
        }
    }
    stats.stop(actions.sent());
    stats.set_missed(scans.missed() + poses.missed() + occupancy.missed() + goals.missed());
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::process_main("floe-policy", args.stats.as_deref(), |shutdown, stats| {
        run(&args, shutdown, stats)
    })
}
