//! Episode bookkeeping shared by `Env` and `floe-sim`: outcome, path length, clearance.
//!
//! ```
//! use sim::{episode::{EpisodeTracker, Outcome}, scenario::Scenario, world::World};
//! let s = Scenario::load("paper-case1").unwrap();
//! let world = World::new(&s, 1);
//! let mut t = EpisodeTracker::new(&world);
//! assert_eq!(t.update(&world), Outcome::Running);
//! ```

use crate::geometry::Vec2;
use crate::world::World;

/// How an episode stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Running,
    Goal,
    Collision,
    Timeout,
}

impl Outcome {
    pub fn is_done(self) -> bool {
        self != Outcome::Running
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Running => "running",
            Outcome::Goal => "goal",
            Outcome::Collision => "collision",
            Outcome::Timeout => "timeout",
        }
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Tracks one episode as the world advances.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeTracker {
    pub outcome: Outcome,
    pub path_length_m: f64,
    pub min_clearance_m: f32,
    last: Vec2,
    max_ticks: u64,
}

impl EpisodeTracker {
    pub fn new(world: &World) -> Self {
        Self {
            outcome: Outcome::Running,
            path_length_m: 0.0,
            min_clearance_m: world.clearance(),
            last: world.pose().position(),
            max_ticks: world.scenario().max_ticks(),
        }
    }

    /// Folds in the world's current tick and returns the outcome. A collision counts
    /// before the goal, and the goal before the timeout. Once done, it stays done.
    pub fn update(&mut self, world: &World) -> Outcome {
        if self.outcome.is_done() {
            return self.outcome;
        }
        let p = world.pose().position();
        self.path_length_m += (p - self.last).length() as f64;
        self.last = p;
        let clearance = world.clearance();
        self.min_clearance_m = self.min_clearance_m.min(clearance);
        self.outcome = if clearance <= 0.0 {
            Outcome::Collision
        } else if world.distance_to_goal() < world.scenario().goal_tolerance {
            Outcome::Goal
        } else if world.tick() >= self.max_ticks {
            Outcome::Timeout
        } else {
            Outcome::Running
        };
        self.outcome
    }

    pub fn max_ticks(&self) -> u64 {
        self.max_ticks
    }
}
