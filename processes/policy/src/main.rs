//! `floe-policy`: observation -> action, with the safety shield.
//!
//! Subscribes `scan`, `pose_estimate`, `trajectory_occupancy` and `goal`; publishes
//! `action`. The logic is [`floe_policy::PolicyNode`]: it decides once per
//! `trajectory_occupancy` sample (SLAM-lite publishes one per step), with the scan and pose
//! estimate of the same origin, towards the newest goal.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_policy::PolicyNode;
use floe_policy::shield::{DEFAULT_PRIORITY_THRESHOLD, ShieldParams};
use floe_runtime::{ProcessArgs, Shutdown, unit_interval_f32};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{Action, FloeNode, Goal, LaserScan, Pose2D, Topic, TrajectoryOccupancy, Waiter};
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// With `--hold-at-goal`, the robot stops once its estimate is this fraction of the
/// scenario's goal tolerance from the goal.
const HOLD_FRACTION: f32 = 0.8;

#[derive(Parser, Debug)]
#[command(
    name = "floe-policy",
    version,
    about = "The policy (DQN, Q-learning or DWA, with a safety shield) as a floe process"
)]
#[command(allow_negative_numbers = true)]
struct Args {
    #[command(flatten)]
    common: ProcessArgs,
    /// `dqn` (the shipped DQN, embedded), `ql` (the shipped Q table), `dwa` (the classical
    /// baseline) or a policy file (DQN or Q table).
    #[arg(long, default_value = "dqn")]
    policy: String,
    /// Do not mask actions whose Priority occupancy is above the threshold.
    #[arg(long)]
    no_shield: bool,
    /// The shield's Priority occupancy threshold, in [0, 1].
    #[arg(long, default_value_t = DEFAULT_PRIORITY_THRESHOLD, value_parser = unit_interval_f32)]
    shield_threshold: f32,
    /// Stop on arrival (within 80 % of the scenario's goal tolerance) and stand still until the next
    /// goal, as on a robot; in the simulator the episode ends at the goal instead.
    #[arg(long)]
    hold_at_goal: bool,
}

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.common.scenario)?;
    let policy = floe_policy::load_policy(&args.policy)?;
    let shield = (!args.no_shield).then_some(ShieldParams {
        priority_threshold: args.shield_threshold,
    });
    let mut decide = PolicyNode::new(policy, scenario.lidar, shield);
    if args.hold_at_goal {
        // Stop a little inside the tolerance: the estimate is a few centimetres off the
        // truth, and a robot that stopped on its edge would stand just outside it.
        decide = decide.hold_at_goal(HOLD_FRACTION * scenario.goal_tolerance);
    }
    let node = FloeNode::builder("floe-policy")
        .namespace(args.common.namespace()?)
        .create()?;
    // One floe-policy per namespace: a second stack here is refused, not cross-wired.
    let _claim = node.claim("floe-policy")?;
    let scans = node.subscriber::<LaserScan>()?;
    let poses = node.subscriber_on::<Pose2D>(Topic::PoseEstimate)?;
    let occupancy = node.subscriber::<TrajectoryOccupancy>()?;
    let goals = node.subscriber::<Goal>()?;
    let waiter = Waiter::new(
        node.listener::<TrajectoryOccupancy>()?,
        args.common.wait_mode(),
    );
    let actions = node.publisher::<Action>()?;
    let missed = || scans.missed() + poses.missed() + occupancy.missed() + goals.missed();

    while !shutdown.requested() {
        waiter.wait(Duration::from_millis(100))?;
        while let Some(occ) = occupancy.receive()? {
            // The tick's goal, scan and pose estimate were published before its values.
            while let Some(g) = goals.receive()? {
                decide.on_goal(&g);
            }
            while let Some(s) = scans.receive()? {
                decide.on_scan(&s);
            }
            while let Some(p) = poses.receive()? {
                decide.on_pose_estimate(&p);
            }
            if let Some(action) = decide.on_trajectory_occupancy(&occ) {
                stats.on_tick(actions.sent(), missed());
                actions.publish(&action)?;
            }
        }
    }
    stats.finish(actions.sent(), missed());
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common
        .main("floe-policy", |shutdown, stats| run(&args, shutdown, stats))
}
