//! Processes the benchmark starts: each one is stopped (SIGINT, then SIGKILL) when its guard
//! drops, pass or fail, and asked to stop by the kernel (SIGINT) if the benchmark itself dies.

use std::ffi::OsStr;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;

/// A started process, stopped on drop.
#[derive(Debug)]
pub struct Proc {
    pub name: String,
    child: Option<Child>,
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
    // SAFETY: the closure runs in the forked child before exec and only calls prctl(2),
    // which is async-signal-safe; it touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            // If the benchmark dies (even by SIGKILL), the child gets SIGINT and shuts down
            // cleanly instead of running on.
            libc::prctl(
                libc::PR_SET_PDEATHSIG,
                libc::SIGINT as libc::c_ulong,
                0,
                0,
                0,
            );
            Ok(())
        });
    }
    let child = cmd
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
    Ok(Proc {
        name,
        child: Some(child),
    })
}

impl Proc {
    pub fn id(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// The child, e.g. to take its stdout.
    pub fn child_mut(&mut self) -> Option<&mut Child> {
        self.child.as_mut()
    }

    /// Sends `sig` if the process still runs.
    pub fn signal(&mut self, sig: libc::c_int) {
        if let Some(c) = self.child.as_mut()
            && matches!(c.try_wait(), Ok(None))
        {
            // SAFETY: kill(2) on the pid of a child we have not reaped yet (so the pid
            // cannot have been reused); no memory is involved.
            unsafe {
                libc::kill(c.id() as libc::pid_t, sig);
            }
        }
    }

    /// Waits up to `timeout` for the process to exit by itself, polling `shutdown`; `None` if
    /// it still runs.
    pub fn wait_timeout(
        &mut self,
        timeout: Duration,
        shutdown: Option<&Shutdown>,
    ) -> Result<Option<ExitStatus>, String> {
        let Some(c) = self.child.as_mut() else {
            return Ok(None);
        };
        let deadline = Instant::now() + timeout;
        loop {
            match c.try_wait() {
                Ok(Some(s)) => return Ok(Some(s)),
                Ok(None) => {}
                Err(e) => return Err(format!("cannot wait for {}: {e}", self.name)),
            }
            if shutdown.is_some_and(Shutdown::requested) {
                return Err("interrupted".into());
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// SIGINT, up to `grace` to exit, then SIGKILL. Returns the exit status (`None` if it
    /// had to be killed).
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        self.signal(libc::SIGINT);
        let status = self.wait_timeout(grace, None).ok().flatten();
        if status.is_some() {
            return status;
        }
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
        None
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut()
            && matches!(c.try_wait(), Ok(None))
        {
            self.stop(Duration::from_secs(3));
        }
    }
}

/// A scratch directory removed on drop.
#[derive(Debug)]
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Result<Self, String> {
        let p = std::env::temp_dir().join(format!("floe-bench-{}-{tag}", std::process::id()));
        std::fs::create_dir_all(&p).map_err(|e| format!("cannot create {}: {e}", p.display()))?;
        Ok(Self(p))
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
