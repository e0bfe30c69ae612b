//! `floe up`: the main job. The embedded launch file on a scenario, a live status line
//! while it runs, and at the end the outcome, path length against the shortest feasible
//! path, simulated time, clearance, latency, and a PNG of the trajectory over the world.
//!
//! ```
//! use floe_launch::up::{UpOptions, launch_sets};
//! let sets = launch_sets(&UpOptions { speed: 4.0, ..UpOptions::default() }, "/tmp/t.csv".as_ref());
//! assert!(sets.contains(&("speed".to_string(), "4".to_string())));
//! ```

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use floe_runtime::ClockMode;
use floe_sim::{EpisodeSummary, LatencySummary};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use shared_types::{EpisodeStatus, FloeNode, LaserScan, Namespace, Pose2D, Topic};
use sim::episode::Outcome;
use sim::geometry::Vec2;
use sim::scenario::Scenario;

/// `floe up`'s settings (its flags).
#[derive(Debug, Clone, PartialEq)]
pub struct UpOptions {
    pub scenario: String,
    pub policy: String,
    pub clock: ClockMode,
    pub speed: f64,
    pub seed: u64,
    pub ns: Option<String>,
    pub busy_poll: bool,
}

impl Default for UpOptions {
    fn default() -> Self {
        Self {
            scenario: "paper-case1".into(),
            policy: "dqn".into(),
            clock: ClockMode::Realtime,
            speed: 8.0,
            seed: 0,
            ns: None,
            busy_poll: false,
        }
    }
}

/// The `--set` values `floe up` gives the default launch file.
pub fn launch_sets(o: &UpOptions, trajectory: &Path) -> Vec<(String, String)> {
    let mut v = vec![
        ("scenario".to_string(), o.scenario.clone()),
        ("policy".to_string(), o.policy.clone()),
        ("clock".to_string(), o.clock.to_string()),
        ("speed".to_string(), format!("{}", o.speed)),
        ("seed".to_string(), o.seed.to_string()),
        ("episodes".to_string(), "1".to_string()),
        ("trajectory".to_string(), trajectory.display().to_string()),
        (
            "busy_poll".to_string(),
            if o.busy_poll {
                "--busy-poll".into()
            } else {
                String::new()
            },
        ),
    ];
    if let Some(ns) = &o.ns {
        v.push(("ns".to_string(), ns.clone()));
    } else if let Ok(ns) = std::env::var(Namespace::ENV) {
        v.push(("ns".to_string(), ns));
    }
    v
}

/// The summary `floe up` prints (`--json`: this object).
#[derive(Debug, Clone, Serialize)]
pub struct UpSummary {
    pub scenario: String,
    pub policy: String,
    pub seed: u64,
    #[serde(with = "floe_sim::summary::outcome_name")]
    pub outcome: Outcome,
    pub path_length_m: f64,
    pub shortest_path_m: Option<f64>,
    pub path_ratio: Option<f64>,
    pub straight_line_m: f64,
    pub sim_time_s: f64,
    pub ticks: u64,
    pub collisions: u32,
    pub min_clearance_m: f64,
    pub e2e_latency_us: LatencySummary,
    pub picture: Option<String>,
}

/// Builds the summary from the sim's episode summary and the scenario.
pub fn summarize(
    episode: &EpisodeSummary,
    s: &Scenario,
    policy: &str,
    picture: Option<&Path>,
) -> UpSummary {
    let shortest = sim::path::shortest_path(s).map(|p| p.length_m as f64);
    let path = episode.path_length_m;
    UpSummary {
        scenario: s.name.clone(),
        policy: policy.to_string(),
        seed: episode.seed,
        collisions: u32::from(episode.outcome == Outcome::Collision),
        outcome: episode.outcome,
        path_length_m: path,
        shortest_path_m: shortest,
        path_ratio: shortest.map(|l| path / l),
        straight_line_m: s.straight_line_m() as f64,
        sim_time_s: episode.sim_time_s,
        ticks: episode.ticks,
        min_clearance_m: episode.min_clearance_m,
        e2e_latency_us: episode.e2e_latency_us,
        picture: picture.map(|p| p.display().to_string()),
    }
}

/// The human-readable summary.
pub fn render(u: &UpSummary) -> String {
    let lat = |v: f64| format!("{v:.0} us");
    let mut s = format!(
        "{} on {} (seed {}): {}\n",
        u.policy,
        u.scenario,
        u.seed,
        u.outcome.as_str().to_uppercase()
    );
    match (u.shortest_path_m, u.path_ratio) {
        (Some(l), Some(r)) => s.push_str(&format!(
            "  path          {:.3} m   shortest feasible {:.3} m   ratio {:.3}   (straight line {:.3} m)\n",
            u.path_length_m, l, r, u.straight_line_m
        )),
        _ => s.push_str(&format!("  path          {:.3} m   (no feasible path on the static map)\n", u.path_length_m)),
    }
    s.push_str(&format!(
        "  sim time      {:.1} s   ({} ticks)\n",
        u.sim_time_s, u.ticks
    ));
    s.push_str(&format!(
        "  collisions    {}   min clearance {:.3} m\n",
        u.collisions, u.min_clearance_m
    ));
    s.push_str(&format!(
        "  e2e latency   p50 {}   p99 {}   max {}",
        lat(u.e2e_latency_us.p50),
        lat(u.e2e_latency_us.p99),
        lat(u.e2e_latency_us.max)
    ));
    if let Some(p) = &u.picture {
        s.push_str(&format!("\n  picture       {p}"));
    }
    s
}

/// Reads the sim's trajectory CSV ([`floe_sim::trajectory`]) as positions.
pub fn read_trajectory(path: &Path) -> Result<Vec<Vec2>, floe_sim::trajectory::TrajectoryError> {
    Ok(floe_sim::trajectory::read(path)?
        .iter()
        .map(|r| Vec2::new(r.x, r.y))
        .collect())
}

/// Draws the trajectory (blue) and the shortest feasible path (green, dashed) over the world.
pub fn draw(s: &Scenario, trajectory: &[Vec2], out: &Path) -> Result<(), viz::VizError> {
    let mut pic = viz::Picture::of_scenario(s, 80.0);
    if let Some(p) = sim::path::shortest_path(s) {
        pic.dashed_path(&p.points, viz::Rgba::GREEN, 2.0);
    }
    pic.path(trajectory, viz::Rgba::BLUE, 3.0);
    if let Some(last) = trajectory.last() {
        pic.disc(*last, 0.08, viz::Rgba::BLUE, None);
    }
    pic.save_png(out)
}

/// The live status line, drawn by a thread tapping `episode`, `ground_truth` and `scan`.
pub struct StatusLine {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl StatusLine {
    /// Starts the tap in namespace `ns`; `tty` redraws one line, otherwise prints a line a second.
    pub fn start(ns: Namespace, tty: bool) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name("floe-up-status".into())
            .stack_size(1 << 20) // iceoryx2 ports need more than 224 KiB of stack
            .spawn(move || status_loop(ns, tty, &flag))
            .ok();
        Self { stop, handle }
    }

    pub fn stop(mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn status_loop(ns: Namespace, tty: bool, stop: &AtomicBool) {
    let Ok(node) = FloeNode::builder("floe-up-status").namespace(ns).create() else {
        return;
    };
    let (Ok(episodes), Ok(truth), Ok(scans)) = (
        node.subscriber::<EpisodeStatus>(),
        node.subscriber_on::<Pose2D>(Topic::GroundTruth),
        node.subscriber::<LaserScan>(),
    ) else {
        return;
    };
    let started = Instant::now();
    let mut last_print = Instant::now() - Duration::from_secs(10);
    let mut last_ticks = (Instant::now(), 0u64);
    let mut rate = 0.0;
    let (mut st, mut pose, mut nearest) = (None::<EpisodeStatus>, None::<Pose2D>, f32::NAN);
    // On a terminal, one line redrawn in place (indicatif keeps it below the children's
    // output); otherwise plain lines.
    let bar = tty.then(|| {
        let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template("{msg}") {
            bar.set_style(style);
        }
        bar
    });
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
        if let Ok(Some(s)) = episodes.latest() {
            st = Some(*s);
        }
        if let Ok(Some(p)) = truth.latest() {
            pose = Some(*p);
        }
        if let Ok(Some(s)) = scans.latest() {
            nearest = s
                .ranges
                .iter()
                .copied()
                .filter(|r| r.is_finite() && *r > 0.0)
                .fold(f32::INFINITY, f32::min);
        }
        let Some(s) = st else { continue };
        let dt = last_ticks.0.elapsed().as_secs_f64();
        if dt >= 1.0 {
            rate = (s.ticks.saturating_sub(last_ticks.1)) as f64 / dt;
            last_ticks = (Instant::now(), s.ticks);
        }
        let line = format!(
            "t {:6.1} s | to goal {:5.2} m | v {:4.2} m/s | nearest {:4.2} m | {:5.0} ticks/s | e2e p50 {:.0} us p99 {:.0} us",
            s.sim_time_s,
            s.distance_to_goal_m,
            pose.map_or(0.0, |p| p.v),
            nearest,
            rate,
            s.e2e_p50_us,
            s.e2e_p99_us
        );
        if let Some(bar) = &bar {
            bar.set_message(line);
        } else if last_print.elapsed() >= Duration::from_secs(1)
            && started.elapsed() > Duration::from_millis(500)
        {
            eprintln!("status | {line}");
            last_print = Instant::now();
        }
    }
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
}

/// A temporary file for the trajectory CSV of this run, removed when it drops.
pub fn temp_trajectory_file() -> std::io::Result<tempfile::NamedTempFile> {
    tempfile::Builder::new()
        .prefix("floe-up-")
        .suffix("-trajectory.csv")
        .tempfile()
}
