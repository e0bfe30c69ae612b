//! Launch files: the one declarative description of a process graph, in TOML.
//!
//! ```toml
//! [launch]
//! name = "demo"
//! grace_period_s = 3.0      # SIGINT, then SIGTERM after this long
//! term_timeout_s = 2.0      # then SIGKILL after this long
//!
//! [vars]                    # defaults; `--set key=value` overrides
//! ns = "default"
//!
//! [[process]]
//! name = "drive"
//! binary = "floe-drive"     # next to floe-launch, on PATH, or a path
//! args = ["--ns", "${ns}"]
//! env = { FLOE_IOX2_LOG = "warn" }
//! restart = "on-failure"    # never | on-failure | always
//! max_restarts = 3
//! restart_delay_s = 0.5     # doubled after each restart
//! critical = false          # its final exit stops the whole stack
//! after = []                # start once these are ready
//! # an argument that expands to "" is dropped: args = ["${maybe_flag}"]
//! ready_topics = ["wheel_cmd"]  # ready when these topics have a publisher in ${ns}
//! cpu_affinity = [1]        # run only on these CPUs (indices below 1024, no repeats)
//! sched = { policy = "fifo", priority = 20 }  # fifo | rr (priority 1..=99) | other
//! mlockall = true           # lock its memory (a floe process does it at start)
//! rt_required = false       # a refusal by the system: a warning (false) or the stack stops
//! ```
//!
//! The real-time settings ([`crate::rt`]) are applied before the program runs, so all its
//! threads have them; the supervisor prints one line per process saying what was applied.
//! What the system refuses (no CAP_SYS_NICE or RLIMIT_RTPRIO, a CPU that is offline or
//! absent) is a warning, or with `rt_required = true` stops the stack with one line naming
//! the process, the setting and the OS reason.
//!
//! Everything is checked before anything starts: unknown keys, unknown or cyclic `after`
//! references, undefined `${variables}`, binaries that cannot be found, unknown topics,
//! durations outside [`MIN_SECONDS`] ..= [`MAX_SECONDS`] (NaN included), CPU lists that are
//! empty, repeat a CPU or name one from [`MAX_CPUS`] on, unknown scheduling policies and
//! priorities outside 1..=99 (fifo, rr) or other than 0 (other), environment
//! names that are empty or hold `=` or a NUL byte, NUL bytes in anything handed to a
//! process (arguments, environment values, binary, `cwd`, after substitution), and a
//! `log_dir` that cannot be created or written; every error names the file, line and field.
//!
//! ```
//! let plan = floe_launch::launch_file::parse(
//!     "demo.toml",
//!     "[vars]\nmsg = \"hi\"\n[[process]]\nname = \"say\"\nbinary = \"sh\"\nargs = [\"-c\", \"echo ${msg}\"]\n",
//!     &[],
//! ).unwrap();
//! assert_eq!(plan.processes[0].args, ["-c", "echo hi"]);
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use floe_runtime::{FileError, MAX_SECONDS, MIN_SECONDS, number_in};
use serde::Deserialize;
use shared_types::Topic;
use toml::Spanned;

use crate::rt::{MAX_CPUS, Policy, RtSettings, Sched};

/// When a process is restarted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// Never.
    #[default]
    Never,
    /// When it exits with a non-zero status or a signal.
    OnFailure,
    /// Whenever it exits (until the stack stops).
    Always,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    launch: Option<RawLaunch>,
    #[serde(default)]
    vars: BTreeMap<String, Spanned<String>>,
    #[serde(default)]
    process: Vec<Spanned<RawProcess>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLaunch {
    name: Option<String>,
    grace_period_s: Option<Spanned<f64>>,
    term_timeout_s: Option<Spanned<f64>>,
    log_dir: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProcess {
    name: Spanned<String>,
    binary: Spanned<String>,
    #[serde(default)]
    args: Vec<Spanned<String>>,
    #[serde(default)]
    env: BTreeMap<String, Spanned<String>>,
    cwd: Option<Spanned<String>>,
    #[serde(default)]
    restart: Restart,
    max_restarts: Option<Spanned<u32>>,
    restart_delay_s: Option<Spanned<f64>>,
    #[serde(default)]
    critical: bool,
    #[serde(default)]
    after: Vec<Spanned<String>>,
    #[serde(default)]
    ready_topics: Vec<Spanned<String>>,
    ready_timeout_s: Option<Spanned<f64>>,
    cpu_affinity: Option<Spanned<Vec<Spanned<i64>>>>,
    sched: Option<Spanned<RawSched>>,
    #[serde(default)]
    mlockall: bool,
    #[serde(default)]
    rt_required: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSched {
    policy: Spanned<String>,
    priority: Option<Spanned<i64>>,
}

/// One process, resolved and checked.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessSpec {
    pub name: String,
    /// The executable, resolved to a path.
    pub binary: PathBuf,
    pub args: Vec<String>,
    pub env: Vec<(String, String)>,
    pub cwd: Option<PathBuf>,
    pub restart: Restart,
    pub max_restarts: u32,
    pub restart_delay: Duration,
    pub critical: bool,
    /// Indices of the processes this one starts after.
    pub after: Vec<usize>,
    pub ready_topics: Vec<Topic>,
    pub ready_timeout: Duration,
    /// CPU affinity, scheduling class, `mlockall`, `rt_required`.
    pub rt: RtSettings,
}

/// A checked launch file.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchPlan {
    pub name: String,
    /// The namespace the readiness checks look in (`${ns}`, else `$FLOE_NS`, else default).
    pub namespace: String,
    pub processes: Vec<ProcessSpec>,
    /// Processes in start order (every process after the ones it names in `after`).
    pub start_order: Vec<usize>,
    pub grace_period: Duration,
    pub term_timeout: Duration,
    pub log_dir: Option<PathBuf>,
}

struct Ctx<'a> {
    file: &'a str,
    text: &'a str,
}

impl Ctx<'_> {
    fn err(
        &self,
        span: std::ops::Range<usize>,
        field: impl Into<String>,
        msg: impl Into<String>,
    ) -> FileError {
        FileError::at_span(self.file, self.text, span, Some(field.into()), msg.into())
    }

    /// A duration field: [`MIN_SECONDS`] to [`MAX_SECONDS`], like every duration flag.
    fn seconds(
        &self,
        v: &Option<Spanned<f64>>,
        field: &str,
        default: f64,
    ) -> Result<Duration, FileError> {
        match v {
            None => Ok(Duration::from_secs_f64(default)),
            Some(s) => {
                // `{:?}` keeps exponents (1e-300) and spells NaN and inf as `number_in` reads them.
                let x = number_in(
                    &format!("{:?}", s.get_ref()),
                    MIN_SECONDS,
                    MAX_SECONDS,
                    "seconds",
                )
                .map_err(|e| self.err(s.span(), field, e))?;
                Ok(Duration::from_secs_f64(x))
            }
        }
    }

    /// A process's real-time settings; `f` names a field of this process.
    fn rt_settings(
        &self,
        p: &RawProcess,
        f: &dyn Fn(&str) -> String,
    ) -> Result<RtSettings, FileError> {
        let mut cpu_affinity = Vec::new();
        if let Some(list) = &p.cpu_affinity {
            if list.get_ref().is_empty() {
                return Err(self.err(
                    list.span(),
                    f("cpu_affinity"),
                    "an empty list allows no CPU (leave cpu_affinity out to run on any)",
                ));
            }
            for (k, cpu) in list.get_ref().iter().enumerate() {
                let field = f(&format!("cpu_affinity[{k}]"));
                let n = *cpu.get_ref();
                let index = u16::try_from(n)
                    .ok()
                    .filter(|&c| c < MAX_CPUS)
                    .ok_or_else(|| {
                        self.err(
                            cpu.span(),
                            &field,
                            format!("CPU {n} is outside 0..={}", MAX_CPUS - 1),
                        )
                    })?;
                if cpu_affinity.contains(&index) {
                    return Err(self.err(
                        cpu.span(),
                        field,
                        format!("CPU {index} is listed twice"),
                    ));
                }
                cpu_affinity.push(index);
            }
        }
        let sched = match &p.sched {
            None => None,
            Some(s) => {
                let s = s.get_ref();
                let name = s.policy.get_ref();
                let policy = Policy::from_name(name).ok_or_else(|| {
                    self.err(
                        s.policy.span(),
                        f("sched.policy"),
                        format!("unknown policy {name:?} (policies: {})", Policy::NAMES),
                    )
                })?;
                let priority = match (&s.priority, policy.is_realtime()) {
                    (None, true) => {
                        return Err(self.err(
                            s.policy.span(),
                            f("sched.policy"),
                            format!("policy {name:?} needs a priority 1..=99"),
                        ));
                    }
                    (None, false) => 0,
                    (Some(pr), true) => u8::try_from(*pr.get_ref())
                        .ok()
                        .filter(|v| (1..=99).contains(v))
                        .ok_or_else(|| {
                            self.err(
                                pr.span(),
                                f("sched.priority"),
                                format!(
                                    "priority {} is outside 1..=99 (policy {name:?})",
                                    pr.get_ref()
                                ),
                            )
                        })?,
                    (Some(pr), false) => {
                        if *pr.get_ref() != 0 {
                            return Err(self.err(
                                pr.span(),
                                f("sched.priority"),
                                format!(
                                    "policy \"other\" takes no priority (or 0), got {}",
                                    pr.get_ref()
                                ),
                            ));
                        }
                        0
                    }
                };
                Some(Sched { policy, priority })
            }
        };
        Ok(RtSettings {
            cpu_affinity,
            sched,
            mlockall: p.mlockall,
            required: p.rt_required,
        })
    }

    /// `${var}` substitution that must also be passable to a process (no NUL byte).
    fn os_string(
        &self,
        s: &Spanned<String>,
        field: &str,
        vars: &BTreeMap<String, String>,
    ) -> Result<String, FileError> {
        let v = self.substitute(s, field, vars)?;
        if v.contains('\0') {
            return Err(self.err(
                s.span(),
                field,
                format!("{v:?} contains a NUL byte, which no program argument, environment variable or path can hold"),
            ));
        }
        Ok(v)
    }

    /// `${var}` substitution; an undefined variable is an error at `span`.
    fn substitute(
        &self,
        s: &Spanned<String>,
        field: &str,
        vars: &BTreeMap<String, String>,
    ) -> Result<String, FileError> {
        let raw = s.get_ref();
        let mut out = String::with_capacity(raw.len());
        let mut rest = raw.as_str();
        while let Some(i) = rest.find("${") {
            out.push_str(&rest[..i]);
            let after = &rest[i + 2..];
            let Some(j) = after.find('}') else {
                return Err(self.err(s.span(), field, format!("unclosed `${{` in {raw:?}")));
            };
            let name = &after[..j];
            match vars.get(name) {
                Some(v) => out.push_str(v),
                None => {
                    let known: Vec<&str> = vars.keys().map(String::as_str).collect();
                    return Err(self.err(
                        s.span(),
                        field,
                        format!("undefined variable ${{{name}}} (defined: {}; set it with --set {name}=...)", known.join(", ")),
                    ));
                }
            }
            rest = &after[j + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }
}

/// Whether `dir` can hold the processes' log files: an existing writable directory, or one
/// that can be created (its nearest existing ancestor is a writable directory). Leaves
/// nothing behind. The error says what is in the way.
pub fn check_log_dir(dir: &Path) -> Result<(), String> {
    if dir.as_os_str().is_empty() {
        return Err("an empty path is no directory".into());
    }
    let mut existing = dir;
    loop {
        match existing.symlink_metadata() {
            Ok(_) => break,
            // Missing, or a file where a directory should be: look further up.
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
                ) =>
            {
                match existing.parent() {
                    Some(p) if !p.as_os_str().is_empty() => existing = p,
                    _ => {
                        existing = Path::new(".");
                        break;
                    }
                }
            }
            Err(e) => return Err(format!("cannot look at {}: {e}", existing.display())),
        }
    }
    // Follows symbolic links: a link to a directory is a directory.
    match existing.metadata() {
        Ok(m) if m.is_dir() => {}
        Ok(_) if existing == dir => {
            return Err(format!("{} is not a directory", dir.display()));
        }
        Ok(_) => {
            return Err(format!(
                "cannot create {}: {} is not a directory",
                dir.display(),
                existing.display()
            ));
        }
        Err(e) => return Err(format!("cannot look at {}: {e}", existing.display())),
    }
    // Whether a file can be created there is best answered by the kernel (permissions, ACLs,
    // read-only mounts): an unnamed temporary file, gone when it drops.
    tempfile::tempfile_in(existing).map(drop).map_err(|e| {
        if existing == dir {
            format!("cannot write in {}: {e}", dir.display())
        } else {
            format!(
                "cannot create {}: cannot write in {}: {e}",
                dir.display(),
                existing.display()
            )
        }
    })
}

/// Whether the log files `dir/<name>.log` of these processes can be written: each one is a
/// regular file that opens for writing, or does not exist yet (see [`check_log_dir`] for
/// the directory). A directory, FIFO or device in the way is refused (a FIFO without a
/// reader would block the supervisor). Changes nothing.
pub fn check_log_files<'a>(
    dir: &Path,
    names: impl IntoIterator<Item = &'a str>,
) -> Result<(), String> {
    for name in names {
        let path = dir.join(format!("{name}.log"));
        match path.metadata() {
            Ok(m) if m.is_file() => {
                // Appending to nothing leaves the file as it is.
                std::fs::OpenOptions::new()
                    .append(true)
                    .open(&path)
                    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
            }
            Ok(m) if m.is_dir() => {
                return Err(format!("{} is a directory", path.display()));
            }
            Ok(_) => return Err(format!("{} is not a regular file", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(format!("cannot look at {}: {e}", path.display())),
        }
    }
    Ok(())
}

/// Where `floe-launch` looks for a binary named without a path: next to itself, then PATH.
pub fn resolve_binary(name: &str) -> Option<PathBuf> {
    if name.contains('/') {
        let p = PathBuf::from(name);
        return is_executable(&p).then_some(p);
    }
    let own_dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf));
    let path_dirs = std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .unwrap_or_default();
    own_dir
        .into_iter()
        .chain(path_dirs)
        .map(|d| d.join(name))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    p.metadata()
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// Parses and checks launch-file text. `sets` are `--set key=value` overrides.
pub fn parse(file: &str, text: &str, sets: &[(String, String)]) -> Result<LaunchPlan, FileError> {
    let raw: RawFile = toml::from_str(text).map_err(|e| FileError::from_toml(file, text, &e))?;
    let c = Ctx { file, text };

    let mut vars: BTreeMap<String, String> = raw
        .vars
        .iter()
        .map(|(k, v)| (k.clone(), v.get_ref().clone()))
        .collect();
    for (k, v) in sets {
        vars.insert(k.clone(), v.clone());
    }

    let launch = raw.launch.unwrap_or(RawLaunch {
        name: None,
        grace_period_s: None,
        term_timeout_s: None,
        log_dir: None,
    });
    let grace_period = c.seconds(&launch.grace_period_s, "launch.grace_period_s", 3.0)?;
    let term_timeout = c.seconds(&launch.term_timeout_s, "launch.term_timeout_s", 2.0)?;
    let log_dir = match &launch.log_dir {
        Some(d) => {
            let dir = PathBuf::from(c.os_string(d, "launch.log_dir", &vars)?);
            check_log_dir(&dir).map_err(|e| c.err(d.span(), "launch.log_dir", e))?;
            Some(dir)
        }
        None => None,
    };

    if raw.process.is_empty() {
        return Err(FileError::plain(
            file,
            "no [[process]] entries: nothing to launch",
        ));
    }
    let names: Vec<String> = raw
        .process
        .iter()
        .map(|p| p.get_ref().name.get_ref().clone())
        .collect();
    let mut processes = Vec::with_capacity(raw.process.len());
    for (i, p) in raw.process.iter().enumerate() {
        let p = p.get_ref();
        let name = p.name.get_ref();
        let f = |field: &str| format!("process[{i}].{field}");
        if name.is_empty()
            || !name
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_')
        {
            return Err(c.err(
                p.name.span(),
                f("name"),
                format!("{name:?}: use letters, digits, '-' or '_'"),
            ));
        }
        if names[..i].contains(name) {
            return Err(c.err(
                p.name.span(),
                f("name"),
                format!("a second process named {name:?}"),
            ));
        }
        let binary_name = c.os_string(&p.binary, &f("binary"), &vars)?;
        let binary = resolve_binary(&binary_name).ok_or_else(|| {
            c.err(
                p.binary.span(),
                f("binary"),
                format!("no executable {binary_name:?} next to floe-launch or on PATH"),
            )
        })?;
        // An argument that expands to nothing is dropped (optional flags via variables).
        let mut args = Vec::with_capacity(p.args.len());
        for (k, a) in p.args.iter().enumerate() {
            let v = c.os_string(a, &f(&format!("args[{k}]")), &vars)?;
            if !v.is_empty() {
                args.push(v);
            }
        }
        let mut env = Vec::with_capacity(p.env.len());
        for (k, v) in &p.env {
            let field = f(&format!("env.{k:?}"));
            if k.is_empty() || k.contains(['=', '\0']) {
                return Err(c.err(
                    v.span(),
                    field,
                    format!("{k:?} is not an environment variable name: it must be non-empty, without '=' or a NUL byte"),
                ));
            }
            env.push((k.clone(), c.os_string(v, &field, &vars)?));
        }
        let cwd = match &p.cwd {
            Some(d) => {
                let dir = PathBuf::from(c.os_string(d, &f("cwd"), &vars)?);
                if !dir.is_dir() {
                    return Err(c.err(
                        d.span(),
                        f("cwd"),
                        format!("{} is not a directory", dir.display()),
                    ));
                }
                Some(dir)
            }
            None => None,
        };
        let mut after = Vec::with_capacity(p.after.len());
        for (k, a) in p.after.iter().enumerate() {
            match names.iter().position(|n| n == a.get_ref()) {
                Some(j) if j == i => {
                    return Err(c.err(
                        a.span(),
                        f(&format!("after[{k}]")),
                        "a process cannot start after itself",
                    ));
                }
                Some(j) => after.push(j),
                None => {
                    return Err(c.err(
                        a.span(),
                        f(&format!("after[{k}]")),
                        format!(
                            "no process named {:?} (processes: {})",
                            a.get_ref(),
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
        let mut ready_topics = Vec::with_capacity(p.ready_topics.len());
        for (k, t) in p.ready_topics.iter().enumerate() {
            let topic: Topic = t.get_ref().parse().map_err(|_| {
                let all: Vec<&str> = Topic::all().iter().map(|t| t.name()).collect();
                c.err(
                    t.span(),
                    f(&format!("ready_topics[{k}]")),
                    format!(
                        "unknown topic {:?} (topics: {})",
                        t.get_ref(),
                        all.join(", ")
                    ),
                )
            })?;
            ready_topics.push(topic);
        }
        let max_restarts = match &p.max_restarts {
            Some(m) => *m.get_ref(),
            None if p.restart == Restart::Never => 0,
            None => 3,
        };
        processes.push(ProcessSpec {
            name: name.clone(),
            binary,
            args,
            env,
            cwd,
            restart: p.restart,
            max_restarts,
            restart_delay: c.seconds(&p.restart_delay_s, &f("restart_delay_s"), 0.5)?,
            critical: p.critical,
            after,
            ready_topics,
            ready_timeout: c.seconds(&p.ready_timeout_s, &f("ready_timeout_s"), 15.0)?,
            rt: c.rt_settings(p, &f)?,
        });
    }

    if let (Some(dir), Some(d)) = (&log_dir, &launch.log_dir) {
        check_log_files(dir, processes.iter().map(|p| p.name.as_str()))
            .map_err(|e| c.err(d.span(), "launch.log_dir", e))?;
    }

    let start_order = topological_order(&processes).map_err(|cycle| {
        let i = cycle[0];
        let p = raw.process[i].get_ref();
        let path: Vec<&str> = cycle.iter().map(|&k| processes[k].name.as_str()).collect();
        c.err(
            p.after.first().map_or(p.name.span(), |a| a.span()),
            format!("process[{i}].after"),
            format!(
                "`after` forms a cycle: {} -> {}",
                path.join(" -> "),
                path[0]
            ),
        )
    })?;

    let namespace = vars
        .get("ns")
        .cloned()
        .or_else(|| std::env::var(shared_types::Namespace::ENV).ok())
        .unwrap_or_else(|| shared_types::Namespace::DEFAULT.to_string());
    if let Err(e) = shared_types::Namespace::new(&namespace) {
        // Point at the file's `ns` when it is the one in use (not --set or $FLOE_NS).
        return Err(match raw.vars.get("ns") {
            Some(v) if v.get_ref() == &namespace => c.err(v.span(), "vars.ns", e.to_string()),
            _ => FileError::plain(file, format!("variable ns: {e}")),
        });
    }
    Ok(LaunchPlan {
        name: launch.name.unwrap_or_else(|| file.to_string()),
        namespace,
        processes,
        start_order,
        grace_period,
        term_timeout,
        log_dir,
    })
}

/// Reads and checks a launch file.
pub fn load(path: &Path, sets: &[(String, String)]) -> Result<LaunchPlan, FileError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| FileError::plain(&name, format!("cannot read the launch file: {e}")))?;
    parse(&name, &text, sets)
}

/// Start order honouring `after`, or the processes of a cycle.
fn topological_order(ps: &[ProcessSpec]) -> Result<Vec<usize>, Vec<usize>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Active,
        Done,
    }
    fn visit(
        i: usize,
        ps: &[ProcessSpec],
        mark: &mut [Mark],
        order: &mut Vec<usize>,
        stack: &mut Vec<usize>,
    ) -> Result<(), Vec<usize>> {
        match mark[i] {
            Mark::Done => return Ok(()),
            Mark::Active => {
                let from = stack.iter().position(|&k| k == i).unwrap_or(0);
                return Err(stack[from..].to_vec());
            }
            Mark::New => {}
        }
        mark[i] = Mark::Active;
        stack.push(i);
        for &j in &ps[i].after {
            visit(j, ps, mark, order, stack)?;
        }
        stack.pop();
        mark[i] = Mark::Done;
        order.push(i);
        Ok(())
    }
    let mut mark = vec![Mark::New; ps.len()];
    let mut order = Vec::with_capacity(ps.len());
    for i in 0..ps.len() {
        visit(i, ps, &mut mark, &mut order, &mut Vec::new())?;
    }
    Ok(order)
}

/// Parses `key=value` (for `--set`).
pub fn parse_set(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v))
            if !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') =>
        {
            Ok((k.to_string(), v.to_string()))
        }
        _ => Err(format!(
            "expected key=value (key: letters, digits, '_'), got {s:?}"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        parse("l.toml", text, &[]).unwrap_err().to_string()
    }

    const TWO: &str = "[[process]]\nname = \"a\"\nbinary = \"sh\"\nafter = [\"b\"]\n[[process]]\nname = \"b\"\nbinary = \"sh\"\n";

    #[test]
    fn order_follows_after() {
        let p = parse("l.toml", TWO, &[]).unwrap();
        assert_eq!(p.start_order, vec![1, 0]);
        assert_eq!(p.processes[0].after, vec![1]);
    }

    #[test]
    fn cycles_are_named() {
        let e = err(&TWO.replace(
            "name = \"b\"\nbinary = \"sh\"\n",
            "name = \"b\"\nbinary = \"sh\"\nafter = [\"a\"]\n",
        ));
        assert!(
            e.contains("cycle") && e.contains("a -> b") && e.starts_with("l.toml:4:"),
            "{e}"
        );
    }

    #[test]
    fn unknown_keys_and_references_are_refused() {
        let e = err(&TWO.replace(
            "binary = \"sh\"\nafter",
            "binary = \"sh\"\nrestrat = \"never\"\nafter",
        ));
        assert!(e.starts_with("l.toml:4:") && e.contains("restrat"), "{e}");
        let e = err(&TWO.replace("after = [\"b\"]", "after = [\"c\"]"));
        assert!(
            e.contains("process[0].after[0]") && e.contains("\"c\""),
            "{e}"
        );
        let e = err("[[process]]\nname = \"a\"\nbinary = \"sh\"\nready_topics = [\"scans\"]\n");
        assert!(
            e.contains("unknown topic") && e.starts_with("l.toml:4:"),
            "{e}"
        );
        let e = err("[[process]]\nname = \"a\"\nbinary = \"sh\"\nrestart = \"sometimes\"\n");
        assert!(e.starts_with("l.toml:4:"), "{e}");
    }

    #[test]
    fn missing_binaries_and_variables_are_refused() {
        let e = err("[[process]]\nname = \"a\"\nbinary = \"floe-no-such-binary\"\n");
        assert!(
            e.starts_with("l.toml:3:")
                && e.contains("process[0].binary")
                && e.contains("floe-no-such-binary"),
            "{e}"
        );
        let e = err("[[process]]\nname = \"a\"\nbinary = \"sh\"\nargs = [\"${nope}\"]\n");
        assert!(
            e.contains("${nope}") && e.contains("process[0].args[0]"),
            "{e}"
        );
    }

    #[test]
    fn sets_override_vars() {
        let text =
            "[vars]\nx = \"1\"\n[[process]]\nname = \"a\"\nbinary = \"sh\"\nargs = [\"${x}\"]\n";
        let p = parse("l.toml", text, &[("x".into(), "2".into())]).unwrap();
        assert_eq!(p.processes[0].args, ["2"]);
        assert!(parse_set("a=b=c").unwrap() == ("a".into(), "b=c".into()));
        assert!(parse_set("=x").is_err() && parse_set("nothing").is_err());
    }

    #[test]
    fn duplicate_names_and_empty_files_are_refused() {
        assert!(err("").contains("nothing to launch"));
        let e = err(
            "[[process]]\nname = \"a\"\nbinary = \"sh\"\n[[process]]\nname = \"a\"\nbinary = \"sh\"\n",
        );
        assert!(e.contains("second process"), "{e}");
    }
}
