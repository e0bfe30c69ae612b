//! Real-time settings of one process (a launch file's `cpu_affinity`, `sched`, `mlockall`
//! and `rt_required`), applied to the child as it starts, and what came of them.
//!
//! CPU affinity and the scheduling class are set in the forked child before it executes
//! the program (a `pre_exec` hook), not from the parent on the child's pid after the
//! spawn: `sched_setaffinity`/`sched_setscheduler` on a pid change that one thread only,
//! and by the time the spawn returns the program already runs and may have started threads
//! that would keep the old settings. Set before `exec`, every thread the program ever has
//! inherits them. The child tells the parent what the kernel said through a pipe (one
//! record, written before `exec`), so a refusal is reported with the setting and the OS
//! reason; with `rt_required` the child does not run the program at all.
//!
//! `mlockall` does not survive `exec`, so the program locks its own memory: the child gets
//! `FLOE_MLOCKALL=1` (and `FLOE_RT_REQUIRED=1` or `0`), which `floe_runtime::process_main`
//! acts on at start.
//!
//! ```
//! use std::process::Command;
//! use floe_launch::rt::{Policy, RtSettings, Sched, spawn};
//! let settings = RtSettings {
//!     cpu_affinity: vec![0],
//!     sched: Some(Sched { policy: Policy::Other, priority: 0 }),
//!     ..RtSettings::default()
//! };
//! let (p, outcome) = spawn("pinned", &mut Command::new("true"), &settings).unwrap();
//! assert!(outcome.refused.is_empty(), "{}", outcome.line("pinned"));
//! assert_eq!(outcome.applied, ["cpu_affinity = [0]", "sched = other"]);
//! assert_eq!(outcome.line("pinned"), "floe launch: pinned: applied cpu_affinity = [0], sched = other");
//! // No process only when a required setting was refused.
//! let mut p = p.unwrap();
//! p.wait_timeout(std::time::Duration::from_secs(10), None).unwrap();
//! ```

use std::io::Read;
use std::os::fd::AsRawFd;
use std::os::unix::process::CommandExt;
use std::process::Command;

use crate::process::{Process, ProcessError};

/// CPU indices must be below this (the size of the kernel interface's `cpu_set_t`).
pub const MAX_CPUS: u16 = 1024;

/// The environment variable that asks a floe process to lock its memory at start.
pub const MLOCKALL_ENV: &str = "FLOE_MLOCKALL";
/// The environment variable that makes a floe process's failed `mlockall` fatal.
pub const RT_REQUIRED_ENV: &str = "FLOE_RT_REQUIRED";

/// A scheduling policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// `SCHED_FIFO`: real-time, runs until it blocks or a higher priority runs.
    Fifo,
    /// `SCHED_RR`: real-time, round-robin among equal priorities.
    RoundRobin,
    /// `SCHED_OTHER`: the normal time-sharing class.
    Other,
}

impl Policy {
    /// Every policy's launch-file name, for messages.
    pub const NAMES: &'static str = "fifo, rr, other";

    /// `fifo`, `rr` or `other`, as in launch files.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Fifo => "fifo",
            Policy::RoundRobin => "rr",
            Policy::Other => "other",
        }
    }

    /// The policy named `name` in a launch file.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "fifo" => Some(Policy::Fifo),
            "rr" => Some(Policy::RoundRobin),
            "other" => Some(Policy::Other),
            _ => None,
        }
    }

    /// Whether it is a real-time policy (priority 1..=99).
    pub fn is_realtime(self) -> bool {
        self != Policy::Other
    }

    fn raw(self) -> libc::c_int {
        match self {
            Policy::Fifo => libc::SCHED_FIFO,
            Policy::RoundRobin => libc::SCHED_RR,
            Policy::Other => libc::SCHED_OTHER,
        }
    }
}

/// A scheduling class: policy and priority (1..=99 for fifo and rr, 0 for other).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sched {
    pub policy: Policy,
    pub priority: u8,
}

impl std::fmt::Display for Sched {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.policy.is_realtime() {
            write!(f, "{} {}", self.policy.name(), self.priority)
        } else {
            f.write_str(self.policy.name())
        }
    }
}

/// A process's real-time settings, as checked by [`crate::launch_file`].
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RtSettings {
    /// The CPUs it may run on, each below [`MAX_CPUS`], no duplicates; empty: any.
    pub cpu_affinity: Vec<u16>,
    pub sched: Option<Sched>,
    /// Lock its memory (done by the program itself, see the module doc).
    pub mlockall: bool,
    /// A refusal by the system stops the stack instead of being a warning.
    pub required: bool,
}

impl RtSettings {
    /// Whether there is nothing to apply.
    pub fn is_empty(&self) -> bool {
        self.cpu_affinity.is_empty() && self.sched.is_none() && !self.mlockall
    }

    fn affinity_text(&self) -> String {
        let cpus: Vec<String> = self.cpu_affinity.iter().map(u16::to_string).collect();
        format!("cpu_affinity = [{}]", cpus.join(", "))
    }
}

/// The CPUs this process may run on (its affinity mask, in increasing order); empty if the
/// kernel does not say.
pub fn usable_cpus() -> Vec<u16> {
    let Ok(set) = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0)) else {
        return Vec::new();
    };
    (0..MAX_CPUS)
        .filter(|&cpu| set.is_set(usize::from(cpu)).unwrap_or(false))
        .collect()
}

/// A layout of the floe stack on CPUs: floe-slam alone on one CPU, the other processes on
/// the rest (`floe up --pin`, `floe bench`'s pinned runs). Busy-polling, more processes
/// than cores share them by yielding; SLAM-lite traces its far cells after it sent the
/// trajectory values, without yielding, so a peer that shares its CPU waits for that
/// tracing when its input arrives. Alone on a CPU, the tracing overlaps the policy, the
/// drive and the simulator instead.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Pinning {
    pub slam: Vec<u16>,
    pub others: Vec<u16>,
}

impl Pinning {
    /// floe-slam on the last of `cpus`, the others on the rest; `None` under two CPUs.
    pub fn for_cpus(cpus: &[u16]) -> Option<Self> {
        let (last, rest) = cpus.split_last()?;
        (!rest.is_empty()).then(|| Self {
            slam: vec![*last],
            others: rest.to_vec(),
        })
    }

    /// The CPUs of the process named `name` in the launch file (`slam`, or any other).
    pub fn cpus_of(&self, name: &str) -> &[u16] {
        if name == "slam" {
            &self.slam
        } else {
            &self.others
        }
    }

    /// E.g. `floe-slam on CPU 1, floe-sim, floe-drive and floe-policy on CPU 0`.
    pub fn describe(&self) -> String {
        let list = |v: &[u16]| {
            let cpus: Vec<String> = v.iter().map(u16::to_string).collect();
            format!(
                "CPU{} {}",
                if v.len() > 1 { "s" } else { "" },
                cpus.join(", ")
            )
        };
        format!(
            "floe-slam on {}, floe-sim, floe-drive and floe-policy on {}",
            list(&self.slam),
            list(&self.others)
        )
    }
}

/// A setting the system refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// The setting as in the launch file, e.g. `sched = fifo 10`.
    pub setting: String,
    /// The OS's reason, e.g. `Operation not permitted (os error 1)` with a hint.
    pub reason: String,
}

/// What came of a process's settings at one start.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RtOutcome {
    /// The settings in effect, e.g. `cpu_affinity = [0]`, `sched = fifo 10`,
    /// `mlockall requested`.
    pub applied: Vec<String>,
    /// The settings the system refused.
    pub refused: Vec<Refusal>,
    /// `rt_required` was set: a refusal kept the program from running.
    pub required: bool,
}

impl RtOutcome {
    /// The refusal that stopped the start (with `rt_required`).
    pub fn fatal(&self) -> Option<&Refusal> {
        if self.required {
            self.refused.first()
        } else {
            None
        }
    }

    /// The one line the supervisor prints for process `name`: what was applied, and what
    /// was refused and why (a warning, or the fatal error).
    pub fn line(&self, name: &str) -> String {
        let applied = if self.applied.is_empty() {
            String::new()
        } else {
            format!("applied {}", self.applied.join(", "))
        };
        if let Some(r) = self.fatal() {
            return format!(
                "floe launch: error: {name}: {} refused: {} (rt_required = true); not started",
                r.setting, r.reason
            );
        }
        if self.refused.is_empty() {
            return format!("floe launch: {name}: {applied}");
        }
        let refused: Vec<String> = self
            .refused
            .iter()
            .map(|r| format!("{} refused: {}", r.setting, r.reason))
            .collect();
        let mut line = format!(
            "floe launch: warning: {name}: {}; runs without it (rt_required = false)",
            refused.join("; ")
        );
        if !applied.is_empty() {
            line.push_str("; ");
            line.push_str(&applied);
        }
        line
    }
}

/// What the child reports: two statuses and the affinity in effect (1024 bits). Small
/// enough (< PIPE_BUF) that its one write is atomic.
const RECORD: usize = 8 + MAX_CPUS as usize / 8;
/// Status: not tried (not asked for, or an earlier required setting failed).
const NOT_TRIED: i32 = -1;
/// Status: the affinity was set, but without some of the CPUs asked for.
const PARTIAL: i32 = -2;

/// Starts `cmd` as [`Process::spawn`] does, with `settings` applied before the program
/// runs (see the module doc), and says what came of them. With `settings.required`, a
/// refusal is an `Ok` with [`RtOutcome::fatal`] set and no process (the child exited
/// before running the program).
pub fn spawn(
    name: &str,
    cmd: &mut Command,
    settings: &RtSettings,
) -> Result<(Option<Process>, RtOutcome), ProcessError> {
    if settings.mlockall {
        cmd.env(MLOCKALL_ENV, "1")
            .env(RT_REQUIRED_ENV, if settings.required { "1" } else { "0" });
    }
    if settings.cpu_affinity.is_empty() && settings.sched.is_none() {
        let p = Process::spawn(name, cmd)?;
        return Ok((Some(p), outcome(settings, None)));
    }
    // Close-on-exec: the program never sees it.
    let (mut reader, writer) = std::io::pipe().map_err(|cause| ProcessError::Spawn {
        name: name.to_string(),
        program: cmd.get_program().into(),
        cause,
    })?;
    let fd = writer.as_raw_fd();
    // Everything the child needs is built here: after the fork it only makes system calls.
    // SAFETY: cpu_set_t is plain integers; all zero is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &cpu in &settings.cpu_affinity {
        // SAFETY: cpu < MAX_CPUS == CPU_SETSIZE (launch_file checks it), so the bit is in
        // the set; the min keeps a hand-made RtSettings from indexing past it.
        unsafe { libc::CPU_SET(usize::from(cpu.min(MAX_CPUS - 1)), &mut set) };
    }
    let affinity = !settings.cpu_affinity.is_empty();
    let sched = settings
        .sched
        .map(|s| (s.policy.raw(), libc::c_int::from(s.priority)));
    let required = settings.required;
    // SAFETY: the closure runs in the forked child before exec. It calls only
    // sched_setaffinity(2), sched_getaffinity(2), sched_setscheduler(2) and write(2), thin
    // system-call wrappers that neither allocate nor lock, reads errno, and touches only
    // its own copies of `set`, `sched`, `fd` and a record on its stack.
    unsafe {
        cmd.pre_exec(move || {
            let mut rec = [0u8; RECORD];
            let errno = || std::io::Error::last_os_error().raw_os_error().unwrap_or(0);
            let report = |rec: &[u8; RECORD]| {
                libc::write(fd, rec.as_ptr().cast(), RECORD);
            };
            let size = std::mem::size_of::<libc::cpu_set_t>();
            let mut aff_status = NOT_TRIED;
            let mut sched_status = NOT_TRIED;
            if affinity {
                aff_status = if libc::sched_setaffinity(0, size, &set) == 0 {
                    0
                } else {
                    errno()
                };
                if aff_status == 0 {
                    // The kernel drops CPUs that are offline, absent or outside the cpuset.
                    let mut now: libc::cpu_set_t = std::mem::zeroed();
                    if libc::sched_getaffinity(0, size, &mut now) == 0 {
                        for cpu in 0..usize::from(MAX_CPUS) {
                            if libc::CPU_ISSET(cpu, &now) {
                                rec[8 + cpu / 8] |= 1 << (cpu % 8);
                            }
                        }
                        if !libc::CPU_EQUAL(&now, &set) {
                            aff_status = PARTIAL;
                        }
                    }
                }
            }
            rec[..4].copy_from_slice(&aff_status.to_ne_bytes());
            if aff_status != 0 && aff_status != NOT_TRIED && required {
                report(&rec);
                return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
            }
            if let Some((policy, priority)) = sched {
                let param = libc::sched_param {
                    sched_priority: priority,
                };
                sched_status = if libc::sched_setscheduler(0, policy, &param) == 0 {
                    0
                } else {
                    errno()
                };
            }
            rec[4..8].copy_from_slice(&sched_status.to_ne_bytes());
            report(&rec);
            if sched_status > 0 && required {
                return Err(std::io::Error::from_raw_os_error(sched_status));
            }
            Ok(())
        });
    }
    let spawned = Process::spawn(name, cmd);
    // Ours is the only writer left (the child's copy closed at exec or exit), so a child
    // that wrote nothing gives EOF here, not a hang.
    drop(writer);
    let mut rec = [0u8; RECORD];
    let report = reader.read_exact(&mut rec).ok().map(|()| rec);
    let outcome = outcome(settings, report.as_ref());
    match spawned {
        Ok(p) => Ok((Some(p), outcome)),
        Err(_) if outcome.fatal().is_some() => Ok((None, outcome)),
        Err(e) => Err(e),
    }
}

/// What the child's record says about `settings` (`None`: it wrote none).
fn outcome(settings: &RtSettings, rec: Option<&[u8; RECORD]>) -> RtOutcome {
    let mut out = RtOutcome {
        required: settings.required,
        ..RtOutcome::default()
    };
    let status = |at: usize| {
        rec.and_then(|r| r.get(at..at + 4))
            .and_then(|b| <[u8; 4]>::try_from(b).ok())
            .map_or(NOT_TRIED, i32::from_ne_bytes)
    };
    let in_effect = |cpu: u16| {
        let cpu = usize::from(cpu);
        rec.and_then(|r| r.get(8 + cpu / 8))
            .is_some_and(|b| b & (1 << (cpu % 8)) != 0)
    };
    if !settings.cpu_affinity.is_empty() {
        let setting = settings.affinity_text();
        match status(0) {
            0 => out.applied.push(setting),
            NOT_TRIED => {}
            PARTIAL => {
                let (kept, missing): (Vec<u16>, Vec<u16>) = settings
                    .cpu_affinity
                    .iter()
                    .copied()
                    .partition(|&c| in_effect(c));
                let list = |v: &[u16]| v.iter().map(u16::to_string).collect::<Vec<_>>().join(", ");
                out.refused.push(Refusal {
                    setting,
                    reason: format!(
                        "CPU {} is offline, absent or outside this cpuset (of the list only {} is usable)",
                        list(&missing),
                        list(&kept)
                    ),
                });
            }
            e => out.refused.push(Refusal {
                setting,
                reason: format!(
                    "{} (no CPU of the list is online and in this cpuset)",
                    std::io::Error::from_raw_os_error(e)
                ),
            }),
        }
    }
    if let Some(s) = settings.sched {
        let setting = format!("sched = {s}");
        match status(4) {
            0 => out.applied.push(setting),
            NOT_TRIED => {}
            e => {
                let hint = if e == libc::EPERM && s.policy.is_realtime() {
                    format!(
                        " (needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least {}, and real-time time in the cgroup)",
                        s.priority
                    )
                } else {
                    String::new()
                };
                out.refused.push(Refusal {
                    setting,
                    reason: format!("{}{hint}", std::io::Error::from_raw_os_error(e)),
                });
            }
        }
    }
    if settings.mlockall && out.fatal().is_none() {
        out.applied.push(format!(
            "mlockall requested ({MLOCKALL_ENV}=1: floe processes lock their memory at start)"
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn status_field(pid: u32, key: &str) -> String {
        let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
        s.lines()
            .find_map(|l| l.strip_prefix(key))
            .map(|v| v.trim().to_string())
            .unwrap_or_default()
    }

    #[test]
    fn slam_gets_the_last_cpu_and_the_others_the_rest() {
        assert_eq!(Pinning::for_cpus(&[]), None);
        assert_eq!(Pinning::for_cpus(&[3]), None);
        let two = Pinning::for_cpus(&[0, 1]).unwrap();
        assert_eq!(
            (two.slam.as_slice(), two.others.as_slice()),
            (&[1][..], &[0][..])
        );
        assert_eq!(
            two.describe(),
            "floe-slam on CPU 1, floe-sim, floe-drive and floe-policy on CPU 0"
        );
        let four = Pinning::for_cpus(&[0, 2, 5, 7]).unwrap();
        assert_eq!(four.slam, [7]);
        assert_eq!(
            four.describe(),
            "floe-slam on CPU 7, floe-sim, floe-drive and floe-policy on CPUs 0, 2, 5"
        );
    }

    #[test]
    fn usable_cpus_are_the_ones_proc_lists() {
        let cpus = usable_cpus();
        assert!(!cpus.is_empty());
        assert!(cpus.windows(2).all(|w| w[0] < w[1]), "{cpus:?}");
        let listed = status_field(std::process::id(), "Cpus_allowed_list:");
        let mut expanded = Vec::new();
        for part in listed.split(',') {
            let (a, b) = part.split_once('-').unwrap_or((part, part));
            expanded.extend(a.trim().parse::<u16>().unwrap()..=b.trim().parse::<u16>().unwrap());
        }
        assert_eq!(cpus, expanded);
    }

    #[test]
    fn affinity_is_set_before_the_program_runs() {
        let settings = RtSettings {
            cpu_affinity: vec![0],
            ..RtSettings::default()
        };
        let (p, out) = spawn("pinned", Command::new("sleep").arg("30"), &settings).unwrap();
        let mut p = p.unwrap();
        assert_eq!(out.applied, ["cpu_affinity = [0]"]);
        assert_eq!(status_field(p.id(), "Cpus_allowed_list:"), "0");
        assert_eq!(
            out.line("pinned"),
            "floe launch: pinned: applied cpu_affinity = [0]"
        );
        p.stop(&crate::process::Escalation::default());
    }

    #[test]
    fn an_absent_cpu_is_a_warning_or_stops_the_start() {
        let mut settings = RtSettings {
            cpu_affinity: vec![1000],
            ..RtSettings::default()
        };
        let (p, out) = spawn("far", &mut Command::new("true"), &settings).unwrap();
        let mut p = p.expect("runs without it");
        assert_eq!(out.refused.len(), 1, "{out:?}");
        assert!(out.fatal().is_none());
        let line = out.line("far");
        assert!(
            line.starts_with("floe launch: warning: far: cpu_affinity = [1000] refused: ")
                && line.contains("os error 22")
                && line.ends_with("runs without it (rt_required = false)"),
            "{line}"
        );
        p.wait_timeout(Duration::from_secs(10), None).unwrap();

        settings.required = true;
        let (p, out) = spawn("far", &mut Command::new("true"), &settings).unwrap();
        assert!(p.is_none(), "not started");
        let line = out.line("far");
        assert!(
            line.starts_with("floe launch: error: far: cpu_affinity = [1000] refused: ")
                && line.contains("os error 22")
                && line.ends_with("(rt_required = true); not started"),
            "{line}"
        );
    }

    #[test]
    fn some_absent_cpus_leave_the_others() {
        let settings = RtSettings {
            cpu_affinity: vec![0, 999],
            ..RtSettings::default()
        };
        let (p, out) = spawn("half", Command::new("sleep").arg("30"), &settings).unwrap();
        let mut p = p.unwrap();
        assert_eq!(status_field(p.id(), "Cpus_allowed_list:"), "0");
        assert_eq!(
            out.refused[0].reason,
            "CPU 999 is offline, absent or outside this cpuset (of the list only 0 is usable)"
        );
        p.stop(&crate::process::Escalation::default());
    }

    #[test]
    fn a_missing_program_is_still_a_spawn_error() {
        let settings = RtSettings {
            cpu_affinity: vec![0],
            required: true,
            ..RtSettings::default()
        };
        let e = spawn("none", &mut Command::new("/nonexistent/floe-x"), &settings).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/floe-x"), "{e}");
    }
}
