//! [`SimNode`]: the `floe-sim` process's logic, one tick at a time.
//!
//! A tick: [`SimNode::publish_tick`] writes the tick's samples into a [`TickSink`] in the
//! order the consumers rely on (`scan`, which starts the tick's causal chain, then
//! `episode`, `goal`, `ground_truth` and `wheel_ticks`, all caused by the scan); the main
//! hands every `wheel_cmd` it receives to [`SimNode::on_wheel_command`] and asks
//! [`SimNode::poll`] whether to apply one ([`SimClock`] decides which: lockstep or
//! realtime), and [`SimNode::apply`] steps the world.
//!
//! ```
//! use std::time::Instant;
//! use floe_sim::{ClockStep, SimClock, SimCore, SimNode, TickSink};
//! use shared_types::{EpisodeStatus, Goal, LaserScan, Pose2D, WheelCommand, WheelTicks, Header};
//! use sim::scenario::Scenario;
//!
//! /// Keeps the last tick's wheel_ticks (a process publishes each sample instead).
//! #[derive(Default)]
//! struct Keep { scan: LaserScan, ticks: WheelTicks, order: Vec<&'static str> }
//! impl TickSink for Keep {
//!     type Error = std::convert::Infallible;
//!     fn scan(&mut self, w: impl FnOnce(&mut LaserScan)) -> Result<(), Self::Error> { w(&mut self.scan); self.order.push("scan"); Ok(()) }
//!     fn episode(&mut self, w: impl FnOnce(&mut EpisodeStatus)) -> Result<(), Self::Error> { w(&mut EpisodeStatus::default()); self.order.push("episode"); Ok(()) }
//!     fn goal(&mut self, w: impl FnOnce(&mut Goal)) -> Result<(), Self::Error> { w(&mut Goal::default()); self.order.push("goal"); Ok(()) }
//!     fn ground_truth(&mut self, w: impl FnOnce(&mut Pose2D)) -> Result<(), Self::Error> { w(&mut Pose2D::default()); self.order.push("ground_truth"); Ok(()) }
//!     fn wheel_ticks(&mut self, w: impl FnOnce(&mut WheelTicks)) -> Result<(), Self::Error> { w(&mut self.ticks); self.order.push("wheel_ticks"); Ok(()) }
//! }
//!
//! let core = SimCore::new(Scenario::load("club-room").unwrap(), 1);
//! let mut node = SimNode::new(core, SimClock::lockstep(std::time::Duration::from_secs(10)));
//! node.start_episode(0, Instant::now());
//! let mut sink = Keep::default();
//! node.publish_tick(1_000, Instant::now(), &mut sink).unwrap();
//! assert_eq!(sink.order, ["scan", "episode", "goal", "ground_truth", "wheel_ticks"]);
//! assert_eq!(sink.ticks.header.origin_stamp_ns, 1_000);
//! let cmd = WheelCommand { header: Header::caused_by(1_200, &sink.scan.header), left_rad_s: 2.0, right_rad_s: 2.0, ..WheelCommand::default() };
//! node.on_wheel_command(&cmd, 1_300);
//! let ClockStep::Apply(wheels) = node.poll(Instant::now()) else { panic!() };
//! node.apply(wheels);
//! assert_eq!(node.core().world().tick(), 1);
//! ```

use std::time::Instant;

use shared_types::{EpisodeStatus, Goal, LaserScan, People, Pose2D, WheelCommand, WheelTicks};
use sim::episode::Outcome;
use sim::robot::WheelSpeeds;

use crate::clock::{ClockStep, SimClock};
use crate::{EpisodeSummary, LatencySummary, SimCore};

/// Where a tick's samples go, one method per topic; each hands `write` the sample to fill
/// in place (in a process: an iceoryx2 loan, then published).
pub trait TickSink {
    type Error;
    fn scan(&mut self, write: impl FnOnce(&mut LaserScan)) -> Result<(), Self::Error>;
    fn episode(&mut self, write: impl FnOnce(&mut EpisodeStatus)) -> Result<(), Self::Error>;
    fn goal(&mut self, write: impl FnOnce(&mut Goal)) -> Result<(), Self::Error>;
    fn ground_truth(&mut self, write: impl FnOnce(&mut Pose2D)) -> Result<(), Self::Error>;
    fn wheel_ticks(&mut self, write: impl FnOnce(&mut WheelTicks)) -> Result<(), Self::Error>;
    /// The walking people (ground truth, for viewers only): a sink no viewer reads leaves
    /// it out.
    fn people(&mut self, write: impl FnOnce(&mut People)) -> Result<(), Self::Error> {
        let _ = write;
        Ok(())
    }
}

/// The simulator process's state: the world, its clock, the latency it reports.
#[derive(Debug, Clone)]
pub struct SimNode {
    core: SimCore,
    clock: SimClock,
    /// The latency quantiles the `episode` samples carry (refreshed once a simulated second:
    /// computing them walks the histogram).
    reported: LatencySummary,
}

impl SimNode {
    pub fn new(core: SimCore, clock: SimClock) -> Self {
        let reported = clock.latency().summary();
        Self {
            core,
            clock,
            reported,
        }
    }

    /// Starts episode `k` at `now` (the world reset for its seed, the clock restarted).
    pub fn start_episode(&mut self, k: u32, now: Instant) {
        self.core.start_episode(k);
        self.clock.start_episode(now);
        self.reported = self.clock.latency().summary();
    }

    /// Writes this tick's samples into `sink`, in order, the scan stamped `stamp_ns` (the
    /// tick's origin), and starts waiting for the command it causes (at `now`).
    pub fn publish_tick<S: TickSink>(
        &mut self,
        stamp_ns: u64,
        now: Instant,
        sink: &mut S,
    ) -> Result<(), S::Error> {
        let tick = self.core.world().tick();
        if tick.is_multiple_of(10) {
            self.reported = self.clock.latency().summary();
        }
        self.write_samples(stamp_ns, sink)?;
        self.clock.start_tick(tick, stamp_ns, now);
        Ok(())
    }

    /// Writes the samples of the state as it stands once more (after an episode ended, so
    /// that every subscriber sees how it ended), with the latency up to date.
    pub fn publish_final<S: TickSink>(
        &mut self,
        stamp_ns: u64,
        sink: &mut S,
    ) -> Result<(), S::Error> {
        self.reported = self.clock.latency().summary();
        self.write_samples(stamp_ns, sink)
    }

    fn write_samples<S: TickSink>(&self, stamp_ns: u64, sink: &mut S) -> Result<(), S::Error> {
        let core = &self.core;
        let (scan_h, caused) = SimCore::headers(stamp_ns);
        sink.scan(|s| {
            s.header = scan_h;
            core.fill_scan(s);
        })?;
        // Order matters to the consumers of the tick: the episode status and goal come before
        // the ticks (so a process woken by odometry sees this tick's episode and goal), and
        // the ground truth before the ticks (the drive takes an episode's initial pose from it).
        sink.episode(|s| {
            s.header = caused;
            core.fill_status(s, &self.reported);
        })?;
        sink.goal(|g| {
            g.header = caused;
            core.fill_goal(g);
        })?;
        sink.ground_truth(|t| {
            t.header = caused;
            core.fill_truth(t);
        })?;
        sink.wheel_ticks(|t| {
            t.header = caused;
            core.fill_ticks(t);
        })?;
        // last: nothing of the stack waits for it
        sink.people(|p| {
            p.header = caused;
            core.fill_people(p);
        })
    }

    /// A `wheel_cmd` sample received at `now_ns` (monotonic).
    pub fn on_wheel_command(&mut self, cmd: &WheelCommand, now_ns: u64) {
        self.clock.on_wheel_command(cmd, now_ns);
    }

    /// What to do at `now` (see [`SimClock::poll`]).
    pub fn poll(&self, now: Instant) -> ClockStep {
        self.clock.poll(now)
    }

    /// Applies the tick's command and advances the world; the outcome after it.
    pub fn apply(&mut self, wheels: WheelSpeeds) -> Outcome {
        self.core.apply(wheels)
    }

    /// The line `floe-sim` prints for the episode (latency included).
    pub fn summary(&self) -> EpisodeSummary {
        self.core.summary(self.clock.latency())
    }

    pub fn core(&self) -> &SimCore {
        &self.core
    }

    pub fn clock(&self) -> &SimClock {
        &self.clock
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Header;
    use sim::scenario::Scenario;
    use std::time::Duration;

    /// Records the order of the samples and the last of each.
    #[derive(Default)]
    struct Recorder {
        order: Vec<&'static str>,
        status: EpisodeStatus,
        ticks: WheelTicks,
    }

    impl TickSink for Recorder {
        type Error = ();
        fn scan(&mut self, write: impl FnOnce(&mut LaserScan)) -> Result<(), ()> {
            write(&mut LaserScan::default());
            self.order.push("scan");
            Ok(())
        }
        fn episode(&mut self, write: impl FnOnce(&mut EpisodeStatus)) -> Result<(), ()> {
            write(&mut self.status);
            self.order.push("episode");
            Ok(())
        }
        fn goal(&mut self, write: impl FnOnce(&mut Goal)) -> Result<(), ()> {
            write(&mut Goal::default());
            self.order.push("goal");
            Ok(())
        }
        fn ground_truth(&mut self, write: impl FnOnce(&mut Pose2D)) -> Result<(), ()> {
            write(&mut Pose2D::default());
            self.order.push("ground_truth");
            Ok(())
        }
        fn wheel_ticks(&mut self, write: impl FnOnce(&mut WheelTicks)) -> Result<(), ()> {
            write(&mut self.ticks);
            self.order.push("wheel_ticks");
            Ok(())
        }
    }

    fn command(origin: u64, left: f32) -> WheelCommand {
        WheelCommand {
            header: Header::caused_by(origin + 10, &Header::at(origin)),
            left_rad_s: left,
            right_rad_s: left,
            ..WheelCommand::default()
        }
    }

    #[test]
    fn lockstep_matches_the_sim_core_stepped_by_hand() {
        let scenario = Scenario::load("club-room").unwrap();
        let mut node = SimNode::new(
            SimCore::new(scenario.clone(), 4),
            SimClock::lockstep(Duration::from_secs(10)),
        );
        let mut by_hand = SimCore::new(scenario, 4);
        node.start_episode(1, Instant::now());
        by_hand.start_episode(1);
        let mut sink = Recorder::default();
        for k in 0..30u64 {
            let stamp = 1_000 + k;
            node.publish_tick(stamp, Instant::now(), &mut sink).unwrap();
            assert_eq!(sink.ticks.header.origin_stamp_ns, stamp);
            assert_eq!((sink.ticks.tick, sink.status.episode), (k, 1));
            // a watchdog command and a stale one first: not this tick's
            node.on_wheel_command(&WheelCommand::default(), stamp);
            node.on_wheel_command(&command(stamp - 1, 9.0), stamp);
            let left = 1.0 + (k % 3) as f32;
            node.on_wheel_command(&command(stamp, left), stamp + 20);
            let ClockStep::Apply(w) = node.poll(Instant::now()) else {
                panic!("tick {k}: the command came")
            };
            let wheels = WheelSpeeds { left, right: left };
            assert_eq!(w, wheels);
            assert_eq!(node.apply(w), by_hand.apply(wheels));
        }
        assert_eq!(node.core().world().pose(), by_hand.world().pose());
        assert_eq!(sink.order.len(), 30 * 5);
        assert_eq!(
            &sink.order[..5],
            ["scan", "episode", "goal", "ground_truth", "wheel_ticks"]
        );
        let summary = node.summary();
        assert_eq!(summary.e2e_samples, 30);
        assert_eq!(summary.ticks, 30);
    }

    #[test]
    fn lockstep_stalls_when_no_command_comes() {
        let mut node = SimNode::new(
            SimCore::new(Scenario::load("club-room").unwrap(), 4),
            SimClock::lockstep(Duration::from_millis(200)),
        );
        let t0 = Instant::now();
        node.start_episode(0, t0);
        node.publish_tick(5, t0, &mut Recorder::default()).unwrap();
        node.on_wheel_command(&command(4, 1.0), 6);
        assert!(matches!(node.poll(t0), ClockStep::Wait(_)));
        assert_eq!(
            node.poll(t0 + Duration::from_millis(300)),
            ClockStep::Stalled {
                tick: 0,
                seconds: 0.2
            }
        );
    }

    #[test]
    fn the_episode_sample_carries_the_latency_refreshed_each_second() {
        let mut node = SimNode::new(
            SimCore::new(Scenario::load("club-room").unwrap(), 4),
            SimClock::lockstep(Duration::from_secs(10)),
        );
        node.start_episode(0, Instant::now());
        let mut sink = Recorder::default();
        for k in 0..11u64 {
            node.publish_tick(k * 1_000_000, Instant::now(), &mut sink)
                .unwrap();
            // 50 us from scan to command
            node.on_wheel_command(&command(k * 1_000_000, 0.0), k * 1_000_000 + 50_000);
            let ClockStep::Apply(w) = node.poll(Instant::now()) else {
                panic!()
            };
            node.apply(w);
        }
        // tick 10 published the quantiles of ticks 0..9
        assert!(
            (sink.status.e2e_p50_us - 50.0).abs() < 0.1,
            "{}",
            sink.status.e2e_p50_us
        );
        node.publish_final(20_000_000, &mut sink).unwrap();
        assert_eq!(sink.status.ticks, 11);
    }
}
