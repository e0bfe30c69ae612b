//! The Zenoh bridge's cost: `floe bridge` exporting a namespace and a second bridge mirroring
//! it into another namespace, peered over loopback TCP (what a robot and a laptop do over a
//! network, minus the network).
//!
//! - **Latency**: the benchmark publishes scans (1,480 B) at 50 Hz and grids (64 KiB) at
//!   10 Hz in namespace A, stamped when sent, and takes the monotonic clock when each
//!   arrives, through the two bridges in namespace B and, in the same run from the same
//!   publications, straight from namespace A (one iceoryx2 hop to a subscriber in the
//!   benchmark's own process, the baseline). Both receivers are polled by one thread every
//!   50 us.
//! - **CPU and the stack's latency**: episodes of the stack at realtime x1 (paper-case1, the
//!   shipped DQN), alternately without and with the two bridges (every topic exported with
//!   the default rates, the grid at 2 Hz, and mirrored; the order swapped every pair): the
//!   exporter's and the mirror's CPU time (`/proc/PID/stat`) over the episode's wall time,
//!   and the stack's end-to-end latency (floe-sim's summary) with and without.
//! - **Throughput**: scans at rising rates for a second each; the share that arrives in B.
//!   The first rate below 99 % is where the bridge starts to drop.
//!
//! ```
//! use floe_bench::bridge::first_drop;
//! use floe_bench::bridge::RatePoint;
//! let p = |rate_hz: f64, delivered_pct: f64| RatePoint { rate_hz, sent: 0, received: 0, delivered_pct };
//! assert_eq!(first_drop(&[p(100.0, 100.0), p(1000.0, 99.5), p(5000.0, 60.0)]), Some(5000.0));
//! assert_eq!(first_drop(&[p(100.0, 100.0)]), None);
//! ```

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use floe_runtime::{ClockMode, Shutdown};
use serde::Serialize;
use shared_types::{
    FloeNode, Header, LaserScan, Namespace, OccupancyGrid, ServicePath, Subscriber, Topic,
    monotonic_ns,
};

use crate::pipeline::{Bins, Interleaved, last_e2e, realtime_stack};
use crate::procs::{self, Proc};
use crate::stats::{self, Quantiles, median};
use crate::view::process_cpu_s;

/// Delivery at one publishing rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RatePoint {
    /// Scans published per second.
    pub rate_hz: f64,
    /// Scans published.
    pub sent: u64,
    /// Scans that arrived through both bridges.
    pub received: u64,
    /// `received / sent`, percent.
    pub delivered_pct: f64,
}

/// The bridge's figures, measured in one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BridgeFigures {
    /// Scan: stamp -> received through both bridges, us.
    pub scan_through_bridges: Quantiles,
    /// Scan: stamp -> received in the publishing namespace (one iceoryx2 hop), us.
    pub scan_iceoryx2: Quantiles,
    /// Grid: the same through both bridges.
    pub grid_through_bridges: Quantiles,
    /// Grid: the same, one iceoryx2 hop.
    pub grid_iceoryx2: Quantiles,
    /// The stack's latency without and with the bridges.
    #[serde(flatten)]
    pub stack: Interleaved,
    /// The exporter's CPU time over wall time per episode, percent of one core.
    pub exporter_cpu_pct: Vec<f64>,
    /// Their median.
    pub exporter_cpu_pct_median: f64,
    /// The mirror's, median.
    pub mirror_cpu_pct_median: f64,
    /// Delivery at rising rates.
    pub throughput: Vec<RatePoint>,
    /// The first rate that delivered less than 99 %.
    pub drops_from_hz: Option<f64>,
}

/// The first rate that delivered less than 99 %.
pub fn first_drop(points: &[RatePoint]) -> Option<f64> {
    points
        .iter()
        .find(|p| p.delivered_pct < 99.0)
        .map(|p| p.rate_hz)
}

/// An exporting bridge of `ns` on `port` and a mirror of it into `mirror`.
fn bridges(
    zenoh_bin: &Path,
    ns: &str,
    mirror: &str,
    extra: &[&str],
    dir: &Path,
) -> Result<(Proc, Proc), String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("no free port: {e}"))?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut args = vec!["bridge", "--ns", ns, "--listen", &ep, "--no-multicast"];
    args.extend_from_slice(extra);
    let exporter = procs::spawn(
        zenoh_bin,
        &args,
        Stdio::null(),
        Some(&dir.join("exporter.stderr")),
    )?;
    let mirror = procs::spawn(
        zenoh_bin,
        [
            "bridge",
            "--ns",
            mirror,
            "--mirror",
            ns,
            "--connect",
            &ep,
            "--no-multicast",
        ],
        Stdio::null(),
        Some(&dir.join("mirror.stderr")),
    )?;
    Ok((exporter, mirror))
}

fn namespace(tag: &str) -> Result<Namespace, String> {
    Namespace::new(&format!("bench-{tag}-{}", std::process::id())).map_err(|e| e.to_string())
}

/// How often the benchmark's receivers are polled.
const POLL: Duration = Duration::from_micros(50);

struct Ends {
    node: FloeNode,
    a: Namespace,
    b: Namespace,
}

impl Ends {
    /// A publisher of scans in namespace A.
    fn scan_publisher(&self) -> Result<shared_types::Publisher<LaserScan>, String> {
        self.node
            .publisher_at::<LaserScan>(ServicePath {
                ns: self.a,
                topic: Topic::Scan,
            })
            .map_err(|e| e.to_string())
    }

    fn tap<T: shared_types::TopicSample>(
        &self,
        ns: Namespace,
        topic: Topic,
    ) -> Result<Subscriber<T>, String> {
        self.node
            .tap::<T>(ServicePath { ns, topic })
            .map_err(|e| e.to_string())
    }
}

/// Stamp -> arrival of scans and grids, through the bridges and straight.
fn latency(
    ends: &Ends,
    scans_n: u32,
    stop: &Shutdown,
) -> Result<[hdrhistogram::Histogram<u64>; 4], String> {
    let scans = ends.scan_publisher()?;
    let grids = ends
        .node
        .publisher_at::<OccupancyGrid>(ServicePath {
            ns: ends.a,
            topic: Topic::Grid,
        })
        .map_err(|e| e.to_string())?;
    let scan_a = ends.tap::<LaserScan>(ends.a, Topic::Scan)?;
    let scan_b = ends.tap::<LaserScan>(ends.b, Topic::Scan)?;
    let grid_a = ends.tap::<OccupancyGrid>(ends.a, Topic::Grid)?;
    let grid_b = ends.tap::<OccupancyGrid>(ends.b, Topic::Grid)?;
    let send_scan = || scans.publish_with(|s| s.header = Header::now());
    // the bridges are up once a scan comes through
    let ready_by = Instant::now() + Duration::from_secs(30);
    loop {
        send_scan().map_err(|e| e.to_string())?;
        std::thread::sleep(Duration::from_millis(20));
        if scan_b.receive().map_err(|e| e.to_string())?.is_some() {
            break;
        }
        if Instant::now() > ready_by || stop.requested() {
            return Err("no scan came through the bridges within 30 s".into());
        }
    }
    std::thread::sleep(Duration::from_millis(200));
    let t0 = monotonic_ns();
    let mut h = [
        stats::histogram(),
        stats::histogram(),
        stats::histogram(),
        stats::histogram(),
    ];
    let mut record = |h: &mut hdrhistogram::Histogram<u64>, stamp: u64| {
        if stamp >= t0 {
            let _ = h.record(monotonic_ns().saturating_sub(stamp).max(1));
        }
    };
    let period = Duration::from_millis(20);
    let mut next = Instant::now();
    let drain_until = |until: Instant,
                       h: &mut [hdrhistogram::Histogram<u64>; 4],
                       record: &mut dyn FnMut(&mut hdrhistogram::Histogram<u64>, u64)|
     -> Result<(), String> {
        while Instant::now() < until {
            let e = |e: shared_types::ReceiveError| e.to_string();
            while let Some(s) = scan_b.receive().map_err(e)? {
                record(&mut h[0], s.header.stamp_ns);
            }
            while let Some(s) = scan_a.receive().map_err(e)? {
                record(&mut h[1], s.header.stamp_ns);
            }
            while let Some(s) = grid_b.receive().map_err(e)? {
                record(&mut h[2], s.header.stamp_ns);
            }
            while let Some(s) = grid_a.receive().map_err(e)? {
                record(&mut h[3], s.header.stamp_ns);
            }
            std::thread::sleep(POLL);
        }
        Ok(())
    };
    for i in 0..scans_n {
        if stop.requested() {
            return Err("interrupted".into());
        }
        send_scan().map_err(|e| e.to_string())?;
        if i % 5 == 0 {
            grids
                .publish_overwrite(|g| {
                    g.header = Header::now();
                    g.width = 256;
                    g.height = 256;
                    g.resolution_m = 0.05;
                    g.origin_x = -6.4;
                    g.origin_y = -6.4;
                    g.cells.fill(0);
                })
                .map_err(|e| e.to_string())?;
        }
        next += period;
        drain_until(next, &mut h, &mut record)?;
    }
    drain_until(
        Instant::now() + Duration::from_millis(300),
        &mut h,
        &mut record,
    )?;
    Ok(h)
}

/// Delivery of scans published at `rate_hz` for `seconds`.
fn delivery(ends: &Ends, rate_hz: f64, seconds: f64) -> Result<RatePoint, String> {
    let scans = ends.scan_publisher()?;
    let scan_b = ends.tap::<LaserScan>(ends.b, Topic::Scan)?;
    while scan_b.receive().map_err(|e| e.to_string())?.is_some() {}
    let t0 = monotonic_ns();
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(seconds);
    let mut next = start;
    let mut sent = 0u64;
    let mut received = 0u64;
    let take = |received: &mut u64| -> Result<(), String> {
        while let Some(s) = scan_b.receive().map_err(|e| e.to_string())? {
            if s.header.stamp_ns >= t0 {
                *received += 1;
            }
        }
        Ok(())
    };
    while Instant::now() < end {
        // a sender on schedule: it catches up after a late wake-up
        while next <= Instant::now() && next < end {
            scans
                .publish_with(|s| s.header = Header::now())
                .map_err(|e| e.to_string())?;
            sent += 1;
            next += period;
        }
        take(&mut received)?;
        std::thread::sleep(POLL);
    }
    let linger = Instant::now() + Duration::from_millis(500);
    while Instant::now() < linger {
        take(&mut received)?;
        std::thread::sleep(POLL);
    }
    Ok(RatePoint {
        rate_hz,
        sent,
        received,
        delivered_pct: if sent == 0 {
            0.0
        } else {
            100.0 * received as f64 / sent as f64
        },
    })
}

/// Measures the bridge: latency, throughput, then CPU with the stack at realtime x1.
pub fn measure(
    bins: &Bins,
    zenoh_bin: &Path,
    quick: bool,
    dir: &Path,
    stop: &Shutdown,
) -> Result<BridgeFigures, String> {
    let ends = Ends {
        node: FloeNode::builder("floe-bench")
            .namespace(namespace("zb-a")?)
            .create()
            .map_err(|e| e.to_string())?,
        a: namespace("zb-a")?,
        b: namespace("zb-b")?,
    };
    let (a, b) = (ends.a.to_string(), ends.b.to_string());
    // the grid unthrottled: the latency is measured on every one sent
    let (exporter, mirror) = bridges(zenoh_bin, &a, &b, &["--rate", "grid=1000"], dir)?;
    let h = latency(&ends, if quick { 150 } else { 500 }, stop)?;
    eprintln!(
        "floe bench: bridge: scan p50 {} us through the bridges, {} us one iceoryx2 hop",
        stats::fmt_us(stats::quantiles(&h[0]).p50_us),
        stats::fmt_us(stats::quantiles(&h[1]).p50_us)
    );
    let rates: &[f64] = if quick {
        &[100.0, 1000.0, 5000.0]
    } else {
        &[100.0, 500.0, 1000.0, 2000.0, 5000.0, 10_000.0, 20_000.0]
    };
    let mut throughput = Vec::new();
    for &r in rates {
        if stop.requested() {
            return Err("interrupted".into());
        }
        let p = delivery(&ends, r, if quick { 0.5 } else { 1.0 })?;
        eprintln!(
            "floe bench: bridge: {r} scans/s: {:.1} % delivered",
            p.delivered_pct
        );
        throughput.push(p);
    }
    drop((exporter, mirror));

    let episode_s = if quick { 8.0 } else { 15.0 };
    let pairs = if quick { 1 } else { 2 };
    let mut stack = realtime_stack(bins, "bench-bridge", episode_s, stop)?;
    let mirror_ns = namespace("zb-view")?.to_string();
    let mut exporter_cpu = Vec::new();
    let mut mirror_cpu = Vec::new();
    let mut without = Vec::new();
    let mut with = Vec::new();
    for k in 0..pairs {
        for bridged in [k % 2 == 1, k % 2 == 0] {
            if stop.requested() {
                return Err("interrupted".into());
            }
            if !bridged {
                let run = stack
                    .run_episodes(ClockMode::Realtime, 0, 1)
                    .map_err(|e| e.to_string())?;
                without.push(last_e2e(&run.episodes)?);
                continue;
            }
            let ns = stack.namespace().to_string();
            let (exporter, mirror) = bridges(zenoh_bin, &ns, &mirror_ns, &[], dir)?;
            let cpu0 = (process_cpu_s(exporter.id()), process_cpu_s(mirror.id()));
            let t0 = Instant::now();
            let run = stack
                .run_episodes(ClockMode::Realtime, 0, 1)
                .map_err(|e| e.to_string())?;
            let wall = t0.elapsed().as_secs_f64();
            let cpu1 = (process_cpu_s(exporter.id()), process_cpu_s(mirror.id()));
            drop((exporter, mirror));
            let share = |a: Option<f64>, b: Option<f64>| match (a, b) {
                (Some(a), Some(b)) if wall > 0.0 => Ok(100.0 * (b - a) / wall),
                _ => Err("cannot read a bridge's CPU time".to_string()),
            };
            let e = share(cpu0.0, cpu1.0)?;
            let m = share(cpu0.1, cpu1.1)?;
            let e2e = last_e2e(&run.episodes)?;
            eprintln!(
                "floe bench: bridge pair {}/{pairs}: exporter CPU {e:.1} %, mirror {m:.1} % of a core; stack e2e p50 {} us",
                k + 1,
                stats::fmt_us(e2e.p50)
            );
            exporter_cpu.push(e);
            mirror_cpu.push(m);
            with.push(e2e);
        }
    }
    let stopped = stack.stop();
    if let Some(name) = stopped.escalated.first() {
        return Err(format!("{name} did not exit within the grace period"));
    }
    Ok(BridgeFigures {
        stack: Interleaved::of(episode_s, pairs, without, with),
        scan_through_bridges: stats::quantiles(&h[0]),
        scan_iceoryx2: stats::quantiles(&h[1]),
        grid_through_bridges: stats::quantiles(&h[2]),
        grid_iceoryx2: stats::quantiles(&h[3]),
        exporter_cpu_pct_median: median(&exporter_cpu).unwrap_or(0.0),
        exporter_cpu_pct: exporter_cpu,
        mirror_cpu_pct_median: median(&mirror_cpu).unwrap_or(0.0),
        drops_from_hz: first_drop(&throughput),
        throughput,
    })
}
