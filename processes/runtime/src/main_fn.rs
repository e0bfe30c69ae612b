//! The `main` of a floe process ([`process_main`]) and of a floe tool ([`tool_main`]): install
//! the shutdown handler, run, and print an error as one line `name: error: ...` (the whole
//! `anyhow` chain, `{e:#}`).
//!
//! ```no_run
//! use floe_runtime::process_main;
//!
//! fn main() -> std::process::ExitCode {
//!     process_main("floe-doc", None, |shutdown, stats| {
//!         stats.start(0);
//!         while !shutdown.requested() {
//!             stats.tick();
//! #           break;
//!         }
//!         stats.stop(0);
//!         Ok(())
//!     })
//! }
//! ```

use std::path::Path;
use std::process::ExitCode;

use shared_types::alloc_count::LoopStats;

use crate::Shutdown;

/// The `main` of a floe process: installs the SIGINT/SIGTERM handler, runs the process,
/// writes its loop statistics to `stats` if asked (also after an error), prints an error
/// as one line `name: error: ...`, and returns the exit status (0 on a clean stop).
pub fn process_main(
    name: &str,
    stats: Option<&Path>,
    run: impl FnOnce(&Shutdown, &mut LoopStats) -> anyhow::Result<()>,
) -> ExitCode {
    let shutdown = Shutdown::install();
    let mut loop_stats = LoopStats::new(name);
    let result = run(&shutdown, &mut loop_stats);
    if let Some(path) = stats
        && let Err(e) = loop_stats.write(path)
    {
        eprintln!("{name}: error: cannot write {}: {e}", path.display());
    }
    match result.and_then(|()| output_written()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Whether everything written to stdout reached it ([`crate::output::finish`]).
fn output_written() -> anyhow::Result<()> {
    crate::output::finish().map_err(|e| anyhow::anyhow!("cannot write the output: {e}"))
}

/// The `main` of a floe tool that runs until done or interrupted (`floe record`, `floe
/// replay`, `floe map`): installs the SIGINT/SIGTERM handler, runs the tool, and prints an
/// error as one line `name: error: ...` with a failure status; so does output that did not
/// reach stdout ([`crate::output`]).
pub fn tool_main(name: &str, run: impl FnOnce(&Shutdown) -> anyhow::Result<ExitCode>) -> ExitCode {
    let shutdown = Shutdown::install();
    let result = run(&shutdown).and_then(|code| output_written().map(|()| code));
    result.unwrap_or_else(|e| {
        eprintln!("{name}: error: {e:#}");
        ExitCode::FAILURE
    })
}
