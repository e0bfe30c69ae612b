//! [`DriveNode`]: the `floe-drive` process's logic, one input sample at a time.
//!
//! Each method takes one sample of one topic the drive subscribes to and returns, or writes
//! in place, what the drive publishes in answer (so a main can write straight into an
//! iceoryx2 loan). Nothing allocates per call.
//!
//! - `ground_truth` gives the initial pose of an episode (as `initialpose` does in ROS): it
//!   is kept until the first `wheel_ticks` of the episode (same origin stamp) reset the
//!   odometry there.
//! - `wheel_ticks` advance the odometry (-> `odom`) and the drive's clock (tick x dt, the
//!   simulator's clock); a change of the episode id they carry starts a new episode. While
//!   no fresh action is there the watchdog answers with a command ramping to zero, on a
//!   causal chain of its own, so lockstep never takes it for the tick's command.
//! - `action` gives the command caused by it; `estop` latches or releases the e-stop and
//!   answers with a command of its own chain.
//! - [`DriveNode::on_clock`] drives the watchdog from a host clock, for a base whose
//!   encoders do not tick the drive's clock.
//!
//! ```
//! use floe_drive::{DriveConfig, DriveNode};
//! use shared_types::{Action, Header, Pose2D, WheelCommand, WheelTicks};
//! use sim::{geometry::Pose2, robot::RobotParams};
//!
//! let mut node = DriveNode::new(RobotParams::default(), DriveConfig::default(), Pose2::default(), 0.1);
//! let tick = WheelTicks { header: Header::at(100), tick: 1, dt_s: 0.1, ..WheelTicks::default() };
//! let mut odom = Pose2D::default();
//! let watchdog = node.on_wheel_ticks(&tick, &mut odom);
//! assert!(watchdog.is_some_and(|c| c.flags == 1)); // no action yet: the watchdog holds the wheels
//! assert_eq!(odom.header.origin_stamp_ns, 100);
//!
//! let action = Action { header: Header::caused_by(120, &tick.header), v: 0.15, ..Action::default() };
//! let mut cmd = WheelCommand::default();
//! node.on_action(&action, &mut cmd);
//! assert!(cmd.left_rad_s > 0.0 && cmd.flags == 0);
//! assert_eq!(cmd.header.origin_stamp_ns, 100); // the tick's chain
//! ```

use shared_types::{Action, EStop, Header, Pose2D, WheelCommand, WheelTicks, monotonic_ns};
use sim::geometry::Pose2;
use sim::kinematics::EncoderTicks;
use sim::robot::RobotParams;

use crate::{Drive, DriveConfig, DriveOutput};

/// The drive process's state between samples.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveNode {
    drive: Drive,
    /// Where an episode starts when no ground truth of its first tick came.
    default_start: Pose2,
    /// The episode the odometry is in (`None` before the first `wheel_ticks`).
    episode: Option<u32>,
    /// The newest ground truth: its origin stamp and pose.
    truth: Option<(u64, Pose2)>,
    /// The drive's clock, seconds (tick x dt of the newest `wheel_ticks`, or the host clock).
    now_s: f64,
    /// The control period, seconds (dt of the newest `wheel_ticks`).
    dt_s: f32,
    /// The previous reading of a motor controller's counters and its host stamp.
    last_counts: Option<EncoderTicks>,
    last_reading_ns: Option<u64>,
}

impl DriveNode {
    /// A drive for `robot`; `start` is the initial pose when no ground truth gives one,
    /// `dt_s` the control period until `wheel_ticks` say otherwise.
    pub fn new(robot: RobotParams, config: DriveConfig, start: Pose2, dt_s: f32) -> Self {
        Self {
            drive: Drive::new(robot, config, start),
            default_start: start,
            episode: None,
            truth: None,
            now_s: 0.0,
            dt_s,
            last_counts: None,
            last_reading_ns: None,
        }
    }

    /// A `ground_truth` sample: the initial pose of the episode whose first `wheel_ticks`
    /// carry the same origin stamp (it is published just before them).
    pub fn on_ground_truth(&mut self, truth: &Pose2D) {
        let pose = Pose2::new(truth.x as f32, truth.y as f32, truth.theta as f32);
        self.truth = Some((truth.header.origin_stamp_ns, pose));
    }

    /// A `wheel_ticks` sample: writes the `odom` sample into `odom` and returns the
    /// watchdog's command if it holds the wheels (at most one per control period).
    ///
    /// A new episode id restarts the odometry at the ground truth of the same origin, or at
    /// the configured start if that was lost (an older ground truth may be the end of the
    /// previous episode, so it is not used).
    pub fn on_wheel_ticks(
        &mut self,
        ticks: &WheelTicks,
        odom: &mut Pose2D,
    ) -> Option<WheelCommand> {
        if self.episode != Some(ticks.episode) {
            let start = match self.truth {
                Some((origin, pose)) if origin == ticks.header.origin_stamp_ns => pose,
                _ => self.default_start,
            };
            self.drive.start_episode(start);
            self.episode = Some(ticks.episode);
        }
        self.now_s = ticks.tick as f64 * ticks.dt_s as f64;
        self.dt_s = ticks.dt_s;
        self.drive.on_ticks(EncoderTicks {
            left: ticks.left_ticks,
            right: ticks.right_ticks,
        });
        let (ds, dtheta) = self.drive.odometry().delta;
        let (x, y, theta) = self.drive.odometry().pose_f64();
        let dt = ticks.dt_s.max(f32::MIN_POSITIVE) as f64;
        odom.header = Header::caused_by(monotonic_ns(), &ticks.header);
        odom.x = x;
        odom.y = y;
        odom.theta = theta;
        odom.v = ds / dt;
        odom.omega = dtheta / dt;
        self.watchdog()
    }

    /// Encoder counts read from a motor controller at host time `stamp_ns` (monotonic):
    /// writes the `odom` sample (a chain of its own, stamped at the reading) into `odom`
    /// and returns `false` if the counts moved further than the wheels can turn since the
    /// previous reading (a garbled reply or a reset controller): then nothing is
    /// integrated, the counts become the new baseline and `odom` holds the pose as it was.
    pub fn on_encoders(&mut self, counts: EncoderTicks, stamp_ns: u64, odom: &mut Pose2D) -> bool {
        let dt = match self.last_reading_ns {
            Some(prev) if stamp_ns > prev => (stamp_ns - prev) as f64 * 1e-9,
            _ => 0.0,
        };
        self.last_reading_ns = Some(stamp_ns);
        let plausible = self.last_counts.is_none_or(|prev| {
            let robot = self.drive.robot();
            // rad per tick * ticks = wheel rotation; allow twice the top speed, and 20 ticks
            // for readings whose stamps came closer than the counts were taken
            let per_tick = std::f64::consts::TAU / robot.ticks_per_rev as f64;
            let most = 2.0 * robot.max_wheel_speed as f64 * dt / per_tick + 20.0;
            let moved = |a: i64, b: i64| a.checked_sub(b).map(i64::unsigned_abs);
            moved(counts.left, prev.left).is_some_and(|d| d as f64 <= most)
                && moved(counts.right, prev.right).is_some_and(|d| d as f64 <= most)
        });
        self.last_counts = Some(counts);
        if !plausible {
            self.drive.relatch_encoders();
        }
        self.drive.on_ticks(counts);
        let (ds, dtheta) = if plausible {
            self.drive.odometry().delta
        } else {
            (0.0, 0.0)
        };
        let (x, y, theta) = self.drive.odometry().pose_f64();
        odom.header = Header::at(stamp_ns);
        odom.x = x;
        odom.y = y;
        odom.theta = theta;
        (odom.v, odom.omega) = if dt > 0.0 {
            (ds / dt, dtheta / dt)
        } else {
            (0.0, 0.0)
        };
        plausible
    }

    /// The motor controller reconnected: its next counts are a new baseline, and its
    /// wheels are at rest.
    pub fn relatch_encoders(&mut self) {
        self.last_counts = None;
        self.last_reading_ns = None;
        self.drive.relatch_encoders();
        self.drive.stopped();
    }

    /// The wheels were stopped at once (`m 0 0`): the next command ramps up from rest.
    pub fn stopped(&mut self) {
        self.drive.stopped();
    }

    /// The host clock at `now_s` (seconds, any steady origin), for a drive whose clock no
    /// `wheel_ticks` advance: returns the watchdog's command if it holds the wheels (at most
    /// one per control period). Use one clock, encoder ticks or this, not both.
    pub fn on_clock(&mut self, now_s: f64) -> Option<WheelCommand> {
        self.now_s = now_s;
        self.watchdog()
    }

    /// Sets the drive's clock to the host clock at `now_s`, without the watchdog's answer
    /// (before an action or e-stop handled between two frames of a motor controller).
    pub fn set_now(&mut self, now_s: f64) {
        self.now_s = now_s;
    }

    /// An `action` sample: writes the command it causes into `cmd`.
    pub fn on_action(&mut self, action: &Action, cmd: &mut WheelCommand) {
        let out = self
            .drive
            .command_for_action(self.now_s, action.v, action.omega, self.dt_s);
        write_command(cmd, Header::caused_by(monotonic_ns(), &action.header), out);
    }

    /// An `estop` sample: latches or releases the e-stop and writes the command that follows
    /// at once into `cmd` (a chain of its own).
    pub fn on_estop(&mut self, estop: &EStop, cmd: &mut WheelCommand) {
        self.drive.on_estop(estop.is_engaged());
        let out = self.drive.step(self.now_s, 0.0);
        write_command(cmd, Header::at(monotonic_ns()), out);
    }

    /// The drive's logic underneath (limits, watchdog, e-stop, odometry).
    pub fn drive(&self) -> &Drive {
        &self.drive
    }

    /// The drive's clock, seconds.
    pub fn now_s(&self) -> f64 {
        self.now_s
    }

    fn watchdog(&mut self) -> Option<WheelCommand> {
        let out = self.drive.watchdog_command(self.now_s, self.dt_s)?;
        let mut cmd = WheelCommand::default();
        write_command(&mut cmd, Header::at(monotonic_ns()), out);
        Some(cmd)
    }
}

fn write_command(cmd: &mut WheelCommand, header: Header, out: DriveOutput) {
    cmd.header = header;
    cmd.left_rad_s = out.wheels.left;
    cmd.right_rad_s = out.wheels.right;
    cmd.flags = out.flags();
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::robot::WheelSpeeds;

    fn node() -> DriveNode {
        DriveNode::new(
            RobotParams::default(),
            DriveConfig::default(),
            Pose2::default(),
            0.1,
        )
    }

    fn action(origin: u64, v: f32, omega: f32) -> Action {
        Action {
            header: Header::at(origin),
            v,
            omega,
            ..Action::default()
        }
    }

    fn wheels(c: &WheelCommand) -> WheelSpeeds {
        WheelSpeeds {
            left: c.left_rad_s,
            right: c.right_rad_s,
        }
    }

    #[test]
    fn watchdog_ramps_to_zero_on_the_host_clock() {
        let mut n = node();
        n.on_clock(0.0);
        let mut cmd = WheelCommand::default();
        n.on_action(&action(1, 0.15, 1.5), &mut cmd);
        let moving = wheels(&cmd);
        assert!(moving.right > 0.0 && cmd.flags == 0);
        // within the 0.5 s timeout the watchdog stays quiet
        for k in 1..=5 {
            assert_eq!(n.on_clock(k as f64 * 0.1), None, "at {k}");
        }
        // then it ramps down once per period, on a chain of its own
        let max_step = RobotParams::default().max_wheel_accel * 0.1;
        let mut prev = moving;
        let mut last = None;
        for k in 6..40 {
            let c = n
                .on_clock(k as f64 * 0.1)
                .expect("a watchdog command each period");
            assert_eq!(c.flags, 1);
            assert_eq!(c.header.origin_stamp_ns, c.header.stamp_ns);
            assert!(prev.right - c.right_rad_s <= max_step + 1e-4);
            prev = wheels(&c);
            last = Some(c);
        }
        assert_eq!(wheels(&last.unwrap()), WheelSpeeds::ZERO);
        // at most one command per period
        assert_eq!(n.on_clock(3.95), None);
        // a fresh action releases it
        n.on_action(&action(2, 0.15, 0.0), &mut cmd);
        assert_eq!(cmd.flags, 0);
        assert_eq!(n.on_clock(4.0), None);
    }

    #[test]
    fn estop_latches_through_samples() {
        let mut n = node();
        let mut cmd = WheelCommand::default();
        n.on_action(&action(1, 0.15, 0.0), &mut cmd);
        n.on_estop(
            &EStop {
                engaged: 1,
                ..EStop::default()
            },
            &mut cmd,
        );
        assert_eq!((wheels(&cmd), cmd.flags), (WheelSpeeds::ZERO, 2));
        let mut odom = Pose2D::default();
        for k in 1..10u64 {
            let ticks = WheelTicks {
                header: Header::at(100 * k),
                tick: k,
                dt_s: 0.1,
                ..WheelTicks::default()
            };
            // the watchdog does not speak for a latched e-stop's wheels either
            if let Some(c) = n.on_wheel_ticks(&ticks, &mut odom) {
                assert_eq!((wheels(&c), c.flags), (WheelSpeeds::ZERO, 2));
            }
            n.on_action(&action(100 * k, 0.15, 0.0), &mut cmd);
            assert_eq!((wheels(&cmd), cmd.flags), (WheelSpeeds::ZERO, 2));
        }
        n.on_estop(&EStop::default(), &mut cmd);
        assert_eq!(cmd.flags & 2, 0);
        n.on_action(&action(2000, 0.15, 0.0), &mut cmd);
        assert!(cmd.left_rad_s > 0.0 && cmd.flags == 0);
    }

    #[test]
    fn an_episode_starts_at_the_ground_truth_of_its_first_tick() {
        let mut n = node();
        let mut odom = Pose2D::default();
        let truth = |origin, x| Pose2D {
            header: Header::at(origin),
            x,
            y: 2.0,
            ..Pose2D::default()
        };
        let ticks = |origin, episode, tick| WheelTicks {
            header: Header::at(origin),
            tick,
            dt_s: 0.1,
            episode,
            ..WheelTicks::default()
        };
        n.on_ground_truth(&truth(10, 1.0));
        n.on_wheel_ticks(&ticks(10, 0, 0), &mut odom);
        assert_eq!((odom.x, odom.y), (1.0, 2.0));
        // the same episode: ground truth is not odometry
        n.on_ground_truth(&truth(20, 5.0));
        n.on_wheel_ticks(&ticks(20, 0, 1), &mut odom);
        assert_eq!(odom.x, 1.0);
        // a new episode id: restart at its ground truth
        n.on_ground_truth(&truth(30, 3.0));
        n.on_wheel_ticks(&ticks(30, 1, 0), &mut odom);
        assert_eq!(odom.x, 3.0);
        // its ground truth lost: the configured start, not an older pose
        n.on_ground_truth(&truth(40, 7.0));
        n.on_wheel_ticks(&ticks(50, 2, 0), &mut odom);
        assert_eq!((odom.x, odom.y), (0.0, 0.0));
    }

    #[test]
    fn odometry_reports_its_twist() {
        let mut n = node();
        let mut odom = Pose2D::default();
        let r = RobotParams::default();
        let per_rev = r.ticks_per_rev as i64;
        n.on_wheel_ticks(&WheelTicks::default(), &mut odom);
        let ticks = WheelTicks {
            header: Header::at(5),
            left_ticks: per_rev / 10,
            right_ticks: per_rev / 10,
            tick: 1,
            dt_s: 0.1,
            ..WheelTicks::default()
        };
        n.on_wheel_ticks(&ticks, &mut odom);
        let expect = r.metres_per_tick() * (per_rev / 10) as f64 / 0.1;
        assert!((odom.v - expect).abs() < 1e-3, "{} vs {expect}", odom.v);
        assert!(odom.omega.abs() < 1e-9);
        assert_eq!(odom.header.origin_stamp_ns, 5);
    }

    #[test]
    fn encoder_readings_give_odometry_on_the_host_clock_and_refuse_jumps() {
        let mut n = node();
        let r = RobotParams::default();
        let mut odom = Pose2D::default();
        let counts = |l, r| EncoderTicks { left: l, right: r };
        assert!(n.on_encoders(counts(5000, 5000), 1_000_000_000, &mut odom));
        assert_eq!(
            (odom.x, odom.v),
            (0.0, 0.0),
            "the first reading is the baseline"
        );
        // 40 ticks in 1/30 s on both wheels: straight ahead
        let t1 = 1_000_000_000 + 33_333_333;
        assert!(n.on_encoders(counts(5040, 5040), t1, &mut odom));
        let ds = r.metres_per_tick() * 40.0;
        assert!((odom.x - ds).abs() < 1e-9 && odom.y.abs() < 1e-12);
        assert!((odom.v - ds / 0.033_333_333).abs() < 1e-3);
        assert_eq!(odom.header.stamp_ns, t1);
        assert_eq!(odom.header.origin_stamp_ns, t1);
        // a jump no wheel can make in 1/30 s: refused, the pose stays, a new baseline
        let t2 = t1 + 33_333_333;
        assert!(!n.on_encoders(counts(900_000, 5080), t2, &mut odom));
        assert!((odom.x - ds).abs() < 1e-9 && odom.v == 0.0);
        let t3 = t2 + 33_333_333;
        assert!(n.on_encoders(counts(900_040, 5120), t3, &mut odom));
        assert!((odom.x - 2.0 * ds).abs() < 1e-9, "{}", odom.x);
        // counts at the ends of the i64 range: refused, no overflow
        assert!(!n.on_encoders(counts(i64::MAX, i64::MIN), t3 + 500, &mut odom));
        assert!(!n.on_encoders(counts(i64::MIN, i64::MAX), t3 + 600, &mut odom));
        // a reconnect: the next counts are a baseline again
        n.relatch_encoders();
        assert!(n.on_encoders(counts(0, 0), t3 + 1000, &mut odom));
        assert!((odom.x - 2.0 * ds).abs() < 1e-9);
    }
}
