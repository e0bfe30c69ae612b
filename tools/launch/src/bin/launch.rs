//! `floe-launch` (run as `floe launch`): the supervisor on any launch file.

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
use floe_launch::{DEFAULT_LAUNCH, launch_file, supervisor};

#[derive(Parser, Debug)]
#[command(name = "floe launch", version, about = "Run a floe launch file under the supervisor")]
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

fn main() -> ExitCode {
    let args = Args::parse();
    if args.print_default {
        {
            use std::io::Write as _;
            let _ = write!(std::io::stdout().lock(), "{DEFAULT_LAUNCH}");
        }
        return ExitCode::SUCCESS;
    }
    let Some(file) = &args.file else {
        return ExitCode::from(2);
    };
    let mut plan = match launch_file::load(file, &args.sets) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("floe launch: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Some(d) = &args.log_dir {
        plan.log_dir = Some(d.clone());
    }
    if args.check {
        let order: Vec<&str> = plan
            .start_order
            .iter()
            .map(|&i| plan.processes[i].name.as_str())
            .collect();
        say!(
            "{}: ok, {} processes, start order: {}",
            plan.name,
            plan.processes.len(),
            order.join(", ")
        );
        return ExitCode::SUCCESS;
    }
    let shutdown = floe_runtime::Shutdown::install();
    let opts = supervisor::Options {
        color: !args.no_color && std::io::stderr().is_terminal(),
        ..supervisor::Options::default()
    };
    let report = supervisor::run(&plan, &opts, &shutdown, &mut |_, _, _| {});
    eprintln!("{}", report.table());
    ExitCode::from(report.exit_code().clamp(0, 255) as u8)
}
