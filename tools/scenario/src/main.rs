//! `floe-scenario` (run as `floe scenario`): list, check, show and print scenarios.

use std::path::PathBuf;
use std::process::ExitCode;

use floe_runtime::say;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "floe scenario",
    version,
    about = "List, check, draw and print simulator scenarios"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The built-in scenarios, one line each.
    List {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Validate a scenario and report its size, obstacles, people and shortest path.
    Check {
        /// A built-in name, random:SEED, or a TOML file.
        scenario: String,
        /// Print JSON (name, shortest_path_m, obstacles, people, ...).
        #[arg(long)]
        json: bool,
    },
    /// Draw a scenario (walls, blocks, people and routes, start, goal, shortest path) to a PNG.
    Show {
        /// A built-in name, random:SEED, or a TOML file.
        scenario: String,
        /// Where to write the picture.
        #[arg(short, long, default_value = "world.png")]
        output: PathBuf,
        /// Leave out the shortest path.
        #[arg(long)]
        no_path: bool,
    },
    /// Print a built-in scenario's TOML, to copy and edit.
    Print {
        /// A built-in name.
        name: String,
    },
}

fn fail(e: impl std::fmt::Display) -> ExitCode {
    eprintln!("floe scenario: error: {e}");
    ExitCode::FAILURE
}

fn main() -> ExitCode {
    let code = run(Cli::parse());
    match floe_runtime::output::finish() {
        Ok(()) => code,
        Err(e) => fail(format!("cannot write the output: {e}")),
    }
}

fn run(cli: Cli) -> ExitCode {
    match cli.command {
        Command::List { json } => {
            let rows = floe_scenario::list();
            if json {
                say!("{}", serde_json::to_string(&rows).unwrap_or_default());
            } else {
                let w = rows.iter().map(|r| r.name.len()).max().unwrap_or(0);
                for r in rows {
                    say!("{:w$}  {}", r.name, r.summary);
                }
                say!(
                    "{:w$}  a generated world (any whole-number seed)",
                    "random:SEED"
                );
            }
            ExitCode::SUCCESS
        }
        Command::Check { scenario, json } => match floe_scenario::check(&scenario) {
            Ok(r) if json => {
                say!("{}", serde_json::to_string(&r).unwrap_or_default());
                ExitCode::SUCCESS
            }
            Ok(r) => {
                say!("{}", floe_scenario::render_report(&r));
                ExitCode::SUCCESS
            }
            Err(e) => fail(e),
        },
        Command::Show {
            scenario,
            output,
            no_path,
        } => match floe_scenario::show(&scenario, &output, !no_path) {
            Ok(r) => {
                say!("{}", floe_scenario::render_report(&r));
                say!("picture: {}", output.display());
                ExitCode::SUCCESS
            }
            Err(e) => fail(e),
        },
        Command::Print { name } => match floe_scenario::print(&name) {
            Ok(t) => {
                floe_runtime::output::print(t);
                ExitCode::SUCCESS
            }
            Err(e) => fail(e),
        },
    }
}
