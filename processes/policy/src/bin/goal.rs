//! `floe-goal` (run as `floe goal`): give a running stack its next goal, or clear it.
//!
//! `floe goal X Y` publishes a goal in the world frame (metres) on the `goal` topic; the
//! policy drives to the newest goal, stops on arrival (with `--hold-at-goal`, as on the
//! robot) and waits for the next. `floe goal --clear` stops the robot where it is.
//! `floe goal --zenoh ENDPOINT X Y` sends it to a remote robot through its bridge (it runs
//! `floe-zenoh goal`).

use std::process::ExitCode;

use clap::Parser;
use floe_runtime::control::{GoalArgs, send_control};
use shared_types::{Header, monotonic_ns};

#[derive(Parser, Debug)]
#[command(
    name = "floe goal",
    version,
    about = "Give a running stack its next goal (world frame, metres), or clear it",
    after_help = "Across the network: floe goal --zenoh tcp/HOST:7447 --ns NS X Y sends it through the robot's bridge."
)]
#[command(allow_negative_numbers = true)]
struct Args {
    #[command(flatten)]
    goal: GoalArgs,
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
}

fn main() -> ExitCode {
    floe_runtime::remote::forward_to_zenoh("goal");
    let args = Args::parse();
    let goal = args.goal.sample(Header::at(monotonic_ns()));
    let sent = args
        .ns
        .namespace()
        .map_err(|e| e.to_string())
        .and_then(|ns| {
            send_control("floe-goal", ns, &goal, args.goal.hold).map_err(|e| e.to_string())
        });
    match sent {
        Ok(s) if s.subscribers > 0 => ExitCode::SUCCESS,
        Ok(_) => {
            eprintln!("floe goal: warning: no floe-policy subscribed to goal in this namespace");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("floe goal: error: {e}");
            ExitCode::FAILURE
        }
    }
}
