//! Harness for process-level tests: find (and if need be build) the floe binaries, start
//! them in a namespace of their own with `floe_launch`'s [`Stack`] and [`Process`], and stop
//! every one of them when the guard drops, pass or fail.
//!
//! ```no_run
//! // The four processes, one lockstep episode, typed summary and trajectory:
//! let run = floe_tests::run_lockstep("club-room", 3, "dwa");
//! assert_eq!(run.summary.ticks + 1, run.trajectory.len() as u64);
//! // Any floe command, stopped (SIGINT, SIGTERM, SIGKILL) when `procs` drops:
//! let mut procs = floe_tests::Processes::new("doc");
//! procs.spawn("floe-drive", &["--scenario", "club-room"]);
//! ```

mod background;
mod largest_alloc;
mod pace;
pub use background::Background;
pub use largest_alloc::{LargestAlloc, largest_allocation, reset_largest_allocation};
pub use pace::{MAX_PAUSE, Pace};

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use floe_launch::process::{Escalation, Process, stop_all};
use floe_launch::stack::{Node, Stack, StackBuilder};
use floe_sim::EpisodeSummary;
use floe_sim::trajectory::PoseRow;

/// The workspace's target directory (the test binary lives in `target/<profile>/deps`).
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps")
        .to_path_buf()
}

/// Builds every binary of the workspace, once per test process, with the cargo that runs
/// the tests (so `cargo test` alone is enough on a fresh clone), and returns the directory
/// they are in.
///
/// The selection is `--workspace --bins --tests`: the same packages and dev-dependencies as
/// `cargo test --workspace`, so cargo resolves every dependency's features as the test run
/// did and builds only the executables it did not (a `-p` list resolves features for those
/// packages alone and rebuilt tokio, the Foxglove SDK and their dependents: minutes of CI).
pub fn built_binaries() -> &'static Path {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let dir = target_dir();
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "--workspace", "--bins", "--tests", "--quiet"]);
        // Without the variables cargo sets for a test's run: build scripts that watch them
        // (ring's watches CARGO_MANIFEST_DIR and CARGO_PKG_NAME) would see them changed
        // from the test build's and run again, rebuilding rustls and Zenoh for every
        // test package (a minute of CI each).
        for (key, _) in std::env::vars_os() {
            let key = key.to_string_lossy();
            if key == "OUT_DIR"
                || key == "CARGO_PRIMARY_PACKAGE"
                || key == "CARGO_TARGET_TMPDIR"
                || [
                    "CARGO_PKG_",
                    "CARGO_MANIFEST_",
                    "CARGO_CRATE_",
                    "CARGO_BIN_",
                ]
                .iter()
                .any(|p| key.starts_with(p))
            {
                cmd.env_remove(&*key);
            }
        }
        if dir.file_name().is_some_and(|p| p == "release") {
            cmd.arg("--release");
        }
        match cmd.status() {
            Ok(s) if s.success() => Ok(dir),
            Ok(s) => Err(format!("cargo build of the floe binaries failed: {s}")),
            Err(e) => Err(format!("cannot run cargo to build the floe binaries: {e}")),
        }
    });
    match built {
        Ok(dir) => dir,
        Err(e) => panic!("{e}"),
    }
}

/// The path of a floe binary of this build ([`built_binaries`]).
pub fn bin(name: &str) -> PathBuf {
    let path = built_binaries().join(name);
    assert!(
        path.exists(),
        "no binary {name} in {} after building the workspace's binaries",
        path.parent().unwrap_or(Path::new("")).display()
    );
    path
}

/// A [`Stack`] of the floe binaries of this build (built if need be), namespace tagged `tag`.
pub fn stack(tag: &str) -> StackBuilder {
    let dir = bin("floe-sim")
        .parent()
        .expect("the binaries' directory")
        .to_path_buf();
    Stack::builder(&format!("t-{tag}")).bin_dir(dir)
}

/// A namespace no other test (in this or another test process) uses.
pub fn unique_ns(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}-{}-{}",
        std::process::id(),
        tag,
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A scratch directory named after `tag`, removed when it drops.
pub fn temp_dir(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("floe-{tag}-"))
        .tempdir()
        .expect("a scratch directory")
}

/// Floe commands started by a test (`floe up`, single processes); all stopped on drop
/// (SIGINT in reverse start order, SIGTERM after 3 s, SIGKILL after 2 s more).
pub struct Processes {
    pub ns: String,
    children: Vec<Process>,
}

impl Processes {
    pub fn new(tag: &str) -> Self {
        Self {
            ns: unique_ns(tag),
            children: Vec::new(),
        }
    }

    /// The four processes in a namespace of their own, realtime at 10 Hz, floe-policy on
    /// the DWA baseline, an episode of up to 300 simulated seconds.
    pub fn realtime_stack(tag: &str) -> Self {
        let mut p = Self::new(tag);
        p.spawn("floe-drive", &[]);
        p.spawn("floe-slam", &[]);
        p.spawn("floe-policy", &["--policy", "dwa"]);
        p.spawn("floe-sim", &["--max-sim-seconds", "300"]);
        p
    }

    /// Runs a floe command to completion (no namespace flag added): exit code, stdout, stderr.
    pub fn run_to_end(
        name: &str,
        args: &[&str],
        env: &[(&str, &str)],
    ) -> (Option<i32>, String, String) {
        let out = Command::new(bin(name))
            .args(args)
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .output()
            .unwrap_or_else(|e| panic!("cannot run {name}: {e}"));
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    /// Starts `name` with `--ns <ns>` and `args`; stdout captured, stderr inherited.
    pub fn spawn(&mut self, name: &str, args: &[&str]) -> u32 {
        let ns = self.ns.clone();
        let mut all = vec!["--ns", ns.as_str()];
        all.extend_from_slice(args);
        self.spawn_plain(name, &all)
    }

    /// Starts `name` with exactly `args` (no `--ns` added); stdout captured, stderr inherited.
    pub fn spawn_plain(&mut self, name: &str, args: &[&str]) -> u32 {
        let mut cmd = Command::new(bin(name));
        cmd.args(args).stderr(Stdio::inherit());
        self.spawn_command(name, &mut cmd)
    }

    /// Starts `name` with exactly `args`, its stderr and stdout captured together (for
    /// `floe launch`, which writes its children's lines to stderr).
    pub fn spawn_merged(&mut self, name: &str, args: &[&str]) -> u32 {
        let mut cmd = Command::new("sh");
        cmd.arg("-c")
            .arg("exec \"$0\" \"$@\" 2>&1")
            .arg(bin(name))
            .args(args);
        self.spawn_command(name, &mut cmd)
    }

    /// Starts `cmd` as `name`, stdin closed and stdout captured, and keeps it to stop.
    fn spawn_command(&mut self, name: &str, cmd: &mut Command) -> u32 {
        cmd.stdin(Stdio::null()).stdout(Stdio::piped());
        let mut child = Process::spawn(name, cmd).unwrap_or_else(|e| panic!("{e}"));
        child.capture_stdout();
        let pid = child.id();
        self.children.push(child);
        pid
    }

    /// Waits for `name` to exit (up to `timeout`) and returns its exit code and stdout.
    pub fn wait_output(&mut self, name: &str, timeout: Duration) -> (Option<i32>, String) {
        let i = self
            .children
            .iter()
            .position(|c| c.name() == name)
            .unwrap_or_else(|| panic!("{name} was not started"));
        let mut child = self.children.remove(i);
        let exit = child
            .wait_timeout(timeout, None)
            .unwrap_or_else(|e| panic!("{e}"))
            .unwrap_or_else(|| panic!("{name} did not exit within {timeout:?}"));
        let mut out = String::new();
        for (_, line) in child.take_stdout_lines() {
            out.push_str(&line);
            out.push('\n');
        }
        (exit.code(), out)
    }

    /// Stops everything still running (SIGINT in reverse start order, SIGTERM after
    /// `grace`, SIGKILL 2 s later); each process's exit code (`None`: ended by a signal).
    pub fn stop_all(&mut self, grace: Duration) -> Vec<(String, Option<i32>)> {
        let mut children = std::mem::take(&mut self.children);
        let mut procs: Vec<&mut Process> = children.iter_mut().collect();
        let escalation = Escalation {
            grace,
            term_timeout: Duration::from_secs(2),
        };
        let stopped = stop_all(&mut procs, &escalation, &mut std::thread::sleep);
        children
            .iter()
            .zip(stopped.exits)
            .map(|(c, e)| (c.name().to_string(), e.and_then(|e| e.code())))
            .collect()
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        self.stop_all(Duration::from_secs(3));
    }
}

/// The pid of a running `binary` started with `--ns ns` (found in /proc), if any.
pub fn find_pid(binary: &str, ns: &str) -> Option<u32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        let is_bin = args.first().is_some_and(|a| a.ends_with(binary.as_bytes()));
        let in_ns = args
            .windows(2)
            .any(|w| w[0] == b"--ns" && w[1] == ns.as_bytes());
        if is_bin && in_ns {
            return Some(pid);
        }
    }
    None
}

/// Waits until `pred` holds, polling every 5 ms, or panics with `what` after `timeout`.
pub fn wait_until(timeout: Duration, what: &str, mut pred: impl FnMut() -> bool) {
    let until = Instant::now() + timeout;
    while !pred() {
        assert!(
            Instant::now() < until,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Sends a signal by name with kill(1) (no `unsafe` for libc's kill in test code).
pub fn signal(pid: u32, sig: &str) {
    let _ = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(pid.to_string())
        .status();
}

/// One lockstep episode of the four real processes.
#[derive(Debug, Clone)]
pub struct LockstepEpisode {
    /// floe-sim's summary line.
    pub summary: EpisodeSummary,
    /// The ground-truth trajectory, one row per tick.
    pub trajectory: Vec<PoseRow>,
    /// The stack's namespace.
    pub ns: String,
    /// Each process's `--stats` object, by node name (`sim`, `drive`, `slam`, `policy`).
    pub stats: HashMap<&'static str, serde_json::Value>,
}

/// Runs the four processes in lockstep for one episode of `scenario` with `seed` and
/// `policy` in a fresh namespace, each with `--stats`; every process must exit 0 on SIGINT
/// and leave no iceoryx2 service behind.
pub fn run_lockstep(scenario: &str, seed: u64, policy: &str) -> LockstepEpisode {
    let mut stack = stack("lockstep")
        .scenario(scenario)
        .policy(policy)
        .stats(true)
        .sim_timeout(Duration::from_secs(180))
        .start()
        .unwrap_or_else(|e| panic!("{e}"));
    let run = stack
        .run_lockstep(seed, 1)
        .unwrap_or_else(|e| panic!("{e}"));
    let stop = stack.stop();
    for (node, exit) in &stop.exits {
        assert_eq!(
            exit.and_then(|e| e.code()),
            Some(0),
            "{node} did not exit cleanly on SIGINT"
        );
    }
    assert!(
        stop.leftover_services.is_empty(),
        "services left behind: {:?}",
        stop.leftover_services
    );
    let stats = Node::ALL
        .iter()
        .map(|n| {
            let path = stack.stats_path(*n);
            let text = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let v =
                serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (n.name(), v)
        })
        .collect();
    LockstepEpisode {
        summary: run.summary().clone(),
        trajectory: run.trajectory,
        ns: stack.namespace().to_string(),
        stats,
    }
}
