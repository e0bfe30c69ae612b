//! `Env`: the in-process environment the trainer and evaluator step, one action a tick.
//!
//! One `step(action)` is exactly what the four-process stack does in one lockstep tick:
//! the action's twist becomes wheel speeds under the drive's limits
//! (`robot::limit_wheel_speeds`), the world advances, the encoders feed odometry, and the
//! observation is built from the 24 policy beams and the odometry pose with
//! `observation::observation`. Only the 24 policy beams are cast; their noise is
//! counter-based (`noise`), so they equal the same beams of `floe-sim`'s full scan.
//!
//! ```
//! use sim::{env::Env, scenario::Scenario, episode::Outcome};
//! let mut env = Env::new(Scenario::load("paper-case1").unwrap());
//! let obs = env.reset(3);
//! assert_eq!(obs.len(), 28);
//! let step = env.step(2); // straight ahead
//! assert_eq!(step.outcome, Outcome::Running);
//! assert!(step.reward.is_finite());
//! ```

use crate::episode::{EpisodeTracker, Outcome};
use crate::kinematics::Odometry;
use crate::observation::{N_POLICY_BEAMS, OBS_LEN, POLICY_BEAMS, observation};
use crate::reward::RewardParams;
use crate::robot::{WheelSpeeds, action_twist, limit_wheel_speeds};
use crate::scenario::Scenario;
use crate::world::World;

/// What one step returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub obs: [f32; OBS_LEN],
    pub reward: f32,
    pub done: bool,
    pub outcome: Outcome,
}

/// The training environment.
#[derive(Debug, Clone)]
pub struct Env {
    world: World,
    tracker: EpisodeTracker,
    odometry: Odometry,
    command: WheelSpeeds,
    reward: RewardParams,
    distance: f32,
    beams: [f32; N_POLICY_BEAMS],
}

impl Env {
    /// An environment on `scenario`; call `reset` before stepping.
    pub fn new(scenario: Scenario) -> Self {
        let world = World::new(&scenario, 0);
        let tracker = EpisodeTracker::new(&world);
        Self {
            odometry: Odometry::new(scenario.start),
            distance: world.distance_to_goal(),
            world,
            tracker,
            command: WheelSpeeds::ZERO,
            reward: RewardParams::default(),
            beams: [0.0; N_POLICY_BEAMS],
        }
    }

    /// Starts the episode with `seed` and returns its first observation.
    pub fn reset(&mut self, seed: u64) -> [f32; OBS_LEN] {
        self.world.reset(seed);
        self.tracker = EpisodeTracker::new(&self.world);
        self.odometry = Odometry::new(self.world.scenario().start);
        self.odometry
            .update(&self.world.scenario().robot, self.world.encoder_ticks());
        self.command = WheelSpeeds::ZERO;
        self.distance = self.world.distance_to_goal();
        self.observe()
    }

    fn observe(&mut self) -> [f32; OBS_LEN] {
        self.world.beams(&POLICY_BEAMS, &mut self.beams);
        let s = self.world.scenario();
        observation(&self.beams, self.odometry.pose(), s.goal, &s.lidar)
    }

    /// Applies discrete `action` for one tick. After the episode is done, further steps
    /// return the final outcome with zero reward and leave the world as it is.
    pub fn step(&mut self, action: usize) -> Step {
        if self.tracker.outcome.is_done() {
            return Step {
                obs: self.observe(),
                reward: 0.0,
                done: true,
                outcome: self.tracker.outcome,
            };
        }
        let robot = self.world.scenario().robot;
        let dt = self.world.scenario().dt;
        let (v, omega) = action_twist(action);
        let (l, r) = robot.wheel_speeds(v, omega);
        self.command =
            limit_wheel_speeds(&robot, self.command, WheelSpeeds { left: l, right: r }, dt);
        self.world.advance(self.command);
        self.odometry.update(&robot, self.world.encoder_ticks());
        let outcome = self.tracker.update(&self.world);
        let d = self.world.distance_to_goal();
        let reward = self
            .reward
            .reward(outcome, self.distance, d, self.tracker.max_ticks());
        self.distance = d;
        Step {
            obs: self.observe(),
            reward,
            done: outcome.is_done(),
            outcome,
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn tracker(&self) -> &EpisodeTracker {
        &self.tracker
    }

    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }

    /// The wheel command applied during the last step.
    pub fn command(&self) -> WheelSpeeds {
        self.command
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(seed: u64) -> (Vec<u32>, Outcome) {
        let mut env = Env::new(Scenario::load("paper-case1").unwrap());
        env.reset(seed);
        let mut trace = Vec::new();
        for k in 0..400 {
            // A fixed, seed-independent action sequence.
            let s = env.step([2, 2, 3, 2, 1, 2, 4, 2, 0][k % 9]);
            trace.push(env.world().pose().x.to_bits());
            trace.push(env.world().pose().y.to_bits());
            trace.extend(s.obs.iter().map(|v| v.to_bits()));
            if s.done {
                return (trace, s.outcome);
            }
        }
        (trace, Outcome::Running)
    }

    #[test]
    fn same_seed_same_trajectory_bit_for_bit() {
        assert_eq!(run(11), run(11));
        assert_ne!(run(11).0, run(12).0);
    }

    #[test]
    fn env_beams_equal_the_full_scan() {
        let s = Scenario::load("paper-case1").unwrap();
        let mut env = Env::new(s.clone());
        let obs = env.reset(4);
        let mut scan = [0.0; crate::lidar::SCAN_BEAMS];
        env.world().scan(&mut scan);
        let from_scan = observation(
            &crate::observation::policy_beams(&scan),
            env.odometry().pose(),
            s.goal,
            &s.lidar,
        );
        assert_eq!(obs, from_scan);
    }

    #[test]
    fn driving_into_a_wall_is_a_collision_with_the_fail_reward() {
        let mut env = Env::new(Scenario::load("paper-case1").unwrap());
        env.reset(0);
        // Start at (1, 1) facing the goal (45 degrees); turning right hard then straight
        // heads for the south wall.
        let mut last = None;
        for k in 0..2000 {
            let s = env.step(if k < 12 { 0 } else { 2 });
            if s.done {
                last = Some(s);
                break;
            }
        }
        let s = last.expect("episode ends");
        assert_eq!(s.outcome, Outcome::Collision);
        assert_eq!(s.reward, RewardParams::default().r_fail);
        assert!(env.tracker().min_clearance_m <= 0.0);
    }
}
