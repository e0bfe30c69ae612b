//! `floe-record` (run as `floe record`): floe topics into an MCAP file Foxglove opens. The
//! recorder lives in the library ([`floe_bag::recorder`]); this parses the command line.
//! `floe record --zenoh ENDPOINT ...` records a remote robot through its bridge (it runs
//! `floe-zenoh record`).

use std::process::ExitCode;

use clap::Parser;
use floe_bag::recorder::{LocalTaps, RecordArgs, run};

#[derive(Parser, Debug)]
#[command(
    name = "floe record",
    version,
    about = "Record floe topics into an MCAP file (JSON messages, Foxglove schemas, lz4 chunks)",
    after_help = "Across the network: floe record --zenoh tcp/HOST:7447 ... records a robot through its bridge.",
    allow_negative_numbers = true
)]
struct Args {
    #[command(flatten)]
    record: RecordArgs,
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
}

fn main() -> ExitCode {
    floe_runtime::remote::forward_to_zenoh("record");
    let args = Args::parse();
    floe_runtime::tool_main("floe record", |shutdown| {
        let ns = args.ns.namespace()?;
        let mut source = LocalTaps::new("floe-record", ns).map_err(anyhow::Error::msg)?;
        run(&args.record, &mut source, shutdown).map_err(anyhow::Error::msg)?;
        Ok(ExitCode::SUCCESS)
    })
}
