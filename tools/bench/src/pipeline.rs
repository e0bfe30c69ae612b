//! The four real processes (floe-sim, floe-drive, floe-slam, floe-policy) on `paper-case1`
//! with the shipped DQN: lockstep ticks per second, realtime end-to-end latency, and each
//! process's resident memory and heap allocations per tick (from their `--stats` files).
//! Each run is a `floe_launch` [`Stack`] of its own.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use floe_launch::rt::Pinning;
use floe_launch::stack::{EpisodeEnd, Node, Stack, Stderr};
use floe_runtime::{ClockMode, Shutdown};
use floe_sim::EpisodeSummary;
use serde::{Deserialize, Serialize};
use shared_types::alloc_count::LoopReport;

use crate::procs;

/// The scenario and policy every pipeline run uses: `floe up`'s defaults (the shipped DQN).
pub const SCENARIO: &str = "paper-case1";
pub const POLICY: &str = "dqn";

/// IPC hops from a scan to the wheel command it causes:
/// sim -(wheel_ticks)-> drive -(odom)-> slam -(trajectory_occupancy)-> policy
/// -(action)-> drive -(wheel_cmd)-> sim.
pub const CHAIN_HOPS: u32 = 5;

/// The four binaries (all in `dir`).
#[derive(Debug, Clone)]
pub struct Bins {
    pub dir: PathBuf,
    pub sim: PathBuf,
    pub drive: PathBuf,
    pub slam: PathBuf,
    pub policy: PathBuf,
}

impl Bins {
    pub fn find(dir: &Path) -> Result<Self, String> {
        Ok(Self {
            dir: dir.to_path_buf(),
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
    /// CPU time of the process's loop per tick while counting, us (its compute and the
    /// cost of its wake-ups, not the time it waits).
    pub cpu_us_per_tick: Option<f64>,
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
            cpu_us_per_tick: s
                .cpu_ns
                .filter(|_| s.ticks > 0)
                .map(|ns| ns as f64 / 1e3 / s.ticks as f64),
            process: s.process,
        })
    }
}

/// Ticks per second of the timed episodes: every episode but the first, over the wall time
/// between the first episode's summary line and the last one's.
pub fn lockstep_rate(ends: &[EpisodeEnd]) -> Option<(f64, u64, f64)> {
    let (first, rest) = ends.split_first()?;
    let last = rest.last()?;
    let ticks: u64 = rest.iter().map(|e| e.summary.ticks).sum();
    let secs = last.at.duration_since(first.at).as_secs_f64();
    (secs > 0.0 && ticks > 0).then(|| (ticks as f64 / secs, ticks, secs))
}

impl E2e {
    /// The end-to-end latency of one episode summary of floe-sim.
    pub fn of(s: &EpisodeSummary) -> Self {
        Self {
            p50: s.e2e_latency_us.p50,
            p99: s.e2e_latency_us.p99,
            max: s.e2e_latency_us.max,
            samples: s.e2e_samples,
            ticks: s.ticks,
        }
    }
}

struct StackRun {
    ends: Vec<EpisodeEnd>,
    stats: Vec<serde_json::Value>,
}

/// Starts drive, slam and policy, then the sim (`clock`, seed 0, `episodes`, `sim_args`),
/// all busy-polling or not and pinned to CPUs if a [`Pinning`] is given; waits for the sim
/// to finish, stops the others with SIGINT and reads everyone's stats.
fn run_stack(
    bins: &Bins,
    clock: ClockMode,
    episodes: u32,
    sim_args: &[String],
    (busy_poll, pinning): (bool, Option<&Pinning>),
    timeout: Duration,
    stop: &Shutdown,
) -> Result<StackRun, String> {
    let mut builder = Stack::builder("bench");
    if let Some(p) = pinning {
        builder = builder.pinning(p);
    }
    let mut stack = builder
        .bin_dir(&bins.dir)
        .scenario(SCENARIO)
        .policy(POLICY)
        .stats(true)
        .busy_poll(busy_poll)
        .trajectory(false)
        .stderr(Stderr::Files)
        .ready_timeout(Duration::from_secs(20))
        .args(Node::Sim, ["--ready-timeout", "20"])
        .args(Node::Sim, sim_args.iter().cloned())
        .sim_timeout(timeout)
        .escalation(floe_launch::process::Escalation {
            grace: Duration::from_secs(5),
            term_timeout: Duration::from_secs(1),
        })
        .interrupt(stop.clone())
        .start()
        .map_err(|e| e.to_string())?;
    let run = stack
        .run_episodes(clock, 0, episodes)
        .map_err(|e| e.to_string())?;
    let stopped = stack.stop();
    if let Some(name) = stopped.escalated.first() {
        return Err(format!("{name} did not exit within 5 s of SIGINT"));
    }
    let mut stats = Vec::new();
    for node in [Node::Sim, Node::Drive, Node::Slam, Node::Policy] {
        let path = stack.stats_path(node);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("{node} wrote no stats ({}: {e})", path.display()))?;
        stats.push(
            serde_json::from_str(&text).map_err(|e| format!("{node}'s stats are not JSON: {e}"))?,
        );
    }
    Ok(StackRun {
        ends: run.episodes,
        stats,
    })
}

/// Lockstep: `episodes` episodes back to back; the rate of all but the first.
pub fn lockstep(
    bins: &Bins,
    episodes: u32,
    busy_poll: bool,
    pinning: Option<&Pinning>,
    stop: &Shutdown,
) -> Result<Lockstep, String> {
    let run = run_stack(
        bins,
        ClockMode::Lockstep,
        episodes,
        &[],
        (busy_poll, pinning),
        Duration::from_secs(300),
        stop,
    )?;
    let (ticks_per_s, timed_ticks, timed_s) = lockstep_rate(&run.ends).ok_or_else(|| {
        format!(
            "floe-sim printed {} episode summaries, at least 2 are needed",
            run.ends.len()
        )
    })?;
    let e2e_us = last_e2e(&run.ends)?;
    let memory = run
        .stats
        .iter()
        .map(MemoryRow::from_stats)
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Lockstep {
        ticks_per_s,
        timed_ticks,
        timed_s,
        episodes: run.ends.len(),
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
    stop: &Shutdown,
) -> Result<E2e, String> {
    let args: Vec<String> = vec![
        "--speed".into(),
        speed.to_string(),
        "--max-sim-seconds".into(),
        sim_seconds.to_string(),
    ];
    let timeout = Duration::from_secs_f64(sim_seconds / speed + 60.0);
    let run = run_stack(
        bins,
        ClockMode::Realtime,
        1,
        &args,
        (busy_poll, None),
        timeout,
        stop,
    )?;
    last_e2e(&run.ends)
}

/// The median over episodes of one of their e2e figures (0 without episodes).
fn e2e_median(xs: &[E2e], f: fn(&E2e) -> f64) -> f64 {
    crate::stats::median(&xs.iter().map(f).collect::<Vec<_>>()).unwrap_or(0.0)
}

/// The stack's e2e latency over interleaved episodes without and with a tool beside it
/// (the live view, the bridges): what the tool costs the stack.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Interleaved {
    /// Simulated (= wall) seconds per episode.
    pub episode_s: f64,
    /// Pairs of episodes (one without, one with; the order swapped every pair).
    pub pairs: u32,
    /// The stack's e2e latency per episode without the tool, us.
    pub e2e_without: Vec<E2e>,
    /// The same with it.
    pub e2e_with: Vec<E2e>,
    /// Medians over the episodes of their p50 and p99, us.
    pub e2e_p50_without_us: f64,
    pub e2e_p50_with_us: f64,
    pub e2e_p99_without_us: f64,
    pub e2e_p99_with_us: f64,
}

impl Interleaved {
    /// The medians of `without` and `with`.
    pub fn of(episode_s: f64, pairs: u32, without: Vec<E2e>, with: Vec<E2e>) -> Self {
        Self {
            episode_s,
            pairs,
            e2e_p50_without_us: e2e_median(&without, |e| e.p50),
            e2e_p50_with_us: e2e_median(&with, |e| e.p50),
            e2e_p99_without_us: e2e_median(&without, |e| e.p99),
            e2e_p99_with_us: e2e_median(&with, |e| e.p99),
            e2e_without: without,
            e2e_with: with,
        }
    }
}

/// The stack (drive, slam, policy; the sim started per episode) on the benchmark's scenario
/// and policy at realtime x1, episodes of `episode_s` simulated seconds: what the view and
/// bridge benchmarks run beside their tool.
pub fn realtime_stack(
    bins: &Bins,
    name: &str,
    episode_s: f64,
    stop: &Shutdown,
) -> Result<Stack, String> {
    Stack::builder(name)
        .bin_dir(&bins.dir)
        .scenario(SCENARIO)
        .policy(POLICY)
        .trajectory(false)
        .stderr(Stderr::Files)
        .ready_timeout(Duration::from_secs(20))
        .args(Node::Sim, ["--ready-timeout", "20", "--speed", "1"])
        .args(
            Node::Sim,
            ["--max-sim-seconds".to_string(), episode_s.to_string()],
        )
        .sim_timeout(Duration::from_secs_f64(episode_s + 60.0))
        .interrupt(stop.clone())
        .start()
        .map_err(|e| e.to_string())
}

/// The e2e latency of the last of `ends` (floe-sim's summary of its last episode).
pub fn last_e2e(ends: &[EpisodeEnd]) -> Result<E2e, String> {
    ends.last()
        .map(|e| E2e::of(&e.summary))
        .ok_or_else(|| "floe-sim printed no episode summary".into())
}

/// The same episodes' step functions composed in one process, on one thread
/// ([`floe_pipeline::InProcessStack`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InProcess {
    pub ticks_per_s: f64,
    /// Of a tick's wall time, SLAM-lite's far cells, microseconds: the processes trace them
    /// off the tick's critical path.
    pub far_cells_us_per_tick: f64,
}

/// `episodes` episodes of [`SCENARIO`] in one process (the first untimed): what lockstep
/// computes, without IPC, waiting or the 64 KiB grid copy.
pub fn in_process(episodes: u32) -> Result<InProcess, String> {
    use floe_pipeline::{InProcessStack, StackOptions};
    let scenario = sim::scenario::Scenario::load(SCENARIO).map_err(|e| e.to_string())?;
    let policy = floe_policy::load_policy(POLICY).map_err(|e| e.to_string())?;
    let stack = InProcessStack::new(scenario, policy, StackOptions::default())?;
    let _ = stack.run_episode(0, 0);
    let t = Instant::now();
    let (mut ticks, mut far_ns) = (0u64, 0u64);
    for k in 1..episodes.max(2) {
        let run = stack.run_episode(0, k);
        ticks += run.summary.ticks;
        far_ns += run.far_cells_ns;
    }
    let secs = t.elapsed().as_secs_f64();
    let per_tick = |x: f64| if ticks > 0 { x / ticks as f64 } else { 0.0 };
    Ok(InProcess {
        ticks_per_s: if secs > 0.0 { ticks as f64 / secs } else { 0.0 },
        far_cells_us_per_tick: per_tick(far_ns as f64 / 1e3),
    })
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

    /// A summary line of floe-sim with `ticks` ticks.
    fn summary(ticks: u64) -> EpisodeSummary {
        EpisodeSummary::from_json_line(&format!(
            r#"{{"scenario":"paper-case1","episode":0,"seed":0,"outcome":"goal","path_length_m":15.0,"sim_time_s":110.0,"ticks":{ticks},"min_clearance_m":0.3,"final_distance_to_goal_m":0.2,"e2e_latency_us":{{"p50":80.5,"p99":150.0,"max":900.0}},"e2e_samples":{}}}"#,
            ticks - 1
        ))
        .unwrap()
    }

    #[test]
    fn rate_skips_the_first_episode() {
        let t0 = Instant::now();
        let l = |ms: u64, ticks: u64| EpisodeEnd {
            at: t0 + Duration::from_millis(ms),
            summary: summary(ticks),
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
        let e = E2e::of(&summary(1200));
        assert_eq!(
            (e.p50, e.p99, e.max, e.samples, e.ticks),
            (80.5, 150.0, 900.0, 1199, 1200)
        );
        assert!(EpisodeSummary::from_json_line(r#"{"ticks": 3}"#).is_err());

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
        assert_eq!(
            m.cpu_us_per_tick, None,
            "stats without CPU time (older processes)"
        );
        let mut with_cpu = s.clone();
        with_cpu["cpu_ns"] = serde_json::json!(4_250_000);
        let m = MemoryRow::from_stats(&with_cpu).unwrap();
        assert_eq!(m.cpu_us_per_tick, Some(42.5));
        assert!(MemoryRow::from_stats(&serde_json::json!({"ticks": 1})).is_err());
    }
}
