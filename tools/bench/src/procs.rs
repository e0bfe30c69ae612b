//! Processes the benchmark starts besides the floe stack (the echo peers, `floe-train`):
//! `floe_launch`'s [`Process`] (own process group, SIGINT if the benchmark dies, stopped
//! and reaped on drop) with the benchmark's string errors; the floe binaries' directory;
//! and the scratch directory type the benchmarks share.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use floe_launch::process::{Escalation, ExitDesc, Process, ProcessError};
use floe_runtime::Shutdown;
/// The benchmark's scratch directory (removed when it drops).
pub use tempfile::TempDir;

/// A started process, stopped on drop.
#[derive(Debug)]
pub struct Proc {
    pub name: String,
    process: Process,
}

/// Starts `bin` with `args`; stdin from /dev/null, stdout as given, stderr into `stderr` (a
/// file) or discarded.
pub fn spawn<I, S>(
    bin: &Path,
    args: I,
    stdout: Stdio,
    stderr: Option<&Path>,
) -> Result<Proc, String>
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let name = bin
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| bin.display().to_string());
    let err = match stderr {
        Some(p) => Stdio::from(
            std::fs::File::create(p).map_err(|e| format!("cannot create {}: {e}", p.display()))?,
        ),
        None => Stdio::null(),
    };
    let mut cmd = Command::new(bin);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(err);
    let process = Process::spawn(name.clone(), &mut cmd).map_err(|e| e.to_string())?;
    Ok(Proc { name, process })
}

impl Proc {
    pub fn id(&self) -> u32 {
        self.process.id()
    }

    /// The child, e.g. to take its stdout.
    pub fn child_mut(&mut self) -> Option<&mut Child> {
        Some(self.process.child_mut())
    }

    /// Waits up to `timeout` for the process to exit by itself, polling `shutdown`; `None` if
    /// it still runs.
    pub fn wait_timeout(
        &mut self,
        timeout: Duration,
        shutdown: Option<&Shutdown>,
    ) -> Result<Option<ExitDesc>, String> {
        self.process
            .wait_timeout(timeout, shutdown)
            .map_err(|e| match e {
                ProcessError::Interrupted { .. } => "interrupted".into(),
                e => e.to_string(),
            })
    }

    /// SIGINT, up to `grace` to exit, then SIGTERM and after a second SIGKILL. Returns how it
    /// ended.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitDesc> {
        self.process.stop(&Escalation {
            grace,
            term_timeout: Duration::from_secs(1),
        })
    }
}

/// The last non-empty line of a file (a process's stderr), for error messages.
pub fn last_line(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .map(str::to_string)
}

/// The directory of the floe binaries: `--bin-dir`, else the directory of this executable.
pub fn bin_dir(given: Option<&Path>) -> Result<PathBuf, String> {
    if let Some(d) = given {
        return Ok(d.to_path_buf());
    }
    let exe = std::env::current_exe()
        .map_err(|e| format!("cannot locate the floe-bench executable: {e}"))?;
    exe.parent()
        .map(Path::to_path_buf)
        .ok_or_else(|| format!("{} has no parent directory", exe.display()))
}

/// `dir/name` if it is a file, else an error saying how to build it.
pub fn find_bin(dir: &Path, name: &str) -> Result<PathBuf, String> {
    let p = dir.join(name);
    if p.is_file() {
        Ok(p)
    } else {
        Err(format!(
            "{name} not found in {} (build it: cargo build --release -p floe-bench -p floe-sim -p floe-drive -p floe-slam -p floe-policy, or pass --bin-dir)",
            dir.display()
        ))
    }
}

/// A scratch directory for one benchmark run.
pub fn scratch_dir() -> Result<TempDir, String> {
    tempfile::Builder::new()
        .prefix("floe-bench-")
        .tempdir()
        .map_err(|e| format!("cannot create a scratch directory: {e}"))
}
