//! `floe-estop` (run as `floe estop`): engage or release the drive's latching e-stop.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use shared_types::{EStop, FloeNode, Header, Topic, monotonic_ns};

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
    let run = || -> Result<bool, String> {
        if !(args.hold.is_finite() && (0.0..=3600.0).contains(&args.hold)) {
            return Err(format!(
                "--hold must be between 0 and 3600 s, got {}",
                args.hold
            ));
        }
        let ns = args.ns.namespace().map_err(|e| e.to_string())?;
        let node = FloeNode::builder("floe-estop")
            .namespace(ns)
            .create()
            .map_err(|e| e.to_string())?;
        let publisher = node.publisher::<EStop>().map_err(|e| e.to_string())?;
        let header = Header::at(monotonic_ns());
        let sample = match args.command {
            Command::On => EStop::engage(header),
            Command::Off => EStop::release(header),
        };
        publisher.publish(&sample).map_err(|e| e.to_string())?;
        // iceoryx2 delivers a sample (and the history) to a subscriber only once it has
        // connected; keep the publisher alive and connecting for a while.
        let until = Instant::now() + Duration::from_secs_f64(args.hold);
        while Instant::now() < until {
            publisher.update_connections().map_err(|e| e.to_string())?;
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(node
            .port_counts(Topic::EStop)
            .is_some_and(|c| c.subscribers > 0))
    };
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => {
            eprintln!("floe estop: warning: no floe-drive subscribed to estop in this namespace");
            ExitCode::from(3)
        }
        Err(e) => {
            eprintln!("floe estop: error: {e}");
            ExitCode::FAILURE
        }
    }
}
