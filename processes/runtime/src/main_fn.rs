//! The `main` of a floe process ([`process_main`]) and of a floe tool ([`tool_main`]): install
//! the shutdown handler, run, and print an error as one line `name: error: ...` (the whole
//! `anyhow` chain, `{e:#}`). A process started with `FLOE_MLOCKALL=1` (a launch file's
//! `mlockall = true`) locks its memory at start; a failure is one line, and fatal with
//! `FLOE_RT_REQUIRED=1`.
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
    if let Err(code) = lock_memory_if_asked(name) {
        return code;
    }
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

/// `mlockall(MCL_CURRENT | MCL_FUTURE)` when the supervisor asks (`FLOE_MLOCKALL=1`; it
/// cannot do it for the process, a lock does not survive exec). On failure one line, and a
/// failure status with `FLOE_RT_REQUIRED=1`.
fn lock_memory_if_asked(name: &str) -> Result<(), ExitCode> {
    if std::env::var_os("FLOE_MLOCKALL").is_none_or(|v| v != "1") {
        return Ok(());
    }
    // A finite RLIMIT_MEMLOCK lets mlockall succeed while the process is small and then
    // fails its later mappings (iceoryx2's shared memory) with ENOMEM: refuse it up front
    // unless the limit is unlimited or the process is root (CAP_IPC_LOCK).
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit(2) writes one rlimit into the struct we own; geteuid(2) takes nothing.
    let unlimited = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) } == 0
        && limit.rlim_cur == libc::RLIM_INFINITY;
    // SAFETY: as above.
    let root = unsafe { libc::geteuid() } == 0;
    let e = if !(unlimited || root) {
        std::io::Error::other(format!(
            "RLIMIT_MEMLOCK is {} KiB, not unlimited",
            limit.rlim_cur / 1024
        ))
    } else {
        // SAFETY: mlockall(2) takes flags only and touches no memory of ours.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            return Ok(());
        }
        std::io::Error::last_os_error()
    };
    const HINT: &str = " (needs root or an unlimited RLIMIT_MEMLOCK)";
    if std::env::var_os("FLOE_RT_REQUIRED").is_some_and(|v| v == "1") {
        eprintln!("{name}: error: mlockall refused: {e}{HINT} (rt_required = true)");
        return Err(ExitCode::FAILURE);
    }
    eprintln!("{name}: warning: mlockall refused: {e}{HINT}; runs with its memory unlocked");
    Ok(())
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
