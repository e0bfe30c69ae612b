//! The four on-robot processes composed in one process, tick for tick as the lockstep
//! stack runs them: sim -> drive (odometry) -> SLAM-lite -> policy -> drive (wheels) -> sim.
//!
//! Every process is its library's node ([`SimNode`], [`DriveNode`], [`SlamNode`],
//! [`PolicyNode`]: the code the processes run), and each node is handed the samples the
//! processes exchange, in the order they are published: the sim's tick (`scan`, `episode`,
//! `goal`, `ground_truth`, `wheel_ticks`), the drive's `odom` and watchdog `wheel_cmd`,
//! SLAM-lite's `pose_estimate` and `trajectory_occupancy`, the policy's `action`, the
//! drive's `wheel_cmd`. This crate only routes samples; it decides nothing, so an episode
//! run here is the episode the real stack runs in lockstep, bit for bit, by construction.
//! The evaluator uses it for speed; a test compares it with the four binaries.
//!
//! ```
//! use floe_pipeline::{InProcessStack, StackOptions};
//! use sim::scenario::Scenario;
//! let stack = InProcessStack::new(Scenario::load("club-room").unwrap(), floe_policy::load_policy("dwa").unwrap(),
//!                                 StackOptions::default()).unwrap();
//! let run = stack.run_episode(1, 0);
//! assert_eq!(run.trajectory.len() as u64, run.summary.ticks + 1);
//! ```

use std::convert::Infallible;
use std::time::{Duration, Instant};

use floe_drive::{DriveConfig, DriveNode};
use floe_policy::shield::ShieldParams;
use floe_policy::{Policy, PolicyNode};
use floe_sim::{ClockStep, Latency, SimClock, SimCore, SimNode, TickSink};
use floe_slam::{Slam, SlamConfig, SlamNode};
use shared_types::{EpisodeStatus, Goal, LaserScan, Pose2D, WheelCommand, WheelTicks};
use sim::geometry::Pose2;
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
    /// Wall time of each decision (the policy node on a `trajectory_occupancy` sample:
    /// observation + policy + shield), nanoseconds.
    pub decision_ns: Vec<u32>,
    /// Wall time SLAM-lite spent on its scans' far cells ([`SlamNode::finish`]) over the
    /// episode, nanoseconds: the part of a tick the processes spend off its critical path
    /// (floe-slam traces them while the policy, the drive and the simulator go on).
    pub far_cells_ns: u64,
}

/// The composed stack.
pub struct InProcessStack {
    scenario: Scenario,
    policy: Policy,
    options: StackOptions,
    /// SLAM-lite as built for the scenario (the labels are the costly part): each episode
    /// starts from a copy.
    slam: SlamNode,
}

/// The nodes of one episode.
struct Nodes {
    sim: SimNode,
    drive: DriveNode,
    slam: SlamNode,
    policy: PolicyNode,
}

/// The subscriptions of one tick: each sample the sim publishes goes to the nodes that
/// subscribe to its topic, and what they publish in answer goes on the same way.
struct Wiring<'a> {
    drive: &'a mut DriveNode,
    slam: &'a mut SlamNode,
    policy: &'a mut PolicyNode,
    scan: &'a mut LaserScan,
    /// The `wheel_cmd` samples of the tick, in the order they were published (the drive's
    /// watchdog on `wheel_ticks`, then the command of the `action`).
    commands: [Option<WheelCommand>; 2],
    /// The `action` of the tick and the wall time the policy took for it.
    decision: Option<(u8, u32)>,
    /// The wall time of SLAM-lite's far cells this tick.
    far_cells_ns: u64,
}

impl Wiring<'_> {
    /// `odom`: to SLAM-lite; its samples to the policy; the policy's `action` to the drive.
    fn odom(&mut self, odom: &Pose2D) {
        let Some(step) = self.slam.on_odometry(odom) else {
            return;
        };
        let started = Instant::now();
        self.slam.finish();
        self.far_cells_ns = started.elapsed().as_nanos().min(u64::MAX as u128) as u64;
        self.policy.on_pose_estimate(&step.pose_estimate);
        let started = Instant::now();
        let action = self.policy.on_trajectory_occupancy(&step.occupancy);
        let took = started.elapsed().as_nanos().min(u32::MAX as u128) as u32;
        if let Some(action) = action {
            self.decision = Some((action.index as u8, took));
            let mut cmd = WheelCommand::default();
            self.drive.on_action(&action, &mut cmd);
            self.commands[1] = Some(cmd);
        }
    }
}

impl TickSink for Wiring<'_> {
    type Error = Infallible;

    fn scan(&mut self, write: impl FnOnce(&mut LaserScan)) -> Result<(), Infallible> {
        write(self.scan);
        self.slam.on_scan(self.scan);
        self.policy.on_scan(self.scan);
        Ok(())
    }

    fn episode(&mut self, write: impl FnOnce(&mut EpisodeStatus)) -> Result<(), Infallible> {
        let mut status = EpisodeStatus::default();
        write(&mut status);
        self.slam.on_episode(&status);
        Ok(())
    }

    fn goal(&mut self, write: impl FnOnce(&mut Goal)) -> Result<(), Infallible> {
        let mut goal = Goal::default();
        write(&mut goal);
        self.policy.on_goal(&goal);
        Ok(())
    }

    fn ground_truth(&mut self, write: impl FnOnce(&mut Pose2D)) -> Result<(), Infallible> {
        let mut truth = Pose2D::default();
        write(&mut truth);
        self.drive.on_ground_truth(&truth);
        Ok(())
    }

    fn wheel_ticks(&mut self, write: impl FnOnce(&mut WheelTicks)) -> Result<(), Infallible> {
        let mut ticks = WheelTicks::default();
        write(&mut ticks);
        let mut odom = Pose2D::default();
        self.commands[0] = self.drive.on_wheel_ticks(&ticks, &mut odom);
        self.odom(&odom);
        Ok(())
    }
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
        let slam = SlamNode::new(slam);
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
        let config = DriveConfig {
            watchdog_timeout_s: self.options.watchdog_timeout_s,
        };
        // Lockstep; the stall timeout never comes into play (see below).
        let clock = SimClock::lockstep(Duration::MAX);
        let mut nodes = Nodes {
            sim: SimNode::new(SimCore::new(s.clone(), seed), clock),
            drive: DriveNode::new(s.robot, config, s.start, s.dt),
            slam: self.slam.clone(),
            policy: PolicyNode::new(self.policy.clone(), s.lidar, self.options.shield),
        };
        nodes.sim.start_episode(k, Instant::now());
        let mut scan = Box::new(LaserScan::default());
        let capacity = nodes.sim.core().tracker().max_ticks() as usize + 1;
        let mut trajectory = Vec::with_capacity(capacity);
        let mut actions = Vec::with_capacity(capacity);
        let mut decision_ns = Vec::with_capacity(capacity);
        let mut far_cells_ns = 0u64;
        trajectory.push(nodes.sim.core().world().pose());
        loop {
            // Stamps count ticks: only their order and equality matter to the nodes.
            let stamp = nodes.sim.core().world().tick() + 1;
            let mut wiring = Wiring {
                drive: &mut nodes.drive,
                slam: &mut nodes.slam,
                policy: &mut nodes.policy,
                scan: &mut scan,
                commands: [None; 2],
                decision: None,
                far_cells_ns: 0,
            };
            let Ok(()) = nodes.sim.publish_tick(stamp, Instant::now(), &mut wiring);
            let (commands, decision) = (wiring.commands, wiring.decision);
            far_cells_ns += wiring.far_cells_ns;
            if let Some((action, ns)) = decision {
                actions.push(action);
                decision_ns.push(ns);
            }
            for cmd in commands.iter().flatten() {
                nodes.sim.on_wheel_command(cmd, stamp);
            }
            // Every sample of the tick has been handed on: without the tick's command now,
            // none will come (the policy lacked an input), and the episode ends as it stands.
            let ClockStep::Apply(wheels) = nodes.sim.poll(Instant::now()) else {
                break;
            };
            let outcome = nodes.sim.apply(wheels);
            trajectory.push(nodes.sim.core().world().pose());
            if outcome.is_done() {
                break;
            }
        }
        EpisodeRun {
            // In one process there is no transport whose latency to report.
            summary: nodes.sim.core().summary(&Latency::new()),
            trajectory,
            actions,
            decision_ns,
            far_cells_ns,
        }
    }
}
