//! `floe-drive`: action -> wheel commands (limits, watchdog, e-stop); odometry from ticks.
//!
//! Subscribes `wheel_ticks`, `ground_truth` (only to take the initial pose of each
//! episode), `action`, `estop`; publishes `odom` and `wheel_cmd`. Its clock is the
//! simulator's (tick x dt from `wheel_ticks`), so the watchdog's 0.5 s are simulated
//! seconds in both clock modes.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_drive::{Drive, DriveConfig, DriveOutput};
use floe_runtime::Shutdown;
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{
    Action, EStop, FloeNode, Header, Namespace, Pose2D, SendError, Topic, WaitMode, WheelCommand,
    WheelTicks, monotonic_ns,
};
use sim::geometry::Pose2;
use sim::kinematics::EncoderTicks;
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Ticks before allocation counting starts (connections settle).
const WARMUP_TICKS: u64 = 5;

#[derive(Parser, Debug)]
#[command(
    name = "floe-drive",
    version,
    about = "The motor drive as a floe process"
)]
struct Args {
    /// Topic namespace (default: $FLOE_NS, else "default").
    #[arg(long)]
    ns: Option<String>,
    /// The scenario whose robot parameters (limits, geometry) the drive uses.
    #[arg(long, default_value = "paper-case1")]
    scenario: String,
    /// Ramp the wheels to zero when no fresh action came for this long (simulated s).
    #[arg(long, default_value_t = 0.5)]
    watchdog_timeout: f64,
    /// Poll (yielding) instead of sleeping on events.
    #[arg(long)]
    busy_poll: bool,
    /// Write steady-state loop statistics (ticks, heap allocations, resident memory) as JSON here at exit.
    #[arg(long)]
    stats: Option<std::path::PathBuf>,
}

struct State {
    drive: Drive,
    episode: Option<u32>,
    now_s: f64,
    dt_s: f32,
}

fn publish_cmd(
    pubs: &shared_types::Publisher<WheelCommand>,
    cause: &Header,
    out: DriveOutput,
) -> Result<usize, SendError> {
    pubs.publish_with(|c| {
        c.header = Header::caused_by(monotonic_ns(), cause);
        c.left_rad_s = out.wheels.left;
        c.right_rad_s = out.wheels.right;
        c.flags = out.flags();
    })
}

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.scenario).map_err(anyhow::Error::msg)?;
    if !(args.watchdog_timeout.is_finite() && args.watchdog_timeout > 0.0) {
        anyhow::bail!(
            "--watchdog-timeout must be positive, got {}",
            args.watchdog_timeout
        );
    }
    let ns = Namespace::from_arg_or_env(args.ns.as_deref()).map_err(anyhow::Error::msg)?;
    let node = FloeNode::builder("floe-drive").namespace(ns).create()?;
    // Subscribers before publishers: once our publishers exist, the sim may start.
    let ticks = node.subscriber::<WheelTicks>()?;
    let truth = node.subscriber_on::<Pose2D>(Topic::GroundTruth)?;
    let actions = node.subscriber::<Action>()?;
    let estops = node.subscriber::<EStop>()?;
    let l_ticks = node.listener::<WheelTicks>()?;
    let l_actions = node.listener::<Action>()?;
    let l_estop = node.listener::<EStop>()?;
    let odom = node.publisher_on::<Pose2D>(Topic::Odom)?;
    let cmds = node.publisher::<WheelCommand>()?;

    let config = DriveConfig {
        watchdog_timeout_s: args.watchdog_timeout,
    };
    let mut st = State {
        drive: Drive::new(scenario.robot, config, scenario.start),
        episode: None,
        now_s: 0.0,
        dt_s: scenario.dt,
    };
    let mode = WaitMode::from_busy_poll(args.busy_poll);
    let waitset = node.waitset()?;
    let _guards = if mode == WaitMode::Event {
        Some((
            waitset.attach(&l_ticks)?,
            waitset.attach(&l_actions)?,
            waitset.attach(&l_estop)?,
        ))
    } else {
        None
    };

    let mut seen_ticks = 0u64;
    let sent = || odom.sent() + cmds.sent();
    while !shutdown.requested() {
        match mode {
            WaitMode::Event => {
                stats.wakeup();
                waitset.wait(Duration::from_millis(100))?;
                // The WaitSet only says something arrived; consume the notifications.
                for l in [&l_ticks, &l_actions, &l_estop] {
                    l.try_wait()?;
                }
            }
            WaitMode::BusyPoll => std::thread::yield_now(),
        }
        while let Some(e) = estops.receive()? {
            st.drive.on_estop(e.is_engaged());
            let out = st.drive.step(st.now_s, 0.0);
            // Not caused by a scan: a chain of its own, which lockstep does not mistake
            // for the tick's command.
            publish_cmd(&cmds, &Header::at(monotonic_ns()), out)?;
        }
        while let Some(t) = ticks.receive()? {
            seen_ticks += 1;
            if seen_ticks == WARMUP_TICKS {
                stats.start(sent());
                stats.set_missed(
                    ticks.missed() + truth.missed() + actions.missed() + estops.missed(),
                );
            }
            stats.tick();
            if st.episode != Some(t.episode) {
                // New episode: the initial pose is the simulator's pose at its first tick
                // (published just before the ticks).
                let mut start = None;
                while let Some(p) = truth.receive()? {
                    if p.header.origin_stamp_ns == t.header.origin_stamp_ns {
                        start = Some(Pose2::new(p.x as f32, p.y as f32, p.theta as f32));
                    }
                }
                st.drive.start_episode(start.unwrap_or(scenario.start));
                st.episode = Some(t.episode);
            } else {
                while truth.receive()?.is_some() {}
            }
            st.now_s = t.tick as f64 * t.dt_s as f64;
            st.dt_s = t.dt_s;
            st.drive.on_ticks(EncoderTicks {
                left: t.left_ticks,
                right: t.right_ticks,
            });
            let (ds, dtheta) = st.drive.odometry().delta;
            let (x, y, theta) = st.drive.odometry().pose_f64();
            let dt = t.dt_s.max(f32::MIN_POSITIVE) as f64;
            odom.publish_with(|o| {
                o.header = Header::caused_by(monotonic_ns(), &t.header);
                o.x = x;
                o.y = y;
                o.theta = theta;
                o.v = ds / dt;
                o.omega = dtheta / dt;
            })?;
            // Watchdog: with no fresh action, keep commanding (ramping to zero) once a tick,
            // on a chain of its own (lockstep waits for the command caused by the scan).
            if let Some(out) = st.drive.watchdog_command(st.now_s, st.dt_s) {
                publish_cmd(&cmds, &Header::at(monotonic_ns()), out)?;
            }
        }
        while let Some(a) = actions.receive()? {
            let out = st.drive.command_for_action(st.now_s, a.v, a.omega, st.dt_s);
            publish_cmd(&cmds, &a.header, out)?;
        }
    }
    stats.stop(sent());
    stats.set_missed(ticks.missed() + truth.missed() + actions.missed() + estops.missed());
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::process_main("floe-drive", args.stats.as_deref(), |shutdown, stats| {
        run(&args, shutdown, stats)
    })
}
