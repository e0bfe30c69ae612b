//! The reward of the paper's Eq. 14-16.
//!
//! ```text
//! r = r_goal                                       if d_target < tau_target
//!     r_fail                                       else if n > n_max or collision
//!     beta_target * (d_prev - d_now) - beta_step / n_max   otherwise
//! ```
//! The paper's `d_obs < tau_fail` is floe's exact footprint overlap (`tau_fail = 0`): the
//! simulator knows the footprint, so there is no need for a LIDAR proxy. `n_max` is the
//! scenario's tick budget. The constants are TurtleBot3-like (r_goal 200, r_fail -200)
//! with the shaping weighted so that one metre of progress is worth 10.
//!
//! ```
//! use sim::reward::RewardParams;
//! use sim::episode::Outcome;
//! let r = RewardParams::default();
//! assert_eq!(r.reward(Outcome::Goal, 1.0, 0.9, 3000), r.r_goal);
//! assert!(r.reward(Outcome::Running, 1.0, 0.9, 3000) > 0.0);
//! assert!(r.reward(Outcome::Running, 1.0, 1.0, 3000) < 0.0, "standing still costs");
//! ```

use crate::episode::Outcome;

/// The reward's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardParams {
    pub r_goal: f32,
    pub r_fail: f32,
    /// Weight of the progress term, per metre.
    pub beta_target: f32,
    /// Total step penalty over a full episode (divided by n_max per step).
    pub beta_step: f32,
}

impl Default for RewardParams {
    fn default() -> Self {
        Self {
            r_goal: 200.0,
            r_fail: -200.0,
            beta_target: 10.0,
            beta_step: 50.0,
        }
    }
}

impl RewardParams {
    /// The reward of one step that ended in `outcome`, having moved the goal distance from
    /// `d_prev` to `d_now`, in an episode of at most `n_max` steps.
    pub fn reward(&self, outcome: Outcome, d_prev: f32, d_now: f32, n_max: u64) -> f32 {
        match outcome {
            Outcome::Goal => self.r_goal,
            Outcome::Collision | Outcome::Timeout => self.r_fail,
            Outcome::Running => {
                self.beta_target * (d_prev - d_now) - self.beta_step / n_max.max(1) as f32
            }
        }
    }
}
