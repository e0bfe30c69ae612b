//! The host side: [`Lidar`] speaks to an RPLIDAR over a port.
//!
//! The port is anything `Read + Write + Dtr`: a real serial port (`serialport::TTYPort`
//! implements [`Dtr`]), or a pseudo-terminal to an emulated device. A reply's wait is
//! bounded by the port's own read timeout (each `read` returns or times out) and by
//! [`LidarConfig::reply_timeout`] / [`LidarConfig::silent_after`] measured on the injected
//! clock.
//!
//! Motor: the A2's accessory board sets the motor speed by `SET_MOTOR_PWM` when its flag
//! says so; otherwise the USB adapter's DTR line switches the motor (low = on). A pty has
//! no DTR, so the emulated device advertises PWM.
//!
//! Time stamps: the protocol carries no time. [`RevolutionEnd::last_byte_ns`] is the
//! clock just after the `read` that delivered the byte completing the revolution (the
//! last byte of the next revolution's first node or capsule). A standard node is 5 bytes
//! of 10 bits at the baud rate, so the last sample of the revolution was measured about
//! `last_byte_ns - 5 * 10 / baud` seconds (plus one sample period, and the port's
//! latency) before, and the revolution spans about `1 / revolution_rate` before that.
//! In express mode samples arrive one capsule (84 bytes) late.
//!
//! ```no_run
//! use floe_devices::rplidar::driver::{monotonic_ns, Lidar, LidarConfig, ScanMode};
//! use floe_devices::rplidar::revolution::Revolution;
//! use std::time::Duration;
//!
//! let port = floe_devices::serial::open("/dev/ttyUSB0", 115_200, Duration::from_millis(50))?;
//! let mut lidar = Lidar::new(port, monotonic_ns, LidarConfig::default());
//! lidar.stop()?;
//! println!("{}", lidar.info()?);
//! lidar.start_motor()?;
//! lidar.start_scan(ScanMode::Standard)?;
//! let mut rev = Revolution::new();
//! let end = lidar.next_revolution(&mut rev)?;
//! println!("{} samples, last byte at {} ns", end.samples, end.last_byte_ns);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::io::{self, Read, Write};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use super::decode::{Counters, Decoder, Event};
use super::protocol::{
    ACC_BOARD_MOTOR_PWM, CAPSULE_LEN, DEFAULT_MOTOR_PWM, Descriptor, DeviceInfo, Health, NODE_LEN,
    ProtocolError, Request, SampleRate, SendMode, answer, parse_acc_board_flag, reply_len,
};
use super::revolution::{REVOLUTION_CAPACITY, Revolution};

/// The DTR line of a port (the A2's USB adapter switches the motor with it).
pub trait Dtr {
    /// Sets DTR (`true` = asserted).
    fn set_dtr(&mut self, level: bool) -> io::Result<()>;
}

/// Monotonic nanoseconds since the first call: a default clock for [`Lidar::new`].
pub fn monotonic_ns() -> u64 {
    static START: OnceLock<Instant> = OnceLock::new();
    let start = START.get_or_init(Instant::now);
    u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

/// Standard or express scanning.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScanMode {
    /// `SCAN`: 5-byte nodes, about 2,000 samples/s on the A2.
    Standard,
    /// `EXPRESS_SCAN` (legacy mode 0): 84-byte capsules of 32 samples, about 4,000/s.
    Express,
}

/// Timeouts and motor settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LidarConfig {
    /// How long a request waits for its reply.
    pub reply_timeout: Duration,
    /// A scan with no byte for this long is [`LidarError::Silent`].
    pub silent_after: Duration,
    /// The PWM [`Lidar::start_motor`] uses on an accessory board.
    pub motor_pwm: u16,
}

impl Default for LidarConfig {
    /// 1 s replies, 1 s of silence, the SDK's PWM 660.
    fn default() -> Self {
        LidarConfig {
            reply_timeout: Duration::from_secs(1),
            silent_after: Duration::from_secs(1),
            motor_pwm: DEFAULT_MOTOR_PWM,
        }
    }
}

/// What went wrong talking to the lidar.
#[derive(Debug, thiserror::Error)]
pub enum LidarError {
    /// Writing a request failed.
    #[error("writing the {request:?} request to the lidar failed: {source}")]
    Write {
        /// The request.
        request: Request,
        /// The port's error.
        source: io::Error,
    },
    /// Reading failed (other than a read timeout).
    #[error("reading from the lidar failed: {0}")]
    Read(io::Error),
    /// The port reported end of file (the device side closed).
    #[error("the lidar's port was closed")]
    Closed,
    /// No complete reply in time.
    #[error("no complete reply to {request:?} within {} ms", timeout.as_millis())]
    Timeout {
        /// The request.
        request: Request,
        /// The reply timeout.
        timeout: Duration,
    },
    /// No byte at all for too long while scanning.
    #[error("the lidar sent nothing for {} ms while scanning", silent.as_millis())]
    Silent {
        /// How long it was silent.
        silent: Duration,
    },
    /// A reply whose descriptor is not the one the request expects.
    #[error("{request:?} expects a reply of type 0x{expected:02X}, the lidar sent {got}")]
    UnexpectedDescriptor {
        /// The request.
        request: Request,
        /// The expected data type.
        expected: u8,
        /// What came.
        got: Descriptor,
    },
    /// A reply's payload does not parse.
    #[error("the reply to {request:?} is bad: {source}")]
    Protocol {
        /// The request.
        request: Request,
        /// Why.
        source: ProtocolError,
    },
    /// The device kept streaming after `STOP`/`RESET`.
    #[error("the lidar kept sending for {} ms after {request:?}", within.as_millis())]
    StillStreaming {
        /// The request.
        request: Request,
        /// How long the host waited for quiet.
        within: Duration,
    },
    /// A request that needs the scan stopped was made while scanning.
    #[error("{0:?} needs the scan stopped first")]
    Scanning(Request),
    /// Samples keep coming but none starts a revolution.
    #[error("{samples} samples arrived without a revolution start flag")]
    NoStartFlag {
        /// How many.
        samples: usize,
    },
    /// [`Lidar::next_revolution`] without a scan.
    #[error("no scan was started")]
    NotScanning,
    /// Setting DTR failed (a pty has no DTR; such ports need the accessory board's PWM).
    #[error("setting DTR for the motor failed: {0}")]
    Dtr(io::Error),
}

/// How a revolution ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RevolutionEnd {
    /// Clock after the read that delivered the byte completing the revolution (see the
    /// module doc for what that means in sample time).
    pub last_byte_ns: u64,
    /// Samples in the revolution.
    pub samples: usize,
    /// Samples dropped because the revolution was full.
    pub dropped: u32,
    /// Revolutions discarded since the previous one (two start flags among one capsule's
    /// samples).
    pub skipped_revolutions: u32,
}

const READ_BUF: usize = 512;

/// An RPLIDAR on a port `P`, with an injected monotonic clock (ns).
pub struct Lidar<P> {
    port: P,
    clock: fn() -> u64,
    cfg: LidarConfig,
    decoder: Decoder,
    buf: [u8; READ_BUF],
    pos: usize,
    len: usize,
    scanning: Option<ScanMode>,
    current: Revolution,
    in_revolution: bool,
    pwm: Option<bool>,
    last_byte_ns: u64,
    skipped_revolutions: u32,
    without_start: usize,
}

/// Samples without a start flag after which [`Lidar::next_revolution`] gives up.
pub const NO_START_LIMIT: usize = 2 * REVOLUTION_CAPACITY;

enum Want {
    Single(Request, u8, u32),
    Scan(Request, u8, u32),
}

impl<P: Read + Write + Dtr> Lidar<P> {
    /// A lidar on `port`; nothing is sent yet.
    pub fn new(port: P, clock: fn() -> u64, cfg: LidarConfig) -> Lidar<P> {
        Lidar {
            port,
            clock,
            cfg,
            decoder: Decoder::new(),
            buf: [0; READ_BUF],
            pos: 0,
            len: 0,
            scanning: None,
            current: Revolution::new(),
            in_revolution: false,
            pwm: None,
            last_byte_ns: 0,
            skipped_revolutions: 0,
            without_start: 0,
        }
    }

    /// The decoder's counters (bad nodes, checksum failures, skipped bytes...).
    pub fn counters(&self) -> Counters {
        self.decoder.counters()
    }

    /// The scan running, if any.
    pub fn scan_mode(&self) -> Option<ScanMode> {
        self.scanning
    }

    /// The port (e.g. to change its settings).
    pub fn port_mut(&mut self) -> &mut P {
        &mut self.port
    }

    /// Gives the port back.
    pub fn into_port(self) -> P {
        self.port
    }

    fn send(&mut self, r: Request) -> Result<(), LidarError> {
        let e = r.encode();
        self.port
            .write_all(e.as_bytes())
            .and_then(|()| self.port.flush())
            .map_err(|source| LidarError::Write { request: r, source })
    }

    /// One read into the buffer; `Ok(false)` on a read timeout.
    fn fill(&mut self) -> Result<bool, LidarError> {
        match self.port.read(&mut self.buf) {
            Ok(0) => Err(LidarError::Closed),
            Ok(n) => {
                self.pos = 0;
                self.len = n.min(READ_BUF);
                self.last_byte_ns = (self.clock)();
                Ok(true)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::TimedOut
                        | io::ErrorKind::WouldBlock
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(false)
            }
            Err(e) => Err(LidarError::Read(e)),
        }
    }

    /// Sends `STOP` and discards input until the port has been quiet for one read
    /// timeout (a scan in flight keeps arriving for a moment).
    pub fn stop(&mut self) -> Result<(), LidarError> {
        self.send(Request::Stop)?;
        self.quiesce(Request::Stop)
    }

    /// Sends `RESET` (the device reboots and prints a banner) and discards input until
    /// quiet.
    pub fn reset(&mut self) -> Result<(), LidarError> {
        self.send(Request::Reset)?;
        self.pwm = None;
        self.quiesce(Request::Reset)
    }

    fn quiesce(&mut self, request: Request) -> Result<(), LidarError> {
        self.scanning = None;
        self.in_revolution = false;
        self.current.clear();
        self.pos = 0;
        self.len = 0;
        self.decoder.expect_response();
        let t0 = (self.clock)();
        let within = self.cfg.reply_timeout;
        while self.fill()? {
            if elapsed(t0, (self.clock)()) > within {
                return Err(LidarError::StillStreaming { request, within });
            }
        }
        self.pos = 0;
        self.len = 0;
        Ok(())
    }

    /// Sends `request` and waits for its reply with data type `data_type` and `len` bytes.
    fn request(&mut self, want: Want) -> Result<Option<[u8; 64]>, LidarError> {
        let (request, data_type, len, single) = match want {
            Want::Single(r, t, l) => (r, t, l, true),
            Want::Scan(r, t, l) => (r, t, l, false),
        };
        if self.scanning.is_some() {
            return Err(LidarError::Scanning(request));
        }
        self.decoder.expect_response();
        self.pos = 0;
        self.len = 0;
        self.send(request)?;
        let t0 = (self.clock)();
        let mut got_descriptor = false;
        loop {
            while self.pos < self.len {
                let b = self.buf.get(self.pos).copied().unwrap_or(0);
                self.pos += 1;
                match self.decoder.push(b) {
                    Some(Event::Descriptor(d)) | Some(Event::OversizedResponse(d)) => {
                        let mode_ok = if single {
                            d.mode == SendMode::Single
                        } else {
                            d.mode == SendMode::Multiple
                        };
                        if d.data_type != data_type || d.len != len || !mode_ok {
                            self.decoder.expect_response();
                            return Err(LidarError::UnexpectedDescriptor {
                                request,
                                expected: data_type,
                                got: d,
                            });
                        }
                        if !single {
                            return Ok(None);
                        }
                        got_descriptor = true;
                    }
                    Some(Event::Response { payload, .. }) if got_descriptor => {
                        let mut out = [0u8; 64];
                        let n = payload.len().min(64);
                        out[..n].copy_from_slice(&payload[..n]);
                        return Ok(Some(out));
                    }
                    _ => {}
                }
            }
            if elapsed(t0, (self.clock)()) > self.cfg.reply_timeout {
                return Err(LidarError::Timeout {
                    request,
                    timeout: self.cfg.reply_timeout,
                });
            }
            self.fill()?;
        }
    }

    fn single(
        &mut self,
        request: Request,
        data_type: u8,
        len: u32,
    ) -> Result<[u8; 64], LidarError> {
        match self.request(Want::Single(request, data_type, len))? {
            Some(p) => Ok(p),
            None => Err(LidarError::Timeout {
                request,
                timeout: self.cfg.reply_timeout,
            }),
        }
    }

    /// `GET_INFO`.
    pub fn info(&mut self) -> Result<DeviceInfo, LidarError> {
        self.query(
            Request::GetInfo,
            answer::INFO,
            reply_len::INFO,
            DeviceInfo::parse,
        )
    }

    /// `GET_HEALTH`.
    pub fn health(&mut self) -> Result<Health, LidarError> {
        self.query(
            Request::GetHealth,
            answer::HEALTH,
            reply_len::HEALTH,
            Health::parse,
        )
    }

    /// `GET_SAMPLERATE`.
    pub fn sample_rate(&mut self) -> Result<SampleRate, LidarError> {
        let (r, len) = (Request::GetSampleRate, reply_len::SAMPLERATE);
        self.query(r, answer::SAMPLERATE, len, SampleRate::parse)
    }

    /// A request with a single reply of type `answer` and `len` bytes, parsed by `parse`.
    fn query<T>(
        &mut self,
        r: Request,
        answer: u8,
        len: u32,
        parse: fn(&[u8]) -> Result<T, ProtocolError>,
    ) -> Result<T, LidarError> {
        let p = self.single(r, answer, len)?;
        parse(&p[..len as usize]).map_err(|source| LidarError::Protocol { request: r, source })
    }

    /// `GET_ACC_BOARD_FLAG`: whether the motor is driven by `SET_MOTOR_PWM`.
    pub fn accessory_board_pwm(&mut self) -> Result<bool, LidarError> {
        let r = Request::GetAccBoardFlag;
        let p = self.single(r, answer::ACC_BOARD_FLAG, reply_len::ACC_BOARD_FLAG)?;
        let flag = parse_acc_board_flag(&p[..reply_len::ACC_BOARD_FLAG as usize])
            .map_err(|source| LidarError::Protocol { request: r, source })?;
        let pwm = flag & ACC_BOARD_MOTOR_PWM != 0;
        self.pwm = Some(pwm);
        Ok(pwm)
    }

    /// `SET_MOTOR_PWM` (0 stops the motor; the A2 takes 0 to 1023). No reply.
    pub fn set_motor_pwm(&mut self, pwm: u16) -> Result<(), LidarError> {
        self.send(Request::SetMotorPwm(pwm))
    }

    /// Starts the motor: PWM [`LidarConfig::motor_pwm`] when the accessory board says so
    /// (asked once), else DTR low.
    pub fn start_motor(&mut self) -> Result<(), LidarError> {
        self.motor(true)
    }

    /// Stops the motor: PWM 0, or DTR high.
    pub fn stop_motor(&mut self) -> Result<(), LidarError> {
        self.motor(false)
    }

    fn motor(&mut self, on: bool) -> Result<(), LidarError> {
        let pwm = match self.pwm {
            Some(p) => p,
            // Asking needs the scan stopped; guessing DTR would fail silently on a board.
            None if self.scanning.is_some() => {
                return Err(LidarError::Scanning(Request::GetAccBoardFlag));
            }
            None => self.accessory_board_pwm()?,
        };
        if pwm {
            self.set_motor_pwm(if on { self.cfg.motor_pwm } else { 0 })
        } else {
            self.port.set_dtr(!on).map_err(LidarError::Dtr)
        }
    }

    /// Starts a scan; its descriptor must come back.
    pub fn start_scan(&mut self, mode: ScanMode) -> Result<(), LidarError> {
        let want = match mode {
            ScanMode::Standard => Want::Scan(Request::Scan, answer::MEASUREMENT, NODE_LEN as u32),
            ScanMode::Express => Want::Scan(
                Request::ExpressScan,
                answer::MEASUREMENT_CAPSULED,
                CAPSULE_LEN as u32,
            ),
        };
        self.request(want)?;
        self.scanning = Some(mode);
        self.in_revolution = false;
        self.current.clear();
        self.skipped_revolutions = 0;
        self.without_start = 0;
        Ok(())
    }

    /// Blocks until one full revolution (start flag to start flag) is in `out`. Samples
    /// before the first start flag of a scan are discarded.
    pub fn next_revolution(&mut self, out: &mut Revolution) -> Result<RevolutionEnd, LidarError> {
        if self.scanning.is_none() {
            return Err(LidarError::NotScanning);
        }
        let mut quiet_since = (self.clock)();
        loop {
            let mut done = false;
            while self.pos < self.len {
                let b = self.buf.get(self.pos).copied().unwrap_or(0);
                self.pos += 1;
                let Some(Event::Samples(samples)) = self.decoder.push(b) else {
                    continue;
                };
                for &s in samples {
                    self.without_start = if s.start { 0 } else { self.without_start + 1 };
                    if self.without_start > NO_START_LIMIT {
                        self.without_start = 0;
                        self.in_revolution = false;
                        self.current.clear();
                        return Err(LidarError::NoStartFlag {
                            samples: NO_START_LIMIT,
                        });
                    }
                    if s.start {
                        if self.in_revolution && !self.current.is_empty() {
                            if done {
                                // A second revolution inside one capsule: implausible, dropped.
                                self.skipped_revolutions =
                                    self.skipped_revolutions.saturating_add(1);
                            } else {
                                std::mem::swap(out, &mut self.current);
                                done = true;
                            }
                        }
                        self.current.clear();
                        self.in_revolution = true;
                    }
                    if self.in_revolution {
                        self.current.push(s);
                    }
                }
                if done {
                    let end = RevolutionEnd {
                        last_byte_ns: self.last_byte_ns,
                        samples: out.len(),
                        dropped: out.dropped(),
                        skipped_revolutions: self.skipped_revolutions,
                    };
                    self.skipped_revolutions = 0;
                    return Ok(end);
                }
            }
            if self.fill()? {
                quiet_since = self.last_byte_ns;
            } else {
                let silent = Duration::from_nanos(elapsed_ns(quiet_since, (self.clock)()));
                if silent > self.cfg.silent_after {
                    return Err(LidarError::Silent { silent });
                }
            }
        }
    }
}

fn elapsed_ns(t0: u64, now: u64) -> u64 {
    now.saturating_sub(t0)
}

fn elapsed(t0: u64, now: u64) -> Duration {
    Duration::from_nanos(elapsed_ns(t0, now))
}

#[cfg(test)]
mod tests {
    use super::super::protocol::Node;
    use super::*;
    use std::collections::VecDeque;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// A scripted port: reads come from `input` in the given chunks, then time out.
    struct Script {
        input: VecDeque<Vec<u8>>,
        written: Vec<u8>,
        dtr: Vec<bool>,
    }

    impl Read for Script {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            // Each read advances the fake clock by 10 ms.
            NOW.fetch_add(10_000_000, Ordering::Relaxed);
            match self.input.pop_front() {
                Some(c) => {
                    let n = c.len().min(buf.len());
                    buf[..n].copy_from_slice(&c[..n]);
                    Ok(n)
                }
                None => Err(io::Error::new(io::ErrorKind::TimedOut, "timeout")),
            }
        }
    }
    impl Write for Script {
        fn write(&mut self, b: &[u8]) -> io::Result<usize> {
            self.written.extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }
    impl Dtr for Script {
        fn set_dtr(&mut self, level: bool) -> io::Result<()> {
            self.dtr.push(level);
            Ok(())
        }
    }

    static NOW: AtomicU64 = AtomicU64::new(0);
    fn now() -> u64 {
        NOW.load(Ordering::Relaxed)
    }

    fn lidar(chunks: Vec<Vec<u8>>) -> Lidar<Script> {
        let port = Script {
            input: chunks.into(),
            written: Vec::new(),
            dtr: Vec::new(),
        };
        Lidar::new(port, now, LidarConfig::default())
    }

    fn single(t: u8, payload: &[u8]) -> Vec<u8> {
        let mut v = Descriptor {
            len: payload.len() as u32,
            mode: SendMode::Single,
            data_type: t,
        }
        .encode()
        .to_vec();
        v.extend_from_slice(payload);
        v
    }

    #[test]
    fn replies_parse_and_bad_replies_are_errors() {
        let mut l = lidar(vec![single(answer::HEALTH, &[2, 0x34, 0x12])]);
        assert!(matches!(l.health(), Ok(Health::Error(0x1234))));
        assert_eq!(l.port.written, [0xA5, 0x52]);
        // Wrong type.
        let mut l = lidar(vec![single(answer::INFO, &[0; 20])]);
        assert!(matches!(
            l.health(),
            Err(LidarError::UnexpectedDescriptor { expected: 0x06, .. })
        ));
        // Short payload then silence.
        let mut l = lidar(vec![single(answer::INFO, &[0; 20])[..15].to_vec()]);
        assert!(matches!(
            l.info(),
            Err(LidarError::Timeout {
                request: Request::GetInfo,
                ..
            })
        ));
        // Garbage only.
        let mut l = lidar(vec![vec![0x55; 50]; 3]);
        assert!(matches!(l.sample_rate(), Err(LidarError::Timeout { .. })));
        assert_eq!(l.counters().skipped_bytes, 150);
        // Bad health status.
        let mut l = lidar(vec![single(answer::HEALTH, &[9, 0, 0])]);
        assert!(matches!(l.health(), Err(LidarError::Protocol { .. })));
    }

    #[test]
    fn no_start_flag_is_an_error_not_a_hang() {
        let mut chunks = vec![
            Descriptor {
                len: 5,
                mode: SendMode::Multiple,
                data_type: answer::MEASUREMENT,
            }
            .encode()
            .to_vec(),
        ];
        let node = Node {
            quality: 10,
            start: false,
            angle_q6: 64,
            distance_q2: 400,
        }
        .encode();
        let stream: Vec<u8> = (0..NO_START_LIMIT + 10).flat_map(|_| node).collect();
        chunks.extend(stream.chunks(500).map(|c| c.to_vec()));
        let mut l = lidar(chunks);
        l.start_scan(ScanMode::Standard).unwrap();
        let mut rev = Revolution::new();
        assert!(matches!(
            l.next_revolution(&mut rev),
            Err(LidarError::NoStartFlag { .. })
        ));
    }

    #[test]
    fn motor_uses_dtr_without_the_pwm_flag() {
        let mut l = lidar(vec![single(answer::ACC_BOARD_FLAG, &[0, 0, 0, 0])]);
        l.start_motor().unwrap();
        l.stop_motor().unwrap();
        assert_eq!(l.port.dtr, [false, true]);
        let mut l = lidar(vec![single(answer::ACC_BOARD_FLAG, &[1, 0, 0, 0])]);
        l.start_motor().unwrap();
        assert_eq!(
            &l.port.written[l.port.written.len() - 6..],
            Request::SetMotorPwm(660).encode().as_bytes()
        );
    }

    #[test]
    fn revolutions_split_at_start_flags_and_silence_is_an_error() {
        let mut chunks = vec![
            Descriptor {
                len: 5,
                mode: SendMode::Multiple,
                data_type: answer::MEASUREMENT,
            }
            .encode()
            .to_vec(),
        ];
        let mut stream = Vec::new();
        // Half a revolution first (no start flag), then 3 starts of 10 nodes each.
        for i in 0..35u16 {
            let node = Node {
                quality: 10,
                start: i % 10 == 5,
                angle_q6: (i % 10) * 36 * 64,
                distance_q2: 4 * i,
            };
            stream.extend(node.encode());
        }
        chunks.extend(stream.chunks(7).map(|c| c.to_vec()));
        let mut l = lidar(chunks);
        l.start_scan(ScanMode::Standard).unwrap();
        let mut rev = Revolution::new();
        let e = l.next_revolution(&mut rev).unwrap();
        assert_eq!(e.samples, 10);
        assert_eq!(rev.samples()[0].distance_mm, 5.0);
        let t1 = e.last_byte_ns;
        let e = l.next_revolution(&mut rev).unwrap();
        assert_eq!((e.samples, rev.samples()[0].distance_mm), (10, 15.0));
        assert!(e.last_byte_ns > t1);
        assert!(matches!(
            l.next_revolution(&mut rev),
            Err(LidarError::Silent { .. })
        ));
        assert!(matches!(
            l.info(),
            Err(LidarError::Scanning(Request::GetInfo))
        ));
        l.stop().unwrap();
        assert!(matches!(
            l.next_revolution(&mut rev),
            Err(LidarError::NotScanning)
        ));
    }
}
