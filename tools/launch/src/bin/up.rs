//! `floe-up` (run as `floe up`): the main job. The run lives in the library
//! ([`floe_launch::up::run`]); this parses the command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use floe_launch::up::{self, UpDisplay, UpOptions};
use floe_runtime::ClockMode;

#[derive(Parser, Debug)]
#[command(
    name = "floe up",
    version,
    about = "Run the whole floe stack on a scenario and report: outcome, path, latency, a trajectory picture",
    // `--speed -1` is a value out of range, not an unknown flag.
    allow_negative_numbers = true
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
    /// Realtime speed factor (simulated seconds per wall second), 0.001 to 1000.
    #[arg(long, default_value_t = 8.0, value_parser = floe_runtime::speed_factor)]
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
    /// Pin floe-slam alone to the last usable CPU and the other processes to the rest
    /// (busy-polling on two cores: SLAM-lite's far cells then overlap the rest of the tick).
    #[arg(long)]
    pin: bool,
    /// Where to write the trajectory picture (default: floe-up-SCENARIO-SEED.png).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Also serve the stack live to Foxglove (`floe view`) on this address.
    #[arg(long, num_args = 0..=1, default_missing_value = "127.0.0.1:8765", value_name = "ADDR")]
    view: Option<std::net::SocketAddr>,
}

fn main() -> ExitCode {
    let args = match floe_runtime::output::parse_args::<Args>("floe up") {
        Ok(a) => a,
        Err(code) => return code,
    };
    let opts = UpOptions {
        scenario: args.scenario,
        policy: args.policy,
        clock: args.clock,
        speed: args.speed,
        seed: args.seed,
        ns: args.ns,
        busy_poll: args.busy_poll,
        pin: args.pin,
        view: args.view,
    };
    let display = UpDisplay {
        headless: args.headless,
        json: args.json,
        picture: args.output,
    };
    let shutdown = floe_runtime::Shutdown::install();
    match up::run(&opts, &display, &shutdown) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            floe_runtime::output::report_error("floe up", &e);
            ExitCode::from(e.exit_code())
        }
    }
}
