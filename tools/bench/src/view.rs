//! The live view's cost to the stack: `floe view` with one Foxglove client subscribed to
//! every channel, against the same stack without them, at realtime x1.
//!
//! One stack (drive, slam, policy; the sim restarted per episode) runs episodes of the same
//! seed, alternately without and with `floe-view` plus a client (the order swapped every
//! pair, so a trend in the machine's load falls on both). Per episode: the stack's
//! end-to-end latency (floe-sim's summary), and with the view its CPU time
//! (`/proc/PID/stat`) over the episode's wall time. The client (a thread of the benchmark,
//! [`floe_foxglove_client`]) takes the monotonic clock the moment each message arrives and
//! subtracts the floe stamp carried in it: stamp -> WebSocket message received, for the scan
//! and the grid, for the samples stamped while the client is subscribed and the episode
//! runs (older ones are history: the grid's last sample, kept for late joiners, and the
//! episode's end state, published once more with the last tick's stamps). The view's own
//! figure (stamp -> message handed to the server) comes from its
//! `--json` report.
//!
//! ```
//! // utime + stime of a /proc/PID/stat line (clock ticks)
//! let line = "42 (floe-view) S 1 2 3 4 5 6 7 8 9 10 250 30 0 0 20 0 3";
//! assert_eq!(floe_bench::view::cpu_ticks(line), Some(280));
//! ```

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use floe_foxglove_client::{Event, FoxgloveClient};
use floe_launch::stack::Stack;
use floe_runtime::{ClockMode, Shutdown};
use serde::Serialize;

use crate::pipeline::{Bins, E2e, Interleaved, last_e2e, realtime_stack};
use crate::procs;
use crate::stats::{self, Quantiles, median};

/// What the view costs, measured in one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewFigures {
    /// The stack's latency without and with the view and one client subscribed to
    /// everything.
    #[serde(flatten)]
    pub stack: Interleaved,
    /// floe-view's CPU time over wall time per episode with a client, percent of one core.
    pub view_cpu_pct: Vec<f64>,
    /// Their median.
    pub view_cpu_pct_median: f64,
    /// Messages the client received over all episodes.
    pub client_messages: u64,
    /// Stamp -> message received by the client, us: the scan.
    pub scan_to_client: Quantiles,
    /// The same for the 64 KiB grid (sent at 2 Hz, the default).
    pub grid_to_client: Quantiles,
    /// Stamp -> message handed to the server, from the view's report (the last episode), us.
    pub scan_to_send_p50_us: f64,
    pub scan_to_send_p99_us: f64,
}

/// utime + stime (clock ticks) of a `/proc/PID/stat` line.
pub fn cpu_ticks(stat: &str) -> Option<u64> {
    // the command may hold spaces and parentheses: the fields start after the last ')'
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // fields 14 and 15 of stat(5), counting from 1 with pid and comm as 1 and 2
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// The CPU time (user + system) process `pid` has used, seconds.
pub fn process_cpu_s(pid: u32) -> Option<f64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // SAFETY: sysconf(3) has no memory effects.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    let hz = if hz > 0 { hz as f64 } else { 100.0 };
    Some(cpu_ticks(&text)? as f64 / hz)
}

/// A port nothing listens on now.
fn free_port() -> Result<u16, String> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("no free port: {e}"))
}

/// What the client thread measured.
struct ClientRun {
    messages: u64,
    scan: hdrhistogram::Histogram<u64>,
    grid: hdrhistogram::Histogram<u64>,
}

/// Connects to `url`, subscribes to every channel and measures until `stop`.
fn client(url: &str, stop: &AtomicBool, subscribed: &AtomicBool) -> Result<ClientRun, String> {
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut c = loop {
        match FoxgloveClient::connect(url, Duration::from_secs(5)) {
            Ok(c) => break c,
            Err(e) if Instant::now() > deadline => return Err(format!("cannot connect: {e}")),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    };
    c.wait_for_channel("/scene", Duration::from_secs(20))
        .map_err(|e| e.to_string())?;
    let subs: Vec<(u32, u64)> = c
        .channels
        .keys()
        .enumerate()
        .map(|(i, id)| (i as u32 + 1, *id))
        .collect();
    let topic_of: BTreeMap<u32, String> = subs
        .iter()
        .map(|(sub, id)| (*sub, c.channels[id].topic.clone()))
        .collect();
    c.subscribe(&subs).map_err(|e| e.to_string())?;
    let since = shared_types::monotonic_ns();
    subscribed.store(true, Ordering::Release);
    let mut run = ClientRun {
        messages: 0,
        scan: stats::histogram(),
        grid: stats::histogram(),
    };
    let mut over = false;
    while !stop.load(Ordering::Acquire) {
        let event = c
            .next_event(Duration::from_millis(50))
            .map_err(|e| e.to_string())?;
        let Some(Event::Message {
            subscription,
            payload,
            ..
        }) = event
        else {
            continue;
        };
        let received = shared_types::monotonic_ns();
        run.messages += 1;
        let h = match topic_of.get(&subscription).map(String::as_str) {
            Some("/scan") => &mut run.scan,
            Some("/grid") => &mut run.grid,
            Some("/episode") => {
                // after the episode the stack publishes its final state once more, with the
                // last tick's stamps: not a live sample, so the figures stop here
                let v: serde_json::Value = serde_json::from_slice(&payload)
                    .map_err(|e| format!("a message is not JSON: {e}"))?;
                over |= v["state"].as_u64().is_some_and(|s| s != 0);
                continue;
            }
            _ => continue,
        };
        if over {
            continue;
        }
        let v: serde_json::Value =
            serde_json::from_slice(&payload).map_err(|e| format!("a message is not JSON: {e}"))?;
        // a sample stamped before the client subscribed is history (the grid keeps its last
        // sample for late joiners, delivered when SLAM-lite next publishes): not live
        if let Some(stamp) = v["floe_header"]["stamp_ns"]
            .as_u64()
            .filter(|s| *s >= since)
        {
            let _ = h.record(received.saturating_sub(stamp).max(1));
        }
    }
    c.close();
    Ok(run)
}

/// One episode with the view and a client: the stack's e2e latency, the view's CPU share,
/// the client's figures and the view's report.
fn episode_with_view(
    stack: &mut Stack,
    view_bin: &Path,
    dir: &Path,
    stop: &Shutdown,
) -> Result<(E2e, f64, ClientRun, serde_json::Value), String> {
    let port = free_port()?;
    let bind = format!("127.0.0.1:{port}");
    let mut view = procs::spawn(
        view_bin,
        ["--ns", stack.namespace(), "--bind", &bind, "--json"],
        Stdio::piped(),
        Some(&dir.join("view.stderr")),
    )?;
    let url = format!("ws://{bind}");
    let halt = Arc::new(AtomicBool::new(false));
    let subscribed = Arc::new(AtomicBool::new(false));
    let worker = {
        let (halt, subscribed) = (halt.clone(), subscribed.clone());
        std::thread::spawn(move || client(&url, &halt, &subscribed))
    };
    let ready_by = Instant::now() + Duration::from_secs(30);
    while !subscribed.load(Ordering::Acquire) {
        if worker.is_finished() || Instant::now() > ready_by || stop.requested() {
            halt.store(true, Ordering::Release);
            return Err(match worker.join() {
                Ok(Err(e)) => format!("the client: {e}"),
                _ => "the client did not subscribe within 30 s".into(),
            });
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let cpu0 = process_cpu_s(view.id());
    let t0 = Instant::now();
    let run = stack.run_episodes(ClockMode::Realtime, 0, 1);
    let wall = t0.elapsed().as_secs_f64();
    let cpu1 = process_cpu_s(view.id());
    halt.store(true, Ordering::Release);
    let client = worker
        .join()
        .map_err(|_| "the client thread panicked".to_string())?;
    view.stop(Duration::from_secs(5));
    let mut out = String::new();
    if let Some(mut o) = view.child_mut().and_then(|c| c.stdout.take()) {
        let _ = o.read_to_string(&mut out);
    }
    let run = run.map_err(|e| e.to_string())?;
    let client = client?;
    let e2e = last_e2e(&run.episodes)?;
    let cpu = match (cpu0, cpu1) {
        (Some(a), Some(b)) if wall > 0.0 => 100.0 * (b - a) / wall,
        _ => return Err("cannot read floe-view's CPU time".into()),
    };
    let report: serde_json::Value = serde_json::from_str(out.trim()).map_err(|e| {
        format!(
            "floe-view printed no JSON report ({e}): {}",
            procs::last_line(&dir.join("view.stderr")).unwrap_or_default()
        )
    })?;
    Ok((e2e, cpu, client, report))
}

/// Measures the view's cost over `pairs` pairs of episodes of `episode_s` seconds each.
pub fn measure(
    bins: &Bins,
    view_bin: &Path,
    pairs: u32,
    episode_s: f64,
    dir: &Path,
    stop: &Shutdown,
) -> Result<ViewFigures, String> {
    let mut stack = realtime_stack(bins, "bench-view", episode_s, stop)?;
    let mut without = Vec::new();
    let mut with = Vec::new();
    let mut cpu = Vec::new();
    let mut messages = 0;
    let mut scan = stats::histogram();
    let mut grid = stats::histogram();
    let mut last_report = serde_json::Value::Null;
    for k in 0..pairs {
        for viewed in [k % 2 == 1, k % 2 == 0] {
            if stop.requested() {
                return Err("interrupted".into());
            }
            if viewed {
                let (e2e, share, c, report) = episode_with_view(&mut stack, view_bin, dir, stop)?;
                eprintln!(
                    "floe bench: view pair {}/{pairs} with the view: e2e p50 {} us, p99 {} us; view CPU {share:.1} %; {} messages",
                    k + 1,
                    stats::fmt_us(e2e.p50),
                    stats::fmt_us(e2e.p99),
                    c.messages
                );
                with.push(e2e);
                cpu.push(share);
                messages += c.messages;
                let _ = scan.add(&c.scan);
                let _ = grid.add(&c.grid);
                last_report = report;
            } else {
                let run = stack
                    .run_episodes(ClockMode::Realtime, 0, 1)
                    .map_err(|e| e.to_string())?;
                let e2e = last_e2e(&run.episodes)?;
                eprintln!(
                    "floe bench: view pair {}/{pairs} without: e2e p50 {} us, p99 {} us",
                    k + 1,
                    stats::fmt_us(e2e.p50),
                    stats::fmt_us(e2e.p99)
                );
                without.push(e2e);
            }
        }
    }
    let stopped = stack.stop();
    if let Some(name) = stopped.escalated.first() {
        return Err(format!("{name} did not exit within the grace period"));
    }
    let send = &last_report["scan_stamp_to_send_us"];
    Ok(ViewFigures {
        stack: Interleaved::of(episode_s, pairs, without, with),
        view_cpu_pct_median: median(&cpu).unwrap_or(0.0),
        view_cpu_pct: cpu,
        client_messages: messages,
        scan_to_client: stats::quantiles(&scan),
        grid_to_client: stats::quantiles(&grid),
        scan_to_send_p50_us: send["p50"].as_f64().unwrap_or(0.0),
        scan_to_send_p99_us: send["p99"].as_f64().unwrap_or(0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_ticks_skip_a_command_with_spaces_and_parentheses() {
        let line = "7 (a (b) c) R 1 1 1 0 -1 4194560 100 0 0 0 12 3 0 0 20 0 1 0";
        assert_eq!(cpu_ticks(line), Some(15));
        assert_eq!(cpu_ticks("7 (x) R 1"), None);
        assert_eq!(cpu_ticks("no parenthesis"), None);
    }
}
