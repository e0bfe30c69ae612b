//! `floe-sim`'s logic: the world of the `sim` library, one tick at a time, and the samples
//! it publishes. The process (`main.rs`) moves them over iceoryx2.
//!
//! Each tick: publish the scan, encoder ticks, ground truth, episode status and goal of
//! the current state; then apply one wheel command (lockstep: the one caused by this
//! tick's scan; realtime: the newest at the tick's deadline) and advance.
//!
//! [`SimNode`] (in `node.rs`) is the process's tick: the samples in their order and the
//! clock ([`SimClock`], in `clock.rs`) that says when to apply which command; [`SimCore`]
//! is the world underneath.
//!
//! ```
//! use floe_sim::SimCore;
//! use sim::{scenario::Scenario, robot::WheelSpeeds, episode::Outcome};
//! let mut core = SimCore::new(Scenario::load("paper-case1").unwrap(), 7);
//! core.start_episode(0);
//! assert_eq!(core.apply(WheelSpeeds { left: 3.0, right: 3.0 }), Outcome::Running);
//! let mut scan = shared_types::LaserScan::default();
//! core.fill_scan(&mut scan);
//! assert_eq!(scan.ranges.len(), 360);
//! ```

pub mod args;
pub mod clock;
pub mod emulate;
pub mod node;
pub mod ports;
pub mod ready;
pub mod summary;
pub mod trajectory;

pub use args::SimArgs;
pub use clock::{ClockPolicy, ClockStep, SimClock};
pub use node::{SimNode, TickSink};
pub use ports::{InputError, SimInputs, SimPublishers};
pub use summary::EpisodeSummary;

pub use floe_runtime::latency::{Latency, LatencySummary};
use shared_types::{
    EpisodeState, EpisodeStatus, Goal, Header, LaserScan, People, Person, Pose2D, WheelTicks,
};
use sim::episode::{EpisodeTracker, Outcome};
use sim::lidar::{ANGLE_INCREMENT, ANGLE_MIN};
use sim::robot::WheelSpeeds;
use sim::scenario::Scenario;
use sim::world::World;

/// The seed of episode `k` of a run started with `seed`.
pub fn episode_seed(seed: u64, k: u32) -> u64 {
    seed.wrapping_add(k as u64)
}

/// The simulator's state across episodes.
#[derive(Debug, Clone)]
pub struct SimCore {
    world: World,
    tracker: EpisodeTracker,
    seed: u64,
    episode: u32,
    /// A new generated world every episode (`--scenario random`).
    fresh_world_per_episode: bool,
}

/// The scenario name that asks for a new random world every episode (episode k's world
/// is `random:<seed + k>`).
pub const RANDOM_PER_EPISODE: &str = "random";

fn state_of(outcome: Outcome) -> EpisodeState {
    match outcome {
        Outcome::Running => EpisodeState::Running,
        Outcome::Goal => EpisodeState::Goal,
        Outcome::Collision => EpisodeState::Collision,
        Outcome::Timeout => EpisodeState::Timeout,
    }
}

impl SimCore {
    pub fn new(scenario: Scenario, seed: u64) -> Self {
        let world = World::new(&scenario, episode_seed(seed, 0));
        let tracker = EpisodeTracker::new(&world);
        Self {
            world,
            tracker,
            seed,
            episode: 0,
            fresh_world_per_episode: false,
        }
    }

    /// A simulator that generates a new random world for every episode.
    pub fn random_worlds(seed: u64) -> Self {
        let mut core = Self::new(sim::random_world::generate(episode_seed(seed, 0)), seed);
        core.fresh_world_per_episode = true;
        core
    }

    /// Resets the world for episode `k` (seed `episode_seed(seed, k)`).
    pub fn start_episode(&mut self, k: u32) {
        self.episode = k;
        let seed = episode_seed(self.seed, k);
        if self.fresh_world_per_episode && self.world.scenario().name != format!("random:{seed}") {
            self.world = World::new(&sim::random_world::generate(seed), seed);
        }
        self.world.reset(seed);
        self.tracker = EpisodeTracker::new(&self.world);
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// Steps the world `dt_s` seconds a tick from now on (the emulated robot steps once per
    /// PID frame); the episode's timeout stays in seconds. Call before
    /// [`SimCore::start_episode`].
    pub fn set_period(&mut self, dt_s: f32) {
        let mut scenario = self.world.scenario().clone();
        scenario.dt = dt_s;
        self.world = World::new(&scenario, self.seed);
        self.tracker = EpisodeTracker::new(&self.world);
    }

    pub fn tracker(&self) -> &EpisodeTracker {
        &self.tracker
    }

    pub fn episode(&self) -> u32 {
        self.episode
    }

    pub fn seed(&self) -> u64 {
        episode_seed(self.seed, self.episode)
    }

    /// Applies one tick's wheel command and returns the outcome after it.
    pub fn apply(&mut self, cmd: WheelSpeeds) -> Outcome {
        if self.tracker.outcome.is_done() {
            return self.tracker.outcome;
        }
        self.world.advance(cmd);
        self.tracker.update(&self.world)
    }

    /// Writes the current scan into `out` (in place: `out` may be a loaned sample).
    pub fn fill_scan(&self, out: &mut LaserScan) {
        let l = &self.world.scenario().lidar;
        out.angle_min = ANGLE_MIN;
        out.angle_increment = ANGLE_INCREMENT;
        out.range_min = l.range_min;
        out.range_max = l.range_max;
        self.world.scan(&mut out.ranges);
    }

    pub fn fill_ticks(&self, out: &mut WheelTicks) {
        let t = self.world.encoder_ticks();
        out.left_ticks = t.left;
        out.right_ticks = t.right;
        out.tick = self.world.tick();
        out.dt_s = self.world.scenario().dt;
        out.episode = self.episode;
    }

    pub fn fill_truth(&self, out: &mut Pose2D) {
        let p = self.world.pose();
        let (v, w) = self.world.twist();
        out.x = p.x as f64;
        out.y = p.y as f64;
        out.theta = p.theta as f64;
        out.v = v as f64;
        out.omega = w as f64;
    }

    /// The walking people (ground truth), the first [`shared_types::MAX_PEOPLE`] of them.
    pub fn fill_people(&self, out: &mut People) {
        let people = self.world.people();
        out.count = people.len().min(u32::MAX as usize) as u32;
        out._pad = 0;
        for (i, slot) in out.people.iter_mut().enumerate() {
            *slot = people.get(i).map_or(Person::default(), |w| {
                let p = w.position();
                Person {
                    x: p.x,
                    y: p.y,
                    radius: w.radius,
                    speed: if w.stopped { 0.0 } else { w.speed },
                }
            });
        }
    }

    pub fn fill_goal(&self, out: &mut Goal) {
        let g = self.world.scenario().goal;
        out.x = g.x as f64;
        out.y = g.y as f64;
    }

    pub fn fill_status(&self, out: &mut EpisodeStatus, latency: &LatencySummary) {
        out.episode = self.episode;
        out.state = state_of(self.tracker.outcome) as u32;
        out.ticks = self.world.tick();
        out.sim_time_s = self.world.sim_time();
        out.path_length_m = self.tracker.path_length_m;
        out.distance_to_goal_m = self.world.distance_to_goal() as f64;
        out.min_clearance_m = self.tracker.min_clearance_m as f64;
        out.e2e_p50_us = latency.p50;
        out.e2e_p99_us = latency.p99;
        out.e2e_max_us = latency.max;
    }

    pub fn summary(&self, latency: &Latency) -> EpisodeSummary {
        EpisodeSummary {
            scenario: self.world.scenario().name.clone(),
            episode: self.episode,
            seed: self.seed(),
            outcome: self.tracker.outcome,
            path_length_m: self.tracker.path_length_m,
            sim_time_s: self.world.sim_time(),
            ticks: self.world.tick(),
            min_clearance_m: self.tracker.min_clearance_m as f64,
            final_distance_to_goal_m: self.world.distance_to_goal() as f64,
            e2e_latency_us: latency.summary(),
            e2e_samples: latency.count(),
        }
    }

    /// A wheel command sample's set-points, sanitised: the sim never applies a non-finite speed.
    pub fn command_of(left: f32, right: f32) -> WheelSpeeds {
        let f = |v: f32| if v.is_finite() { v } else { 0.0 };
        WheelSpeeds {
            left: f(left),
            right: f(right),
        }
    }

    /// Headers of one tick: the scan starts the causal chain, the rest are caused by it.
    pub fn headers(stamp_ns: u64) -> (Header, Header) {
        let scan = Header::at(stamp_ns);
        (scan, Header::caused_by(stamp_ns, &scan))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_follow_their_seeds() {
        let s = Scenario::load("paper-case1").unwrap();
        let mut a = SimCore::new(s.clone(), 10);
        a.start_episode(3);
        let mut b = SimCore::new(s, 13);
        b.start_episode(0);
        let (mut sa, mut sb) = (LaserScan::default(), LaserScan::default());
        a.fill_scan(&mut sa);
        b.fill_scan(&mut sb);
        assert_eq!(sa.ranges, sb.ranges);
        assert_eq!(a.seed(), 13);
    }

    #[test]
    fn status_and_summary_report_the_episode() {
        let mut core = SimCore::new(Scenario::load("club-room").unwrap(), 1);
        core.start_episode(0);
        for _ in 0..20 {
            core.apply(WheelSpeeds {
                left: 3.0,
                right: 3.0,
            });
        }
        let mut st = EpisodeStatus::default();
        let mut lat = Latency::new();
        lat.record_ns(50_000);
        lat.record_ns(70_000);
        core.fill_status(&mut st, &lat.summary());
        assert_eq!(st.ticks, 20);
        assert!((st.sim_time_s - 2.0).abs() < 1e-9, "{}", st.sim_time_s);
        assert!(st.path_length_m > 0.2);
        let sum = core.summary(&lat);
        assert_eq!(sum.outcome, Outcome::Running);
        assert!(
            (sum.e2e_latency_us.p50 - 50.0).abs() < 0.1,
            "{:?}",
            sum.e2e_latency_us
        );
        assert!((sum.e2e_latency_us.max - 70.0).abs() < 0.1);
    }

    #[test]
    fn non_finite_commands_are_applied_as_zero() {
        assert_eq!(
            SimCore::command_of(f32::NAN, f32::INFINITY),
            WheelSpeeds::ZERO
        );
    }
}
