//! `floe-launch` (run as `floe launch`): the supervisor on any launch file.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use floe_launch::{DEFAULT_LAUNCH, launch_file, supervisor};
use floe_runtime::output::{OutputError, print_stderr, print_stdout, report_error, write_text_to};

#[derive(Parser, Debug)]
#[command(
    name = "floe launch",
    version,
    about = "Run a floe launch file under the supervisor",
    allow_negative_numbers = true
)]
struct Args {
    /// The launch file (TOML).
    #[arg(required_unless_present = "print_default")]
    file: Option<PathBuf>,
    /// Override a launch-file variable: --set key=value (repeatable).
    #[arg(long = "set", value_parser = launch_file::parse_set)]
    sets: Vec<(String, String)>,
    /// Print the embedded default launch file (what `floe up` runs) and exit.
    #[arg(long)]
    print_default: bool,
    /// Check the launch file and print the start order; start nothing.
    #[arg(long)]
    check: bool,
    /// Also write each process's output to DIR/<name>.log.
    #[arg(long)]
    log_dir: Option<PathBuf>,
    /// Never colour the process prefixes.
    #[arg(long)]
    no_color: bool,
}

/// What went wrong before or after the run (the run's own outcome is its report).
#[derive(Debug, thiserror::Error)]
enum LaunchError {
    #[error("{0}")]
    File(#[from] floe_runtime::FileError),
    #[error("--log-dir: {0}")]
    LogDir(String),
    #[error("{0}")]
    Output(#[from] OutputError),
}

fn main() -> ExitCode {
    let args = match floe_runtime::output::parse_args::<Args>("floe launch") {
        Ok(a) => a,
        Err(code) => return code,
    };
    match launch(&args) {
        Ok(code) => code,
        Err(e) => {
            report_error("floe launch", &e);
            ExitCode::FAILURE
        }
    }
}

fn launch(args: &Args) -> Result<ExitCode, LaunchError> {
    if args.print_default {
        write_text_to(&mut std::io::stdout().lock(), "stdout", DEFAULT_LAUNCH)?;
        return Ok(ExitCode::SUCCESS);
    }
    let Some(file) = &args.file else {
        return Ok(ExitCode::from(2));
    };
    let mut plan = launch_file::load(file, &args.sets)?;
    if let Some(d) = &args.log_dir {
        launch_file::check_log_dir(d)
            .and_then(|()| {
                launch_file::check_log_files(d, plan.processes.iter().map(|p| p.name.as_str()))
            })
            .map_err(LaunchError::LogDir)?;
        plan.log_dir = Some(d.clone());
    }
    if args.check {
        let order: Vec<&str> = plan
            .start_order
            .iter()
            .map(|&i| plan.processes[i].name.as_str())
            .collect();
        print_stdout(&format!(
            "{}: ok, {} processes, start order: {}",
            plan.name,
            plan.processes.len(),
            order.join(", ")
        ))?;
        return Ok(ExitCode::SUCCESS);
    }
    let shutdown = floe_runtime::Shutdown::install();
    let opts = supervisor::Options {
        color: !args.no_color && std::io::stderr().is_terminal(),
        ..supervisor::Options::default()
    };
    let report = supervisor::run(&plan, &opts, &shutdown, &mut |_, _, _| {});
    match report.outcome {
        // nothing ran: the reason alone
        supervisor::RunOutcome::NamespaceInUse { .. } => {
            print_stderr(&format!("floe launch: error: {}", report.reason()))?
        }
        _ => print_stderr(&report.table())?,
    }
    Ok(ExitCode::from(report.exit_code().clamp(0, 255) as u8))
}
