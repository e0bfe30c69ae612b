//! The four on-robot processes composed in one process, tick for tick as the lockstep
//! stack runs them: sim -> drive (odometry) -> SLAM-lite -> policy -> drive (wheels) -> sim.
//!
//! Every step is the processes' own library function, fed the same values the samples
//! carry (poses go through `f64` and back as the `Pose2D` sample does), so an episode run
//! here is the episode the real stack runs, bit for bit. The evaluator uses it for speed;
//! a test compares it with the four binaries.
//!
//! ```
//! use floe_pipeline::{InProcessStack, StackOptions};
//! use sim::scenario::Scenario;
//! let stack = InProcessStack::new(Scenario::load("club-room").unwrap(), floe_policy::load_policy("dwa").unwrap(),
//!                                 StackOptions::default()).unwrap();
//! let run = stack.run_episode(1, 0);
//! assert_eq!(run.trajectory.len() as u64, run.summary.ticks + 1);
//! ```

use floe_drive::{Drive, DriveConfig};
use floe_policy::Policy;
use floe_policy::shield::ShieldParams;
use floe_sim::{Latency, SimCore};
use floe_slam::{Slam, SlamConfig};
use shared_types::LaserScan;
use sim::geometry::{Pose2, Vec2};
use sim::scenario::Scenario;

/// Options that the processes take as flags.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackOptions {
    /// `None`: `--no-shield`.
    pub shield: Option<ShieldParams>,
    pub watchdog_timeout_s: f64,
}

impl Default for StackOptions {
    fn default() -> Self {
        Self {
            shield: Some(ShieldParams::default()),
            watchdog_timeout_s: DriveConfig::default().watchdog_timeout_s,
        }
    }
}

/// One episode's result.
#[derive(Debug, Clone)]
pub struct EpisodeRun {
    pub summary: floe_sim::EpisodeSummary,
    /// Ground-truth pose at every tick, 0 through the last.
    pub trajectory: Vec<Pose2>,
    /// Action chosen at every tick.
    pub actions: Vec<u8>,
    /// Wall time of each decision (observation + policy + shield), nanoseconds.
    pub decision_ns: Vec<u32>,
}

/// The composed stack.
pub struct InProcessStack {
    scenario: Scenario,
    policy: Policy,
    options: StackOptions,
    slam: Slam,
}

/// What the `Pose2D` sample does to a pose: `f32` -> `f64` -> `f32`.
fn through_sample(p: Pose2) -> Pose2 {
    let (x, y, t) = (p.x as f64, p.y as f64, p.theta as f64);
    Pose2::new(x as f32, y as f32, t as f32)
}

impl InProcessStack {
    pub fn new(scenario: Scenario, policy: Policy, options: StackOptions) -> Result<Self, String> {
        let slam = Slam::new(
            SlamConfig::default(),
            scenario.lidar,
            scenario.robot,
            scenario.start,
        )
        .map_err(|e| e.to_string())?;
        Ok(Self {
            scenario,
            policy,
            options,
            slam,
        })
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Runs episode `k` of a run seeded `seed` (the seed `floe-sim --seed seed` gives episode k).
    pub fn run_episode(&self, seed: u64, k: u32) -> EpisodeRun {
        let s = &self.scenario;
        let mut core = SimCore::new(s.clone(), seed);
        core.start_episode(k);
        let config = DriveConfig {
            watchdog_timeout_s: self.options.watchdog_timeout_s,
        };
        let mut drive = Drive::new(s.robot, config, s.start);
        let mut slam = self.slam.clone();
        let goal = {
            let mut g = shared_types::Goal::default();
            core.fill_goal(&mut g);
            Vec2::new(g.x as f32, g.y as f32)
        };
        let mut scan = Box::new(LaserScan::default());
        let mut trajectory = Vec::with_capacity(core.tracker().max_ticks() as usize + 1);
        let mut actions = Vec::with_capacity(trajectory.capacity());
        let mut decision_ns = Vec::with_capacity(trajectory.capacity());
        let dt = s.dt;
        loop {
            let world = core.world();
            trajectory.push(world.pose());
            core.fill_scan(&mut scan);
            let mut ticks = shared_types::WheelTicks::default();
            core.fill_ticks(&mut ticks);
            if world.tick() == 0 {
                drive.start_episode(through_sample(world.pose()));
            }
            let now = ticks.tick as f64 * ticks.dt_s as f64;
            drive.on_ticks(sim::kinematics::EncoderTicks {
                left: ticks.left_ticks,
                right: ticks.right_ticks,
            });
            let (x, y, th) = drive.odometry().pose_f64();
            let odom = Pose2::new(x as f32, y as f32, th as f32);
            if world.tick() == 0 {
                slam.reset(odom);
            }
            let _ = drive.watchdog_command(now, ticks.dt_s);
            let out = slam.step(&scan.ranges, odom);
            let started = std::time::Instant::now();
            let d = floe_policy::decide_from_scan(
                &self.policy,
                &scan.ranges,
                through_sample(out.pose),
                goal,
                &s.lidar,
                (&out.priority, &out.support),
                self.options.shield,
            );
            decision_ns.push(started.elapsed().as_nanos().min(u32::MAX as u128) as u32);
            actions.push(d.index as u8);
            let cmd = drive.command_for_action(now, d.v, d.omega, dt);
            if core
                .apply(SimCore::command_of(cmd.wheels.left, cmd.wheels.right))
                .is_done()
            {
                break;
            }
        }
        trajectory.push(core.world().pose());
        EpisodeRun {
            summary: core.summary(&Latency::new()),
            trajectory,
            actions,
            decision_ns,
        }
    }
}
