//! `floe-topic` (run as `floe topic`): list, info, echo, hz, delay and bw on live topics.
//! The commands live in the library; this parses the command line and wires them up.

use std::process::ExitCode;

use clap::Parser;
use floe_runtime::Shutdown;
use floe_topic::cli::{Cli, Command};
use floe_topic::echo::{self, EchoOptions};
use floe_topic::error::Ending;
use floe_topic::list::{self, ListOptions};
use floe_topic::report::{self, StatKind};
use floe_topic::{info, tap};
use shared_types::Namespace;

fn main() -> ExitCode {
    floe_runtime::remote::forward_to_zenoh("topic");
    let cli = Cli::parse();
    let ns = match Namespace::from_arg_or_env(cli.ns.as_deref()) {
        Ok(ns) => ns,
        Err(e) => return fail(e),
    };
    let shutdown = Shutdown::install();
    if !cli.no_idle && !floe_topic::become_idle() {
        eprintln!("floe topic: warning: cannot switch to the idle scheduling class");
    }
    let node = match tap::tap_node("floe-topic", ns) {
        Ok(n) => n,
        Err(e) => return fail(e),
    };
    let result = match cli.command {
        Command::List {
            all_ns,
            rate,
            rate_window,
            json,
        } => {
            let o = ListOptions {
                all_ns,
                rate_window: rate.then_some(rate_window),
                json,
            };
            list::list(&node, ns, &o, &shutdown).map(|()| Ending::Finished)
        }
        Command::Info { topic, json } => {
            info::info(&node, ns, &topic, json).map(|()| Ending::Finished)
        }
        Command::Echo {
            tap,
            count,
            json,
            field,
            raw,
        } => {
            let o = EchoOptions {
                count,
                json,
                field,
                raw,
            };
            echo::echo(&node, ns, &tap, &o, &shutdown)
        }
        Command::Hz(o) => report::stat(&node, ns, &o, StatKind::Hz, &shutdown),
        Command::Delay(o) => report::stat(&node, ns, &o, StatKind::Delay, &shutdown),
        Command::Bw(o) => report::stat(&node, ns, &o, StatKind::Bw, &shutdown),
    };
    let written = floe_runtime::output::finish();
    match result {
        Err(e) => fail(e),
        Ok(_) if let Err(e) = written => fail(format!("cannot write the output: {e}")),
        Ok(Ending::Finished) => ExitCode::SUCCESS,
        Ok(Ending::Interrupted) => ExitCode::from(130),
    }
}

fn fail(e: impl std::fmt::Display) -> ExitCode {
    eprintln!("floe topic: error: {e}");
    ExitCode::FAILURE
}
