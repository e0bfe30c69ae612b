//! The four real processes (floe-sim, floe-drive, floe-slam, floe-policy) on `paper-case1`
//! with the DWA policy: lockstep ticks per second, realtime end-to-end latency, and each
//! process's resident memory and heap allocations per tick (from their `--stats` files).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use serde::{Deserialize, Serialize};
use shared_types::alloc_count::LoopReport;

use crate::procs::{self, Proc, TempDir};

/// The scenario and policy every pipeline run uses: `floe up`'s defaults (the shipped DQN).
pub const SCENARIO: &str = "paper-case1";
pub const POLICY: &str = "dqn";

/// IPC hops from a scan to the wheel command it causes:
/// sim -(wheel_ticks)-> drive -(odom)-> slam -(trajectory_occupancy)-> policy
/// -(action)-> drive -(wheel_cmd)-> sim.
pub const CHAIN_HOPS: u32 = 5;

/// The four binaries.
#[derive(Debug, Clone)]
pub struct Bins {
    pub sim: PathBuf,
    pub drive: PathBuf,
    pub slam: PathBuf,
    pub policy: PathBuf,
}

impl Bins {
    pub fn find(dir: &Path) -> Result<Self, String> {
        Ok(Self {
            sim: procs::find_bin(dir, "floe-sim")?,
            drive: procs::find_bin(dir, "floe-drive")?,
            slam: procs::find_bin(dir, "floe-slam")?,
            policy: procs::find_bin(dir, "floe-policy")?,
        })
    }
}

/// p50 / p99 / max of an end-to-end latency, microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct E2e {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    /// Commands measured.
    pub samples: u64,
    /// Ticks of the run.
    pub ticks: u64,
}

/// A lockstep run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Lockstep {
    pub ticks_per_s: f64,
    /// Ticks and wall seconds of the timed episodes (all but the first).
    pub timed_ticks: u64,
    pub timed_s: f64,
    pub episodes: usize,
    /// Ticks per second of every run of this mode, in the order run; this one is the median.
    pub runs_ticks_per_s: Vec<f64>,
    /// Scan published -> the wheel command it caused received, last episode.
    pub e2e_us: E2e,
    #[serde(skip)]
    pub memory: Vec<MemoryRow>,
}

/// Resident memory and allocations of one process, from its `--stats` file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MemoryRow {
    pub process: String,
    pub rss_kib: Option<u64>,
    /// Every heap allocation per tick in the steady-state loop.
    pub allocs_per_tick: f64,
    /// Measured: made outside iceoryx2 calls, i.e. floe's own (the goal is zero).
    pub floe_allocs_per_tick: f64,
    /// Measured: made inside iceoryx2 calls.
    pub iceoryx2_allocs_per_tick: f64,
    pub ticks: u64,
    pub loans: u64,
    pub waitset_wakeups: u64,
    /// Every heap allocation while counting.
    pub allocations: u64,
    /// Made inside iceoryx2 calls, while counting.
    pub iceoryx2_allocations: u64,
    /// Made outside iceoryx2 calls (floe's own), while counting.
    pub floe_allocations: u64,
}

impl MemoryRow {
    /// Parses a `--stats` JSON object ([`LoopReport`]).
    pub fn from_stats(v: &serde_json::Value) -> Result<Self, String> {
        let s = LoopReport::deserialize(v).map_err(|e| {
            let process = v.get("process").and_then(serde_json::Value::as_str);
            format!("{}: bad stats: {e}", process.unwrap_or("?"))
        })?;
        let per_tick = |n: u64| {
            if s.ticks == 0 {
                0.0
            } else {
                n as f64 / s.ticks as f64
            }
        };
        Ok(Self {
            rss_kib: s.rss_kib,
            allocs_per_tick: per_tick(s.allocations),
            floe_allocs_per_tick: s.outside_iceoryx2_per_tick,
            iceoryx2_allocs_per_tick: s.inside_iceoryx2_per_tick,
            ticks: s.ticks,
            loans: s.loans,
            waitset_wakeups: s.waitset_wakeups,
            allocations: s.allocations,
            iceoryx2_allocations: s.allocations_inside_iceoryx2,
            floe_allocations: s.allocations_outside_iceoryx2,
            process: s.process,
        })
    }
}

/// Ticks per second of the timed episodes: every episode but the first, over the wall time
/// between the first episode's summary line and the last one's.
pub fn lockstep_rate(lines: &[(Instant, serde_json::Value)]) -> Option<(f64, u64, f64)> {
    let (first, rest) = lines.split_first()?;
    let last = rest.last()?;
    let ticks: u64 = rest
        .iter()
        .filter_map(|(_, v)| v.get("ticks").and_then(serde_json::Value::as_u64))
        .sum();
    let secs = last.0.duration_since(first.0).as_secs_f64();
    (secs > 0.0 && ticks > 0).then(|| (ticks as f64 / secs, ticks, secs))
}

/// The end-to-end latency of one summary line of floe-sim.
pub fn e2e_of(v: &serde_json::Value) -> Option<E2e> {
    let l = v.get("e2e_latency_us")?;
    Some(E2e {
        p50: l.get("p50")?.as_f64()?,
        p99: l.get("p99")?.as_f64()?,
        max: l.get("max")?.as_f64()?,
        samples: v.get("e2e_samples")?.as_u64()?,
        ticks: v.get("ticks")?.as_u64()?,
    })
}

struct StackRun {
    lines: Vec<(Instant, serde_json::Value)>,
    stats: Vec<serde_json::Value>,
}

static STACK_ID: AtomicU32 = AtomicU32::new(0);

/// Starts drive, slam and policy, then the sim with `sim_args`; waits for the sim to finish,
/// stops the others with SIGINT and reads everyone's stats.
fn run_stack(
    bins: &Bins,
    sim_args: &[String],
    busy_poll: bool,
    timeout: Duration,
    tmp: &TempDir,
    stop: &Shutdown,
) -> Result<StackRun, String> {
    let k = STACK_ID.fetch_add(1, Ordering::Relaxed);
    let ns = format!("bench-{}-stack{k}", std::process::id());
    let stats = |p: &str| tmp.path(&format!("stack{k}-{p}.json"));
    let errs = |p: &str| tmp.path(&format!("stack{k}-{p}.err"));
    let common = |p: &str| {
        let mut a = vec![
            "--ns".to_string(),
            ns.clone(),
            "--scenario".into(),
            SCENARIO.into(),
            "--stats".into(),
            stats(p).display().to_string(),
        ];
        if busy_poll {
            a.push("--busy-poll".into());
        }
        a
    };
    let mut others: Vec<Proc> = Vec::new();
    for (name, bin) in [
        ("drive", &bins.drive),
        ("slam", &bins.slam),
        ("policy", &bins.policy),
    ] {
        let mut a = common(name);
        if name == "policy" {
            a.extend(["--policy".into(), POLICY.into()]);
        }
        others.push(procs::spawn(bin, a, Stdio::null(), Some(&errs(name)))?);
    }
    let mut a = common("sim");
    a.extend(["--ready-timeout".into(), "20".into()]);
    a.extend(sim_args.iter().cloned());
    let mut sim = procs::spawn(&bins.sim, a, Stdio::piped(), Some(&errs("sim")))?;

    let (tx, rx) = mpsc::channel();
    let stdout = sim
        .child_mut()
        .and_then(|c| c.stdout.take())
        .ok_or("floe-sim has no stdout")?;
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send((Instant::now(), line)).is_err() {
                break;
            }
        }
    });

    let deadline = Instant::now() + timeout;
    let status = loop {
        if let Some(s) = sim.wait_timeout(Duration::from_millis(5), Some(stop))? {
            break s;
        }
        for (p, name) in others.iter_mut().zip(["drive", "slam", "policy"]) {
            if let Ok(Some(s)) = p.wait_timeout(Duration::ZERO, None) {
                return Err(format!(
                    "floe-{name} exited early ({s}){}",
                    procs::last_line(&errs(name)).map_or(String::new(), |l| format!(": {l}"))
                ));
            }
        }
        if Instant::now() > deadline {
            return Err(format!(
                "floe-sim did not finish within {} s",
                timeout.as_secs()
            ));
        }
    };
    let _ = reader.join();
    if !matches!(status.code(), Some(0) | Some(3)) {
        return Err(format!(
            "floe-sim failed ({status}){}",
            procs::last_line(&errs("sim")).map_or(String::new(), |l| format!(": {l}"))
        ));
    }
    for p in others.iter_mut().rev() {
        p.signal(libc::SIGINT);
    }
    for (p, name) in others.iter_mut().zip(["drive", "slam", "policy"]) {
        if p.wait_timeout(Duration::from_secs(5), None)?.is_none() {
            p.stop(Duration::from_secs(1));
            return Err(format!("floe-{name} did not exit within 5 s of SIGINT"));
        }
    }
    let mut lines = Vec::new();
    for (t, l) in rx.try_iter() {
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&l) {
            lines.push((t, v));
        }
    }
    let mut all_stats = Vec::new();
    for p in ["sim", "drive", "slam", "policy"] {
        let path = stats(p);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("floe-{p} wrote no stats ({}: {e})", path.display()))?;
        all_stats.push(
            serde_json::from_str(&text)
                .map_err(|e| format!("floe-{p}'s stats are not JSON: {e}"))?,
        );
    }
    Ok(StackRun {
        lines,
        stats: all_stats,
    })
}

/// Lockstep: `episodes` episodes back to back; the rate of all but the first.
pub fn lockstep(
    bins: &Bins,
    episodes: u32,
    busy_poll: bool,
    tmp: &TempDir,
    stop: &Shutdown,
) -> Result<Lockstep, String> {
    let args: Vec<String> = [
        "--clock",
        "lockstep",
        "--seed",
        "0",
        "--episodes",
        &episodes.to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let run = run_stack(bins, &args, busy_poll, Duration::from_secs(300), tmp, stop)?;
    let (ticks_per_s, timed_ticks, timed_s) = lockstep_rate(&run.lines).ok_or_else(|| {
        format!(
            "floe-sim printed {} episode summaries, at least 2 are needed",
            run.lines.len()
        )
    })?;
    let e2e_us = run
        .lines
        .last()
        .and_then(|(_, v)| e2e_of(v))
        .ok_or("floe-sim's summary has no e2e_latency_us")?;
    let memory = run
        .stats
        .iter()
        .map(MemoryRow::from_stats)
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Lockstep {
        ticks_per_s,
        timed_ticks,
        timed_s,
        episodes: run.lines.len(),
        runs_ticks_per_s: vec![ticks_per_s],
        e2e_us,
        memory,
    })
}

/// The median run of several (by ticks per second; the upper median of an even count), with
/// every run's rate recorded in it.
pub fn median_run(mut runs: Vec<Lockstep>) -> Option<Lockstep> {
    let rates: Vec<f64> = runs.iter().map(|r| r.ticks_per_s).collect();
    runs.sort_by(|a, b| a.ticks_per_s.total_cmp(&b.ticks_per_s));
    let mid = runs.len() / 2;
    let mut m = runs.into_iter().nth(mid)?;
    m.runs_ticks_per_s = rates;
    Some(m)
}

/// Realtime at `speed` for at most `sim_seconds` (one episode: it may reach the goal first).
pub fn realtime(
    bins: &Bins,
    sim_seconds: f64,
    speed: f64,
    busy_poll: bool,
    tmp: &TempDir,
    stop: &Shutdown,
) -> Result<E2e, String> {
    let args: Vec<String> = vec![
        "--clock".to_string(),
        "realtime".into(),
        "--speed".into(),
        speed.to_string(),
        "--seed".into(),
        "0".into(),
        "--episodes".into(),
        "1".into(),
        "--max-sim-seconds".into(),
        sim_seconds.to_string(),
    ];
    let timeout = Duration::from_secs_f64(sim_seconds / speed + 60.0);
    let run = run_stack(bins, &args, busy_poll, timeout, tmp, stop)?;
    run.lines
        .last()
        .and_then(|(_, v)| e2e_of(v))
        .ok_or_else(|| "floe-sim printed no episode summary".into())
}

/// The same step functions composed in one process (`floe_pipeline::InProcessStack`: what
/// lockstep computes, without IPC, waiting or the 64 KiB grid copy), over the same episodes as
/// [`lockstep`] times: ticks per second, ticks, seconds.
pub fn in_process(episodes: u32) -> Result<(f64, u64, f64), String> {
    use floe_pipeline::{InProcessStack, StackOptions};
    let scenario = sim::scenario::Scenario::load(SCENARIO).map_err(|e| e.to_string())?;
    let policy = floe_policy::load_policy(POLICY).map_err(|e| e.to_string())?;
    let stack = InProcessStack::new(scenario, policy, StackOptions::default())?;
    let _ = stack.run_episode(0, 0);
    let t = Instant::now();
    let ticks: u64 = (1..episodes.max(2))
        .map(|k| stack.run_episode(0, k).summary.ticks)
        .sum();
    let secs = t.elapsed().as_secs_f64();
    Ok((
        if secs > 0.0 { ticks as f64 / secs } else { 0.0 },
        ticks,
        secs,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_run_is_reported_with_every_rate() {
        let run = |r: f64| Lockstep {
            ticks_per_s: r,
            timed_ticks: 1,
            timed_s: 1.0,
            episodes: 2,
            runs_ticks_per_s: vec![r],
            e2e_us: E2e::default(),
            memory: Vec::new(),
        };
        let m = median_run(vec![run(5.0), run(1.0), run(4.0), run(2.0), run(3.0)]).unwrap();
        assert_eq!(m.ticks_per_s, 3.0);
        assert_eq!(m.runs_ticks_per_s, vec![5.0, 1.0, 4.0, 2.0, 3.0]);
        assert_eq!(
            median_run(vec![run(1.0), run(2.0)]).unwrap().ticks_per_s,
            2.0
        );
        assert!(median_run(Vec::new()).is_none());
    }

    #[test]
    fn rate_skips_the_first_episode() {
        let t0 = Instant::now();
        let l = |ms: u64, ticks: u64| {
            (
                t0 + Duration::from_millis(ms),
                serde_json::json!({ "ticks": ticks }),
            )
        };
        let (rate, ticks, secs) =
            lockstep_rate(&[l(100, 999), l(300, 1000), l(500, 1000)]).unwrap();
        assert_eq!(ticks, 2000);
        assert!((secs - 0.4).abs() < 1e-9);
        assert!((rate - 5000.0).abs() < 1e-6);
        assert!(lockstep_rate(&[l(100, 999)]).is_none());
        assert!(lockstep_rate(&[]).is_none());
    }

    #[test]
    fn e2e_and_stats_parse() {
        let v = serde_json::json!({
            "ticks": 1200, "e2e_samples": 1199,
            "e2e_latency_us": { "p50": 80.5, "p99": 150.0, "max": 900.0 }
        });
        let e = e2e_of(&v).unwrap();
        assert_eq!(
            (e.p50, e.p99, e.max, e.samples, e.ticks),
            (80.5, 150.0, 900.0, 1199, 1200)
        );
        assert!(e2e_of(&serde_json::json!({"ticks": 3})).is_none());

        let s = serde_json::json!({
            "process": "floe-slam", "ticks": 100, "missed": 0, "allocations": 300,
            "allocations_inside_iceoryx2": 298, "allocations_outside_iceoryx2": 2,
            "inside_iceoryx2_per_tick": 2.98, "outside_iceoryx2_per_tick": 0.02,
            "loans": 300, "waitset_wakeups": 0, "rss_kib": 5120
        });
        let m = MemoryRow::from_stats(&s).unwrap();
        assert_eq!(m.process, "floe-slam");
        assert_eq!(m.rss_kib, Some(5120));
        assert_eq!((m.allocs_per_tick, m.floe_allocs_per_tick), (3.0, 0.02));
        assert_eq!(m.iceoryx2_allocs_per_tick, 2.98);
        assert_eq!(
            (m.allocations, m.iceoryx2_allocations, m.floe_allocations),
            (300, 298, 2),
            "measured, not clamped"
        );
        assert!(MemoryRow::from_stats(&serde_json::json!({"ticks": 1})).is_err());
    }
}
