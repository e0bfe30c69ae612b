//! Supervision: start the processes of a [`LaunchPlan`] in order once their dependencies
//! are ready, multiplex their output line by line, restart them by policy with back-off,
//! and shut everything down (SIGINT in reverse start order, SIGTERM after the grace
//! period, SIGKILL after that) on Ctrl-C or when a critical process ends.
//!
//! Each child runs in its own process group, so a terminal's Ctrl-C reaches only the
//! supervisor, which then stops the children in order, and signals reach a child's own
//! children too; a child dies with its supervisor, even a SIGKILLed one (see
//! [`crate::process`]), and each run first removes what dead iceoryx2 nodes left behind.
//!
//! A run never waits on what cannot happen: a process whose dependency ended for good (no
//! restarts left, or not restarted) fails the launch at once ([`RunOutcome::DependencyEnded`]),
//! and a process not ready within its `ready_timeout_s` fails it naming the topics it
//! waited for. The last stderr line of every child is kept, printed or not, and ends the
//! failure line ([`RunReport::reason`]).
//!
//! A process's real-time settings ([`crate::rt`]) are applied as it starts, with one line
//! saying what was applied or refused; a refused one with `rt_required` stops the run
//! ([`RunOutcome::RtRefused`]).
//!
//! ```no_run
//! use floe_launch::{launch_file, supervisor::{run, Options}};
//! let plan = launch_file::load("stack.toml".as_ref(), &[]).unwrap();
//! let report = run(&plan, &Options::default(), &floe_runtime::Shutdown::install(), &mut |_, _, _| {});
//! println!("{}", report.table());
//! std::process::exit(report.exit_code());
//! ```

use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use shared_types::{ClaimError, FloeNode, Namespace, Topic};

use crate::launch_file::{LaunchPlan, ProcessSpec, Restart};
pub use crate::process::ExitDesc;
use crate::process::{Escalation, Process, ProcessError, stop_all};
use crate::rt::RtOutcome;

/// Which output stream a line came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Stdout,
    Stderr,
}

/// How the supervisor prints.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Colour the process prefixes (when printing to a terminal).
    pub color: bool,
    /// Do not print the children's lines (the hook still sees them).
    pub quiet: bool,
    /// Print only the children's stderr (stdout goes to the hook and log files only).
    pub stderr_only: bool,
}

/// How a process stands at the end of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessReport {
    pub name: String,
    pub critical: bool,
    pub restarts: u32,
    /// How its last run ended; `None` if it never started.
    pub exit: Option<ExitDesc>,
    pub run_time: Duration,
    /// The last line it wrote on stderr (kept even when the output is not printed).
    pub last_stderr: Option<String>,
    /// What came of its real-time settings at its last start (`None`: it has none, or
    /// never started).
    pub rt: Option<RtOutcome>,
}

/// Why the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// A critical process ended for good.
    CriticalExited { name: String, exit: ExitDesc },
    /// Ctrl-C (or SIGTERM) to the supervisor.
    Interrupted,
    /// Every process ended for good.
    AllExited,
    /// A process did not become ready in time: these of its `ready_topics` had no publisher.
    NotReady {
        name: String,
        waiting_for: Vec<Topic>,
    },
    /// A process ended for good (no restarts left, or never restarted) before `dependent`,
    /// which starts after it, could start: the stack can never come up.
    DependencyEnded {
        name: String,
        exit: ExitDesc,
        dependent: String,
    },
    /// A process could not be started.
    SpawnFailed { name: String, error: String },
    /// The system refused a real-time setting of a process with `rt_required = true`
    /// (it was not started).
    RtRefused {
        name: String,
        setting: String,
        reason: String,
    },
    /// A log file could not be created.
    LogFile { path: PathBuf, error: String },
    /// Another supervisor runs a stack in the namespace (nothing was started).
    NamespaceInUse { message: String },
}

/// The run's result.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    pub processes: Vec<ProcessReport>,
    pub outcome: RunOutcome,
    /// Processes that did not stop by SIGINT within the grace period.
    pub escalated: Vec<String>,
    pub shutdown_time: Duration,
}

impl RunReport {
    /// The supervisor's exit status: the critical process's own code (0 = success),
    /// 128 + signal, 130 when interrupted, 1 when the stack could not run.
    pub fn exit_code(&self) -> i32 {
        match &self.outcome {
            RunOutcome::CriticalExited {
                exit: ExitDesc::Code(c),
                ..
            } => *c,
            RunOutcome::CriticalExited {
                exit: ExitDesc::Signal(s),
                ..
            } => 128 + s,
            RunOutcome::Interrupted => 130,
            RunOutcome::AllExited => {
                if self
                    .processes
                    .iter()
                    .all(|p| p.exit.is_none_or(ExitDesc::success))
                {
                    0
                } else {
                    1
                }
            }
            RunOutcome::NotReady { .. }
            | RunOutcome::DependencyEnded { .. }
            | RunOutcome::SpawnFailed { .. }
            | RunOutcome::RtRefused { .. }
            | RunOutcome::LogFile { .. }
            | RunOutcome::NamespaceInUse { .. } => 1,
        }
    }

    /// The last stderr line of the process `name`, if it wrote one.
    pub fn last_stderr(&self, name: &str) -> Option<&str> {
        self.processes
            .iter()
            .find(|p| p.name == name)
            .and_then(|p| p.last_stderr.as_deref())
    }

    /// One line saying why the run ended; for a failed process, with its last stderr line.
    pub fn reason(&self) -> String {
        let said = |name: &str| {
            self.last_stderr(name)
                .map_or_else(String::new, |l| format!(": {l}"))
        };
        match &self.outcome {
            RunOutcome::CriticalExited { name, exit } if exit.success() => {
                format!("critical process {name} ended ({exit}); stack stopped")
            }
            RunOutcome::CriticalExited { name, exit } => {
                format!(
                    "critical process {name} ended ({exit}); stack stopped{}",
                    said(name)
                )
            }
            RunOutcome::Interrupted => "interrupted; stack stopped".into(),
            RunOutcome::AllExited => "every process ended".into(),
            RunOutcome::NotReady { name, waiting_for } => {
                let topics: Vec<&str> = waiting_for.iter().map(|t| t.name()).collect();
                format!(
                    "{name} did not become ready in time (no publisher on {}); stack stopped{}",
                    topics.join(", "),
                    said(name)
                )
            }
            RunOutcome::DependencyEnded {
                name,
                exit,
                dependent,
            } => format!(
                "{name} ended for good ({exit}), so {dependent} cannot start; stack stopped{}",
                said(name)
            ),
            RunOutcome::SpawnFailed { name, error } => {
                format!("cannot start {name}: {error}; stack stopped")
            }
            RunOutcome::RtRefused {
                name,
                setting,
                reason,
            } => format!(
                "cannot start {name}: {setting} refused: {reason} (rt_required = true); stack stopped"
            ),
            RunOutcome::LogFile { path, error } => {
                format!(
                    "cannot create the log file {}: {error}; stack stopped",
                    path.display()
                )
            }
            RunOutcome::NamespaceInUse { message } => format!("{message}; nothing started"),
        }
    }

    /// The summary table: each process, its restarts, how it ended, how long it ran.
    pub fn table(&self) -> String {
        let mut t = comfy_table::Table::new();
        t.load_style(comfy_table::presets::NOTHING)
            .set_header(["process", "restarts", "exit", "run time"]);
        for p in &self.processes {
            let exit = match p.exit {
                Some(e) => e.to_string(),
                None => "not started".into(),
            };
            let exit = if p.critical {
                format!("{exit} (critical)")
            } else {
                exit
            };
            let run_time = format!("{:.1} s", p.run_time.as_secs_f64());
            t.add_row([p.name.clone(), p.restarts.to_string(), exit, run_time]);
        }
        for (i, column) in t.column_iter_mut().enumerate() {
            // Two spaces between columns, none before the first.
            column.set_padding((0, 2));
            if i == 1 {
                column.set_cell_alignment(comfy_table::CellAlignment::Right);
            }
        }
        if let Some(exit) = t.column_mut(2) {
            exit.set_constraint(comfy_table::ColumnConstraint::LowerBoundary(
                comfy_table::Width::Fixed(24),
            ));
        }
        let mut s = t.trim_fmt();
        s.push('\n');
        s.push_str(&self.reason());
        s
    }
}

enum State {
    Pending,
    Running {
        child: Process,
        since: Instant,
        ready: bool,
    },
    Waiting {
        until: Instant,
    },
    Done,
}

struct Slot<'a> {
    spec: &'a ProcessSpec,
    state: State,
    restarts: u32,
    exit: Option<ExitDesc>,
    run_time: Duration,
    log: Option<std::fs::File>,
    last_stderr: Option<String>,
    rt: Option<RtOutcome>,
}

struct Line {
    slot: usize,
    stream: Stream,
    text: String,
}

const COLORS: [&str; 6] = ["36", "33", "35", "32", "34", "31"];

/// Starts a process of the plan with its real-time settings; `None` if a required one was
/// refused (see [`RtOutcome::fatal`]).
fn spawn(
    spec: &ProcessSpec,
    slot: usize,
    tx: &Sender<Line>,
) -> Result<(Option<Process>, RtOutcome), ProcessError> {
    let mut cmd = Command::new(&spec.binary);
    cmd.args(&spec.args)
        .envs(spec.env.iter().map(|(k, v)| (k, v)))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(d) = &spec.cwd {
        cmd.current_dir(d);
    }
    let (child, rt) = crate::rt::spawn(&spec.name, &mut cmd, &spec.rt)?;
    let Some(mut child) = child else {
        return Ok((None, rt));
    };
    if let Some(out) = child.child_mut().stdout.take() {
        pump(out, slot, Stream::Stdout, tx.clone());
    }
    if let Some(err) = child.child_mut().stderr.take() {
        pump(err, slot, Stream::Stderr, tx.clone());
    }
    Ok((Some(child), rt))
}

fn pump(r: impl std::io::Read + Send + 'static, slot: usize, stream: Stream, tx: Sender<Line>) {
    std::thread::spawn(move || {
        for line in BufReader::new(r).lines() {
            let Ok(text) = line else { break };
            if tx.send(Line { slot, stream, text }).is_err() {
                break;
            }
        }
    });
}

struct Printer<'h> {
    opts: Options,
    width: usize,
    hook: &'h mut dyn FnMut(&ProcessSpec, Stream, &str),
}

impl Printer<'_> {
    fn print(&mut self, slots: &mut [Slot], line: Line) {
        let slot = &mut slots[line.slot];
        (self.hook)(slot.spec, line.stream, &line.text);
        if line.stream == Stream::Stderr && !line.text.trim().is_empty() {
            match &mut slot.last_stderr {
                Some(last) => {
                    last.clear();
                    last.push_str(&line.text);
                }
                None => slot.last_stderr = Some(line.text.clone()),
            }
        }
        if let Some(f) = slot.log.as_mut() {
            let _ = writeln!(f, "{}", line.text);
        }
        if self.opts.quiet || (self.opts.stderr_only && line.stream == Stream::Stdout) {
            return;
        }
        let name = &slot.spec.name;
        let prefix = if self.opts.color {
            format!(
                "\x1b[{}m{name:>w$} |\x1b[0m ",
                COLORS[line.slot % COLORS.len()],
                w = self.width
            )
        } else {
            format!("{name:>w$} | ", w = self.width)
        };
        let mut out = std::io::stderr().lock();
        let _ = writeln!(out, "{prefix}{}", line.text);
    }

    fn drain(&mut self, slots: &mut [Slot], rx: &Receiver<Line>, wait: Duration) {
        if let Ok(l) = rx.recv_timeout(wait) {
            self.print(slots, l);
        }
        while let Ok(l) = rx.try_recv() {
            self.print(slots, l);
        }
    }
}

/// Whether `topic` has a publisher in the plan's namespace (never without a node).
fn has_publisher(node: Option<&FloeNode>, topic: Topic) -> bool {
    node.is_some_and(|n| n.port_counts(topic).is_some_and(|c| c.publishers > 0))
}

/// The `ready_topics` of `spec` that have no publisher yet.
fn missing_topics(spec: &ProcessSpec, node: Option<&FloeNode>) -> Vec<Topic> {
    spec.ready_topics
        .iter()
        .copied()
        .filter(|&t| !has_publisher(node, t))
        .collect()
}

fn is_ready(spec: &ProcessSpec, node: Option<&FloeNode>) -> bool {
    spec.ready_topics.iter().all(|&t| has_publisher(node, t))
}

/// Opens `DIR/<name>.log` for every process of the plan (none without a log directory).
fn open_logs(plan: &LaunchPlan) -> Result<Vec<Option<std::fs::File>>, RunOutcome> {
    let Some(dir) = &plan.log_dir else {
        return Ok(plan.processes.iter().map(|_| None).collect());
    };
    std::fs::create_dir_all(dir).map_err(|e| RunOutcome::LogFile {
        path: dir.clone(),
        error: e.to_string(),
    })?;
    plan.processes
        .iter()
        .map(|spec| {
            let path = dir.join(format!("{}.log", spec.name));
            // Non-blocking open: a FIFO put in the way fails instead of hanging the run.
            std::fs::OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true)
                .custom_flags(libc::O_NONBLOCK)
                .open(&path)
                .map(Some)
                .map_err(|e| RunOutcome::LogFile {
                    path,
                    error: e.to_string(),
                })
        })
        .collect()
}

/// Runs the plan to its end. `hook` sees every line of every child (for `floe up`).
pub fn run(
    plan: &LaunchPlan,
    opts: &Options,
    shutdown: &Shutdown,
    hook: &mut dyn FnMut(&ProcessSpec, Stream, &str),
) -> RunReport {
    let (tx, rx) = channel::<Line>();
    let node = if plan.processes.iter().any(|p| !p.ready_topics.is_empty()) {
        Namespace::new(&plan.namespace)
            .ok()
            .and_then(|ns| FloeNode::builder("floe-launch").namespace(ns).create().ok())
    } else {
        None
    };
    // One stack per namespace: a second supervisor there starts nothing (its processes
    // would each be refused too, one by one).
    let claim = node.as_ref().map(|n| n.claim("floe-supervisor"));
    let in_use = match &claim {
        Some(Err(e @ ClaimError::Taken { .. })) => Some(RunOutcome::NamespaceInUse {
            message: e.to_string(),
        }),
        _ => None,
    };
    let (logs, log_error) = match open_logs(plan) {
        Ok(logs) => (logs, in_use),
        Err(e) => (
            plan.processes.iter().map(|_| None).collect(),
            Some(in_use.unwrap_or(e)),
        ),
    };
    let mut slots: Vec<Slot> = plan
        .processes
        .iter()
        .zip(logs)
        .map(|(spec, log)| Slot {
            spec,
            state: State::Pending,
            restarts: 0,
            exit: None,
            run_time: Duration::ZERO,
            log,
            last_stderr: None,
            rt: None,
        })
        .collect();
    let mut printer = Printer {
        opts: opts.clone(),
        width: plan
            .processes
            .iter()
            .map(|p| p.name.len())
            .max()
            .unwrap_or(4),
        hook,
    };

    // A previous run killed before it could clean up may have left its iceoryx2 nodes.
    let _ = shared_types::cleanup_dead_nodes(None);
    let outcome = 'run: loop {
        if let Some(e) = log_error {
            break e;
        }
        printer.drain(&mut slots, &rx, Duration::from_millis(10));
        if shutdown.requested() {
            break RunOutcome::Interrupted;
        }
        let now = Instant::now();
        // Start what is due, in start order.
        for &i in &plan.start_order {
            let due = match &slots[i].state {
                State::Pending => {
                    // A dependency that ended for good will never be ready: fail now, not
                    // never.
                    if let Some(&j) = slots[i]
                        .spec
                        .after
                        .iter()
                        .find(|&&j| matches!(slots[j].state, State::Done))
                    {
                        break 'run RunOutcome::DependencyEnded {
                            name: slots[j].spec.name.clone(),
                            exit: slots[j].exit.unwrap_or(ExitDesc::Code(-1)),
                            dependent: slots[i].spec.name.clone(),
                        };
                    }
                    slots[i]
                        .spec
                        .after
                        .iter()
                        .all(|&j| matches!(slots[j].state, State::Running { ready: true, .. }))
                }
                State::Waiting { until } => now >= *until,
                _ => false,
            };
            if !due {
                continue;
            }
            if matches!(slots[i].state, State::Waiting { .. }) {
                // The previous run may have died without cleaning up its iceoryx2 node.
                let _ = shared_types::cleanup_dead_nodes(None);
                slots[i].restarts += 1;
            }
            match spawn(slots[i].spec, i, &tx) {
                Ok((child, rt)) => {
                    let slot = &mut slots[i];
                    if !slot.spec.rt.is_empty() {
                        // Once at the first start, again only if a restart fares otherwise;
                        // a fatal refusal is the run's reason, printed at its end.
                        let line = rt.line(&slot.spec.name);
                        let printed = slot.rt.as_ref().map(|old| old.line(&slot.spec.name));
                        if rt.fatal().is_none() && printed.as_ref() != Some(&line) {
                            let _ = writeln!(std::io::stderr(), "{line}");
                        }
                        slot.rt = Some(rt.clone());
                    }
                    if let Some(r) = rt.fatal() {
                        break 'run RunOutcome::RtRefused {
                            name: slot.spec.name.clone(),
                            setting: r.setting.clone(),
                            reason: r.reason.clone(),
                        };
                    }
                    if let Some(child) = child {
                        slot.state = State::Running {
                            child,
                            since: Instant::now(),
                            ready: false,
                        }
                    }
                }
                Err(e) => {
                    let error = match e {
                        ProcessError::Spawn { cause, .. } => cause.to_string(),
                        e => e.to_string(),
                    };
                    break 'run RunOutcome::SpawnFailed {
                        name: slots[i].spec.name.clone(),
                        error,
                    };
                }
            }
        }
        // Readiness and exits.
        for slot in slots.iter_mut() {
            let spec = slot.spec;
            let State::Running {
                child,
                since,
                ready,
            } = &mut slot.state
            else {
                continue;
            };
            if !*ready {
                if is_ready(spec, node.as_ref()) {
                    *ready = true;
                } else if since.elapsed() > spec.ready_timeout {
                    break 'run RunOutcome::NotReady {
                        name: spec.name.clone(),
                        waiting_for: missing_topics(spec, node.as_ref()),
                    };
                }
            }
            let Ok(Some(exit)) = child.try_wait() else {
                continue;
            };
            let ran = since.elapsed();
            slot.exit = Some(exit);
            slot.run_time += ran;
            let again = match spec.restart {
                Restart::Never => false,
                Restart::OnFailure => !exit.success(),
                Restart::Always => true,
            } && slot.restarts < spec.max_restarts;
            if again {
                let backoff = spec
                    .restart_delay
                    .mul_f64(2f64.powi(slot.restarts.min(16) as i32));
                let _ = writeln!(
                    std::io::stderr(),
                    "floe launch: {} ended ({exit}); restarting in {:.2} s ({}/{}){}",
                    spec.name,
                    backoff.as_secs_f64(),
                    slot.restarts + 1,
                    spec.max_restarts,
                    slot.last_stderr
                        .as_deref()
                        .map_or_else(String::new, |l| format!(": {l}"))
                );
                let now = Instant::now();
                slot.state = State::Waiting {
                    // Durations are bounded (launch_file), so this only guards the sum.
                    until: now.checked_add(backoff).unwrap_or(now),
                };
            } else {
                slot.state = State::Done;
                if spec.critical {
                    break 'run RunOutcome::CriticalExited {
                        name: spec.name.clone(),
                        exit,
                    };
                }
            }
        }
        if slots.iter().all(|s| matches!(s.state, State::Done)) {
            break RunOutcome::AllExited;
        }
    };

    // Shutdown: SIGINT in reverse start order, then SIGTERM, then SIGKILL.
    let stop_started = Instant::now();
    let mut running: Vec<(usize, Process, Instant)> = Vec::new();
    for &i in &plan.start_order {
        if let State::Running { child, since, .. } =
            std::mem::replace(&mut slots[i].state, State::Done)
        {
            running.push((i, child, since));
        }
    }
    let escalation = Escalation {
        grace: plan.grace_period,
        term_timeout: plan.term_timeout,
    };
    let stopped = {
        let mut procs: Vec<&mut Process> = running.iter_mut().map(|(_, p, _)| p).collect();
        stop_all(&mut procs, &escalation, &mut |wait| {
            printer.drain(&mut slots, &rx, wait)
        })
    };
    for ((i, _, since), exit) in running.iter().zip(&stopped.exits) {
        let s = &mut slots[*i];
        if exit.is_some() {
            s.exit = *exit;
        }
        s.run_time += since.elapsed();
    }
    let escalated = stopped.escalated;
    drop(tx);
    let drain_until = Instant::now() + Duration::from_millis(200);
    while Instant::now() < drain_until {
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(l) => printer.print(&mut slots, l),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            Err(_) => {}
        }
    }
    drop(node);
    let _ = shared_types::cleanup_dead_nodes(None);
    RunReport {
        processes: slots
            .iter()
            .map(|s| ProcessReport {
                name: s.spec.name.clone(),
                critical: s.spec.critical,
                restarts: s.restarts,
                exit: s.exit,
                run_time: s.run_time,
                last_stderr: s.last_stderr.clone(),
                rt: s.rt.clone(),
            })
            .collect(),
        outcome,
        escalated,
        shutdown_time: stop_started.elapsed(),
    }
}
