//! `floe-goal` (run as `floe goal`): give a running stack its next goal, or clear it.
//!
//! `floe goal X Y` publishes a goal in the world frame (metres) on the `goal` topic; the
//! policy drives to the newest goal, stops on arrival (with `--hold-at-goal`, as on the
//! robot) and waits for the next. `floe goal --clear` stops the robot where it is.

use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use floe_runtime::control::send_control;
use shared_types::{Goal, Header, monotonic_ns};

/// Largest coordinate accepted, metres: far beyond any map floe builds, small enough that
/// no arithmetic on it overflows into infinity.
const MAX_COORDINATE_M: f64 = 1.0e6;

#[derive(Parser, Debug)]
#[command(
    name = "floe goal",
    version,
    about = "Give a running stack its next goal (world frame, metres), or clear it"
)]
#[command(allow_negative_numbers = true)]
struct Args {
    /// Goal x, metres.
    #[arg(required_unless_present = "clear", value_parser = coordinate)]
    x: Option<f64>,
    /// Goal y, metres.
    #[arg(required_unless_present = "clear", value_parser = coordinate)]
    y: Option<f64>,
    /// No goal: the robot stops where it is and waits for the next one.
    #[arg(long, conflicts_with_all = ["x", "y"])]
    clear: bool,
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
    /// Keep the publisher up this long so late subscribers get it too, seconds.
    #[arg(long, default_value = "1", value_parser = floe_runtime::seconds)]
    hold: Duration,
}

/// A finite coordinate within +-[`MAX_COORDINATE_M`].
fn coordinate(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !v.is_finite() {
        return Err(format!(
            "{s:?} is not finite: a goal needs finite coordinates"
        ));
    }
    if v.abs() > MAX_COORDINATE_M {
        return Err(format!("{v} m is beyond +-{MAX_COORDINATE_M} m"));
    }
    Ok(v)
}

fn main() -> ExitCode {
    let args = Args::parse();
    let header = Header::at(monotonic_ns());
    let goal = match (args.clear, args.x, args.y) {
        (false, Some(x), Some(y)) => Goal::at(header, x, y),
        _ => Goal::cleared(header),
    };
    let sent = args
        .ns
        .namespace()
        .map_err(|e| e.to_string())
        .and_then(|ns| send_control("floe-goal", ns, &goal, args.hold).map_err(|e| e.to_string()));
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
