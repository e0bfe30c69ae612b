//! `floe-sim --emulate DIR`: the paper's robot emulated on pseudo-terminals, so that the
//! real drivers (`floe-lidar`, `floe-drive --motors serial:...`) run against real bytes.
//!
//! Two pseudo-terminals stand for the two devices, their host ends linked as
//! `DIR/rplidar` and `DIR/motors`:
//! - an RPLIDAR A2 ([`EmulatedLidar`]): health and info replies, PWM motor control (a pty
//!   has no DTR, so the accessory-board flag advertises PWM), standard scans of the
//!   simulated world at 10 Hz and 2,000 samples/s, express at 4,000;
//! - a ROSArduinoBridge motor controller ([`EmulatedController`]): the firmware's integer
//!   PID at 30 Hz on the simulated wheels, encoder counts, the 2 s auto-stop.
//!
//! The world steps once per PID frame (its period is the scenario's `dt` replaced by
//! 1/30 s) under the wheel speeds the PID's PWM gives ([`pwm_to_wheel_speed`]), in real
//! time: the devices' timing is the point. The emulator publishes what only a simulator
//! knows (`ground_truth`, `episode`) and, unless `--no-goal`, the scenario's goal once, as
//! a user would with `floe goal`; the drivers publish everything else. The run ends like
//! any floe-sim episode (goal, collision, timeout) with the same JSON summary line.
//!
//! Faults for tests ([`Fault`], `--fault KIND@START[+DURATION]`, seconds from the start):
//! `lidar-close` (the LIDAR's pty disappears, and comes back as a new one after
//! DURATION), `lidar-health` (a health error: the scan stops until a RESET),
//! `lidar-garbage` (every byte the LIDAR sends is scrambled, as at a wrong baud rate),
//! `motor-silent` (the controller obeys but answers nothing), `motor-garbled`.
//!
//! ```
//! use floe_sim::emulate::{Fault, FaultKind};
//! let f: Fault = "lidar-close@5+2.5".parse().unwrap();
//! assert_eq!(f.kind, FaultKind::LidarClose);
//! assert_eq!((f.start_s, f.duration_s), (5.0, 2.5));
//! assert!("lidar-melt@1".parse::<Fault>().unwrap_err().contains("unknown fault"));
//! ```

use std::io::{self, ErrorKind, Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Duration, Instant};

use floe_devices::motor::{EmulatedController, EmulatedParams, pwm_to_wheel_speed};
use floe_devices::rplidar::{EmulatedConfig, EmulatedLidar, Health};
use floe_devices::serial::{PtyPair, SerialError, pty_pair};
use serialport::SerialPort;
use shared_types::{
    EpisodeStatus, FloeNode, Goal, Header, People, Pose2D, Publisher, Topic, monotonic_ns,
};
use sim::episode::Outcome;
use sim::robot::WheelSpeeds;

use crate::{LatencySummary, SimCore};

/// The emulator measures no end-to-end latency (the drivers do).
const NOT_MEASURED: LatencySummary = LatencySummary {
    p50: 0.0,
    p99: 0.0,
    max: 0.0,
};

/// The PID rate of the emulated controller, frames per second; the world's tick.
pub const FRAME_HZ: f64 = 30.0;

/// The emulator's loop waits for the host's next bytes at most this long, then serves the
/// LIDAR's stream (due samples at 2,000/s: two per millisecond).
const SERVE_WAIT: Duration = Duration::from_millis(1);

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    LidarClose,
    LidarHealth,
    LidarGarbage,
    MotorSilent,
    MotorGarbled,
}

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub kind: FaultKind,
    /// Seconds from the start of the run.
    pub start_s: f64,
    /// How long it lasts, seconds (a health error lasts until the host resets the device).
    pub duration_s: f64,
}

impl FromStr for Fault {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        const KINDS: [(&str, FaultKind); 5] = [
            ("lidar-close", FaultKind::LidarClose),
            ("lidar-health", FaultKind::LidarHealth),
            ("lidar-garbage", FaultKind::LidarGarbage),
            ("motor-silent", FaultKind::MotorSilent),
            ("motor-garbled", FaultKind::MotorGarbled),
        ];
        let (name, when) = s.split_once('@').ok_or_else(|| {
            format!("{s:?}: expected KIND@START[+DURATION], e.g. lidar-close@5+2")
        })?;
        let kind = KINDS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, k)| *k)
            .ok_or_else(|| {
                let known: Vec<&str> = KINDS.iter().map(|(n, _)| *n).collect();
                format!(
                    "{s:?}: unknown fault {name:?} (known: {})",
                    known.join(", ")
                )
            })?;
        let (start, duration) = match (kind, when.split_once('+')) {
            (_, Some(pair)) => pair,
            (FaultKind::LidarHealth, None) => (when, "0"),
            (_, None) => {
                return Err(format!(
                    "{s:?}: {name} needs a duration: {name}@START+DURATION"
                ));
            }
        };
        let secs = |v: &str| floe_runtime::number_in(v, 0.0, 86_400.0, "seconds");
        Ok(Self {
            kind,
            start_s: secs(start).map_err(|e| format!("{s:?}: {e}"))?,
            duration_s: secs(duration).map_err(|e| format!("{s:?}: {e}"))?,
        })
    }
}

impl Fault {
    fn active(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }
}

/// Why the emulator could not run.
#[derive(Debug, thiserror::Error)]
pub enum EmulateError {
    #[error(transparent)]
    Pty(#[from] SerialError),
    #[error("cannot link {link} to {target}: {source}")]
    Link {
        link: PathBuf,
        target: String,
        source: io::Error,
    },
    #[error("cannot create the device directory {dir}: {source}")]
    Dir { dir: PathBuf, source: io::Error },
    #[error("the emulated {device}'s pseudo-terminal failed: {source}")]
    Device {
        device: &'static str,
        source: io::Error,
    },
}

/// One emulated device's pseudo-terminal, linked into the device directory.
struct Pty {
    pair: PtyPair,
    link: PathBuf,
}

impl Pty {
    /// A new pty whose host end `DIR/name` links to (replacing an old link atomically).
    fn create(dir: &Path, name: &str) -> Result<Self, EmulateError> {
        let mut pair = pty_pair()?;
        pair.master
            .set_timeout(Duration::ZERO)
            .map_err(|e| EmulateError::Device {
                device: "pty",
                source: e.into(),
            })?;
        let link = dir.join(name);
        let tmp = dir.join(format!(".{name}.new"));
        let _ = std::fs::remove_file(&tmp);
        let linked = std::os::unix::fs::symlink(&pair.slave_path, &tmp)
            .and_then(|()| std::fs::rename(&tmp, &link));
        linked.map_err(|source| EmulateError::Link {
            link: link.clone(),
            target: pair.slave_path.clone(),
            source,
        })?;
        Ok(Self { pair, link })
    }

    /// Reads what the host sent, if anything (never waits: [`wait_for_hosts`] does).
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        // Asked first: a read that finds nothing costs an allocated timeout error.
        if self.pair.master.bytes_to_read().unwrap_or(0) == 0 {
            return Ok(0);
        }
        match self.pair.master.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if no_host(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }
}

/// Whether a pty master's error only says that no host takes part right now: nothing to
/// read or no room to write (timed out), or the host end closed (EIO) until it opens again.
fn no_host(e: &io::Error) -> bool {
    matches!(e.kind(), ErrorKind::TimedOut | ErrorKind::WouldBlock) || e.raw_os_error() == Some(5)
}

/// Waits until one of the pty masters `fds` (a negative one is skipped) has bytes from its
/// host, or `timeout` passed: the emulator's pace between the LIDAR's samples.
fn wait_for_hosts(fds: [RawFd; 2], timeout: Duration) -> io::Result<()> {
    use rustix::event::{PollFd, PollFlags, Timespec, poll};
    use std::os::fd::BorrowedFd;
    // SAFETY: the descriptors belong to the emulator's `TTYPort`s, which are open for the
    // whole call (owned by the emulator while `serve` runs); the borrows end with this
    // function. A negative descriptor is never borrowed.
    let borrow = |fd: RawFd| unsafe { BorrowedFd::borrow_raw(fd) };
    let mut polled = [
        PollFd::from_borrowed_fd(borrow(fds[0]), PollFlags::IN),
        PollFd::from_borrowed_fd(
            borrow(if fds[1] >= 0 { fds[1] } else { fds[0] }),
            PollFlags::IN,
        ),
    ];
    let n = if fds[1] >= 0 { 2 } else { 1 };
    let timeout = Timespec {
        tv_sec: 0,
        tv_nsec: i64::from(timeout.subsec_nanos()),
    };
    match poll(&mut polled[..n], Some(&timeout)) {
        Ok(_) | Err(rustix::io::Errno::INTR) => Ok(()),
        Err(e) => Err(e.into()),
    }
}

/// A writer that drops what the host does not take (a device streams whether or not
/// anyone reads) and, when `scramble` is set, garbles every byte.
struct DeviceOut<'a> {
    port: &'a mut serialport::TTYPort,
    scramble: bool,
}

impl Write for DeviceOut<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let mut chunk = [0u8; 256];
        for part in buf.chunks(chunk.len()) {
            let out = &mut chunk[..part.len()];
            out.copy_from_slice(part);
            if self.scramble {
                // What a UART at the wrong baud rate makes of a byte: bits smeared.
                for b in out.iter_mut() {
                    *b = b.rotate_left(3) ^ 0x5A;
                }
            }
            match self.port.write_all(out) {
                Ok(()) => {}
                Err(e) if no_host(&e) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// The emulated robot: world, devices, faults.
pub struct Emulator {
    core: SimCore,
    dir: PathBuf,
    lidar: EmulatedLidar,
    lidar_pty: Option<Pty>,
    motors: EmulatedController,
    motor_pty: Pty,
    faults: Vec<Fault>,
    /// Whether each fault's start was applied.
    applied: Vec<bool>,
    max_wheel_speed: f64,
    epoch: Instant,
    next_frame: Instant,
}

impl Emulator {
    /// The emulated robot in `core`'s world (its period becomes one PID frame), its devices
    /// linked into `dir`.
    pub fn new(core: SimCore, dir: &Path, faults: Vec<Fault>) -> Result<Self, EmulateError> {
        std::fs::create_dir_all(dir).map_err(|source| EmulateError::Dir {
            dir: dir.to_owned(),
            source,
        })?;
        let max_wheel_speed = core.world().scenario().robot.max_wheel_speed as f64;
        let ticks_per_rev = core.world().scenario().robot.ticks_per_rev;
        let params = EmulatedParams {
            ticks_per_rev,
            pid_rate_hz: FRAME_HZ,
            ..EmulatedParams::default()
        };
        let now = Instant::now();
        Ok(Self {
            lidar: EmulatedLidar::new(EmulatedConfig::default()),
            lidar_pty: Some(Pty::create(dir, "rplidar")?),
            motors: EmulatedController::new(params),
            motor_pty: Pty::create(dir, "motors")?,
            applied: vec![false; faults.len()],
            faults,
            core,
            dir: dir.to_owned(),
            max_wheel_speed,
            epoch: now,
            next_frame: now,
        })
    }

    /// The host ends: (LIDAR, motor controller).
    pub fn links(&self) -> (PathBuf, PathBuf) {
        (self.dir.join("rplidar"), self.dir.join("motors"))
    }

    pub fn core(&self) -> &SimCore {
        &self.core
    }

    /// Serves both devices once (waiting at most a millisecond for the host's next bytes)
    /// and, when a PID
    /// frame is due, steps the world: returns the outcome after the frame, if one ran.
    pub fn serve(&mut self) -> Result<Option<Outcome>, EmulateError> {
        let fds = [
            self.motor_pty.pair.master.as_raw_fd(),
            self.lidar_pty
                .as_ref()
                .map_or(-1, |p| p.pair.master.as_raw_fd()),
        ];
        wait_for_hosts(fds, SERVE_WAIT).map_err(|source| EmulateError::Device {
            device: "pty",
            source,
        })?;
        let now = Instant::now();
        let t = now.duration_since(self.epoch).as_secs_f64();
        self.apply_faults(t)?;
        let now_ns = monotonic_ns();
        let garbage = self.fault_active(FaultKind::LidarGarbage, t);
        let mut buf = [0u8; 256];
        if let Some(pty) = self.lidar_pty.as_mut() {
            let lidar_err = |source| EmulateError::Device {
                device: "LIDAR",
                source,
            };
            let n = pty.read(&mut buf).map_err(lidar_err)?;
            let world = self.core.world();
            let mut out = DeviceOut {
                port: &mut pty.pair.master,
                scramble: garbage,
            };
            if n > 0 {
                self.lidar
                    .receive(&buf[..n], now_ns, &mut out)
                    .map_err(lidar_err)?;
            }
            self.lidar
                .poll(now_ns, &mut |beams| world.scan(beams), &mut out)
                .map_err(lidar_err)?;
        }
        let motor_err = |source| EmulateError::Device {
            device: "motor controller",
            source,
        };
        let n = self.motor_pty.read(&mut buf).map_err(motor_err)?;
        if n > 0 {
            let mut out = DeviceOut {
                port: &mut self.motor_pty.pair.master,
                scramble: false,
            };
            self.motors
                .feed(&buf[..n], t, &mut out)
                .map_err(motor_err)?;
        }
        if now < self.next_frame {
            return Ok(None);
        }
        self.next_frame += Duration::from_secs_f64(1.0 / FRAME_HZ);
        if self.next_frame < now {
            self.next_frame = now;
        }
        let pwm = self.motors.pid_frame(t);
        let wheels = WheelSpeeds {
            left: pwm_to_wheel_speed(pwm.left, self.max_wheel_speed) as f32,
            right: pwm_to_wheel_speed(pwm.right, self.max_wheel_speed) as f32,
        };
        let outcome = self.core.apply(wheels);
        let ticks = self.core.world().encoder_ticks();
        self.motors.set_encoder_counts(ticks.left, ticks.right);
        Ok(Some(outcome))
    }

    fn fault_active(&self, kind: FaultKind, t: f64) -> bool {
        self.faults.iter().any(|f| f.kind == kind && f.active(t))
    }

    fn apply_faults(&mut self, t: f64) -> Result<(), EmulateError> {
        for (i, f) in self.faults.iter().enumerate() {
            if !self.applied[i] && t >= f.start_s {
                self.applied[i] = true;
                eprintln!("floe-sim: emulated fault {:?} at {t:.1} s", f.kind);
                match f.kind {
                    FaultKind::LidarClose => {
                        if let Some(pty) = self.lidar_pty.take() {
                            let _ = std::fs::remove_file(&pty.link);
                        }
                    }
                    FaultKind::LidarHealth => self.lidar.set_health(Health::Error(0x8002)),
                    FaultKind::LidarGarbage | FaultKind::MotorSilent | FaultKind::MotorGarbled => {}
                }
            }
        }
        let silent = self.fault_active(FaultKind::MotorSilent, t);
        self.motors.set_silent(silent);
        let garbled = self.fault_active(FaultKind::MotorGarbled, t);
        self.motors.set_garbled(garbled);
        // A closed LIDAR comes back, a new device on a new pty, when its fault ends.
        if self.lidar_pty.is_none() && !self.fault_active(FaultKind::LidarClose, t) {
            self.lidar = EmulatedLidar::new(EmulatedConfig::default());
            self.lidar_pty = Some(Pty::create(&self.dir, "rplidar")?);
            eprintln!("floe-sim: emulated LIDAR back at {t:.1} s");
        }
        Ok(())
    }

    /// Removes the device links.
    pub fn remove_links(&self) {
        let (a, b) = self.links();
        let _ = std::fs::remove_file(a);
        let _ = std::fs::remove_file(b);
    }
}

impl Drop for Emulator {
    /// The device links go with the emulator, whatever ended it.
    fn drop(&mut self) {
        self.remove_links();
    }
}

/// The emulator's own topics: what only a simulator knows, and the goal.
pub struct EmulatorPorts {
    truth: Publisher<Pose2D>,
    episode: Publisher<EpisodeStatus>,
    people: Publisher<People>,
    goal: Option<Publisher<Goal>>,
}

impl EmulatorPorts {
    /// Opens them; `goal`: publish the scenario's goal (kept for late joiners).
    pub fn open(node: &FloeNode, goal: bool) -> Result<Self, shared_types::OpenError> {
        Ok(Self {
            truth: node.publisher_on::<Pose2D>(Topic::GroundTruth)?,
            episode: node.publisher::<EpisodeStatus>()?,
            people: node.publisher::<People>()?,
            goal: if goal {
                Some(node.publisher::<Goal>()?)
            } else {
                None
            },
        })
    }

    /// The scenario's goal, once.
    pub fn publish_goal(&self, core: &SimCore) -> Result<(), shared_types::SendError> {
        if let Some(g) = &self.goal {
            g.publish_with(|goal| {
                goal.header = Header::now();
                core.fill_goal(goal);
            })?;
        }
        Ok(())
    }

    /// Ground truth and the episode's status after a frame.
    pub fn publish_frame(&self, core: &SimCore) -> Result<(), shared_types::SendError> {
        let header = Header::now();
        self.truth.publish_with(|p| {
            core.fill_truth(p);
            p.header = header;
        })?;
        self.episode.publish_with(|s| {
            core.fill_status(s, &NOT_MEASURED);
            s.header = header;
        })?;
        self.people.publish_with(|p| {
            core.fill_people(p);
            p.header = header;
        })?;
        // Keep connecting late subscribers of the goal (its history holds it for them).
        if let Some(g) = &self.goal {
            g.update_connections()?;
        }
        Ok(())
    }

    pub fn sent(&self) -> u64 {
        self.truth.sent()
            + self.episode.sent()
            + self.people.sent()
            + self.goal.as_ref().map_or(0, |g| g.sent())
    }
}
