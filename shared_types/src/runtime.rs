//! What every floe process loop shares: the clock mode, the waiting strategy, and a
//! shutdown flag set by SIGINT/SIGTERM.
//!
//! Waiting is event-driven by default: [`Waiter::wait`] sleeps on an iceoryx2 [`Listener`]
//! (no allocation, woken by the publisher's notify). `--busy-poll` instead yields the CPU
//! once and returns, for the lowest latency: spinning without yielding collapses when
//! more processes than cores spin.
//!
//! ```
//! use shared_types::runtime::{ClockMode, WaitMode};
//! assert_eq!("lockstep".parse::<ClockMode>().unwrap(), ClockMode::Lockstep);
//! assert!("sometimes".parse::<ClockMode>().is_err());
//! assert_eq!(WaitMode::from_busy_poll(true), WaitMode::BusyPoll);
//! ```

use core::time::Duration;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::ipc::{IpcError, Listener};

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockMode {
    /// The wall clock (times a speed factor).
    Realtime,
    /// Tick k+1 only after the wheel command caused by tick k arrived.
    Lockstep,
}

impl core::str::FromStr for ClockMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "realtime" => Ok(Self::Realtime),
            "lockstep" => Ok(Self::Lockstep),
            other => Err(format!("unknown clock {other:?}: use realtime or lockstep")),
        }
    }
}

impl core::fmt::Display for ClockMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        })
    }
}

/// How a process waits for its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// Sleep on the topic's event until a publisher notifies.
    Event,
    /// Poll, yielding the CPU between polls.
    BusyPoll,
}

impl WaitMode {
    pub fn from_busy_poll(busy: bool) -> Self {
        if busy { Self::BusyPoll } else { Self::Event }
    }
}

/// Waits for new samples on one topic.
#[derive(Debug)]
pub struct Waiter {
    listener: Listener,
    mode: WaitMode,
}

impl Waiter {
    pub fn new(listener: Listener, mode: WaitMode) -> Self {
        Self { listener, mode }
    }

    /// Waits up to `timeout` for a notification (event mode), or yields once (busy-poll).
    /// The caller then polls its subscriber; either way nothing is allocated. A wait cut
    /// short by a signal is no error: the caller checks its [`Shutdown`] flag next.
    pub fn wait(&self, timeout: Duration) -> Result<(), IpcError> {
        match self.mode {
            WaitMode::Event => match self.listener.timed_wait(timeout) {
                Ok(_) | Err(IpcError::Interrupted { .. }) => Ok(()),
                Err(e) => Err(e),
            },
            WaitMode::BusyPoll => {
                // Notifications of one event id coalesce in iceoryx2 (a flag, not a
                // queue), so a poller need not drain them: it only yields the CPU.
                std::thread::yield_now();
                Ok(())
            }
        }
    }
}

/// Set when the process is asked to stop (SIGINT or SIGTERM).
#[derive(Debug, Clone)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// Installs the SIGINT/SIGTERM handler. A second installation in one process (tests)
    /// keeps the first handler and returns a flag that is never set by signals.
    pub fn install() -> Self {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
        Self(flag)
    }

    /// A flag no signal sets (for tests and in-process use).
    pub fn manual() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }

    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// The `main` of a floe process: installs the SIGINT/SIGTERM handler, runs the process,
/// writes its loop statistics to `stats` if asked (also after an error), prints an error
/// as one line `name: error: ...`, and returns the exit status (0 on a clean stop).
pub fn process_main(
    name: &str,
    stats: Option<&std::path::Path>,
    run: impl FnOnce(&Shutdown, &mut crate::alloc_count::LoopStats) -> Result<(), String>,
) -> std::process::ExitCode {
    let shutdown = Shutdown::install();
    let mut loop_stats = crate::alloc_count::LoopStats::new(name);
    let result = run(&shutdown, &mut loop_stats);
    if let Some(path) = stats {
        if let Err(e) = loop_stats.write(path) {
            eprintln!("{name}: error: cannot write {}: {e}", path.display());
        }
    }
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// The `main` of a floe tool that runs until done or interrupted (`floe record`, `floe
/// replay`, `floe map`): installs the SIGINT/SIGTERM handler, runs the tool, and prints an
/// error as one line `name: error: ...` with a failure status.
pub fn tool_main(
    name: &str,
    run: impl FnOnce(&Shutdown) -> Result<std::process::ExitCode, String>,
) -> std::process::ExitCode {
    let shutdown = Shutdown::install();
    run(&shutdown).unwrap_or_else(|e| {
        eprintln!("{name}: error: {e}");
        std::process::ExitCode::FAILURE
    })
}

/// `YYYY-MM-DDTHH:MM:SSZ` (RFC 3339, UTC) of `secs` seconds since the Unix epoch: the
/// stamp reports and policy files carry, without a date crate.
pub fn utc_rfc3339(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// The current wall-clock time as [`utc_rfc3339`] (the epoch if the clock is before it).
pub fn now_utc_rfc3339() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    utc_rfc3339(secs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_civil() {
        assert_eq!(utc_rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_rfc3339(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(utc_rfc3339(4_107_542_399), "2100-02-28T23:59:59Z");
        let now = now_utc_rfc3339();
        assert!(
            now.ends_with('Z') && now.len() == 20 && now.as_str() > "2024",
            "{now}"
        );
    }
}
