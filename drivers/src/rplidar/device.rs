//! The device side: [`EmulatedLidar`], an RPLIDAR A2 in software for tests and the
//! robot emulator.
//!
//! It parses requests from bytes in any chunking (garbage and bad checksums ignored),
//! answers `GET_INFO`, `GET_HEALTH`, `GET_SAMPLERATE` and `GET_ACC_BOARD_FLAG`
//! (advertising PWM motor control), obeys `SET_MOTOR_PWM` (motor on when the PWM is
//! above 0), `STOP`, `RESET` (prints a banner, stops the scan) and starts `SCAN` /
//! `EXPRESS_SCAN`. While scanning with the motor on, [`EmulatedLidar::poll`] writes the
//! samples due up to `now_ns`: 10 revolutions per second, 2,000 samples/s standard or
//! 4,000 express (configurable), sample `k` of a revolution at device angle
//! `k * 360 / samples_per_revolution`. At each revolution start it asks for a fresh
//! 360-beam floe scan of the world, and a sample at device angle `a` takes the range of
//! the beam at floe angle `-a` (mount yaw 0, no flip). No randomness: the stream depends
//! only on the requests, the times and the world.
//!
//! A device in [`Health::Error`] refuses to scan (it answers nothing to `SCAN`), as the
//! A2 does in protection stop.
//!
//! ```
//! use floe_devices::rplidar::device::{EmulatedConfig, EmulatedLidar};
//! use floe_devices::rplidar::protocol::{Request, DESCRIPTOR_LEN, NODE_LEN};
//!
//! let mut dev = EmulatedLidar::new(EmulatedConfig::default());
//! let mut out = Vec::new();
//! let mut req = Vec::new();
//! req.extend_from_slice(Request::SetMotorPwm(660).encode().as_bytes());
//! req.extend_from_slice(Request::Scan.encode().as_bytes());
//! dev.receive(&req, 0, &mut out).unwrap();
//! assert_eq!(out.len(), DESCRIPTOR_LEN);
//! // A wall 2 m away all round; 100 ms later one revolution (200 samples) is due.
//! dev.poll(100_000_000, &mut |beams| beams.fill(2.0), &mut out).unwrap();
//! assert_eq!(out.len(), DESCRIPTOR_LEN + 200 * NODE_LEN);
//! ```

use std::io::{self, Write};

use super::driver::ScanMode;
use super::protocol::{
    ACC_BOARD_MOTOR_PWM, ANGLE_360_Q6, CAPSULE_LEN, CAPSULE_SAMPLES, CMD_HAS_PAYLOAD, Cabin,
    Capsule, Descriptor, DeviceInfo, Health, NODE_LEN, Node, REQUEST_SYNC, SampleRate, SendMode,
    answer, cmd, reply_len,
};
use super::revolution::{BEAMS, beam_of};

/// The emulated device's identity and rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmulatedConfig {
    /// What `GET_INFO` answers.
    pub info: DeviceInfo,
    /// Revolutions per second.
    pub revolution_hz: u32,
    /// Standard-mode samples per second.
    pub standard_rate: u32,
    /// Express-mode samples per second.
    pub express_rate: u32,
    /// Advertise motor control by `SET_MOTOR_PWM` (accessory-board flag bit 0).
    pub pwm_motor: bool,
    /// Quality of a standard-mode return (6 bits).
    pub quality: u8,
}

impl Default for EmulatedConfig {
    /// An A2M8 at 10 Hz, 2,000 / 4,000 samples/s, PWM motor control.
    fn default() -> Self {
        EmulatedConfig {
            info: DeviceInfo {
                model: 0x28,
                firmware_minor: 29,
                firmware_major: 1,
                hardware: 7,
                serial: *b"floe-emulated-A2",
            },
            revolution_hz: 10,
            standard_rate: 2000,
            express_rate: 4000,
            pwm_motor: true,
            quality: 47,
        }
    }
}

/// What the emulator counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DeviceCounters {
    /// Requests obeyed.
    pub requests: u64,
    /// Requests with a bad checksum, or unknown commands.
    pub bad_requests: u64,
    /// Bytes outside any request.
    pub garbage_bytes: u64,
    /// Samples emitted.
    pub samples: u64,
    /// Samples skipped because `poll` came too late (more than a revolution behind).
    pub samples_skipped: u64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Parse {
    Sync,
    Cmd,
    Size(u8),
    Payload { cmd: u8, size: u8, got: u8 },
    Checksum { cmd: u8, size: u8 },
}

#[derive(Clone, Copy, Debug)]
struct Scan {
    mode: ScanMode,
    /// Time the current run of samples started (motor on while scanning), and samples
    /// emitted since.
    epoch_ns: Option<u64>,
    emitted: u64,
    first_capsule: bool,
}

/// The emulated RPLIDAR. Fixed size; no allocation.
pub struct EmulatedLidar {
    cfg: EmulatedConfig,
    parse: Parse,
    payload: [u8; 256],
    health: Health,
    pwm: u16,
    scan: Option<Scan>,
    beams: [f32; BEAMS],
    /// Samples of the capsule being built (express).
    pending: [u16; CAPSULE_SAMPLES],
    silent: bool,
    counters: DeviceCounters,
}

impl EmulatedLidar {
    /// A stopped device, motor off, health good.
    pub fn new(cfg: EmulatedConfig) -> EmulatedLidar {
        EmulatedLidar {
            cfg,
            parse: Parse::Sync,
            payload: [0; 256],
            health: Health::Good,
            pwm: 0,
            scan: None,
            beams: [f32::INFINITY; BEAMS],
            pending: [0; CAPSULE_SAMPLES],
            silent: false,
            counters: DeviceCounters::default(),
        }
    }

    /// Fault injection: what `GET_HEALTH` reports. An error is a protection stop: a running
    /// scan stops and scans are refused until a `RESET` (which clears it, as it does on an
    /// A2 whose cause of the stop went away).
    pub fn set_health(&mut self, h: Health) {
        self.health = h;
        if matches!(h, Health::Error(_)) {
            self.scan = None;
        }
    }

    /// Fault injection: a silent device ignores every request and sends nothing.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// The motor PWM last set.
    pub fn motor_pwm(&self) -> u16 {
        self.pwm
    }

    /// The scan running, if any.
    pub fn scan_mode(&self) -> Option<ScanMode> {
        self.scan.map(|s| s.mode)
    }

    /// What was counted.
    pub fn counters(&self) -> DeviceCounters {
        self.counters
    }

    /// Bytes from the host: requests are obeyed at `now_ns`, replies written to `out`.
    pub fn receive(&mut self, bytes: &[u8], now_ns: u64, out: &mut impl Write) -> io::Result<()> {
        for &b in bytes {
            if let Some((c, size)) = self.parse_byte(b) {
                self.obey(c, size, now_ns, out)?;
            }
        }
        Ok(())
    }

    /// Parses one byte; a complete request gives its command and payload size.
    fn parse_byte(&mut self, b: u8) -> Option<(u8, u8)> {
        match self.parse {
            Parse::Sync => {
                if b == REQUEST_SYNC {
                    self.parse = Parse::Cmd;
                } else {
                    self.counters.garbage_bytes += 1;
                }
                None
            }
            Parse::Cmd => {
                if b == REQUEST_SYNC {
                    // A5 A5: the first was garbage; this one may start a request.
                    self.counters.garbage_bytes += 1;
                    return None;
                }
                if b & CMD_HAS_PAYLOAD != 0 {
                    self.parse = Parse::Size(b);
                    None
                } else {
                    self.parse = Parse::Sync;
                    Some((b, 0))
                }
            }
            Parse::Size(c) => {
                self.parse = if b == 0 {
                    Parse::Checksum { cmd: c, size: 0 }
                } else {
                    Parse::Payload {
                        cmd: c,
                        size: b,
                        got: 0,
                    }
                };
                None
            }
            Parse::Payload { cmd, size, got } => {
                if let Some(slot) = self.payload.get_mut(usize::from(got)) {
                    *slot = b;
                }
                let got = got.saturating_add(1);
                self.parse = if got >= size {
                    Parse::Checksum { cmd, size }
                } else {
                    Parse::Payload { cmd, size, got }
                };
                None
            }
            Parse::Checksum { cmd, size } => {
                self.parse = Parse::Sync;
                let body = self.payload.get(..usize::from(size)).unwrap_or(&[]);
                let sum = body.iter().fold(REQUEST_SYNC ^ cmd ^ size, |a, x| a ^ x);
                if sum == b {
                    Some((cmd, size))
                } else {
                    self.counters.bad_requests += 1;
                    None
                }
            }
        }
    }

    fn reply(&self, out: &mut impl Write, data_type: u8, payload: &[u8]) -> io::Result<()> {
        let d = Descriptor {
            len: payload.len() as u32,
            mode: SendMode::Single,
            data_type,
        };
        out.write_all(&d.encode())?;
        out.write_all(payload)
    }

    fn obey(&mut self, c: u8, size: u8, now_ns: u64, out: &mut impl Write) -> io::Result<()> {
        if self.silent {
            return Ok(());
        }
        self.counters.requests += 1;
        match c {
            cmd::STOP => self.scan = None,
            cmd::RESET => {
                self.scan = None;
                if matches!(self.health, Health::Error(_)) {
                    self.health = Health::Good;
                }
                out.write_all(
                    b"RP LIDAR System.\r\nFirmware Ver 1.29 - rtm, HW Ver 7\r\nModel: 28\r\n",
                )?;
            }
            cmd::GET_INFO => self.reply(out, answer::INFO, &self.cfg.info.encode())?,
            cmd::GET_HEALTH => self.reply(out, answer::HEALTH, &self.health.encode())?,
            cmd::GET_SAMPLERATE => {
                let us = |rate: u32| u16::try_from(1_000_000 / rate.max(1)).unwrap_or(u16::MAX);
                let r = SampleRate {
                    standard_us: us(self.cfg.standard_rate),
                    express_us: us(self.cfg.express_rate),
                };
                self.reply(out, answer::SAMPLERATE, &r.encode())?;
            }
            cmd::GET_ACC_BOARD_FLAG => {
                let flag = if self.cfg.pwm_motor {
                    ACC_BOARD_MOTOR_PWM
                } else {
                    0
                };
                debug_assert_eq!(reply_len::ACC_BOARD_FLAG, 4);
                self.reply(out, answer::ACC_BOARD_FLAG, &flag.to_le_bytes())?;
            }
            cmd::SET_MOTOR_PWM if size >= 2 => {
                self.pwm = u16::from_le_bytes([self.payload[0], self.payload[1]]);
                self.start_epoch(now_ns);
                if self.pwm == 0
                    && let Some(s) = self.scan.as_mut()
                {
                    s.epoch_ns = None;
                }
            }
            cmd::SCAN | cmd::EXPRESS_SCAN => {
                if matches!(self.health, Health::Error(_)) {
                    return Ok(());
                }
                let (mode, len, t) = if c == cmd::SCAN {
                    (ScanMode::Standard, NODE_LEN, answer::MEASUREMENT)
                } else {
                    (ScanMode::Express, CAPSULE_LEN, answer::MEASUREMENT_CAPSULED)
                };
                let d = Descriptor {
                    len: len as u32,
                    mode: SendMode::Multiple,
                    data_type: t,
                };
                out.write_all(&d.encode())?;
                self.scan = Some(Scan {
                    mode,
                    epoch_ns: None,
                    emitted: 0,
                    first_capsule: true,
                });
                self.start_epoch(now_ns);
            }
            _ => {
                self.counters.requests -= 1;
                self.counters.bad_requests += 1;
            }
        }
        Ok(())
    }

    fn start_epoch(&mut self, now_ns: u64) {
        if let Some(s) = self.scan.as_mut()
            && self.pwm > 0
            && s.epoch_ns.is_none()
        {
            s.epoch_ns = Some(now_ns);
            s.emitted = 0;
        }
    }

    fn rate(&self, mode: ScanMode) -> u32 {
        match mode {
            ScanMode::Standard => self.cfg.standard_rate,
            ScanMode::Express => self.cfg.express_rate,
        }
        .max(1)
    }

    /// Samples per revolution in `mode`.
    pub fn samples_per_revolution(&self, mode: ScanMode) -> u64 {
        (u64::from(self.rate(mode)) / u64::from(self.cfg.revolution_hz.max(1))).max(1)
    }

    /// Writes the scan's samples due up to `now_ns`; `world` fills a fresh 360-beam floe
    /// scan (metres, `INFINITY` = nothing) at each revolution start. Returns the samples
    /// written. In express mode a capsule is written when its 32 samples are due.
    pub fn poll(
        &mut self,
        now_ns: u64,
        world: &mut dyn FnMut(&mut [f32; BEAMS]),
        out: &mut impl Write,
    ) -> io::Result<usize> {
        if self.silent {
            return Ok(0);
        }
        self.start_epoch(now_ns);
        let Some(scan) = self.scan else { return Ok(0) };
        let Some(epoch) = scan.epoch_ns else {
            return Ok(0);
        };
        let rate = u64::from(self.rate(scan.mode));
        let per_rev = self.samples_per_revolution(scan.mode);
        let due = u64::try_from(
            u128::from(now_ns.saturating_sub(epoch)) * u128::from(rate) / 1_000_000_000,
        )
        .unwrap_or(u64::MAX);
        let mut emitted = scan.emitted;
        // More than a revolution behind: skip to the last revolution's worth.
        if due.saturating_sub(emitted) > per_rev {
            let skip = due - emitted - per_rev;
            let skip = match scan.mode {
                ScanMode::Standard => skip,
                ScanMode::Express => skip - skip % CAPSULE_SAMPLES as u64,
            };
            self.counters.samples_skipped += skip;
            emitted += skip;
        }
        let mut written = 0;
        let mut first_capsule = scan.first_capsule;
        match scan.mode {
            ScanMode::Standard => {
                while emitted < due {
                    let (start, q6, dist_q2) = self.sample(emitted, per_rev, world);
                    let q = if dist_q2 > 0 { self.cfg.quality } else { 0 };
                    let node = Node {
                        quality: q,
                        start,
                        angle_q6: q6,
                        distance_q2: dist_q2,
                    };
                    out.write_all(&node.encode())?;
                    emitted += 1;
                    written += 1;
                }
            }
            ScanMode::Express => {
                while emitted + CAPSULE_SAMPLES as u64 <= due {
                    let (_, start_q6) = self.sample_angle(emitted, per_rev);
                    for j in 0..CAPSULE_SAMPLES {
                        let (_, _, d) = self.sample(emitted + j as u64, per_rev, world);
                        // Express distances are whole millimetres.
                        self.pending[j] = d / 4;
                    }
                    let mut cabins = [Cabin::default(); 16];
                    for (i, c) in cabins.iter_mut().enumerate() {
                        *c = Cabin::new([self.pending[2 * i], self.pending[2 * i + 1]], [0, 0]);
                    }
                    let capsule = Capsule {
                        start_angle_q6: start_q6,
                        start: first_capsule,
                        cabins,
                    };
                    first_capsule = false;
                    out.write_all(&capsule.encode())?;
                    emitted += CAPSULE_SAMPLES as u64;
                    written += CAPSULE_SAMPLES;
                }
            }
        }
        self.counters.samples += written as u64;
        if let Some(s) = self.scan.as_mut() {
            s.emitted = emitted;
            s.first_capsule = first_capsule;
        }
        Ok(written)
    }

    /// Whether sample `k` starts a revolution, and its angle in q6.
    fn sample_angle(&self, k: u64, per_rev: u64) -> (bool, u16) {
        let i = k % per_rev;
        // Rounded, so that interpolating between capsule start angles lands on the grid.
        let q6 = (u128::from(i) * u128::from(ANGLE_360_Q6) + u128::from(per_rev / 2))
            / u128::from(per_rev);
        (i == 0, (q6 % u128::from(ANGLE_360_Q6)) as u16)
    }

    /// Sample `k`: start flag, angle q6, distance q2 (0 = no return). Fetches the world at
    /// each revolution start.
    fn sample(
        &mut self,
        k: u64,
        per_rev: u64,
        world: &mut dyn FnMut(&mut [f32; BEAMS]),
    ) -> (bool, u16, u16) {
        let (start, q6) = self.sample_angle(k, per_rev);
        if start {
            self.beams.fill(f32::INFINITY);
            world(&mut self.beams);
        }
        let device_deg = f32::from(q6) / 64.0;
        let r = self
            .beams
            .get(beam_of(-device_deg))
            .copied()
            .unwrap_or(f32::INFINITY);
        // 14 bits of millimetres in q2 (16.383 m) is what both modes can carry.
        let dist_q2 = if r.is_finite() && r > 0.0 && r * 1000.0 < 16_383.0 {
            (r * 4000.0).round() as u16
        } else {
            0
        };
        (start, q6, dist_q2)
    }
}

#[cfg(test)]
mod tests {
    use super::super::decode::{Decoder, Event};
    use super::super::protocol::{Request, Sample};
    use super::*;

    fn collect(bytes: &[u8]) -> (Vec<Sample>, Vec<Descriptor>, Vec<Vec<u8>>) {
        let mut d = Decoder::new();
        let (mut s, mut ds, mut ps) = (Vec::new(), Vec::new(), Vec::new());
        d.feed(bytes, |e| match e {
            Event::Samples(x) => s.extend_from_slice(x),
            Event::Descriptor(x) | Event::OversizedResponse(x) => ds.push(x),
            Event::Response { payload, .. } => ps.push(payload.to_vec()),
        });
        (s, ds, ps)
    }

    fn req(rs: &[Request]) -> Vec<u8> {
        rs.iter()
            .flat_map(|r| r.encode().as_bytes().to_vec())
            .collect()
    }

    #[test]
    fn answers_queries_in_any_chunking_ignoring_garbage() {
        let mut bytes = vec![0x00, 0xA5, 0xA5];
        bytes.extend(req(&[Request::GetInfo, Request::GetHealth]));
        bytes.extend([0xA5, 0xF0, 2, 1, 0, 0x00]); // PWM with a bad checksum
        bytes.extend(req(&[
            Request::GetSampleRate,
            Request::GetAccBoardFlag,
            Request::SetMotorPwm(600),
        ]));
        for chunk in [1, 3, 64] {
            let mut dev = EmulatedLidar::new(EmulatedConfig::default());
            dev.set_health(Health::Warning(7));
            let mut out = Vec::new();
            for c in bytes.chunks(chunk) {
                dev.receive(c, 0, &mut out).unwrap();
            }
            let (_, ds, ps) = collect(&out);
            let types: Vec<u8> = ds.iter().map(|d| d.data_type).collect();
            assert_eq!(
                types,
                [
                    answer::INFO,
                    answer::HEALTH,
                    answer::SAMPLERATE,
                    answer::ACC_BOARD_FLAG
                ]
            );
            assert_eq!(
                DeviceInfo::parse(&ps[0]).unwrap(),
                EmulatedConfig::default().info
            );
            assert_eq!(Health::parse(&ps[1]), Ok(Health::Warning(7)));
            assert_eq!(
                SampleRate::parse(&ps[2]),
                Ok(SampleRate {
                    standard_us: 500,
                    express_us: 250
                })
            );
            assert_eq!(ps[3], [1, 0, 0, 0]);
            assert_eq!(dev.motor_pwm(), 600);
            assert_eq!(dev.counters().bad_requests, 1);
        }
    }

    #[test]
    fn standard_scan_is_paced_and_follows_the_world() {
        let mut dev = EmulatedLidar::new(EmulatedConfig::default());
        let mut out = Vec::new();
        dev.receive(&req(&[Request::Scan]), 0, &mut out).unwrap();
        assert_eq!(
            dev.poll(50_000_000, &mut |b| b.fill(1.0), &mut out)
                .unwrap(),
            0,
            "motor off"
        );
        dev.receive(&req(&[Request::SetMotorPwm(660)]), 50_000_000, &mut out)
            .unwrap();
        // Device angle a sees floe beam at -a: beam 90 (floe -90) is device 90.
        let world = &mut |b: &mut [f32; BEAMS]| {
            b.fill(3.0);
            b[90] = 1.5;
            b[270] = f32::INFINITY;
        };
        assert_eq!(dev.poll(100_000_000, world, &mut out).unwrap(), 100);
        assert_eq!(dev.poll(200_000_000, world, &mut out).unwrap(), 200);
        let (s, ds, _) = collect(&out);
        assert_eq!(ds.len(), 1);
        assert_eq!(s.len(), 300);
        assert_eq!(s.iter().filter(|x| x.start).count(), 2);
        assert_eq!((s[50].angle_deg, s[50].distance_mm), (90.0, 1500.0));
        assert_eq!(
            (s[150].angle_deg, s[150].distance_mm, s[150].quality),
            (270.0, 0.0, 0)
        );
        assert_eq!(s[1].distance_mm, 3000.0);
        dev.receive(&req(&[Request::Stop]), 0, &mut out).unwrap();
        assert_eq!(dev.poll(900_000_000, world, &mut out).unwrap(), 0);
        // A late poll emits at most a revolution.
        dev.receive(&req(&[Request::Scan]), 1_000_000_000, &mut out)
            .unwrap();
        assert_eq!(dev.poll(3_000_000_000, world, &mut out).unwrap(), 200);
        assert_eq!(dev.counters().samples_skipped, 3800);
    }

    #[test]
    fn express_scan_gives_capsules_the_decoder_reads_back() {
        let mut dev = EmulatedLidar::new(EmulatedConfig::default());
        let mut out = Vec::new();
        dev.receive(
            &req(&[Request::SetMotorPwm(660), Request::ExpressScan]),
            0,
            &mut out,
        )
        .unwrap();
        let world = &mut |b: &mut [f32; BEAMS]| {
            for (i, r) in b.iter_mut().enumerate() {
                *r = 1.0 + i as f32 / 100.0;
            }
        };
        let mut n = 0;
        for t in [100_000_000, 200_000_000, 250_000_000] {
            n += dev.poll(t, world, &mut out).unwrap();
        }
        assert_eq!(n, 992, "31 capsules of 32 are due at 1,000 samples");
        let (s, ds, _) = collect(&out);
        assert_eq!(ds[0].data_type, answer::MEASUREMENT_CAPSULED);
        assert_eq!(s.len(), 30 * 32, "the last capsule waits for its successor");
        assert_eq!(
            s.iter().filter(|x| x.start).count(),
            3,
            "samples 0, 400, 800"
        );
        for (k, x) in s.iter().enumerate() {
            let a = (k % 400) as f32 * 0.9;
            let err = (x.angle_deg - a + 180.0).rem_euclid(360.0) - 180.0;
            assert!(err.abs() < 0.02, "sample {k}: {} vs {a}", x.angle_deg);
            assert_eq!(x.start, k % 400 == 0, "sample {k}");
            let want = 1.0 + beam_of(-a) as f32 / 100.0;
            assert!((x.distance_mm / 1000.0 - want).abs() <= 0.001, "sample {k}");
        }
    }

    #[test]
    fn health_error_refuses_scans_reset_prints_and_silence() {
        let mut dev = EmulatedLidar::new(EmulatedConfig::default());
        let mut out = Vec::new();
        dev.set_health(Health::Error(0x8001));
        dev.receive(&req(&[Request::Scan]), 0, &mut out).unwrap();
        assert!(out.is_empty() && dev.scan_mode().is_none());
        dev.set_health(Health::Good);
        dev.receive(&req(&[Request::Scan, Request::Reset]), 0, &mut out)
            .unwrap();
        assert!(dev.scan_mode().is_none());
        assert!(out.ends_with(b"Model: 28\r\n"));
        dev.set_silent(true);
        let n = out.len();
        dev.receive(&req(&[Request::GetInfo]), 0, &mut out).unwrap();
        assert_eq!(out.len(), n);
    }
}
