//! # floe-learn: `floe train` and `floe eval`
//!
//! - [`replay`]: the DQN's replay memory, a preallocated ring of fixed-size transitions.
//! - [`episodes`]: what each training episode runs on: a scenario of the mix (named
//!   scenarios and/or the random-world generator), its seed, and a start pose.
//! - [`dqn`]: Deep Q-learning (the paper's Algorithm 2) on two threads in lockstep.
//! - [`ql`]: tabular Q-learning (Algorithm 1) on `floe_policy::qtable`'s discretisation.
//! - [`trainer`]: the one training loop both run (episode drawing, validation,
//!   checkpoints, Ctrl-C, progress), each algorithm an [`trainer::Algorithm`].
//! - [`run`]: the loop's pieces: the episode statistics, the progress bar, the learning
//!   curve (CSV and PNG), validation and the policy file.
//! - [`shaping`]: the geodesic progress reward the learners are paid.
//! - [`train_cli`] and [`training`]: `floe train`, its command line and the run.
//! - [`eval`]: `floe eval`: policies x scenarios x seeds, in-process or through the four
//!   real processes, the report and the trajectory pictures.
//!
//! Seeds: training episodes use seeds with the top bit set (`>= 2^63`) and random worlds
//! with seeds `>= 2^40`; evaluation seeds and `random:N` worlds below those are never seen
//! in training (the evaluator warns about seeds in the training ranges).

pub mod dqn;
pub mod episodes;
pub mod eval;
pub mod ql;
pub mod replay;
pub mod run;
pub mod shaping;
pub mod train_cli;
pub mod trainer;
pub mod training;

pub use sim::rng::{SplitMix64, below, unit};

/// Training episode seeds have this bit set; evaluation seeds should not.
pub const TRAIN_SEED_BIT: u64 = 1 << 63;

/// Random worlds drawn for training have seeds at or above this.
pub const TRAIN_WORLD_BASE: u64 = 1 << 40;

/// A well-mixed 64-bit hash of two values: how the trainers derive their streams' seeds
/// from the training seed ([`sim::rng::hash_pair`]).
pub use sim::rng::hash_pair as mix;

/// The epsilon of the paper's Table 2 schedule after `episodes` finished episodes:
/// `max(min, start * decay^episodes)`.
pub fn epsilon(start: f32, decay: f32, min: f32, episodes: u64) -> f32 {
    let e = start as f64 * (decay as f64).powf(episodes as f64);
    (e as f32).max(min)
}

/// The current UTC time as RFC 3339 (`2025-01-01T00:00:00Z`).
pub use floe_runtime::now_utc_rfc3339 as now_rfc3339;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_schedule_follows_table_2() {
        assert_eq!(epsilon(1.0, 0.99, 0.05, 0), 1.0);
        assert!((epsilon(1.0, 0.99, 0.05, 1) - 0.99).abs() < 1e-6);
        assert!((epsilon(1.0, 0.99, 0.05, 100) - 0.99f32.powi(100)).abs() < 1e-5);
        // 0.99^298 = 0.0501, 0.99^299 = 0.0496: the floor from episode 299 on
        assert!(epsilon(1.0, 0.99, 0.05, 298) > 0.05);
        assert_eq!(epsilon(1.0, 0.99, 0.05, 299), 0.05);
        assert_eq!(epsilon(1.0, 0.99, 0.05, 1_000_000), 0.05);
        // monotone
        let mut last = 2.0;
        for n in 0..400 {
            let e = epsilon(1.0, 0.99, 0.05, n);
            assert!(e <= last);
            last = e;
        }
    }

    #[test]
    fn timestamps_are_rfc3339() {
        assert!(now_rfc3339().ends_with('Z') && now_rfc3339().len() == 20);
    }
}
