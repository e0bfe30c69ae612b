//! `floe-map` (run as `floe map`): the SLAM-lite grid, the robot, its candidate
//! trajectories and the goal, as a PNG (`-o`) or a live text view in the terminal.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use floe_runtime::Shutdown;
use serde_json::json;
use shared_types::{
    Action, FloeNode, Goal, Namespace, OccupancyGrid, Pose2D, ServicePath, Subscriber, Topic,
    TopicSample, TrajectoryOccupancy,
};

use floe_map::{Snapshot, picture, text};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum PoseSource {
    /// SLAM's pose estimate (the pose the grid was built from).
    PoseEstimate,
    /// The simulator's ground truth.
    GroundTruth,
    /// Wheel odometry.
    Odom,
}

#[derive(Parser, Debug)]
#[command(
    name = "floe map",
    version,
    about = "The SLAM-lite grid, the robot, its candidate trajectories (coloured by Priority/Support occupancy) and the goal",
    long_about = "The SLAM-lite grid, the robot, its five candidate trajectories and the goal. With -o, \
waits for the grid and the robot's pose and writes a PNG: trajectories are coloured by their Priority \
occupancy from green (clear) to red (blocked), over a band coloured by their Support occupancy; the chosen \
action is thicker, shield-masked actions dashed. Without -o, a live text view (Ctrl-C to stop)."
)]
struct Args {
    /// Namespace of the stack (default: $FLOE_NS, else "default").
    #[arg(long)]
    ns: Option<String>,
    /// Write a PNG here and exit.
    #[arg(long, short = 'o')]
    output: Option<PathBuf>,
    /// Print one text frame and exit.
    #[arg(long)]
    once: bool,
    /// Width of the text view, characters.
    #[arg(long, default_value_t = 96)]
    cols: usize,
    /// Seconds between text frames.
    #[arg(long, default_value_t = 0.5)]
    interval: f64,
    /// Colour the text view (default: when stdout is a terminal).
    #[arg(long)]
    color: Option<bool>,
    /// Which pose to draw the robot and its trajectories at.
    #[arg(long, value_enum, default_value = "pose-estimate")]
    pose: PoseSource,
    /// Seconds to wait for the grid and the pose.
    #[arg(long, default_value_t = 10.0)]
    timeout: f64,
    /// With -o: print what was drawn as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Run at normal priority (by default in the idle scheduling class, like every tap).
    #[arg(long)]
    no_idle: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::tool_main("floe map", |shutdown| {
        run(&args, shutdown).map_err(anyhow::Error::msg)
    })
}

struct Taps {
    grid: Subscriber<OccupancyGrid>,
    pose: Subscriber<Pose2D>,
    occupancy: Subscriber<TrajectoryOccupancy>,
    goal: Subscriber<Goal>,
    action: Subscriber<Action>,
}

fn open<T: TopicSample>(
    node: &FloeNode,
    ns: Namespace,
    topic: Topic,
) -> Result<Subscriber<T>, String> {
    node.subscriber_at::<T>(ServicePath { ns, topic })
        .map_err(|e| e.to_string())
}

impl Taps {
    /// Takes the newest sample of every topic into the snapshot; whether a new grid came.
    fn update(&self, snap: &mut Option<Snapshot>, pending: &mut Pending) -> Result<(), String> {
        let e = |e: shared_types::ReceiveError| e.to_string();
        if let Some(g) = self.grid.latest().map_err(e)? {
            match snap {
                Some(s) => *s.grid = *g,
                None => {
                    let mut b = OccupancyGrid::new_boxed();
                    *b = *g;
                    *snap = Some(Snapshot::new(b));
                }
            }
        }
        if let Some(p) = self.pose.latest().map_err(e)? {
            pending.pose = Some(*p);
        }
        if let Some(o) = self.occupancy.latest().map_err(e)? {
            pending.occupancy = Some(*o);
        }
        if let Some(g) = self.goal.latest().map_err(e)? {
            pending.goal = Some(*g);
        }
        if let Some(a) = self.action.latest().map_err(e)? {
            pending.action = Some(*a);
        }
        if let Some(s) = snap {
            s.pose = pending.pose.or(s.pose);
            s.occupancy = pending.occupancy.or(s.occupancy);
            s.goal = pending.goal.or(s.goal);
            s.action = pending.action.or(s.action);
        }
        Ok(())
    }
}

#[derive(Default)]
struct Pending {
    pose: Option<Pose2D>,
    occupancy: Option<TrajectoryOccupancy>,
    goal: Option<Goal>,
    action: Option<Action>,
}

fn run(args: &Args, shutdown: &Shutdown) -> Result<ExitCode, String> {
    let ns = Namespace::from_arg_or_env(args.ns.as_deref()).map_err(|e| e.to_string())?;
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(format!("--timeout must be positive, got {}", args.timeout));
    }
    if !(args.interval.is_finite() && args.interval >= 0.02) {
        return Err(format!(
            "--interval must be at least 0.02 s, got {}",
            args.interval
        ));
    }
    if !(8..=1000).contains(&args.cols) {
        return Err(format!(
            "--cols must be within [8, 1000], got {}",
            args.cols
        ));
    }
    if !args.no_idle && !floe_topic::become_idle() {
        eprintln!("floe map: warning: cannot switch to the idle scheduling class");
    }
    let node = floe_topic::tap::tap_node("floe-map", ns).map_err(|e| e.to_string())?;
    let pose_topic = match args.pose {
        PoseSource::PoseEstimate => Topic::PoseEstimate,
        PoseSource::GroundTruth => Topic::GroundTruth,
        PoseSource::Odom => Topic::Odom,
    };
    let taps = Taps {
        grid: open(&node, ns, Topic::Grid)?,
        pose: open(&node, ns, pose_topic)?,
        occupancy: open(&node, ns, Topic::TrajectoryOccupancy)?,
        goal: open(&node, ns, Topic::Goal)?,
        action: open(&node, ns, Topic::Action)?,
    };
    let mut snap: Option<Snapshot> = None;
    let mut pending = Pending::default();
    let start = Instant::now();
    let deadline = start + Duration::from_secs_f64(args.timeout);
    // wait for a grid and a pose (and, briefly, the rest)
    loop {
        taps.update(&mut snap, &mut pending)?;
        let complete = snap.as_ref().is_some_and(|s| {
            s.pose.is_some() && s.occupancy.is_some() && s.goal.is_some() && s.action.is_some()
        });
        let usable = snap.as_ref().is_some_and(|s| s.pose.is_some());
        if complete || (usable && start.elapsed() > Duration::from_secs(2)) {
            break;
        }
        if shutdown.requested() {
            return Ok(ExitCode::from(130));
        }
        if Instant::now() >= deadline {
            if snap.is_some() {
                break;
            }
            return Err(format!(
                "no grid on floe/{ns}/grid within {} s (is floe-slam running in namespace {ns}? `floe topic list --all-ns` shows what runs)",
                args.timeout
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let Some(mut snap) = snap else {
        return Err("no grid".into());
    };
    if snap.pose.is_none() {
        eprintln!(
            "floe map: warning: no pose on floe/{ns}/{} within {} s: drawing the grid alone",
            pose_topic, args.timeout
        );
    }

    if let Some(path) = &args.output {
        let pic = picture(&snap).map_err(|e| e.to_string())?;
        pic.save_png(path).map_err(|e| e.to_string())?;
        if args.json {
            let v = json!({
                "file": path.display().to_string(),
                "width_px": pic.width_px(),
                "height_px": pic.height_px(),
                "grid": {"width": snap.grid.width, "height": snap.grid.height,
                    "resolution_m": snap.grid.resolution_m,
                    "origin_x": snap.grid.origin_x, "origin_y": snap.grid.origin_y},
                "pose": snap.pose.map(|p| json!({"x": p.x, "y": p.y, "theta": p.theta})),
                "goal": snap.goal.map(|g| json!({"x": g.x, "y": g.y})),
                "priority": snap.occupancy.map(|o| o.priority.to_vec()),
                "support": snap.occupancy.map(|o| o.support.to_vec()),
                "action": snap.action.map(|a| a.index),
            });
            floe_topic::out_line(&v.to_string());
        } else {
            eprintln!(
                "floe map: wrote {} ({} x {} px)",
                path.display(),
                pic.width_px(),
                pic.height_px()
            );
        }
        return Ok(ExitCode::SUCCESS);
    }

    let color = args
        .color
        .unwrap_or_else(|| std::io::stdout().is_terminal());
    let live = !args.once;
    loop {
        let frame = text(&snap, args.cols, color);
        let header = format!("floe map: namespace {ns} (Ctrl-C to stop)\n");
        let ok = if live {
            floe_topic::out(&format!("\x1b[H\x1b[2J{header}{frame}"))
        } else {
            floe_topic::out(&frame)
        };
        if !ok || !live {
            return Ok(ExitCode::SUCCESS);
        }
        let next = Instant::now() + Duration::from_secs_f64(args.interval);
        while Instant::now() < next {
            if shutdown.requested() {
                return Ok(ExitCode::SUCCESS);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let mut s = Some(snap);
        taps.update(&mut s, &mut pending)?;
        snap = s.ok_or("no grid")?;
    }
}
