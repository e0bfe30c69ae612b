//! # floe-topic: the inspector
//!
//! `floe topic list / info / echo / hz / delay / bw` tap live floe topics without disturbing
//! the stack (see [`tap`]). The binary only parses its command line ([`cli`]) and calls
//! the commands:
//!
//! - [`list`], [`info`], [`echo`] and [`report`] (hz, delay, bw), which fail with an
//!   [`error::CommandError`],
//! - [`follow`]: opening a tap from the command line and polling it.
//!
//! The rest is shared with `floe record`, `floe replay` and `floe map`:
//!
//! - [`codec`]: the JSON form of every sample type (echo, MCAP messages, replay),
//! - [`tap`]: typed and raw taps on topics chosen at run time,
//! - [`stats`]: windowed rate, period, delay and bandwidth statistics,
//! - [`render`]: human-readable output.

pub mod cli;
pub mod codec;
pub mod echo;
pub mod error;
pub mod follow;
pub mod info;
pub mod list;
pub mod render;
pub mod report;
pub mod stats;
pub mod tap;

use std::io::Write;

/// Writes `s` and a newline to stdout and flushes; `false` once stdout is gone, which ends
/// the command: quietly for a closed pipe (`| head`), with an error at exit for anything
/// else (a full disk: [`floe_runtime::output::finish`]).
pub fn out_line(s: &str) -> bool {
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    floe_runtime::output::keep(writeln!(lock, "{s}").and_then(|()| lock.flush()))
}

/// Like [`out_line`], without the newline.
pub fn out(s: &str) -> bool {
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    floe_runtime::output::keep(write!(lock, "{s}").and_then(|()| lock.flush()))
}

/// Puts the calling process's main thread into the idle scheduling class (`SCHED_IDLE` on
/// Linux; elsewhere the lowest `nice` level), so a tap only ever runs on CPU time the stack
/// leaves unused: on a machine with few cores, an inspector that decodes and prints while
/// the stack's processes handle the same scan would otherwise compete with them and add to
/// the stack's latency. Returns whether it worked (unprivileged processes may always lower
/// their priority).
pub fn become_idle() -> bool {
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: plain system call on the calling thread (pid 0) with a valid parameter.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) == 0 }
    }
    #[cfg(not(target_os = "linux"))]
    {
        // SAFETY: plain system call; lowering one's own priority needs no privilege.
        unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, 19) == 0 }
    }
}
