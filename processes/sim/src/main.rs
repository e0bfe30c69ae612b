//! `floe-sim`: the simulated world as a process.
//!
//! Publishes `scan`, `wheel_ticks`, `ground_truth`, `episode` and `goal`; applies
//! `wheel_cmd`. Prints one JSON line per episode on stdout when it ends. Exit status: 0 if
//! every episode reached the goal, 3 if one ended in a collision or timeout, 130 if
//! interrupted, 1 on an error.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use floe_runtime::{ClockMode, Shutdown};
use floe_sim::{Latency, LatencySummary, SimCore};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{
    EpisodeStatus, FloeNode, Goal, LaserScan, Namespace, Pose2D, SendError, Topic, WaitMode,
    Waiter, WheelCommand, WheelTicks, monotonic_ns,
};
use sim::robot::WheelSpeeds;
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[derive(Parser, Debug)]
#[command(
    name = "floe-sim",
    version,
    about = "The simulated world and LIDAR as a floe process"
)]
struct Args {
    /// Topic namespace (default: $FLOE_NS, else "default").
    #[arg(long)]
    ns: Option<String>,
    /// A built-in scenario, random:SEED, a TOML file, or `random` (a new generated world
    /// every episode: episode k's world is random:<seed + k>).
    #[arg(long, default_value = "paper-case1")]
    scenario: String,
    /// Seed of the first episode (episode k uses seed + k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// realtime (wall clock times --speed) or lockstep (deterministic).
    #[arg(long, default_value = "realtime")]
    clock: ClockMode,
    /// Realtime speed factor (simulated seconds per wall second).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Episodes to run back to back.
    #[arg(long, default_value_t = 1)]
    episodes: u32,
    /// Override the scenario's timeout, simulated seconds.
    #[arg(long)]
    max_sim_seconds: Option<f32>,
    /// Poll for wheel commands (yielding) instead of sleeping on their event.
    #[arg(long)]
    busy_poll: bool,
    /// Seconds to wait for floe-drive, floe-slam and floe-policy to open their ports.
    #[arg(long, default_value_t = 30.0)]
    ready_timeout: f64,
    /// Start at once, without waiting for the other processes.
    #[arg(long)]
    no_wait_ready: bool,
    /// Lockstep: give up when no wheel command arrives for this many wall seconds.
    #[arg(long, default_value_t = 10.0)]
    stall_timeout: f64,
    /// Stop after this many ticks in all (summed over episodes; the episode then under way
    /// is reported as it stands). For soak runs.
    #[arg(long)]
    max_total_ticks: Option<u64>,
    /// Write the ground-truth trajectory here as CSV (episode,tick,x,y,theta; exact f32 values).
    #[arg(long)]
    trajectory: Option<std::path::PathBuf>,
    /// Write steady-state loop statistics (ticks, heap allocations, resident memory) as JSON here at exit.
    #[arg(long)]
    stats: Option<std::path::PathBuf>,
}

#[derive(Debug)]
enum Failure {
    Usage(String),
    /// A port failed (open, send, receive or wait).
    Ipc(anyhow::Error),
    NotReady(Vec<&'static str>),
    Stalled {
        tick: u64,
        seconds: f64,
    },
}

impl<E: std::error::Error + Send + Sync + 'static> From<E> for Failure {
    fn from(e: E) -> Self {
        Self::Ipc(e.into())
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Usage(m) => f.write_str(m),
            Self::Ipc(e) => write!(f, "{e:#}"),
            Self::NotReady(missing) => write!(
                f,
                "gave up waiting for {} (no publisher appeared); start them, or pass --no-wait-ready",
                missing.join(", ")
            ),
            Self::Stalled { tick, seconds } => write!(
                f,
                "lockstep stalled: no wheel command for tick {tick} within {seconds} s (is floe-drive running, and floe-policy?)"
            ),
        }
    }
}

/// Which peer publishes each topic the sim waits for before its first tick.
const PEERS: [(Topic, &str); 4] = [
    (Topic::WheelCommand, "floe-drive (wheel_cmd)"),
    (Topic::Odom, "floe-drive (odom)"),
    (
        Topic::TrajectoryOccupancy,
        "floe-slam (trajectory_occupancy)",
    ),
    (Topic::Action, "floe-policy (action)"),
];

fn wait_ready(node: &FloeNode, timeout: Duration, shutdown: &Shutdown) -> Result<bool, Failure> {
    let start = Instant::now();
    let mut announced = false;
    loop {
        let missing: Vec<&'static str> = PEERS
            .iter()
            .filter(|(t, _)| node.port_counts(*t).is_none_or(|c| c.publishers == 0))
            .map(|(_, who)| *who)
            .collect();
        if missing.is_empty() {
            return Ok(true);
        }
        if shutdown.requested() {
            return Ok(false);
        }
        if start.elapsed() > timeout {
            return Err(Failure::NotReady(missing));
        }
        if !announced && start.elapsed() > Duration::from_millis(500) {
            eprintln!("floe-sim: waiting for {}", missing.join(", "));
            announced = true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

struct Ports {
    scan: shared_types::Publisher<LaserScan>,
    ticks: shared_types::Publisher<WheelTicks>,
    truth: shared_types::Publisher<Pose2D>,
    status: shared_types::Publisher<EpisodeStatus>,
    goal: shared_types::Publisher<Goal>,
    cmds: shared_types::Subscriber<WheelCommand>,
    waiter: Waiter,
}

/// Publishes the current state; returns the scan's stamp (the tick's origin).
fn publish_tick(p: &Ports, core: &SimCore, lat: &LatencySummary) -> Result<u64, SendError> {
    let stamp = monotonic_ns();
    let (scan_h, caused) = SimCore::headers(stamp);
    p.scan.publish_with(|s| {
        s.header = scan_h;
        core.fill_scan(s);
    })?;
    // Order matters to the consumers of the tick: the episode status and goal come before
    // the ticks (so a process woken by odometry sees this tick's episode and goal), and the
    // ground truth before the ticks (the drive takes an episode's initial pose from it).
    p.status.publish_with(|s| {
        s.header = caused;
        core.fill_status(s, lat);
    })?;
    p.goal.publish_with(|g| {
        g.header = caused;
        core.fill_goal(g);
    })?;
    p.truth.publish_with(|t| {
        t.header = caused;
        core.fill_truth(t);
    })?;
    p.ticks.publish_with(|t| {
        t.header = caused;
        core.fill_ticks(t);
    })?;
    Ok(stamp)
}

impl Ports {
    fn sent(&self) -> u64 {
        self.scan.sent()
            + self.ticks.sent()
            + self.truth.sent()
            + self.status.sent()
            + self.goal.sent()
    }
}

/// Ticks of each episode before allocation counting starts (connections settle).
const WARMUP_TICKS: u64 = 5;

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> Result<(bool, bool), Failure> {
    let per_episode = args.scenario == floe_sim::RANDOM_PER_EPISODE;
    let mut scenario = if per_episode {
        sim::random_world::generate(args.seed)
    } else {
        Scenario::load(&args.scenario).map_err(|e| Failure::Usage(e.to_string()))?
    };
    if let Some(t) = args.max_sim_seconds {
        if !(t.is_finite() && t > 0.0) {
            return Err(Failure::Usage(format!(
                "--max-sim-seconds must be positive, got {t}"
            )));
        }
        scenario.max_sim_seconds = t;
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return Err(Failure::Usage(format!(
            "--speed must be positive, got {}",
            args.speed
        )));
    }
    let ns = Namespace::from_arg_or_env(args.ns.as_deref())
        .map_err(|e| Failure::Usage(e.to_string()))?;
    let node = FloeNode::builder("floe-sim").namespace(ns).create()?;
    let ports = Ports {
        cmds: node.subscriber::<WheelCommand>()?,
        waiter: Waiter::new(
            node.listener::<WheelCommand>()?,
            WaitMode::from_busy_poll(args.busy_poll),
        ),
        scan: node.publisher::<LaserScan>()?,
        ticks: node.publisher::<WheelTicks>()?,
        truth: node.publisher_on::<Pose2D>(Topic::GroundTruth)?,
        status: node.publisher::<EpisodeStatus>()?,
        goal: node.publisher::<Goal>()?,
    };
    if !args.no_wait_ready
        && !wait_ready(
            &node,
            Duration::from_secs_f64(args.ready_timeout.max(0.0)),
            shutdown,
        )?
    {
        return Ok((false, true));
    }

    let mut trajectory = match &args.trajectory {
        Some(path) => {
            let f = std::fs::File::create(path)
                .map_err(|e| Failure::Usage(format!("cannot create {}: {e}", path.display())))?;
            let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
            let _ = writeln!(w, "episode,tick,x,y,theta");
            Some(w)
        }
        None => None,
    };
    let dt = scenario.dt as f64;
    let mut core = if per_episode {
        SimCore::random_worlds(args.seed)
    } else {
        SimCore::new(scenario, args.seed)
    };
    let mut latency = Latency::new();
    let mut all_goal = true;
    let mut total_ticks = 0u64;
    let mut budget_spent = false;
    let stdout = std::io::stdout();
    for k in 0..args.episodes {
        core.start_episode(k);
        latency.reset();
        let mut summary = latency.summary();
        let mut cmd = WheelSpeeds::ZERO;
        let t0 = Instant::now();
        let mut interrupted = false;
        loop {
            if core.world().tick() == WARMUP_TICKS {
                stats.start(ports.sent());
                if k == 0 {
                    stats.set_missed(ports.cmds.missed());
                }
            }
            stats.tick();
            if core.world().tick() % 10 == 0 {
                // Quantiles walk the histogram: refresh them once a simulated second.
                summary = latency.summary();
            }
            let stamp = publish_tick(&ports, &core, &summary)?;
            if let Some(w) = trajectory.as_mut() {
                floe_sim::write_pose_row(w, &core);
            }
            match args.clock {
                ClockMode::Lockstep => {
                    let since = Instant::now();
                    let found = loop {
                        let mut hit = None;
                        while let Some(c) = ports.cmds.receive()? {
                            if c.header.origin_stamp_ns == stamp {
                                hit = Some(SimCore::command_of(c.left_rad_s, c.right_rad_s));
                            }
                        }
                        if let Some(h) = hit {
                            latency.record_ns(monotonic_ns().saturating_sub(stamp));
                            break Some(h);
                        }
                        if shutdown.requested() {
                            break None;
                        }
                        if since.elapsed().as_secs_f64() > args.stall_timeout {
                            return Err(Failure::Stalled {
                                tick: core.world().tick(),
                                seconds: args.stall_timeout,
                            });
                        }
                        ports.waiter.wait(Duration::from_millis(100))?;
                    };
                    match found {
                        Some(c) => cmd = c,
                        None => {
                            interrupted = true;
                        }
                    }
                }
                ClockMode::Realtime => {
                    let next = (core.world().tick() + 1) as f64 * dt / args.speed;
                    let deadline = t0 + Duration::from_secs_f64(next);
                    loop {
                        while let Some(c) = ports.cmds.receive()? {
                            if c.header.origin_stamp_ns != c.header.stamp_ns {
                                // Caused by a scan (not a watchdog or e-stop command).
                                latency.record_ns(
                                    monotonic_ns().saturating_sub(c.header.origin_stamp_ns),
                                );
                            }
                            cmd = SimCore::command_of(c.left_rad_s, c.right_rad_s);
                        }
                        let now = Instant::now();
                        if now >= deadline || shutdown.requested() {
                            break;
                        }
                        ports
                            .waiter
                            .wait((deadline - now).min(Duration::from_millis(100)))?;
                    }
                    interrupted = shutdown.requested();
                }
            }
            if interrupted {
                break;
            }
            total_ticks += 1;
            if core.apply(cmd).is_done() {
                break;
            }
            if args.max_total_ticks.is_some_and(|m| total_ticks >= m) {
                budget_spent = true;
                break;
            }
        }
        stats.stop(ports.sent());
        stats.set_missed(ports.cmds.missed());
        if let Some(w) = trajectory.as_mut() {
            if !interrupted {
                floe_sim::write_pose_row(w, &core);
            }
            let _ = w.flush();
        }
        // Final status, so every subscriber sees how the episode ended.
        let summary = latency.summary();
        publish_tick(&ports, &core, &summary)?;
        let line = serde_json::to_string(&core.summary(&latency)).unwrap_or_default();
        let mut out = stdout.lock();
        let _ = writeln!(out, "{line}");
        let _ = out.flush();
        all_goal &= core.tracker().outcome == sim::episode::Outcome::Goal;
        if interrupted {
            return Ok((false, true));
        }
        if budget_spent {
            break;
        }
    }
    Ok((all_goal, false))
}

fn main() -> ExitCode {
    let args = Args::parse();
    let shutdown = Shutdown::install();
    let mut stats = LoopStats::new("floe-sim");
    let result = run(&args, &shutdown, &mut stats);
    if let Some(path) = &args.stats {
        if let Err(e) = stats.write(path) {
            eprintln!("floe-sim: error: cannot write {}: {e}", path.display());
        }
    }
    match result {
        Ok((_, true)) => ExitCode::from(130),
        Ok((true, false)) => ExitCode::SUCCESS,
        Ok((false, false)) => ExitCode::from(3),
        Err(e) => {
            eprintln!("floe-sim: error: {e}");
            ExitCode::FAILURE
        }
    }
}
