//! `floe-lidar`: a Slamtec RPLIDAR A2 on a serial port, as a floe process.
//!
//! Publishes `scan`: one per complete revolution, in floe's frame (see [`floe_lidar`]).
//! Starts the device (stop, health, info printed once, motor on, scan), and on Ctrl-C or
//! SIGTERM stops the scan and the motor. A device that fails (health error, gone, silent,
//! garbage) gives one line and another attempt after a back-off; the process keeps
//! running. At exit it prints one JSON line: revolutions, beams filled, the latency from
//! a revolution's last byte to its scan published, the decoder's counters.
//!
//! This is a driver: between scans it waits on the serial port (a read with a timeout),
//! not on iceoryx2 events, because the device is its only input.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Parser, ValueEnum};
use floe_devices::rplidar::{BeamConfig, Counters, Lidar, LidarConfig, Revolution, ScanMode};
use floe_devices::serial;
use floe_lidar::{FillStats, ScanWriter, start_device};
use floe_runtime::latency::{Latency, LatencySummary};
use floe_runtime::{Backoff, ProcessArgs, Shutdown, number_in, positive_f32, say, seconds};
use shared_types::alloc_count::{CountingAlloc, LoopStats};
use shared_types::{FloeNode, LaserScan, Publisher, monotonic_ns};
use sim::scenario::Scenario;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Mode {
    /// SCAN: 5-byte nodes, about 2,000 samples/s on an A2.
    Standard,
    /// EXPRESS_SCAN: 84-byte capsules, about 4,000 samples/s.
    Express,
}

#[derive(Parser, Debug)]
#[command(name = "floe-lidar", version, about = "The RPLIDAR A2 driver as a floe process")]
#[command(allow_negative_numbers = true)]
struct Args {
    #[command(flatten)]
    common: ProcessArgs,
    /// The LIDAR's serial port.
    #[arg(long, default_value = "/dev/rplidar")]
    port: String,
    /// Baud rate: 115200 for the A2M8, 256000 for the A2M12.
    #[arg(long, default_value_t = 115_200, value_parser = baud)]
    baud: u32,
    #[arg(long, value_enum, default_value_t = Mode::Standard)]
    mode: Mode,
    /// Yaw of the device's 0 degree mark in the robot frame, degrees counter-clockwise.
    #[arg(long, default_value_t = 0.0, value_parser = yaw_deg)]
    mount_yaw_deg: f32,
    /// The device is mounted upside down.
    #[arg(long)]
    flip: bool,
    /// Samples of a lower quality (0..63) are no return.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(0..=63))]
    min_quality: u8,
    /// Shorter ranges are no return, metres (default: the scenario's LIDAR).
    #[arg(long, value_parser = positive_f32)]
    range_min: Option<f32>,
    /// Longer ranges are no return, metres (default: the scenario's LIDAR).
    #[arg(long, value_parser = positive_f32)]
    range_max: Option<f32>,
    /// Motor PWM on an accessory board (0..1023).
    #[arg(long, default_value_t = 660, value_parser = clap::value_parser!(u16).range(1..=1023))]
    motor_pwm: u16,
    /// A scan with no byte for this long is a silent device: stop and try again.
    #[arg(long, default_value = "1", value_parser = seconds)]
    silent_after: Duration,
    /// Longest wait between attempts to reach the device.
    #[arg(long, default_value = "5", value_parser = seconds)]
    max_backoff: Duration,
}

fn baud(s: &str) -> Result<u32, String> {
    number_in(s, 9600.0, 4_000_000.0, "baud").map(|b| b as u32)
}

fn yaw_deg(s: &str) -> Result<f32, String> {
    number_in(s, -360.0, 360.0, "degrees").map(|d| d as f32)
}

/// The run's report, printed as one JSON line at exit.
#[derive(Debug, serde::Serialize)]
struct Report {
    port: String,
    mode: &'static str,
    attempts: u64,
    failures: u64,
    fill: FillStats,
    mean_covered: f64,
    mean_returns: f64,
    last_byte_to_published_us: LatencySummary,
    bad_nodes: u64,
    checksum_failures: u64,
    sync_failures: u64,
    skipped_bytes: u64,
    samples: u64,
    dropped_samples: u64,
    skipped_revolutions: u64,
    rejected_revolutions: u64,
}

struct Driver<'a> {
    args: &'a Args,
    publisher: Publisher<LaserScan>,
    writer: ScanWriter,
    mode: ScanMode,
    revolution: Revolution,
    latency: Latency,
    fill: FillStats,
    counters: Counters,
    dropped: u64,
    skipped: u64,
    rejected: u64,
    info_printed: bool,
}

impl Driver<'_> {
    /// One attempt: open, start, scan until shutdown (Ok) or a failure (Err).
    fn attempt(
        &mut self,
        shutdown: &Shutdown,
        stats: &mut LoopStats,
        backoff: &mut Backoff,
    ) -> anyhow::Result<()> {
        // Port reads return every 20 ms at most, so silence and shutdown are noticed.
        let port = serial::open(&self.args.port, self.args.baud, Duration::from_millis(20))?;
        let config = LidarConfig {
            silent_after: self.args.silent_after,
            motor_pwm: self.args.motor_pwm,
            ..LidarConfig::default()
        };
        let mut lidar = Lidar::new(port, monotonic_ns, config);
        let started = match start_device(&mut lidar, self.mode) {
            Ok(s) => s,
            Err(e) => {
                // The motor may already spin: off, whatever else failed (best effort).
                let _ = lidar.stop_motor();
                self.counters += lidar.counters();
                return Err(e.into());
            }
        };
        if !self.info_printed {
            self.info_printed = true;
            let motor = if started.pwm_motor { "PWM" } else { "DTR" };
            eprintln!(
                "floe-lidar: {} on {} at {} baud, health {:?}, motor by {motor}, {:?} scan",
                started.info, self.args.port, self.args.baud, started.health, self.mode
            );
        }
        let result = self.scan(&mut lidar, shutdown, stats, backoff);
        // Steady-state figures cover scanning only: stopping the device, and whatever
        // failed, are not ticks (counting starts again after the next warm-up).
        stats.stop(self.publisher.sent());
        // Stop the scan and the motor whatever happened (best effort if the port is gone).
        let (scan_stopped, motor_stopped) = (lidar.stop(), lidar.stop_motor());
        let stopped = scan_stopped.and(motor_stopped);
        self.counters += lidar.counters();
        match (result, stopped) {
            (Err(e), _) => Err(e),
            (Ok(()), Err(e)) => Err(e).context("stopping the lidar"),
            (Ok(()), Ok(())) => Ok(()),
        }
    }

    fn scan(
        &mut self,
        lidar: &mut Lidar<serialport::TTYPort>,
        shutdown: &Shutdown,
        stats: &mut LoopStats,
        backoff: &mut Backoff,
    ) -> anyhow::Result<()> {
        while !shutdown.requested() {
            let end = lidar.next_revolution(&mut self.revolution)?;
            if !floe_lidar::plausible_revolution(&self.revolution) {
                // Garbage that passed the node checks, or a device that stalls: no scan.
                self.rejected += 1;
                continue;
            }
            stats.on_tick(self.publisher.sent(), 0);
            let (writer, revolution, fill) = (&self.writer, &self.revolution, &mut self.fill);
            self.publisher.publish_with(|scan| {
                let f = writer.write(revolution, &end, scan);
                fill.record(f, &scan.ranges);
            })?;
            self.latency
                .record_ns(monotonic_ns().saturating_sub(end.last_byte_ns));
            self.dropped += u64::from(end.dropped);
            self.skipped += u64::from(end.skipped_revolutions);
            backoff.succeeded();
        }
        Ok(())
    }
}

/// Sleeps `d` in short steps, returning early on shutdown.
fn pause(d: Duration, shutdown: &Shutdown) {
    let until = Instant::now() + d;
    while !shutdown.requested() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20).min(until - Instant::now()));
    }
}

fn run(args: &Args, shutdown: &Shutdown, stats: &mut LoopStats) -> anyhow::Result<()> {
    let scenario = Scenario::load(&args.common.scenario)?;
    let beams = BeamConfig {
        mount_yaw_rad: args.mount_yaw_deg.to_radians(),
        flip: args.flip,
        min_quality: args.min_quality,
        range_min_m: args.range_min.unwrap_or(scenario.lidar.range_min),
        range_max_m: args.range_max.unwrap_or(scenario.lidar.range_max),
    };
    anyhow::ensure!(
        beams.range_min_m < beams.range_max_m,
        "--range-min ({} m) must be below --range-max ({} m)",
        beams.range_min_m,
        beams.range_max_m
    );
    let mode = match args.mode {
        Mode::Standard => ScanMode::Standard,
        Mode::Express => ScanMode::Express,
    };
    let node = FloeNode::builder("floe-lidar")
        .namespace(args.common.namespace()?)
        .create()?;
    // One LIDAR driver per namespace: a second one is refused, not cross-wired.
    let _claim = node.claim("floe-lidar")?;
    let mut driver = Driver {
        args,
        publisher: node.publisher::<LaserScan>()?,
        writer: ScanWriter::new(beams, args.baud, mode),
        mode,
        revolution: Revolution::new(),
        latency: Latency::new(),
        fill: FillStats::default(),
        counters: Counters::default(),
        dropped: 0,
        skipped: 0,
        rejected: 0,
        info_printed: false,
    };
    let mut backoff = Backoff::new(Duration::from_millis(250), args.max_backoff);
    let (mut attempts, mut failures) = (0u64, 0u64);
    let mut last_error = String::new();
    while !shutdown.requested() {
        attempts += 1;
        match driver.attempt(shutdown, stats, &mut backoff) {
            Ok(()) => break,
            Err(e) => {
                failures += 1;
                let delay = backoff.next_delay();
                // One line per kind of failure, not one per attempt of a device that stays away.
                let text = format!("{e:#}");
                if text != last_error {
                    eprintln!(
                        "floe-lidar: {text}; trying again (every {:.2} s at most {:.0} s)",
                        delay.as_secs_f64(),
                        args.max_backoff.as_secs_f64()
                    );
                    last_error = text;
                }
                pause(delay, shutdown);
            }
        }
    }
    stats.finish(driver.publisher.sent(), 0);
    let f = driver.fill;
    let mean = |sum: u64| sum as f64 / f.revolutions.max(1) as f64;
    let c = driver.counters;
    let report = Report {
        port: args.port.clone(),
        mode: match mode {
            ScanMode::Standard => "standard",
            ScanMode::Express => "express",
        },
        attempts,
        failures,
        fill: f,
        mean_covered: mean(f.sum_covered),
        mean_returns: mean(f.sum_returns),
        last_byte_to_published_us: driver.latency.summary(),
        bad_nodes: c.bad_nodes,
        checksum_failures: c.checksum_failures,
        sync_failures: c.sync_failures,
        skipped_bytes: c.skipped_bytes,
        samples: c.samples,
        dropped_samples: driver.dropped,
        skipped_revolutions: driver.skipped,
        rejected_revolutions: driver.rejected,
    };
    say!("{}", serde_json::to_string(&report)?);
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    args.common
        .main("floe-lidar", |shutdown, stats| run(&args, shutdown, stats))
}
