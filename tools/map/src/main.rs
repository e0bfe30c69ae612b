//! `floe-map` (run as `floe map`): the SLAM-lite grid, the robot, its candidate
//! trajectories and the goal, as a PNG (`-o`) or a live text view in the terminal.
//! The tool lives in the library ([`floe_map::run`]); this parses the command line.

use std::process::ExitCode;

use clap::Parser;
use floe_map::cli::Args;

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::tool_main("floe map", |shutdown| {
        // The message alone, as the tool has always printed it (no cause chain).
        floe_map::run::run(&args, shutdown).map_err(|e| anyhow::Error::msg(e.to_string()))
    })
}
