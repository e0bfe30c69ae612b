//! `floe-estop` (run as `floe estop`): engage or release the drive's latching e-stop.
//! `floe estop --zenoh ENDPOINT on` sends it to a remote robot through its bridge (it runs
//! `floe-zenoh estop`).

use std::process::ExitCode;

use clap::Parser;
use floe_runtime::control::{EStopArgs, send_control};
use shared_types::{Header, monotonic_ns};

#[derive(Parser, Debug)]
#[command(
    name = "floe estop",
    version,
    about = "Engage or release the latching e-stop of a running stack",
    after_help = "Across the network: floe estop --zenoh tcp/HOST:7447 --ns NS on sends it through the robot's bridge."
)]
struct Args {
    #[command(flatten)]
    estop: EStopArgs,
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
}

fn main() -> ExitCode {
    floe_runtime::remote::forward_to_zenoh("estop");
    let args = Args::parse();
    let sample = args.estop.sample(Header::at(monotonic_ns()));
    let sent = args
        .ns
        .namespace()
        .map_err(|e| e.to_string())
        .and_then(|ns| {
            send_control("floe-estop", ns, &sample, args.estop.hold).map_err(|e| e.to_string())
        });
    match sent {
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
