//! The one way to start the four floe processes from a program (tests, `floe eval --ipc`,
//! `floe bench`): a fresh namespace, floe-drive, floe-slam and floe-policy started and
//! waited for, then floe-sim for N episodes, its typed summaries and trajectory read back,
//! and everything stopped (SIGINT -> SIGTERM -> SIGKILL, see [`crate::process`]) with
//! nothing left behind: no process, no iceoryx2 resource of the namespace, no scratch file.
//! Dropping a [`Stack`] (an error, a panicking test) stops it the same way.
//!
//! ```no_run
//! use floe_launch::stack::{Node, Stack};
//! let mut stack = Stack::builder("doc")
//!     .scenario("club-room")
//!     .policy("dwa")
//!     .args(Node::Policy, ["--no-shield"])
//!     .start()?;
//! let run = stack.run_lockstep(3, 2)?; // seed 3, two episodes
//! for e in &run.episodes {
//!     println!("{} in {} ticks", e.summary.outcome, e.summary.ticks);
//! }
//! let stop = stack.stop();
//! assert!(stop.clean(), "{stop:?}");
//! # Ok::<(), floe_launch::stack::StackError>(())
//! ```
//!
//! The processes are children of the thread that starts them: they are asked to stop if
//! that thread ends, so start and run a stack on one thread.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use floe_runtime::{ClockMode, Shutdown};
use floe_sim::EpisodeSummary;
use floe_sim::summary::SummaryError;
use floe_sim::trajectory::{self, PoseRow, TrajectoryError};
use shared_types::{FloeNode, Namespace, NamespaceError, NodeCreateError, Topic};

use crate::process::{Escalation, ExitDesc, Process, ProcessError, stop_all};

/// One of the four floe processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Node {
    Drive,
    Slam,
    Policy,
    Sim,
}

impl Node {
    /// Start order: the sim last (it waits for the others' publishers).
    pub const ALL: [Node; 4] = [Node::Drive, Node::Slam, Node::Policy, Node::Sim];

    /// `drive`, `slam`, `policy`, `sim`.
    pub fn name(self) -> &'static str {
        match self {
            Node::Drive => "drive",
            Node::Slam => "slam",
            Node::Policy => "policy",
            Node::Sim => "sim",
        }
    }

    /// The binary: `floe-drive`, ...
    pub fn binary(self) -> &'static str {
        match self {
            Node::Drive => "floe-drive",
            Node::Slam => "floe-slam",
            Node::Policy => "floe-policy",
            Node::Sim => "floe-sim",
        }
    }

    /// The topics that have this process's publishers once it is ready (the default
    /// launch file's `ready_topics`).
    pub fn ready_topics(self) -> &'static [Topic] {
        match self {
            Node::Drive => &[Topic::WheelCommand, Topic::Odom],
            Node::Slam => &[Topic::TrajectoryOccupancy, Topic::PoseEstimate],
            Node::Policy => &[Topic::Action],
            Node::Sim => &[],
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.binary())
    }
}

/// Where the processes' stderr goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Stderr {
    /// This program's stderr (tests: shown when a test fails).
    #[default]
    Inherit,
    /// Discarded.
    Null,
    /// `<scratch dir>/<node>.err`; errors quote its last line.
    Files,
}

/// What went wrong starting, running or reading a stack.
#[derive(Debug, thiserror::Error)]
pub enum StackError {
    #[error("stack namespace: {0}")]
    Namespace(#[from] NamespaceError),
    #[error("cannot create the stack's scratch directory: {0}")]
    ScratchDir(#[source] std::io::Error),
    #[error("no executable {binary} in {}", dir.display())]
    BinaryMissing { binary: &'static str, dir: PathBuf },
    #[error("no executable {binary} next to this program or on PATH")]
    BinaryNotFound { binary: &'static str },
    #[error(transparent)]
    Process(#[from] ProcessError),
    #[error("{node} not started: {setting} refused: {reason}")]
    Pinning {
        node: Node,
        setting: String,
        reason: String,
    },
    #[error("cannot watch the stack's topics: {0}")]
    Watch(#[from] NodeCreateError),
    #[error("{node} was not ready within {timeout:?} (no publisher on {topic})")]
    NotReady {
        node: Node,
        topic: Topic,
        timeout: Duration,
    },
    #[error("{node} ended early ({exit}){}", tail(.stderr))]
    ExitedEarly {
        node: Node,
        exit: ExitDesc,
        stderr: Option<String>,
    },
    #[error("floe-sim failed ({exit}){}", tail(.stderr))]
    SimFailed {
        exit: ExitDesc,
        stderr: Option<String>,
    },
    #[error("floe-sim did not finish within {0:?}")]
    SimTimeout(Duration),
    #[error("floe-sim is already running in this stack")]
    SimRunning,
    #[error("floe-sim was not started")]
    SimNotStarted,
    #[error("floe-sim: {0}")]
    Summary(#[from] SummaryError),
    #[error("floe-sim printed {got} episode summaries, {expected} expected")]
    MissingEpisodes { got: usize, expected: u32 },
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
}

fn tail(stderr: &Option<String>) -> String {
    stderr.as_ref().map_or(String::new(), |l| format!(": {l}"))
}

/// Settings of a stack; [`start()`](Self::start) starts it.
#[derive(Debug, Clone)]
pub struct StackBuilder {
    tag: String,
    bin_dir: Option<PathBuf>,
    scenario: String,
    policy: String,
    args: [Vec<String>; 4],
    /// Each process's CPUs (empty: any).
    cpus: [Vec<u16>; 4],
    stats: bool,
    busy_poll: bool,
    trajectory: bool,
    stderr: Stderr,
    ready_timeout: Duration,
    sim_timeout: Duration,
    escalation: Escalation,
    interrupt: Option<Shutdown>,
}

impl StackBuilder {
    /// Where the four binaries are (default: next to this program, else on `PATH`).
    pub fn bin_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.bin_dir = Some(dir.into());
        self
    }

    /// Every process's `--scenario` (default `paper-case1`).
    pub fn scenario(mut self, scenario: impl Into<String>) -> Self {
        self.scenario = scenario.into();
        self
    }

    /// floe-policy's `--policy` (default `dqn`, the shipped DQN).
    pub fn policy(mut self, policy: impl Into<String>) -> Self {
        self.policy = policy.into();
        self
    }

    /// Extra arguments for one process (appended; may be called repeatedly).
    pub fn args<I, S>(mut self, node: Node, args: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.args[node.index()].extend(args.into_iter().map(Into::into));
        self
    }

    /// Pins one process to `cpus` (a launch file's `cpu_affinity`, set before the program
    /// runs; see [`crate::rt`]); a refusal by the system fails the start. Default: any CPU.
    pub fn cpu_affinity(mut self, node: Node, cpus: impl Into<Vec<u16>>) -> Self {
        self.cpus[node.index()] = cpus.into();
        self
    }

    /// Pins every process as `pinning` lays them out.
    pub fn pinning(mut self, pinning: &crate::rt::Pinning) -> Self {
        for node in Node::ALL {
            self.cpus[node.index()] = pinning.cpus_of(node.name()).to_vec();
        }
        self
    }

    /// Every process writes `--stats` to [`Stack::stats_path()`] (default off).
    pub fn stats(mut self, on: bool) -> Self {
        self.stats = on;
        self
    }

    /// `--busy-poll` to every process.
    pub fn busy_poll(mut self, on: bool) -> Self {
        self.busy_poll = on;
        self
    }

    /// floe-sim writes its ground-truth trajectory, read back into
    /// [`EpisodesRun::trajectory`] (default on).
    pub fn trajectory(mut self, on: bool) -> Self {
        self.trajectory = on;
        self
    }

    pub fn stderr(mut self, stderr: Stderr) -> Self {
        self.stderr = stderr;
        self
    }

    /// How long drive, slam and policy may take to publish (default 60 s).
    pub fn ready_timeout(mut self, timeout: Duration) -> Self {
        self.ready_timeout = timeout;
        self
    }

    /// How long floe-sim may take for all its episodes (default 900 s).
    pub fn sim_timeout(mut self, timeout: Duration) -> Self {
        self.sim_timeout = timeout;
        self
    }

    /// Waits before SIGTERM and SIGKILL when stopping (default 3 s and 2 s).
    pub fn escalation(mut self, escalation: Escalation) -> Self {
        self.escalation = escalation;
        self
    }

    /// Waits end with [`ProcessError::Interrupted`] once `shutdown` is requested.
    pub fn interrupt(mut self, shutdown: Shutdown) -> Self {
        self.interrupt = Some(shutdown);
        self
    }

    fn binary(&self, node: Node) -> Result<PathBuf, StackError> {
        match &self.bin_dir {
            Some(dir) => {
                let p = dir.join(node.binary());
                if p.is_file() {
                    Ok(p)
                } else {
                    Err(StackError::BinaryMissing {
                        binary: node.binary(),
                        dir: dir.clone(),
                    })
                }
            }
            None => crate::launch_file::resolve_binary(node.binary()).ok_or(
                StackError::BinaryNotFound {
                    binary: node.binary(),
                },
            ),
        }
    }

    /// Creates the namespace and scratch directory, starts floe-drive, floe-slam and
    /// floe-policy and waits until their publishers exist.
    pub fn start(self) -> Result<Stack, StackError> {
        static N: AtomicU32 = AtomicU32::new(0);
        let ns = format!(
            "{}-{}-{}",
            self.tag,
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        );
        let namespace = Namespace::new(&ns)?;
        let dir = tempfile::Builder::new()
            .prefix(&format!("floe-{ns}-"))
            .tempdir()
            .map_err(StackError::ScratchDir)?;
        for node in Node::ALL {
            self.binary(node)?;
        }
        let mut stack = Stack {
            ns,
            dir,
            procs: Vec::new(),
            sim: None,
            cfg: self,
            stopped: None,
        };
        for node in [Node::Drive, Node::Slam, Node::Policy] {
            let mut args = Vec::new();
            if node == Node::Policy {
                args = vec!["--policy".to_string(), stack.cfg.policy.clone()];
            }
            let p = stack.spawn(node, &args, Stdio::null())?;
            stack.procs.push((node, p));
        }
        stack.wait_ready(&namespace)?;
        Ok(stack)
    }
}

/// One episode's end, as floe-sim reported it.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEnd {
    pub summary: EpisodeSummary,
    /// When its summary line arrived.
    pub at: Instant,
}

/// What one floe-sim run gave.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodesRun {
    pub episodes: Vec<EpisodeEnd>,
    /// Every episode's ground-truth trajectory (empty if turned off).
    pub trajectory: Vec<PoseRow>,
    /// floe-sim's exit: 0 when every episode reached the goal, 3 otherwise.
    pub exit: ExitDesc,
}

impl EpisodesRun {
    /// The first episode's summary (a run has at least one).
    pub fn summary(&self) -> &EpisodeSummary {
        &self.episodes[0].summary
    }
}

/// How a stack stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct StopReport {
    /// Every process still running when the stop began, with how it ended (`None`: it
    /// could not be reaped).
    pub exits: Vec<(Node, Option<ExitDesc>)>,
    /// Processes that needed SIGTERM or SIGKILL.
    pub escalated: Vec<String>,
    /// iceoryx2 services of the namespace left after the stop (should be none).
    pub leftover_services: Vec<String>,
}

impl StopReport {
    /// Every process exited 0 on SIGINT and nothing was left behind.
    pub fn clean(&self) -> bool {
        self.exits
            .iter()
            .all(|(_, e)| e.is_some_and(ExitDesc::success))
            && self.escalated.is_empty()
            && self.leftover_services.is_empty()
    }
}

/// A running floe stack; see the [module documentation](self).
#[derive(Debug)]
pub struct Stack {
    ns: String,
    dir: tempfile::TempDir,
    procs: Vec<(Node, Process)>,
    sim: Option<Process>,
    cfg: StackBuilder,
    stopped: Option<StopReport>,
}

impl Stack {
    /// A stack whose namespace starts with `tag` (letters, digits, `-` and `_`).
    pub fn builder(tag: &str) -> StackBuilder {
        StackBuilder {
            tag: tag.to_string(),
            bin_dir: None,
            scenario: "paper-case1".into(),
            policy: "dqn".into(),
            args: Default::default(),
            cpus: Default::default(),
            stats: false,
            busy_poll: false,
            trajectory: true,
            stderr: Stderr::Inherit,
            ready_timeout: Duration::from_secs(60),
            sim_timeout: Duration::from_secs(900),
            escalation: Escalation::default(),
            interrupt: None,
        }
    }

    /// The stack's topic namespace (`--ns`).
    pub fn namespace(&self) -> &str {
        &self.ns
    }

    /// The scratch directory (stats, trajectory, stderr files); removed when the stack drops.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }

    /// The `--stats` file of `node` (written when the process ends; see [`StackBuilder::stats`]).
    pub fn stats_path(&self, node: Node) -> PathBuf {
        self.dir().join(format!("{}.json", node.name()))
    }

    /// The trajectory CSV floe-sim writes.
    pub fn trajectory_path(&self) -> PathBuf {
        self.dir().join("trajectory.csv")
    }

    fn stderr_path(&self, node: Node) -> PathBuf {
        self.dir().join(format!("{}.err", node.name()))
    }

    /// The last non-empty line `node` wrote to stderr (with [`Stderr::Files`]).
    pub fn stderr_tail(&self, node: Node) -> Option<String> {
        let text = std::fs::read_to_string(self.stderr_path(node)).ok()?;
        text.lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .map(str::to_string)
    }

    /// The pid of `node` while it runs.
    pub fn pid(&self, node: Node) -> Option<u32> {
        if node == Node::Sim {
            return self.sim.as_ref().map(Process::id);
        }
        self.procs
            .iter()
            .find(|(n, _)| *n == node)
            .map(|(_, p)| p.id())
    }

    fn spawn(&self, node: Node, args: &[String], stdout: Stdio) -> Result<Process, StackError> {
        let mut cmd = Command::new(self.cfg.binary(node)?);
        cmd.arg("--ns")
            .arg(&self.ns)
            .arg("--scenario")
            .arg(&self.cfg.scenario)
            .args(args);
        if self.cfg.stats {
            cmd.arg("--stats").arg(self.stats_path(node));
        }
        if self.cfg.busy_poll {
            cmd.arg("--busy-poll");
        }
        cmd.args(&self.cfg.args[node.index()])
            .stdin(Stdio::null())
            .stdout(stdout);
        match self.cfg.stderr {
            Stderr::Inherit => cmd.stderr(Stdio::inherit()),
            Stderr::Null => cmd.stderr(Stdio::null()),
            Stderr::Files => {
                let path = self.stderr_path(node);
                let f = std::fs::File::create(&path).map_err(StackError::ScratchDir)?;
                cmd.stderr(f)
            }
        };
        let cpus = &self.cfg.cpus[node.index()];
        if cpus.is_empty() {
            return Ok(Process::spawn(node.binary(), &mut cmd)?);
        }
        let settings = crate::rt::RtSettings {
            cpu_affinity: cpus.clone(),
            required: true,
            ..crate::rt::RtSettings::default()
        };
        match crate::rt::spawn(node.binary(), &mut cmd, &settings)? {
            (Some(p), _) => Ok(p),
            (None, outcome) => {
                let refusal = outcome
                    .fatal()
                    .cloned()
                    .unwrap_or_else(|| crate::rt::Refusal {
                        setting: format!("cpu_affinity = {cpus:?}"),
                        reason: "the process did not start".into(),
                    });
                Err(StackError::Pinning {
                    node,
                    setting: refusal.setting,
                    reason: refusal.reason,
                })
            }
        }
    }

    fn check_alive(&mut self) -> Result<(), StackError> {
        for i in 0..self.procs.len() {
            if let Some(exit) = self.procs[i].1.try_wait()? {
                let node = self.procs[i].0;
                return Err(StackError::ExitedEarly {
                    node,
                    exit,
                    stderr: self.stderr_tail(node),
                });
            }
        }
        Ok(())
    }

    fn wait_ready(&mut self, ns: &Namespace) -> Result<(), StackError> {
        let node = FloeNode::builder("floe-stack-ready")
            .namespace(*ns)
            .create()?;
        let until = Instant::now() + self.cfg.ready_timeout;
        let interrupt = self.cfg.interrupt.clone();
        for i in 0..self.procs.len() {
            let who = self.procs[i].0;
            for &topic in who.ready_topics() {
                while node.port_counts(topic).is_none_or(|c| c.publishers == 0) {
                    self.check_alive()?;
                    if interrupt.as_ref().is_some_and(Shutdown::requested) {
                        return Err(ProcessError::Interrupted {
                            name: who.binary().into(),
                        }
                        .into());
                    }
                    if Instant::now() > until {
                        return Err(StackError::NotReady {
                            node: who,
                            topic,
                            timeout: self.cfg.ready_timeout,
                        });
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
        }
        Ok(())
    }

    /// Starts floe-sim with `--clock clock --seed seed --episodes episodes` (and
    /// `--trajectory`, `--stats`, extra arguments as configured) and returns its pid;
    /// [`wait_sim()`](Self::wait_sim) collects its episodes.
    pub fn start_sim(
        &mut self,
        clock: ClockMode,
        seed: u64,
        episodes: u32,
    ) -> Result<u32, StackError> {
        if self
            .sim
            .as_mut()
            .is_some_and(|s| matches!(s.try_wait(), Ok(None)))
        {
            return Err(StackError::SimRunning);
        }
        let mut args = vec![
            "--clock".to_string(),
            clock.to_string(),
            "--seed".into(),
            seed.to_string(),
            "--episodes".into(),
            episodes.to_string(),
        ];
        if self.cfg.trajectory {
            args.push("--trajectory".into());
            args.push(self.trajectory_path().display().to_string());
        }
        let mut sim = self.spawn(Node::Sim, &args, Stdio::piped())?;
        sim.capture_stdout();
        let pid = sim.id();
        self.sim = Some(sim);
        Ok(pid)
    }

    /// Waits for floe-sim to end (watching that the others keep running), then reads its
    /// summaries (one per episode; fewer than `episodes` only if `--max-total-ticks` or
    /// `--max-sim-seconds` cut the run short) and its trajectory.
    pub fn wait_sim(&mut self) -> Result<EpisodesRun, StackError> {
        let timeout = self.cfg.sim_timeout;
        let interrupt = self.cfg.interrupt.clone();
        let deadline = Instant::now() + timeout;
        let exit = loop {
            let sim = self.sim.as_mut().ok_or(StackError::SimNotStarted)?;
            if let Some(e) = sim.wait_timeout(Duration::from_millis(5), interrupt.as_ref())? {
                break e;
            }
            self.check_alive()?;
            if Instant::now() > deadline {
                return Err(StackError::SimTimeout(timeout));
            }
        };
        if !matches!(exit, ExitDesc::Code(0 | 3)) {
            return Err(StackError::SimFailed {
                exit,
                stderr: self.stderr_tail(Node::Sim),
            });
        }
        let lines = self
            .sim
            .as_mut()
            .map(Process::take_stdout_lines)
            .unwrap_or_default();
        let episodes = lines
            .iter()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(at, l)| {
                Ok(EpisodeEnd {
                    summary: EpisodeSummary::from_json_line(l)?,
                    at: *at,
                })
            })
            .collect::<Result<Vec<_>, SummaryError>>()?;
        let trajectory = if self.cfg.trajectory {
            trajectory::read(&self.trajectory_path())?
        } else {
            Vec::new()
        };
        Ok(EpisodesRun {
            episodes,
            trajectory,
            exit,
        })
    }

    /// [`start_sim()`](Self::start_sim) then [`wait_sim()`](Self::wait_sim), checking that
    /// every episode reported.
    pub fn run_episodes(
        &mut self,
        clock: ClockMode,
        seed: u64,
        episodes: u32,
    ) -> Result<EpisodesRun, StackError> {
        self.start_sim(clock, seed, episodes)?;
        let run = self.wait_sim()?;
        if run.episodes.len() != episodes as usize {
            return Err(StackError::MissingEpisodes {
                got: run.episodes.len(),
                expected: episodes,
            });
        }
        Ok(run)
    }

    /// `episodes` lockstep episodes from `seed` (episode k runs with seed `seed + k`).
    pub fn run_lockstep(&mut self, seed: u64, episodes: u32) -> Result<EpisodesRun, StackError> {
        self.run_episodes(ClockMode::Lockstep, seed, episodes)
    }

    /// Stops every process (SIGINT in reverse start order, then SIGTERM, SIGKILL), cleans
    /// up dead iceoryx2 nodes and reports what is left of the namespace. A second call
    /// returns the first report.
    pub fn stop(&mut self) -> StopReport {
        if let Some(r) = &self.stopped {
            return r.clone();
        }
        let mut nodes: Vec<Node> = self.procs.iter().map(|(n, _)| *n).collect();
        let mut procs: Vec<&mut Process> = self.procs.iter_mut().map(|(_, p)| p).collect();
        if let Some(sim) = self.sim.as_mut()
            && matches!(sim.try_wait(), Ok(None))
        {
            procs.push(sim);
            nodes.push(Node::Sim);
        }
        let stopped = stop_all(&mut procs, &self.cfg.escalation, &mut std::thread::sleep);
        // A process killed on the way cannot remove its iceoryx2 resources itself.
        let _ = shared_types::cleanup_dead_nodes(None);
        let report = StopReport {
            exits: nodes.into_iter().zip(stopped.exits).collect(),
            escalated: stopped.escalated,
            leftover_services: leftover_services(&self.ns),
        };
        self.stopped = Some(report.clone());
        report
    }
}

fn leftover_services(ns: &str) -> Vec<String> {
    let Ok(ns) = Namespace::new(ns) else {
        return Vec::new();
    };
    let node = match FloeNode::builder("floe-stack-check").namespace(ns).create() {
        Ok(node) => node,
        Err(e) => return vec![format!("(cannot list the services: {e})")],
    };
    match node.list_services(Some(&ns)) {
        Ok(services) => services
            .into_iter()
            .map(|s| format!("{}/{}", s.namespace, s.topic))
            .collect(),
        Err(e) => vec![format!("(cannot list the services: {e})")],
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        self.stop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_binary_is_named_and_nothing_starts() {
        let dir = tempfile::tempdir().unwrap();
        let e = Stack::builder("missing")
            .bin_dir(dir.path())
            .start()
            .unwrap_err();
        assert!(
            matches!(
                e,
                StackError::BinaryMissing {
                    binary: "floe-drive",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("floe-drive"), "{e}");
    }

    #[test]
    fn a_bad_tag_is_a_namespace_error() {
        let e = Stack::builder("no/slash").start().unwrap_err();
        assert!(matches!(e, StackError::Namespace(_)), "{e}");
    }

    #[test]
    fn nodes_name_their_binaries_in_start_order() {
        let names: Vec<&str> = Node::ALL.iter().map(|n| n.binary()).collect();
        assert_eq!(
            names,
            ["floe-drive", "floe-slam", "floe-policy", "floe-sim"]
        );
        assert!(Node::Sim.ready_topics().is_empty());
    }
}
