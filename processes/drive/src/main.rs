//! `floe-drive`: action -> wheel commands (limits, watchdog, e-stop); odometry from ticks.
//!
//! Subscribes `wheel_ticks`, `ground_truth` (only to take the initial pose of each
//! episode), `action`, `estop`; publishes `odom` and `wheel_cmd`. Its clock is the
//! simulator's (tick x dt from `wheel_ticks`), so the watchdog's 0.5 s are simulated
//! seconds in both clock modes. The logic is [`floe_drive::DriveNode`]; this loop waits on
//! the three inputs, hands each sample to the node and publishes what it answers.
//!
//! With `--motors serial:PATH` the wheels are a ROSArduinoBridge motor controller
//! ([`floe_drive::serial`]): the drive reads its encoders at `--encoder-rate` (30 Hz, the
//! PID rate, or faster) on the host clock, publishes odometry stamped at each reading,
//! sends every command at once and the target again every PID frame; its watchdog runs on
//! the host clock and sends `m 0 0` as soon as it trips. It waits on iceoryx2 events
//! (actions, e-stops) with the time to the next reading or frame as the timeout. At exit
//! it prints one JSON line: the link's counters and the latency from a scan to the motor
//! command it caused, acknowledged by the controller (its `OK` read).

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_drive::serial::{LinkStats, MotorsArg, PID_RATE_HZ, SerialMotors};
use floe_drive::{DriveConfig, DriveNode};
use floe_runtime::latency::{Latency, LatencySummary};
use floe_runtime::{ProcessArgs, Shutdown, positive_f64, say};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{
    Action, EStop, FloeNode, Listener, MIN_TIMED_WAIT, Pose2D, Publisher, Subscriber, Topic,
    WaitMode, WheelCommand, WheelTicks, monotonic_ns,
};
use sim::kinematics::EncoderTicks;
use sim::robot::WheelSpeeds;
use sim::scenario::Scenario;
use std::time::Instant;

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
    /// `sim` (the simulator's wheels) or `serial:PATH[,baud=N]` (a ROSArduinoBridge motor
    /// controller, 57600 baud by default).
    #[arg(long, default_value = "sim")]
    motors: MotorsArg,
    /// How long a motor-controller reply may take, seconds (at most 0.2: the loop waits
    /// for it, e-stops included).
    #[arg(long, default_value = "0.05", value_parser = reply_timeout)]
    reply_timeout: Duration,
    /// With serial motors: encoder readings per second (the PID rate, 30, or faster; a
    /// scan waits for the first reading after its stamp, so faster readings answer sooner).
    #[arg(long, default_value_t = 30.0, value_parser = encoder_rate)]
    encoder_rate: f64,
}

fn encoder_rate(s: &str) -> Result<f64, String> {
    // One `e` round trip is about 14 bytes, 2.5 ms at 57600 baud: 200 a second at most.
    floe_runtime::number_in(s, PID_RATE_HZ, 200.0, "readings per second")
}

fn reply_timeout(s: &str) -> Result<Duration, String> {
    floe_runtime::number_in(s, 0.001, 0.2, "seconds").map(Duration::from_secs_f64)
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
    if let MotorsArg::Serial { path, baud } = &args.motors {
        let motors = SerialMotors::new(
            path,
            *baud,
            scenario.robot.ticks_per_rev,
            args.reply_timeout,
        );
        let ports = SerialPorts {
            actions: &actions,
            estops: &estops,
            listeners: &listeners[1..],
            odom: &odom,
            cmds: &cmds,
        };
        let read_period = Duration::from_secs_f64(1.0 / args.encoder_rate);
        return run_serial(&node, ports, drive, (motors, read_period), shutdown, stats);
    }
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

/// The deadline one `period` after `deadline`; after a stall, one period from `now` (no
/// burst of catch-up frames).
fn advance(deadline: Instant, period: Duration, now: Instant) -> Instant {
    let next = deadline + period;
    if next < now { now + period } else { next }
}

/// The ports the serial drive uses.
struct SerialPorts<'a> {
    actions: &'a Subscriber<Action>,
    estops: &'a Subscriber<EStop>,
    /// Action and e-stop listeners.
    listeners: &'a [Listener],
    odom: &'a Publisher<Pose2D>,
    cmds: &'a Publisher<WheelCommand>,
}

/// The serial drive's report, one JSON line at exit.
#[derive(serde::Serialize)]
struct SerialReport {
    motors: String,
    link: LinkStats,
    implausible_counts: u64,
    scan_to_motor_command_us: LatencySummary,
}

fn run_serial(
    node: &FloeNode,
    ports: SerialPorts<'_>,
    mut drive: DriveNode,
    (mut motors, read_period): (SerialMotors, Duration),
    shutdown: &Shutdown,
    stats: &mut LoopStats,
) -> anyhow::Result<()> {
    let SerialPorts {
        actions,
        estops,
        listeners,
        odom,
        cmds,
    } = ports;
    let waitset = node.waitset()?;
    let _attached = waitset.attach_all(listeners)?;
    let period = Duration::from_secs_f64(1.0 / PID_RATE_HZ);
    let epoch = Instant::now();
    let clock_s = |t: Instant| t.duration_since(epoch).as_secs_f64();
    let (mut next_frame, mut next_read) = (epoch, epoch);
    let mut latency = Latency::new();
    let mut implausible = 0u64;
    let mut last_error = String::new();
    let report = |e: &dyn std::fmt::Display, last: &mut String| {
        // One line per kind of failure, not one per frame of a controller that stays away.
        let text = e.to_string();
        if text != *last {
            eprintln!(
                "floe-drive: motor controller: {text}; wheels commanded to zero, reconnecting"
            );
            *last = text;
        }
    };
    let wheels = |c: &WheelCommand| WheelSpeeds {
        left: c.left_rad_s,
        right: c.right_rad_s,
    };
    while !shutdown.requested() {
        let now = Instant::now();
        let wait = next_frame
            .min(next_read)
            .saturating_duration_since(now)
            .max(MIN_TIMED_WAIT);
        stats.wakeup();
        waitset.wait_and_consume(listeners, wait)?;
        let now = Instant::now();
        drive.set_now(clock_s(now));
        match motors.connect(now) {
            Ok(true) => {
                drive.relatch_encoders();
                last_error.clear();
                eprintln!("floe-drive: motor controller connected");
            }
            Ok(false) => {}
            Err(e) => report(&e, &mut last_error),
        }
        while let Some(e) = estops.receive()? {
            let mut cmd = WheelCommand::default();
            drive.on_estop(&e, &mut cmd);
            cmds.publish(&cmd)?;
            if let Err(e) = motors.command(wheels(&cmd), now) {
                report(&e, &mut last_error);
            }
        }
        while let Some(a) = actions.receive()? {
            let mut cmd = WheelCommand::default();
            drive.on_action(&a, &mut cmd);
            cmds.publish(&cmd)?;
            match motors.command(wheels(&cmd), now) {
                Ok(true) => {
                    latency.record_ns(monotonic_ns().saturating_sub(a.header.origin_stamp_ns))
                }
                Ok(false) => {}
                Err(e) => report(&e, &mut last_error),
            }
        }
        if now >= next_read {
            next_read = advance(next_read, read_period, now);
            let t0 = monotonic_ns();
            match motors.read_encoders(now) {
                Ok(Some(c)) => {
                    // The reading's time: halfway through the request's round trip.
                    let stamp = t0 + monotonic_ns().saturating_sub(t0) / 2;
                    let counts = EncoderTicks {
                        left: c.left,
                        right: c.right,
                    };
                    let mut pose = Pose2D::default();
                    if !drive.on_encoders(counts, stamp, &mut pose) {
                        implausible += 1;
                    }
                    odom.publish(&pose)?;
                }
                Ok(None) => {}
                Err(e) => report(&e, &mut last_error),
            }
        }
        if now < next_frame {
            continue;
        }
        next_frame = advance(next_frame, period, now);
        stats.on_tick(
            odom.sent() + cmds.sent(),
            actions.missed() + estops.missed(),
        );
        // The watchdog first, so a frame in which it trips sends `m 0 0`, not the old target.
        if let Some(mut c) = drive.on_clock(clock_s(now)) {
            // A real base stops at once (`m 0 0`) when its commands stop coming: the
            // firmware's PID brakes it; the simulator's ramp is for simulated wheels.
            (c.left_rad_s, c.right_rad_s) = (0.0, 0.0);
            drive.stopped();
            cmds.publish(&c)?;
            if let Err(e) = motors.command(wheels(&c), now) {
                report(&e, &mut last_error);
            }
        }
        if let Err(e) = motors.pid_frame(now) {
            report(&e, &mut last_error);
        }
    }
    // The loop's figures end here: the exit's `m 0 0` and its reply wait are not a tick.
    stats.finish(
        odom.sent() + cmds.sent(),
        actions.missed() + estops.missed(),
    );
    motors.stop();
    let line = SerialReport {
        motors: "serial".into(),
        link: motors.stats(),
        implausible_counts: implausible,
        scan_to_motor_command_us: latency.summary(),
    };
    say!("{}", serde_json::to_string(&line)?);
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common
        .main("floe-drive", |shutdown, stats| run(&args, shutdown, stats))
}
