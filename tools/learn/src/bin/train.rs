//! `floe train`: trains a DQN or a Q table in-process on the sim library. The training
//! lives in the library ([`floe_learn::training`]); this parses the command line and
//! handles Ctrl-C.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;
use floe_learn::train_cli::Args;

fn main() -> ExitCode {
    let args = Args::parse();
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                // A second Ctrl-C: leave at once.
                std::process::exit(130);
            }
        });
    }
    let result = floe_learn::training::run(&args, &stop).map_err(|e| e.to_string());
    let result = result.and_then(|()| {
        floe_runtime::output::finish().map_err(|e| format!("cannot write the output: {e}"))
    });
    match result {
        Ok(()) if stop.load(Ordering::SeqCst) => ExitCode::from(130),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("floe-train: error: {e}");
            ExitCode::FAILURE
        }
    }
}
