//! Harness for process-level tests: find (and if need be build) the floe binaries, start
//! them in a namespace of their own, and stop every one of them when the guard drops,
//! pass or fail.
//!
//! ```no_run
//! let mut stack = floe_tests::Processes::new("doc");
//! stack.spawn("floe-drive", &["--scenario", "club-room"]);
//! // ... the guard sends SIGINT, then SIGKILL, to everything it started
//! ```

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The workspace's target directory (the test binary lives in `target/<profile>/deps`).
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps")
        .to_path_buf()
}

const PACKAGES: [&str; 7] = [
    "floe-sim",
    "floe-drive",
    "floe-slam",
    "floe-policy",
    "floe",
    "floe-launch",
    "floe-scenario",
];

/// The path of a floe binary, built once per test process with the cargo that runs the
/// tests (so `cargo test` alone is enough on a fresh clone).
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<Result<(), String>> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let profile = target_dir()
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut cmd = Command::new(cargo);
        cmd.arg("build").arg("--bins").arg("--quiet");
        if profile == "release" {
            cmd.arg("--release");
        }
        for p in PACKAGES {
            cmd.arg("-p").arg(p);
        }
        match cmd.status() {
            Ok(s) if s.success() => Ok(()),
            Ok(s) => Err(format!("cargo build of the floe binaries failed: {s}")),
            Err(e) => Err(format!("cannot run cargo to build the floe binaries: {e}")),
        }
    });
    if let Err(e) = built {
        panic!("{e}");
    }
    let path = target_dir().join(name);
    assert!(
        path.exists(),
        "no binary {name} in {} after building {PACKAGES:?}",
        target_dir().display()
    );
    path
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

/// A scratch directory, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("floe-{}", unique_ns(tag)));
        std::fs::create_dir_all(&p).expect("temp dir");
        Self(p)
    }

    pub fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Processes started by a test; all stopped on drop.
pub struct Processes {
    pub ns: String,
    children: Mutex<Vec<(String, Child)>>,
}

impl Processes {
    pub fn new(tag: &str) -> Self {
        Self {
            ns: unique_ns(tag),
            children: Mutex::new(Vec::new()),
        }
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

    /// Starts `name` with `--ns <ns>` and `args`; stdout piped, stderr inherited.
    pub fn spawn(&mut self, name: &str, args: &[&str]) -> u32 {
        let ns = self.ns.clone();
        let mut all = vec!["--ns", ns.as_str()];
        all.extend_from_slice(args);
        self.spawn_plain(name, &all)
    }

    /// Starts `name` with exactly `args` (no `--ns` added); stdout piped, stderr inherited.
    pub fn spawn_plain(&mut self, name: &str, args: &[&str]) -> u32 {
        let child = Command::new(bin(name))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        let pid = child.id();
        self.children
            .lock()
            .unwrap()
            .push((name.to_string(), child));
        pid
    }

    /// Waits for `name` to exit (up to `timeout`) and returns its exit code and stdout.
    pub fn wait_output(&mut self, name: &str, timeout: Duration) -> (Option<i32>, String) {
        let mut children = self.children.lock().unwrap();
        let i = children
            .iter()
            .position(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("{name} was not started"));
        let (_, mut child) = children.remove(i);
        drop(children);
        let deadline = Instant::now() + timeout;
        loop {
            match child.try_wait() {
                Ok(Some(_)) => break,
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                _ => {
                    let _ = child.kill();
                    let _ = child.wait();
                    panic!("{name} did not exit within {timeout:?}");
                }
            }
        }
        let out = child.wait_with_output().expect("child output");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    }

    /// SIGINT to everything still running (reverse start order), then SIGKILL after `grace`.
    pub fn stop_all(&mut self, grace: Duration) -> Vec<(String, Option<i32>)> {
        let mut children = std::mem::take(&mut *self.children.lock().unwrap());
        for (_, c) in children.iter().rev() {
            signal(c.id(), "INT");
        }
        let deadline = Instant::now() + grace;
        let mut codes = Vec::new();
        for (name, c) in children.iter_mut() {
            loop {
                match c.try_wait() {
                    Ok(Some(s)) => {
                        codes.push((name.clone(), s.code()));
                        break;
                    }
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    _ => {
                        let _ = c.kill();
                        let _ = c.wait();
                        codes.push((name.clone(), None));
                        break;
                    }
                }
            }
        }
        codes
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

impl Drop for Processes {
    fn drop(&mut self) {
        self.stop_all(Duration::from_secs(3));
    }
}

/// Parses the trajectory CSV `floe-sim --trajectory` writes.
pub fn read_trajectory(path: &Path) -> Vec<(u32, u64, [f32; 3])> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[1].parse().unwrap(),
                [
                    f[2].parse().unwrap(),
                    f[3].parse().unwrap(),
                    f[4].parse().unwrap(),
                ],
            )
        })
        .collect()
}

/// Runs the four processes in lockstep for one episode of `scenario` with `seed` and
/// `policy` in a fresh namespace, each with `--stats DIR/<p>.json`; returns floe-sim's
/// summary line and its ground-truth trajectory (`DIR/trajectory.csv`).
pub fn run_lockstep(
    scenario: &str,
    seed: u64,
    policy: &str,
    dir: &TempDir,
) -> (serde_json::Value, Vec<(u32, u64, [f32; 3])>, String) {
    let mut stack = Processes::new("lockstep");
    let stats = |p: &str| dir.path(&format!("{p}.json")).display().to_string();
    let (sd, ss, sp) = (stats("drive"), stats("slam"), stats("policy"));
    stack.spawn("floe-drive", &["--scenario", scenario, "--stats", &sd]);
    stack.spawn("floe-slam", &["--scenario", scenario, "--stats", &ss]);
    stack.spawn(
        "floe-policy",
        &["--scenario", scenario, "--policy", policy, "--stats", &sp],
    );
    let traj = dir.path("trajectory.csv").display().to_string();
    let st = stats("sim");
    let seed = seed.to_string();
    stack.spawn(
        "floe-sim",
        &[
            "--scenario",
            scenario,
            "--clock",
            "lockstep",
            "--seed",
            &seed,
            "--trajectory",
            &traj,
            "--stats",
            &st,
        ],
    );
    let (code, out) = stack.wait_output("floe-sim", Duration::from_secs(180));
    let codes = stack.stop_all(Duration::from_secs(5));
    for (name, c) in codes {
        assert_eq!(c, Some(0), "{name} did not exit cleanly on SIGINT");
    }
    assert!(matches!(code, Some(0) | Some(3)), "floe-sim exit {code:?}");
    let line = out.lines().last().expect("floe-sim printed its summary");
    let summary: serde_json::Value = serde_json::from_str(line).expect("summary is JSON");
    (
        summary,
        read_trajectory(&dir.0.join("trajectory.csv")),
        stack.ns.clone(),
    )
}
