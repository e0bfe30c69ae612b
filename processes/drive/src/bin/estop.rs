//! `floe-estop` (run as `floe estop`): engage or release the drive's latching e-stop.

use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use floe_runtime::control::{ControlSent, send_control};
use shared_types::{EStop, Header, monotonic_ns};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Command {
    /// Stop the wheels now and hold them until released.
    On,
    /// Release the e-stop.
    Off,
}

#[derive(Parser, Debug)]
#[command(
    name = "floe estop",
    version,
    about = "Engage or release the latching e-stop of a running stack"
)]
struct Args {
    command: Command,
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
    /// Keep the publisher up this long so late subscribers get it too, seconds.
    #[arg(long, default_value_t = 1.0, value_parser = floe_runtime::seconds_f64, allow_negative_numbers = true)]
    hold: f64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let run = || -> Result<ControlSent, String> {
        if !(args.hold.is_finite() && (0.0..=3600.0).contains(&args.hold)) {
            return Err(format!(
                "--hold must be between 0 and 3600 s, got {}",
                args.hold
            ));
        }
        let ns = args.ns.namespace().map_err(|e| e.to_string())?;
        let header = Header::at(monotonic_ns());
        let sample = match args.command {
            Command::On => EStop::engage(header),
            Command::Off => EStop::release(header),
        };
        let hold = Duration::from_secs_f64(args.hold);
        send_control("floe-estop", ns, &sample, hold).map_err(|e| e.to_string())
    };
    match run() {
        Ok(sent) if sent.subscribers > 0 => ExitCode::SUCCESS,
        Ok(_) => {
            eprintln!("floe estop: warning: no floe-drive subscribed to estop in this namespace");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("floe estop: error: {e}");
            ExitCode::FAILURE
        }
    }
}
