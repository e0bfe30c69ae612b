//! `floe-up` (run as `floe up`): the main job.

/// `println!` that ends quietly when stdout is closed (`floe ... | head`) instead of panicking.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use floe_launch::supervisor::{self, Stream};
use floe_launch::up::{self, UpOptions};
use floe_launch::{DEFAULT_LAUNCH, launch_file};
use floe_runtime::ClockMode;
use floe_sim::EpisodeSummary;
use sim::scenario::Scenario;

#[derive(Parser, Debug)]
#[command(
    name = "floe up",
    version,
    about = "Run the whole floe stack on a scenario and report: outcome, path, latency, a trajectory picture"
)]
struct Args {
    /// A built-in scenario, random:SEED, or a TOML file.
    #[arg(long, default_value = "paper-case1")]
    scenario: String,
    /// `dqn` (the shipped DQN), `ql` (the shipped Q table), `dwa` (classical baseline) or a policy file.
    #[arg(long, default_value = "dqn")]
    policy: String,
    /// realtime or lockstep.
    #[arg(long, default_value = "realtime")]
    clock: ClockMode,
    /// Realtime speed factor (simulated seconds per wall second).
    #[arg(long, default_value_t = 8.0)]
    speed: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Topic namespace (default: $FLOE_NS, else "default").
    #[arg(long)]
    ns: Option<String>,
    /// No live status line and no process output: just the summary.
    #[arg(long)]
    headless: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// Poll (yielding) instead of sleeping on events, in every process.
    #[arg(long)]
    busy_poll: bool,
    /// Where to write the trajectory picture (default: floe-up-SCENARIO-SEED.png).
    #[arg(short, long)]
    output: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let scenario = match Scenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("floe up: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if !(args.speed.is_finite() && args.speed > 0.0) {
        eprintln!(
            "floe up: error: --speed must be positive, got {}",
            args.speed
        );
        return ExitCode::FAILURE;
    }
    let opts = UpOptions {
        scenario: args.scenario.clone(),
        policy: args.policy.clone(),
        clock: args.clock,
        speed: args.speed,
        seed: args.seed,
        ns: args.ns.clone(),
        busy_poll: args.busy_poll,
    };
    let csv_file = match up::temp_trajectory_file() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("floe up: error: cannot create a temporary trajectory file: {e}");
            return ExitCode::FAILURE;
        }
    };
    let csv = csv_file.path().to_path_buf();
    let plan = match launch_file::parse(
        "floe up (embedded launch file)",
        DEFAULT_LAUNCH,
        &up::launch_sets(&opts, &csv),
    ) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("floe up: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let ns = match shared_types::Namespace::new(&plan.namespace) {
        Ok(ns) => ns,
        Err(e) => {
            eprintln!("floe up: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let shutdown = floe_runtime::Shutdown::install();
    let tty = std::io::stderr().is_terminal();
    let status = (!args.headless).then(|| up::StatusLine::start(ns, tty));
    let sup = supervisor::Options {
        color: tty,
        quiet: args.headless,
        stderr_only: true,
    };
    let mut sim_line = None;
    let report = supervisor::run(&plan, &sup, &shutdown, &mut |spec, stream, line| {
        if spec.name == "sim" && stream == Stream::Stdout && !line.trim().is_empty() {
            sim_line = Some(EpisodeSummary::from_json_line(line));
        }
    });
    if let Some(s) = status {
        s.stop();
    }
    let line = match sim_line {
        Some(Ok(line)) => line,
        Some(Err(e)) => {
            eprintln!("{}", report.table());
            eprintln!("floe up: error: {e}");
            return ExitCode::FAILURE;
        }
        None => {
            eprintln!("{}", report.table());
            eprintln!(
                "floe up: error: the simulator reported no episode ({})",
                report.reason()
            );
            return ExitCode::from(report.exit_code().clamp(1, 255) as u8);
        }
    };
    let picture = args.output.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "floe-up-{}-{}.png",
            scenario.name.replace([':', '/'], "-"),
            args.seed
        ))
    });
    let trajectory = up::read_trajectory(&csv).unwrap_or_else(|e| {
        eprintln!("floe up: warning: {e}");
        Vec::new()
    });
    drop(csv_file);
    let drawn = match up::draw(&scenario, &trajectory, &picture) {
        Ok(()) => Some(picture.as_path()),
        Err(e) => {
            eprintln!("floe up: warning: no picture: {e}");
            None
        }
    };
    let summary = up::summarize(&line, &scenario, &args.policy, drawn);
    if !args.headless {
        eprintln!("{}", report.table());
    }
    if args.json {
        say!("{}", serde_json::to_string(&summary).unwrap_or_default());
    } else {
        say!("{}", up::render(&summary));
    }
    ExitCode::from(report.exit_code().clamp(0, 255) as u8)
}
