//! `floe-drive`: action -> wheel commands (limits, watchdog, e-stop); odometry from ticks.
//!
//! Subscribes `wheel_ticks`, `ground_truth` (only to take the initial pose of each
//! episode), `action`, `estop`; publishes `odom` and `wheel_cmd`. Its clock is the
//! simulator's (tick x dt from `wheel_ticks`), so the watchdog's 0.5 s are simulated
//! seconds in both clock modes. The logic is [`floe_drive::DriveNode`]; this loop waits on
//! the three inputs, hands each sample to the node and publishes what it answers.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_drive::{DriveConfig, DriveNode};
use floe_runtime::{ProcessArgs, Shutdown, positive_f64};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{Action, EStop, FloeNode, Pose2D, Topic, WaitMode, WheelCommand, WheelTicks};
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[derive(Parser, Debug)]
#[command(name = "floe-drive", version, about = "The motor drive as a floe process")]
#[command(allow_negative_numbers = true)]
struct Args {
    #[command(flatten)]
    common: ProcessArgs,
    /// Ramp the wheels to zero when no fresh action came for this long (simulated s).
    #[arg(long, default_value_t = 0.5, value_parser = positive_f64)]
    watchdog_timeout: f64,
}

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.common.scenario)?;
    let node = FloeNode::builder("floe-drive")
        .namespace(args.common.namespace()?)
        .create()?;
    // One floe-drive per namespace: a second stack here is refused, not cross-wired.
    let _claim = node.claim("floe-drive")?;
    // Subscribers before publishers: once our publishers exist, the sim may start.
    let ticks = node.subscriber::<WheelTicks>()?;
    let truth = node.subscriber_on::<Pose2D>(Topic::GroundTruth)?;
    let actions = node.subscriber::<Action>()?;
    let estops = node.subscriber::<EStop>()?;
    let listeners = [
        node.listener::<WheelTicks>()?,
        node.listener::<Action>()?,
        node.listener::<EStop>()?,
    ];
    let odom = node.publisher_on::<Pose2D>(Topic::Odom)?;
    let cmds = node.publisher::<WheelCommand>()?;

    let config = DriveConfig {
        watchdog_timeout_s: args.watchdog_timeout,
    };
    let mut drive = DriveNode::new(scenario.robot, config, scenario.start, scenario.dt);
    let mode = args.common.wait_mode();
    let waitset = node.waitset()?;
    let _attached = match mode {
        WaitMode::Event => Some(waitset.attach_all(&listeners)?),
        WaitMode::BusyPoll => None,
    };
    let sent = || odom.sent() + cmds.sent();
    let missed = || ticks.missed() + truth.missed() + actions.missed() + estops.missed();
    while !shutdown.requested() {
        match mode {
            WaitMode::Event => {
                stats.wakeup();
                waitset.wait_and_consume(&listeners, Duration::from_millis(100))?;
            }
            WaitMode::BusyPoll => std::thread::yield_now(),
        }
        while let Some(e) = estops.receive()? {
            cmds.publish_with(|c| drive.on_estop(&e, c))?;
        }
        while let Some(t) = ticks.receive()? {
            stats.on_tick(sent(), missed());
            // The ground truth of a tick comes just before its ticks (an episode's start).
            while let Some(p) = truth.receive()? {
                drive.on_ground_truth(&p);
            }
            let mut watchdog = None;
            odom.publish_with(|o| watchdog = drive.on_wheel_ticks(&t, o))?;
            if let Some(c) = watchdog {
                cmds.publish(&c)?;
            }
        }
        while let Some(a) = actions.receive()? {
            cmds.publish_with(|c| drive.on_action(&a, c))?;
        }
    }
    stats.finish(sent(), missed());
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common
        .main("floe-drive", |shutdown, stats| run(&args, shutdown, stats))
}
