//! `floe-bench` (`floe bench`): see the library documentation.

use std::process::ExitCode;

use clap::Parser;
use floe_bench::cli::Args;
use floe_bench::{ipc, report};
use floe_runtime::Shutdown;

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    if argv.get(1).map(String::as_str) == Some(ipc::ECHO_SUBCOMMAND) {
        let stop = Shutdown::install();
        return match ipc::echo_main(&argv[2..], &stop) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("floe-bench echo peer: error: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let args = match Args::try_parse_from(&argv) {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    // A path that cannot be written fails now, not after minutes of measuring.
    if let Some(path) = &args.out
        && let Err(e) = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(path)
    {
        eprintln!("floe-bench: error: cannot write {}: {e}", path.display());
        return ExitCode::FAILURE;
    }
    if let Some(dir) = &args.plots
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        eprintln!("floe-bench: error: cannot create {}: {e}", dir.display());
        return ExitCode::FAILURE;
    }
    let stop = Shutdown::install();
    let report = match floe_bench::run(&args, &stop) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("floe-bench: error: {e}");
            return if stop.requested() {
                ExitCode::from(130)
            } else {
                ExitCode::FAILURE
            };
        }
    };
    let json = match serde_json::to_string_pretty(&report) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("floe-bench: error: cannot encode the report as JSON: {e}");
            return ExitCode::FAILURE;
        }
    };
    let table = report::render(&report);
    if args.json {
        eprint!("\n{table}");
        floe_runtime::say!("{json}");
    } else {
        floe_runtime::output::print(&table);
    }
    if let Some(path) = &args.out
        && let Err(e) = std::fs::write(path, json + "\n")
    {
        eprintln!("floe-bench: error: cannot write {}: {e}", path.display());
        return ExitCode::FAILURE;
    }
    if let Some(dir) = &args.plots {
        match floe_bench::plots::write(&report, dir) {
            Ok(drawn) => {
                for (path, r) in drawn {
                    eprintln!(
                        "floe-bench: wrote {} ({} x {} px)",
                        path.display(),
                        r.width,
                        r.height
                    );
                }
            }
            Err(e) => {
                eprintln!("floe-bench: error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if let Err(e) = floe_runtime::output::finish() {
        eprintln!("floe-bench: error: cannot write the output: {e}");
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
