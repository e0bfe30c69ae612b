//! The machine a report was measured on.

use std::process::Command;

use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    /// `model name` from /proc/cpuinfo.
    pub cpu: String,
    /// CPUs this process may run on.
    pub cores: usize,
    /// Kernel release (`uname -r`).
    pub kernel: String,
    /// `PRETTY_NAME` from /etc/os-release.
    pub os: String,
    /// The compiler that built floe-bench.
    pub rustc: String,
    /// Cargo profile of floe-bench (`release` for figures worth quoting).
    pub profile: String,
    /// When the run started, UTC, RFC 3339.
    pub date_utc: String,
    pub hostname: String,
    /// 1, 5 and 15 minute load averages when the run started (others share this machine).
    pub load_avg: [f64; 3],
    pub memory_mib: Option<u64>,
    pub floe_version: &'static str,
    /// `git rev-parse --short HEAD` of the source tree, if it is a checkout.
    pub git_commit: Option<String>,
    /// Whether that checkout had uncommitted changes.
    pub git_dirty: Option<bool>,
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// `model name` of the first CPU in a /proc/cpuinfo text.
pub fn cpu_model(cpuinfo: &str) -> Option<String> {
    cpuinfo
        .lines()
        .find(|l| l.starts_with("model name") || l.starts_with("Model"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// `PRETTY_NAME` of an os-release text.
pub fn os_name(os_release: &str) -> Option<String> {
    os_release
        .lines()
        .find_map(|l| l.strip_prefix("PRETTY_NAME="))
        .map(|v| v.trim().trim_matches('"').to_string())
}

/// The three load averages of a /proc/loadavg text.
pub fn load_avg(text: &str) -> [f64; 3] {
    let mut it = text
        .split_whitespace()
        .map(|s| s.parse::<f64>().unwrap_or(f64::NAN));
    [
        it.next().unwrap_or(f64::NAN),
        it.next().unwrap_or(f64::NAN),
        it.next().unwrap_or(f64::NAN),
    ]
}

fn git(args: &[&str]) -> Option<String> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let out = Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

impl Machine {
    pub fn detect() -> Self {
        let commit = git(&["rev-parse", "--short", "HEAD"]);
        let dirty = commit
            .as_ref()
            .and_then(|_| git(&["status", "--porcelain", "--untracked-files=no"]))
            .map(|s| !s.is_empty());
        Self {
            cpu: read("/proc/cpuinfo")
                .and_then(|t| cpu_model(&t))
                .unwrap_or_else(|| "unknown".into()),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            kernel: read("/proc/sys/kernel/osrelease")
                .map(|s| s.trim().to_string())
                .unwrap_or_else(|| "unknown".into()),
            os: read("/etc/os-release")
                .and_then(|t| os_name(&t))
                .unwrap_or_else(|| "unknown".into()),
            rustc: env!("FLOE_BENCH_RUSTC").to_string(),
            profile: env!("FLOE_BENCH_PROFILE").to_string(),
            date_utc: floe_runtime::now_utc_rfc3339(),
            hostname: read("/proc/sys/kernel/hostname")
                .map(|s| s.trim().to_string())
                .unwrap_or_default(),
            load_avg: read("/proc/loadavg").map_or([f64::NAN; 3], |t| load_avg(&t)),
            memory_mib: read("/proc/meminfo").and_then(|t| {
                t.lines()
                    .find_map(|l| l.strip_prefix("MemTotal:"))
                    .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
                    .map(|kib| kib / 1024)
            }),
            floe_version: env!("CARGO_PKG_VERSION"),
            git_commit: commit,
            git_dirty: dirty,
        }
    }
}

/// `(busy, total)` clock ticks of all CPUs from the first line of a /proc/stat text (busy:
/// user, nice, system, irq, softirq, steal; total adds idle and iowait).
pub fn parse_proc_stat(text: &str) -> Option<(u64, u64)> {
    let line = text.lines().next()?.strip_prefix("cpu ")?;
    let v: Vec<u64> = line
        .split_whitespace()
        .map(|s| s.parse().unwrap_or(0))
        .collect();
    let at = |i: usize| v.get(i).copied().unwrap_or(0);
    let busy = at(0) + at(1) + at(2) + at(5) + at(6) + at(7);
    let total = busy + at(3) + at(4);
    Some((busy, total))
}

/// CPU time of the whole machine and of this process and its reaped children.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CpuSnapshot {
    pub busy_s: f64,
    pub total_s: f64,
    pub ours_s: f64,
}

fn rusage_s(who: libc::c_int) -> f64 {
    // SAFETY: getrusage(2) writes one `rusage` into the zeroed struct we own.
    let ru = unsafe {
        let mut ru: libc::rusage = core::mem::zeroed();
        if libc::getrusage(who, &mut ru) != 0 {
            return 0.0;
        }
        ru
    };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 / 1e6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

impl CpuSnapshot {
    pub fn now() -> Option<Self> {
        let (busy, total) = parse_proc_stat(&read("/proc/stat")?)?;
        // SAFETY: sysconf(3) has no memory effects.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        let hz = if hz > 0 { hz as f64 } else { 100.0 };
        Some(Self {
            busy_s: busy as f64 / hz,
            total_s: total as f64 / hz,
            ours_s: rusage_s(libc::RUSAGE_SELF) + rusage_s(libc::RUSAGE_CHILDREN),
        })
    }

    /// Percent of all CPUs' time between `self` and `later` that other processes used.
    pub fn others_pct(&self, later: &Self) -> Option<f64> {
        let total = later.total_s - self.total_s;
        let others = (later.busy_s - self.busy_s) - (later.ours_s - self.ours_s);
        (total > 0.0).then(|| (100.0 * others / total).clamp(0.0, 100.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn proc_texts_parse() {
        let cpu = "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) CPU @ 2.20GHz\n";
        assert_eq!(
            cpu_model(cpu).as_deref(),
            Some("Intel(R) Xeon(R) CPU @ 2.20GHz")
        );
        assert_eq!(cpu_model("nothing"), None);
        assert_eq!(
            os_name("NAME=\"Debian\"\nPRETTY_NAME=\"Debian GNU/Linux 13 (trixie)\"\n").as_deref(),
            Some("Debian GNU/Linux 13 (trixie)")
        );
        assert_eq!(load_avg("0.05 0.54 0.62 2/118 22122\n"), [0.05, 0.54, 0.62]);
        assert!(load_avg("")[0].is_nan());
        let stat = "cpu  100 5 50 800 20 3 2 10 0 0\ncpu0 1 2 3\n";
        assert_eq!(parse_proc_stat(stat), Some((170, 990)));
        assert_eq!(parse_proc_stat("intr 1 2"), None);
    }

    #[test]
    fn others_share_excludes_our_own_time() {
        let a = CpuSnapshot {
            busy_s: 10.0,
            total_s: 100.0,
            ours_s: 1.0,
        };
        let b = CpuSnapshot {
            busy_s: 15.0,
            total_s: 110.0,
            ours_s: 3.0,
        };
        assert!((a.others_pct(&b).unwrap() - 30.0).abs() < 1e-9);
        assert_eq!(a.others_pct(&a), None);
    }
}
