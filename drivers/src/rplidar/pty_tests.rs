//! The host [`Lidar`] against the [`EmulatedLidar`] over a real pseudo-terminal pair, the
//! emulator on its own thread (pacing itself by 2 ms read timeouts, no sleeps).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

use super::device::{EmulatedConfig, EmulatedLidar};
use super::driver::{Lidar, LidarConfig, LidarError, ScanMode, monotonic_ns};
use super::protocol::{Health, Request};
use super::revolution::{BEAMS, BeamConfig, Revolution, beam_of, fill_beams, floe_angle_deg};
use crate::serial;

/// A 4 m by 4 m room centred on the lidar: range of floe beam `i`.
fn square_room(beams: &mut [f32; BEAMS]) {
    for (i, r) in beams.iter_mut().enumerate() {
        let t = (-180.0 + i as f32).to_radians();
        *r = 2.0 / t.cos().abs().max(t.sin().abs());
    }
}

struct Emulator {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<EmulatedLidar>>,
}

impl Emulator {
    fn start(mut dev: EmulatedLidar, mut master: TTYPort) -> Emulator {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        master
            .set_timeout(Duration::from_millis(2))
            .expect("pty timeout");
        let thread = std::thread::spawn(move || {
            let mut buf = [0u8; 256];
            while !flag.load(Ordering::Relaxed) {
                // A timeout is the pacing; other read errors (host gone) too.
                if let Ok(n) = std::io::Read::read(&mut master, &mut buf) {
                    let _ = dev.receive(&buf[..n], monotonic_ns(), &mut master);
                }
                // A write timing out (host not reading) drops bytes, as a real link would.
                let _ = dev.poll(monotonic_ns(), &mut |b| square_room(b), &mut master);
            }
            dev
        });
        Emulator {
            stop,
            thread: Some(thread),
        }
    }

    fn finish(mut self) -> EmulatedLidar {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .expect("thread")
            .join()
            .expect("emulator thread")
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn connect(dev: EmulatedLidar) -> (Lidar<TTYPort>, Emulator, serial::PtyPair) {
    let pty = serial::pty_pair().expect("pty pair");
    let master = pty.master.try_clone_native().expect("clone master");
    let emu = Emulator::start(dev, master);
    let port =
        serial::open(&pty.slave_path, 115_200, Duration::from_millis(20)).expect("open slave");
    let cfg = LidarConfig {
        reply_timeout: Duration::from_millis(500),
        silent_after: Duration::from_millis(300),
        ..LidarConfig::default()
    };
    (Lidar::new(port, monotonic_ns, cfg), emu, pty)
}

fn scan_the_room(mode: ScanMode, tolerance_m: f32) {
    let (mut lidar, emu, _pty) = connect(EmulatedLidar::new(EmulatedConfig::default()));
    lidar.stop().expect("stop");
    let info = lidar.info().expect("info");
    let text = info.to_string();
    println!("{text}");
    assert!(
        text.contains("A2M8") && text.contains("firmware 1.29"),
        "{text}"
    );
    assert_eq!(lidar.health().expect("health"), Health::Good);
    assert_eq!(lidar.sample_rate().expect("rate").standard_us, 500);
    assert!(lidar.accessory_board_pwm().expect("flag"));

    // Scanning with the motor off gives nothing: the motor is driven by PWM.
    lidar.start_scan(mode).expect("scan");
    let mut rev = Revolution::new();
    assert!(matches!(
        lidar.next_revolution(&mut rev),
        Err(LidarError::Silent { .. })
    ));
    lidar.start_motor().expect("motor");

    let mut world = [0.0f32; BEAMS];
    square_room(&mut world);
    let per_rev = if mode == ScanMode::Standard { 200 } else { 400 };
    let cfg = BeamConfig::default();
    let mut last_ns = 0;
    for r in 0..5 {
        let end = lidar.next_revolution(&mut rev).expect("revolution");
        assert!(end.last_byte_ns > last_ns);
        last_ns = end.last_byte_ns;
        assert!(rev.samples()[0].start);
        assert!(
            end.samples.abs_diff(per_rev) <= 2,
            "revolution {r}: {} samples, counters {:?}",
            end.samples,
            lidar.counters()
        );
        // Each sample decodes back to the range of the beam it was taken from.
        for s in rev.samples() {
            // Express angles are interpolated to within 1/64 degree: a sample on a
            // half-degree boundary may have come from either neighbouring beam.
            let err = [-0.02, 0.0, 0.02]
                .iter()
                .map(|d| {
                    let beam = beam_of(floe_angle_deg(s.angle_deg + d, &cfg));
                    (s.distance_mm / 1000.0 - world[beam]).abs()
                })
                .fold(f32::INFINITY, f32::min);
            assert!(
                err <= tolerance_m,
                "revolution {r}: sample {s:?}, error {err}"
            );
        }
        let mut beams = [0.0f32; BEAMS];
        let fill = fill_beams(&rev, &cfg, &mut beams);
        assert_eq!((fill.covered, fill.returns), (360, 360));
        for (i, (&b, &w)) in beams.iter().zip(&world).enumerate() {
            // A beam between samples takes its neighbour's range: a few cm in the corners.
            assert!((b - w).abs() < 0.06, "revolution {r}, beam {i}: {b} vs {w}");
        }
    }
    let c = lidar.counters();
    assert_eq!((c.bad_nodes, c.checksum_failures), (0, 0), "{c:?}");

    lidar.stop_motor().expect("motor off");
    lidar.stop().expect("stop");
    // The stream has stopped: requests work again.
    assert_eq!(lidar.info().expect("info after stop"), info);
    let dev = emu.finish();
    assert_eq!(dev.motor_pwm(), 0);
    assert!(dev.scan_mode().is_none());
    assert_eq!(dev.counters().bad_requests, 0);
}

#[test]
fn standard_scan_over_a_pty() {
    // q2: a quarter millimetre.
    scan_the_room(ScanMode::Standard, 0.000_26);
}

#[test]
fn express_scan_over_a_pty() {
    // Express distances are whole millimetres.
    scan_the_room(ScanMode::Express, 0.001_01);
}

#[test]
fn health_error_and_silence_over_a_pty() {
    let mut dev = EmulatedLidar::new(EmulatedConfig::default());
    dev.set_health(Health::Error(0x8001));
    let (mut lidar, emu, _pty) = connect(dev);
    assert_eq!(lidar.health().expect("health"), Health::Error(0x8001));
    lidar.start_motor().expect("motor");
    // In protection stop the device does not scan.
    assert!(matches!(
        lidar.start_scan(ScanMode::Standard),
        Err(LidarError::Timeout {
            request: Request::Scan,
            ..
        })
    ));
    lidar.reset().expect("reset");
    emu.finish();
    // Nobody answers at all.
    assert!(matches!(lidar.info(), Err(LidarError::Timeout { .. })));
}
