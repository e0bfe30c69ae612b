//! `floe up`: the main job. The embedded launch file on a scenario, a live status line
//! while it runs, and at the end the outcome, path length against the shortest feasible
//! path, simulated time, clearance, latency, and a PNG of the trajectory over the world.
//!
//! ```
//! use floe_launch::up::{UpOptions, launch_sets};
//! let sets = launch_sets(&UpOptions { speed: 4.0, ..UpOptions::default() }, "/tmp/t.csv".as_ref());
//! assert!(sets.contains(&("speed".to_string(), "4".to_string())));
//! ```

use std::io::IsTerminal;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use floe_runtime::{ClockMode, Shutdown};
use floe_runtime::{FileError, MAX_SPEED, MIN_SPEED};
use floe_sim::summary::SummaryError;
use floe_sim::{EpisodeSummary, LatencySummary};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use shared_types::{EpisodeStatus, FloeNode, LaserScan, Namespace, NamespaceError, Pose2D, Topic};
use sim::episode::Outcome;
use sim::geometry::Vec2;
use sim::scenario::Scenario;

use crate::supervisor::RunOutcome;
use floe_runtime::output::{OutputError, print_stderr, print_stdout};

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
    /// floe-slam alone on one CPU, the other processes on the rest (`--pin`, see
    /// [`crate::rt::Pinning`]).
    pub pin: bool,
    /// Start `floe view` with the stack, listening on this address (`--view`).
    pub view: Option<std::net::SocketAddr>,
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
            pin: false,
            view: None,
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

/// Pins the processes of `plan` as `pinning` lays them out, except those the launch file
/// pins itself.
pub fn pin(plan: &mut crate::launch_file::LaunchPlan, pinning: &crate::rt::Pinning) {
    for p in &mut plan.processes {
        if p.rt.cpu_affinity.is_empty() {
            p.rt.cpu_affinity = pinning.cpus_of(&p.name).to_vec();
        }
    }
}

/// The URL a Foxglove client opens for a view bound to `bind`.
pub fn view_url(bind: std::net::SocketAddr) -> String {
    let host = if bind.ip().is_unspecified() {
        "localhost".to_string()
    } else {
        bind.ip().to_string()
    };
    format!("ws://{host}:{}", bind.port())
}

/// Adds `floe view` to `plan`: a process like any other of the launch file, not critical
/// (the stack runs on if it fails), started after the others.
pub fn add_view(
    plan: &mut crate::launch_file::LaunchPlan,
    bind: std::net::SocketAddr,
    scenario: &str,
) -> Result<(), UpError> {
    let binary = crate::launch_file::resolve_binary("floe-view").ok_or(UpError::NoViewBinary)?;
    let Some(template) = plan.processes.first().cloned() else {
        return Ok(());
    };
    let after: Vec<usize> = (0..plan.processes.len()).collect();
    plan.processes.push(crate::launch_file::ProcessSpec {
        name: "view".into(),
        binary,
        args: vec![
            "--ns".into(),
            plan.namespace.clone(),
            "--bind".into(),
            bind.to_string(),
            "--scenario".into(),
            scenario.into(),
        ],
        restart: crate::launch_file::Restart::OnFailure,
        max_restarts: 3,
        critical: false,
        after,
        ready_topics: Vec::new(),
        rt: Default::default(),
        ..template
    });
    plan.start_order.push(plan.processes.len() - 1);
    Ok(())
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
    /// Whether the episode ended in a collision (an episode ends at its first).
    pub collided: bool,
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
        collided: episode.outcome == Outcome::Collision,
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
        "  collided      {}   min clearance {:.3} m\n",
        if u.collided { "yes" } else { "no" },
        u.min_clearance_m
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

/// Draws the episode: the trajectory (blue) and the shortest feasible path (green, dashed)
/// over the world, titled with the scenario, policy, seed and outcome, with metre axes and a
/// legend. Returns what was drawn.
pub fn draw(
    s: &Scenario,
    summary: &UpSummary,
    trajectory: &[Vec2],
    out: &Path,
) -> Result<viz::Rendered, viz::VizError> {
    let mut pic = viz::Picture::of_scenario(s, 80.0);
    let mut legend = Vec::new();
    if trajectory.len() >= 2 {
        legend.push(viz::LegendEntry::line(
            format!(
                "trajectory ({}, {:.2} m)",
                summary.policy, summary.path_length_m
            ),
            viz::Rgba::BLUE,
            3.0,
        ));
    }
    if let Some(p) = sim::path::shortest_path(s) {
        pic.dashed_path(&p.points, viz::Rgba::GREEN, 2.0);
        legend.push(viz::LegendEntry::dashed(
            format!("shortest feasible path ({:.2} m)", p.length_m),
            viz::Rgba::GREEN,
            2.0,
        ));
    }
    pic.path(trajectory, viz::Rgba::BLUE, 3.0);
    if let Some(last) = trajectory.last() {
        pic.disc(*last, 0.08, viz::Rgba::BLUE, None);
        legend.push(viz::LegendEntry::new(
            "where the episode ended",
            viz::Mark::Disc {
                fill: viz::Rgba::BLUE,
                outline: None,
            },
        ));
    }
    legend.extend(viz::scenario_legend(s));
    let ratio = summary
        .path_ratio
        .map_or(String::new(), |r| format!(", path ratio {r:.3}"));
    viz::WorldFigure::new(
        &pic,
        format!(
            "floe up: {} on {}, seed {}",
            summary.policy, summary.scenario, summary.seed
        ),
    )
    .subtitle(format!(
        "{} after {:.1} s simulated, path {:.2} m{ratio}, closest approach {:.2} m",
        summary.outcome.as_str(),
        summary.sim_time_s,
        summary.path_length_m,
        summary.min_clearance_m
    ))
    .legend(legend)
    .save(out)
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
            // The status line is best effort: a full stderr is reported by the final table.
            let _ = writeln!(std::io::stderr().lock(), "status | {line}");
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

/// How `floe up` shows its run (its output flags).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct UpDisplay {
    /// No live status line and no process output: just the summary.
    pub headless: bool,
    /// The summary as JSON on stdout.
    pub json: bool,
    /// Where to write the trajectory picture (default: [`default_picture`]).
    pub picture: Option<PathBuf>,
}

/// Why `floe up` failed, each variant worded as it prints after `floe up: error: `.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UpError {
    /// The scenario could not be loaded.
    #[error("{0}")]
    Scenario(FileError),
    /// `--speed` out of [`MIN_SPEED`] ..= [`MAX_SPEED`].
    #[error("--speed must be from {MIN_SPEED} to {MAX_SPEED} times real time, got {0}")]
    Speed(f64),
    /// The policy does not load (as floe-policy would load it).
    #[error("{0}")]
    Policy(#[from] floe_policy::file::PolicyFileError),
    /// `--pin` on a machine (or cpuset) with fewer than two CPUs.
    #[error("--pin needs two usable CPUs; this process may use {usable}")]
    PinNeedsTwoCpus { usable: usize },
    /// The scenario loads but floe-slam would refuse it.
    #[error(
        "scenario {scenario}: no collision-free route from start to goal for the robot's footprint (`floe scenario show` draws it)"
    )]
    NoRoute { scenario: String },
    #[error("scenario {scenario}: floe-slam refuses it: {cause}")]
    ScenarioRefused {
        scenario: String,
        cause: floe_slam::ConfigError,
    },
    /// The stack could not come up (a process ended for good, never became ready, did not
    /// start): the supervisor's reason, with the failing process's last stderr line.
    #[error("{reason}")]
    Stack {
        /// Why the stack stopped.
        reason: String,
        /// The supervisor's exit code.
        exit_code: i32,
    },
    /// The summary (or the table) could not be printed.
    #[error("{0}")]
    Output(#[from] OutputError),
    /// The temporary trajectory file could not be created.
    #[error("cannot create a temporary trajectory file: {0}")]
    TrajectoryFile(std::io::Error),
    /// The embedded launch file did not take the settings.
    #[error("{0}")]
    LaunchFile(FileError),
    /// The namespace is not valid.
    #[error("{0}")]
    Namespace(#[from] NamespaceError),
    /// The simulator's episode line could not be read.
    #[error("{0}")]
    Episode(#[from] SummaryError),
    /// The simulator ended without an episode line.
    /// `--view` without a `floe-view` binary next to `floe-up` or on PATH.
    #[error("--view: no floe-view binary next to floe-up or on PATH (cargo build -p floe-view)")]
    NoViewBinary,
    #[error("the simulator reported no episode ({reason})")]
    NoEpisode {
        /// Why the stack stopped.
        reason: String,
        /// The supervisor's exit code.
        exit_code: i32,
    },
}

impl UpError {
    /// The process's exit code for this failure: the supervisor's when the stack ran
    /// without an episode, else 1.
    pub fn exit_code(&self) -> u8 {
        match self {
            UpError::NoEpisode { exit_code, .. } | UpError::Stack { exit_code, .. } => {
                (*exit_code).clamp(1, 255) as u8
            }
            _ => 1,
        }
    }
}

/// Checks `--speed`: [`MIN_SPEED`] ..= [`MAX_SPEED`] (what the flag's parser,
/// [`floe_runtime::speed_factor`], accepts).
pub fn check_speed(speed: f64) -> Result<(), UpError> {
    if speed.is_finite() && (MIN_SPEED..=MAX_SPEED).contains(&speed) {
        Ok(())
    } else {
        Err(UpError::Speed(speed))
    }
}

/// The default picture file: `floe-up-SCENARIO-SEED.png`, the scenario name made a file
/// name.
pub fn default_picture(scenario: &Scenario, seed: u64) -> PathBuf {
    PathBuf::from(format!(
        "floe-up-{}-{}.png",
        scenario.name.replace([':', '/'], "-"),
        seed
    ))
}

/// Checks what `floe up` would start the processes with, with the calls the processes make
/// themselves: the scenario loads (and floe-slam takes it), the policy loads. So a bad
/// argument is one error line before anything starts, not a process failing three times.
pub fn check_options(opts: &UpOptions) -> Result<Scenario, UpError> {
    let scenario = Scenario::load(&opts.scenario).map_err(UpError::Scenario)?;
    check_speed(opts.speed)?;
    floe_slam::Slam::new(
        floe_slam::SlamConfig::default(),
        scenario.lidar,
        scenario.robot,
        scenario.start,
    )
    .map_err(|cause| UpError::ScenarioRefused {
        scenario: opts.scenario.clone(),
        cause,
    })?;
    floe_policy::load_policy(&opts.policy)?;
    // As `floe scenario check` and `floe eval`: an episode that cannot reach its goal is
    // refused, not run to its timeout.
    if sim::path::shortest_path(&scenario).is_none() {
        return Err(UpError::NoRoute {
            scenario: opts.scenario.clone(),
        });
    }
    Ok(scenario)
}

/// Runs `floe up`: the embedded launch file on `opts`, the status line, the summary table on
/// stderr, the trajectory picture and the summary. Returns the exit code (the supervisor's).
pub fn run(opts: &UpOptions, display: &UpDisplay, shutdown: &Shutdown) -> Result<u8, UpError> {
    let scenario = check_options(opts)?;
    let csv_file = temp_trajectory_file().map_err(UpError::TrajectoryFile)?;
    let csv = csv_file.path().to_path_buf();
    let plan = crate::launch_file::parse(
        "floe up (embedded launch file)",
        crate::DEFAULT_LAUNCH,
        &launch_sets(opts, &csv),
    )
    .map_err(UpError::LaunchFile)?;
    let ns = Namespace::new(&plan.namespace)?;
    let mut plan = plan;
    if opts.pin {
        let cpus = crate::rt::usable_cpus();
        let pinning = crate::rt::Pinning::for_cpus(&cpus)
            .ok_or(UpError::PinNeedsTwoCpus { usable: cpus.len() })?;
        pin(&mut plan, &pinning);
    }
    if let Some(bind) = opts.view {
        add_view(&mut plan, bind, &opts.scenario)?;
        print_stderr(&format!(
            "floe up: live view at {} (Foxglove: Open connection -> Foxglove WebSocket -> this URL)",
            view_url(bind)
        ))?;
    }
    let tty = std::io::stderr().is_terminal();
    let status = (!display.headless).then(|| StatusLine::start(ns, tty));
    let sup = crate::supervisor::Options {
        color: tty,
        quiet: display.headless,
        stderr_only: true,
    };
    let mut sim_line = None;
    let report = crate::supervisor::run(&plan, &sup, shutdown, &mut |spec, stream, line| {
        if spec.name == "sim"
            && stream == crate::supervisor::Stream::Stdout
            && !line.trim().is_empty()
        {
            sim_line = Some(EpisodeSummary::from_json_line(line));
        }
    });
    if let Some(s) = status {
        s.stop();
    }
    let line = match sim_line {
        Some(Ok(line)) => line,
        Some(Err(e)) => {
            print_stderr(&report.table())?;
            return Err(e.into());
        }
        None => {
            // Nothing ran when the namespace was in use: the error line says it all.
            if !matches!(report.outcome, RunOutcome::NamespaceInUse { .. }) {
                print_stderr(&report.table())?;
            }
            let (reason, exit_code) = (report.reason(), report.exit_code());
            return Err(match report.outcome {
                RunOutcome::CriticalExited { .. }
                | RunOutcome::AllExited
                | RunOutcome::Interrupted => UpError::NoEpisode { reason, exit_code },
                _ => UpError::Stack { reason, exit_code },
            });
        }
    };
    let picture = display
        .picture
        .clone()
        .unwrap_or_else(|| default_picture(&scenario, opts.seed));
    let trajectory = match read_trajectory(&csv) {
        Ok(t) => t,
        Err(e) => {
            print_stderr(&format!("floe up: warning: {e}"))?;
            Vec::new()
        }
    };
    drop(csv_file);
    let mut summary = summarize(&line, &scenario, &opts.policy, None);
    match draw(&scenario, &summary, &trajectory, &picture) {
        Ok(_) => summary.picture = Some(picture.display().to_string()),
        Err(e) => print_stderr(&format!("floe up: warning: no picture: {e}"))?,
    }
    if !display.headless {
        print_stderr(&report.table())?;
    }
    if display.json {
        // An UpSummary is plain numbers and strings: it always serializes.
        print_stdout(&serde_json::to_string(&summary).unwrap_or_default())?;
    } else {
        print_stdout(&render(&summary))?;
    }
    Ok(report.exit_code().clamp(0, 255) as u8)
}

#[cfg(test)]
mod run_tests {
    use super::*;

    #[test]
    fn pinning_puts_slam_alone_and_keeps_what_the_file_pins() {
        let text = r#"
[launch]
name = "pinned"
[[process]]
name = "slam"
binary = "sh"
[[process]]
name = "policy"
binary = "sh"
[[process]]
name = "sim"
binary = "sh"
"#;
        let mut plan = crate::launch_file::parse("pinned.toml", text, &[]).unwrap();
        let policy = plan
            .processes
            .iter()
            .position(|p| p.name == "policy")
            .unwrap();
        plan.processes[policy].rt.cpu_affinity = vec![5];
        let pinning = crate::rt::Pinning::for_cpus(&[0, 1]).unwrap();
        pin(&mut plan, &pinning);
        for p in &plan.processes {
            let expected: &[u16] = match p.name.as_str() {
                "slam" => &[1],
                "policy" => &[5],
                _ => &[0],
            };
            assert_eq!(p.rt.cpu_affinity, expected, "{}", p.name);
        }
        assert_eq!(
            UpError::PinNeedsTwoCpus { usable: 1 }.to_string(),
            "--pin needs two usable CPUs; this process may use 1"
        );
    }

    #[test]
    fn the_picture_says_what_it_shows() {
        let s = Scenario::load("paper-case1").unwrap();
        let episode = EpisodeSummary::from_json_line(
            r#"{"scenario":"paper-case1","episode":0,"seed":3,"outcome":"goal","path_length_m":15.2,"sim_time_s":101.0,"ticks":1010,"min_clearance_m":0.3,"final_distance_to_goal_m":0.2,"e2e_latency_us":{"p50":1.0,"p99":2.0,"max":3.0},"e2e_samples":10}"#,
        )
        .unwrap();
        let summary = summarize(&episode, &s, "dqn", None);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("up.png");
        let trajectory = [s.start.position(), Vec2::new(6.0, 6.0), s.goal];
        let r = draw(&s, &summary, &trajectory, &out).unwrap();
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(viz::png_size(&bytes), Some((r.width, r.height)));
        assert_eq!(r.legend[0], "trajectory (dqn, 15.20 m)");
        assert!(
            r.legend[1].starts_with("shortest feasible path ("),
            "{:?}",
            r.legend
        );
        assert_eq!(r.legend[2], "where the episode ended");
        assert!(
            r.legend.contains(&"person's route".to_string()),
            "{:?}",
            r.legend
        );
    }

    #[test]
    fn speed_must_be_in_range() {
        assert!(check_speed(8.0).is_ok());
        assert!(check_speed(1e-3).is_ok() && check_speed(1e3).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-300, 1e9, 1000.5] {
            assert!(matches!(check_speed(bad), Err(UpError::Speed(_))), "{bad}");
        }
        assert_eq!(
            UpError::Speed(0.0).to_string(),
            "--speed must be from 0.001 to 1000 times real time, got 0"
        );
    }

    #[test]
    fn exit_codes() {
        assert_eq!(UpError::Speed(0.0).exit_code(), 1);
        let e = |exit_code| UpError::NoEpisode {
            reason: "x".into(),
            exit_code,
        };
        assert_eq!(
            (e(0).exit_code(), e(7).exit_code(), e(300).exit_code()),
            (1, 7, 255)
        );
        assert_eq!(e(7).to_string(), "the simulator reported no episode (x)");
    }

    #[test]
    fn the_default_picture_names_scenario_and_seed() {
        let s = Scenario::load("paper-case1").unwrap();
        assert_eq!(
            default_picture(&s, 3),
            PathBuf::from("floe-up-paper-case1-3.png")
        );
        let r = Scenario::load("random:5").unwrap();
        let p = default_picture(&r, 0);
        assert!(!p.to_string_lossy().contains(':'), "{p:?}");
    }
}
