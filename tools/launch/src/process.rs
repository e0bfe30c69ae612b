//! One child process under floe's control, and the one way to stop several of them.
//!
//! A [`Process`] runs in a process group of its own (so a terminal's Ctrl-C reaches only its
//! parent, and signals reach the child's own children too), is stopped by the kernel
//! (SIGTERM, its parent-death signal) if the thread that started it dies, even by SIGKILL,
//! and is stopped and reaped when it drops. The parent-death signal reaches the child
//! itself, not its own children: a shell should `exec` its last command.
//! [`stop_all`] stops processes the way the supervisor always has: SIGINT in reverse start
//! order, SIGTERM to whatever still runs after the grace period, SIGKILL after the term
//! timeout, then reaping.
//!
//! ```
//! use std::process::{Command, Stdio};
//! use std::time::Duration;
//! use floe_launch::process::{Escalation, ExitDesc, Process, stop_all};
//! let mut echo =
//!     Process::spawn("echo", Command::new("echo").arg("hello").stdout(Stdio::piped())).unwrap();
//! echo.capture_stdout();
//! assert_eq!(echo.wait_timeout(Duration::from_secs(10), None).unwrap(), Some(ExitDesc::Code(0)));
//! assert_eq!(echo.take_stdout_lines()[0].1, "hello");
//! let mut sleeper = Process::spawn("sleep", Command::new("sleep").arg("60")).unwrap();
//! let stopped = stop_all(&mut [&mut sleeper], &Escalation::default(), &mut std::thread::sleep);
//! assert_eq!(stopped.exits, vec![Some(ExitDesc::Signal(2))]); // SIGINT ended it
//! ```

use std::io::BufRead;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use nix::sys::signal::{Signal, killpg};
use nix::unistd::Pid;

/// How long [`stop_all`] waits before escalating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Escalation {
    /// After SIGINT, before SIGTERM.
    pub grace: Duration,
    /// After SIGTERM, before SIGKILL.
    pub term_timeout: Duration,
}

impl Default for Escalation {
    /// The default launch file's: 3 s grace, 2 s term timeout.
    fn default() -> Self {
        Self {
            grace: Duration::from_secs(3),
            term_timeout: Duration::from_secs(2),
        }
    }
}

/// An exit: a code, or the signal that ended it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitDesc {
    Code(i32),
    Signal(i32),
}

impl ExitDesc {
    pub fn of(s: ExitStatus) -> Self {
        use std::os::unix::process::ExitStatusExt;
        match (s.code(), s.signal()) {
            (Some(c), _) => Self::Code(c),
            (None, Some(sig)) => Self::Signal(sig),
            (None, None) => Self::Code(-1),
        }
    }

    pub fn success(self) -> bool {
        self == Self::Code(0)
    }

    /// The exit code, `None` if a signal ended the process.
    pub fn code(self) -> Option<i32> {
        match self {
            Self::Code(c) => Some(c),
            Self::Signal(_) => None,
        }
    }
}

impl std::fmt::Display for ExitDesc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Code(c) => write!(f, "exit {c}"),
            Self::Signal(s) => match Signal::try_from(*s) {
                Ok(sig) => write!(f, "killed by {sig}"),
                Err(_) => write!(f, "killed by signal {s}"),
            },
        }
    }
}

/// What went wrong with a child process.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    #[error("cannot start {name} ({}): {cause}", program.display())]
    Spawn {
        name: String,
        program: PathBuf,
        #[source]
        cause: std::io::Error,
    },
    #[error("cannot wait for {name}: {cause}")]
    Wait {
        name: String,
        #[source]
        cause: std::io::Error,
    },
    #[error("interrupted while waiting for {name}")]
    Interrupted { name: String },
}

/// A started child process; stopped (escalating, see [`stop_all`]) and reaped on drop.
#[derive(Debug)]
pub struct Process {
    name: String,
    child: Child,
    exit: Option<ExitDesc>,
    stdout: Option<Receiver<(Instant, String)>>,
}

impl Process {
    /// Starts `cmd` (stdio as the caller set it) in a process group of its own, with SIGTERM
    /// as its parent-death signal (see the module doc). `name` is for messages and reports.
    pub fn spawn(name: impl Into<String>, cmd: &mut Command) -> Result<Self, ProcessError> {
        let name = name.into();
        cmd.process_group(0);
        // Captured before the fork: in the child, a different parent means this one is gone.
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: the closure runs in the forked child before exec; it calls only prctl(2),
        // getppid(2) and _exit(2), all async-signal-safe, and touches no memory but its copy
        // of `parent`.
        unsafe {
            cmd.pre_exec(move || {
                // When the thread that started it dies (even by SIGKILL), the kernel stops the
                // child instead of letting it run on as an orphan of PID 1.
                if libc::prctl(
                    libc::PR_SET_PDEATHSIG,
                    libc::SIGTERM as libc::c_ulong,
                    0,
                    0,
                    0,
                ) != 0
                {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent may have died between fork and prctl: then no signal comes.
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let child = cmd.spawn().map_err(|cause| ProcessError::Spawn {
            name: name.clone(),
            program: PathBuf::from(cmd.get_program()),
            cause,
        })?;
        Ok(Self {
            name,
            child,
            exit: None,
            stdout: None,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// The child, e.g. to take its piped stdout or stderr.
    pub fn child_mut(&mut self) -> &mut Child {
        &mut self.child
    }

    /// Reads the piped stdout line by line on a thread of its own (so the child never blocks
    /// on a full pipe), each line with the instant it arrived; see
    /// [`take_stdout_lines()`](Self::take_stdout_lines). False if stdout is not piped (or
    /// already taken).
    pub fn capture_stdout(&mut self) -> bool {
        let Some(out) = self.child.stdout.take() else {
            return false;
        };
        let (tx, rx) = channel();
        let spawned = std::thread::Builder::new()
            .name(format!("{}-stdout", self.name))
            .spawn(move || {
                let mut r = std::io::BufReader::new(out);
                let mut buf = Vec::new();
                loop {
                    buf.clear();
                    match r.read_until(b'\n', &mut buf) {
                        Ok(0) | Err(_) => break,
                        Ok(_) => {
                            let line = String::from_utf8_lossy(&buf);
                            let line = line.trim_end_matches(['\n', '\r']).to_string();
                            if tx.send((Instant::now(), line)).is_err() {
                                break;
                            }
                        }
                    }
                }
            });
        self.stdout = spawned.is_ok().then_some(rx);
        self.stdout.is_some()
    }

    /// The captured stdout lines that arrived so far; once the process has exited, every
    /// line up to the end of its output (waiting at most a second for the last ones).
    pub fn take_stdout_lines(&mut self) -> Vec<(Instant, String)> {
        let Some(rx) = &self.stdout else {
            return Vec::new();
        };
        let mut lines: Vec<_> = rx.try_iter().collect();
        if self.exit.is_some() {
            let until = Instant::now() + Duration::from_secs(1);
            loop {
                match rx.recv_timeout(until.saturating_duration_since(Instant::now())) {
                    Ok(l) => lines.push(l),
                    Err(RecvTimeoutError::Disconnected) => {
                        self.stdout = None;
                        break;
                    }
                    Err(RecvTimeoutError::Timeout) => break,
                }
            }
        }
        lines
    }

    /// How it ended, if it has (and was reaped by [`try_wait()`](Self::try_wait) or a wait).
    pub fn exit(&self) -> Option<ExitDesc> {
        self.exit
    }

    /// Reaps the process if it has ended.
    pub fn try_wait(&mut self) -> Result<Option<ExitDesc>, ProcessError> {
        if self.exit.is_none() {
            let status = self.child.try_wait().map_err(|cause| ProcessError::Wait {
                name: self.name.clone(),
                cause,
            })?;
            self.exit = status.map(ExitDesc::of);
        }
        Ok(self.exit)
    }

    /// Waits up to `timeout` for the process to end by itself (polling `interrupt`, if
    /// given, which ends the wait with [`ProcessError::Interrupted`]); `None` if it still runs.
    pub fn wait_timeout(
        &mut self,
        timeout: Duration,
        interrupt: Option<&Shutdown>,
    ) -> Result<Option<ExitDesc>, ProcessError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(e) = self.try_wait()? {
                return Ok(Some(e));
            }
            if interrupt.is_some_and(Shutdown::requested) {
                return Err(ProcessError::Interrupted {
                    name: self.name.clone(),
                });
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            std::thread::sleep(left.min(Duration::from_millis(2)));
        }
    }

    /// Sends `sig` to the process's group, if the process has not been reaped (after reaping
    /// its pid could belong to someone else).
    pub fn signal(&mut self, sig: Signal) {
        if matches!(self.try_wait(), Ok(None)) {
            // The child leads its own process group (process_group(0)): pgid == pid.
            let _ = killpg(Pid::from_raw(self.child.id() as i32), sig);
        }
    }

    /// Stops this one process (see [`stop_all`]) and returns how it ended.
    pub fn stop(&mut self, escalation: &Escalation) -> Option<ExitDesc> {
        stop_all(&mut [self], escalation, &mut std::thread::sleep).exits[0]
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if matches!(self.try_wait(), Ok(None)) {
            self.stop(&Escalation::default());
        }
    }
}

/// How [`stop_all`] went.
#[derive(Debug, Clone, PartialEq)]
pub struct Stopped {
    /// Per process, in the order given: how it ended (`None`: it could not be reaped).
    pub exits: Vec<Option<ExitDesc>>,
    /// The processes that did not stop by SIGINT within the grace period.
    pub escalated: Vec<String>,
}

/// Stops `procs` (given in start order): SIGINT in reverse start order, SIGTERM after
/// `escalation.grace`, SIGKILL after `escalation.term_timeout` (and once more after 5 s),
/// then reaps everything. `idle(d)` is called while waiting, for about `d` (sleep, or drain
/// the processes' output).
pub fn stop_all(
    procs: &mut [&mut Process],
    escalation: &Escalation,
    idle: &mut dyn FnMut(Duration),
) -> Stopped {
    for p in procs.iter_mut().rev() {
        p.signal(Signal::SIGINT);
    }
    let mut escalated = Vec::new();
    for (next, limit) in [
        (Signal::SIGTERM, escalation.grace),
        (Signal::SIGKILL, escalation.term_timeout),
        (Signal::SIGKILL, Duration::from_secs(5)),
    ] {
        let phase_start = Instant::now();
        loop {
            let mut running = false;
            for p in procs.iter_mut() {
                running |= !matches!(p.try_wait(), Ok(Some(_)));
            }
            if !running {
                break;
            }
            if phase_start.elapsed() >= limit {
                for p in procs.iter_mut() {
                    if matches!(p.try_wait(), Ok(None)) {
                        if next == Signal::SIGTERM {
                            escalated.push(p.name.clone());
                        }
                        p.signal(next);
                    }
                }
                break;
            }
            idle(Duration::from_millis(5));
        }
    }
    // Reap anything left (after SIGKILL this returns at once).
    for p in procs.iter_mut() {
        if p.exit.is_none()
            && let Ok(status) = p.child.wait()
        {
            p.exit = Some(ExitDesc::of(status));
        }
    }
    Stopped {
        exits: procs.iter().map(|p| p.exit).collect(),
        escalated,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Stdio;

    #[test]
    fn a_process_ignoring_sigint_is_escalated_to_sigterm() {
        let mut stubborn = Process::spawn(
            "stubborn",
            Command::new("sh")
                .args(["-c", "trap '' INT; echo ready; exec sleep 60"])
                .stdin(Stdio::null())
                .stdout(Stdio::piped()),
        )
        .unwrap();
        // Wait until the shell ignores SIGINT (it says so once the trap is set; an ignored
        // signal stays ignored across exec).
        let out = stubborn.child_mut().stdout.take().unwrap();
        let mut line = String::new();
        std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut line).unwrap();
        assert_eq!(line, "ready\n");
        let mut polite = Process::spawn("polite", Command::new("sleep").arg("60")).unwrap();
        let t = Instant::now();
        let esc = Escalation {
            grace: Duration::from_millis(300),
            term_timeout: Duration::from_secs(2),
        };
        let s = stop_all(
            &mut [&mut polite, &mut stubborn],
            &esc,
            &mut std::thread::sleep,
        );
        assert_eq!(s.escalated, vec!["stubborn".to_string()]);
        assert_eq!(
            s.exits,
            vec![Some(ExitDesc::Signal(2)), Some(ExitDesc::Signal(15))]
        );
        assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
        // A stopped process is not signalled again (its pid may be someone else's now).
        polite.signal(Signal::SIGKILL);
        assert_eq!(polite.exit(), Some(ExitDesc::Signal(2)));
    }

    #[test]
    fn output_is_captured_line_by_line_and_a_missing_program_is_an_error() {
        let mut p = Process::spawn(
            "printer",
            Command::new("sh")
                .args(["-c", "echo one; echo two; exit 3"])
                .stdout(Stdio::piped()),
        )
        .unwrap();
        assert!(p.capture_stdout());
        let exit = p.wait_timeout(Duration::from_secs(10), None).unwrap();
        assert_eq!(exit, Some(ExitDesc::Code(3)));
        let lines: Vec<String> = p.take_stdout_lines().into_iter().map(|l| l.1).collect();
        assert_eq!(lines, ["one", "two"]);
        let e = Process::spawn("nothing", &mut Command::new("/nonexistent/floe-x")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/floe-x"), "{e}");
    }
}
