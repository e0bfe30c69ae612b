//! The one training loop both algorithms run: [`train`] with an [`Algorithm`].
//!
//! The loop owns everything that is not the learning rule: drawing each episode from the
//! [`Mix`] (in episode order, one counter for every lane), the epsilon schedule, the
//! episode statistics and learning curve, the progress bar, validation every N episodes
//! with [`Validation::keep_best`], checkpoints, Ctrl-C and the result. An algorithm runs
//! one or more *lanes* (episodes in progress at once) and provides:
//!
//! - [`Algorithm::begin`]: start a drawn episode in a lane;
//! - [`Algorithm::act`]: act in every lane and observe the step (one round);
//! - [`Algorithm::update`]: learn from the round, and hand its steps and finished
//!   episodes to the [`Session`] (which draws the lane's next episode);
//! - [`Algorithm::policy`]: what is validated, checkpointed and saved (a [`Learned`]).
//!
//! A round is `act` then `update`; the loop stops after the round in which the last
//! episode finished, or in which Ctrl-C was seen.
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use floe_learn::episodes::{Mix, StartParams};
//! use floe_learn::ql::{Ql, QlConfig};
//! use floe_learn::run::Validation;
//! let mut cfg = QlConfig::default();
//! cfg.schedule.episodes = 3;
//! let mut mix = Mix::parse(&["paper-case1".into()], 1, StartParams::default()).unwrap();
//! let no_validation = Validation::new(Vec::new(), 0, 0);
//! let stop = AtomicBool::new(false);
//! let t = floe_learn::trainer::train(
//!     &mut Ql::new(&cfg), &cfg.schedule, &mut mix, &no_validation, &stop, true,
//!     &mut |_episodes, _env_steps, _table| {},
//! );
//! assert_eq!(t.stats.episodes(), 3);
//! assert_eq!(t.stats.env_steps, t.stats.rows.iter().map(|r| r.steps).sum::<u64>());
//! ```

use std::sync::atomic::{AtomicBool, Ordering};

use floe_policy::Policy;
use floe_policy::file::LoadedPolicy;
use floe_policy::mlp::Mlp;
use floe_policy::qtable::QTable;
use serde_json::{Map, Value, json};
use sim::episode::Outcome;

use crate::episodes::{EpisodeSpec, Mix};
use crate::epsilon;
use crate::run::{Progress, Stats, Validated, Validation};

/// The settings of the loop itself (each algorithm has its own for the learning rule).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    /// Episodes to train.
    pub episodes: u64,
    /// The training seed: it fixes every episode drawn.
    pub seed: u64,
    /// Epsilon schedule ([`crate::epsilon`]), by finished episodes.
    pub eps_start: f32,
    pub eps_decay: f32,
    pub eps_min: f32,
    /// Validate (and keep the best policy) every this many episodes; 0: never.
    pub validate_every: u64,
    /// No validation before this many episodes (0: from the start); with validation on,
    /// the last episode is always validated too.
    pub validate_from: u64,
}

impl LoopConfig {
    /// Whether the policy after `done` episodes is validated.
    pub fn validation_due(&self, done: u64) -> bool {
        let every = self.validate_every;
        every > 0
            && done >= self.validate_from
            && (done.is_multiple_of(every) || done == self.episodes)
    }

    /// A policy file's hyper-parameters: the algorithm's own (a JSON object) and the loop's.
    pub fn hyperparameters(&self, algorithm: Value) -> Map<String, Value> {
        let mut all = match algorithm {
            Value::Object(map) => map,
            _ => Map::new(),
        };
        all.insert("epsilon_start".into(), json!(self.eps_start));
        all.insert("epsilon_decay_per_episode".into(), json!(self.eps_decay));
        all.insert("epsilon_min".into(), json!(self.eps_min));
        all.insert("validate_every".into(), json!(self.validate_every));
        all.insert("validate_from".into(), json!(self.validate_from));
        all
    }
}

/// One finished episode, as an algorithm reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finished<'a> {
    /// The mix entry it ran on.
    pub label: &'a str,
    pub outcome: Outcome,
    pub steps: u64,
    /// The environment's (unshaped) return.
    pub episode_return: f32,
    /// The exploration rate it ran with.
    pub epsilon: f32,
}

/// A learning rule the loop drives (see the module doc).
pub trait Algorithm {
    /// What is validated, checkpointed and shipped: the network, the table.
    type Policy: Learned;
    /// Its name on the progress bar (`dqn`, `ql`).
    const NAME: &'static str;
    /// Episodes it runs at once.
    fn lanes(&self) -> usize;

    /// Starts `spec` in `lane` (`lane < lanes()`) with exploration rate `epsilon`.
    fn begin(&mut self, lane: usize, spec: EpisodeSpec, epsilon: f32);
    /// Acts once in every running lane and observes the step.
    fn act(&mut self);
    /// Learns from the round; reports every environment step
    /// ([`Session::count_steps`]) and every finished episode ([`Session::finish`]), and
    /// begins the next episode a finished lane gets ([`Session::next_episode`]).
    fn update(&mut self, session: &mut Session<'_, Self::Policy>);
    /// The current policy.
    fn policy(&self) -> &Self::Policy;
    /// Learner updates so far.
    fn updates(&self) -> u64;
}

/// A policy an algorithm learns: the network, the table.
pub trait Learned: Clone {
    /// The policy as the stack runs it (for validation).
    fn into_policy(self) -> Policy;
    /// The policy as a policy file stores it.
    fn into_saved(self) -> LoadedPolicy;
}

impl Learned for Mlp {
    fn into_policy(self) -> Policy {
        Policy::Dqn(self)
    }

    fn into_saved(self) -> LoadedPolicy {
        LoadedPolicy::Dqn(self)
    }
}

impl Learned for QTable {
    fn into_policy(self) -> Policy {
        Policy::QTable(self)
    }

    fn into_saved(self) -> LoadedPolicy {
        LoadedPolicy::QTable(self)
    }
}

/// Checkpoint hook: called with (episodes done, env steps so far, current policy) after
/// every finished episode.
pub type Checkpoint<'a, P> = &'a mut dyn FnMut(u64, u64, &P);

/// The loop's state that an algorithm reports to during [`Algorithm::update`].
pub struct Session<'a, P> {
    cfg: &'a LoopConfig,
    mix: &'a mut Mix,
    validation: &'a Validation,
    checkpoint: Checkpoint<'a, P>,
    next_episode: u64,
    stats: Stats,
    progress: Progress,
    best: Option<(u64, Validated, P)>,
    last_validation: Option<(u64, Validated)>,
}

impl<P: Learned> Session<'_, P> {
    /// The next episode to run and its exploration rate, or `None` once every episode
    /// of the run has finished.
    pub fn next_episode(&mut self) -> Option<(EpisodeSpec, f32)> {
        let done = self.stats.episodes();
        if done >= self.cfg.episodes {
            return None;
        }
        let spec = self.mix.episode(self.cfg.seed, self.next_episode);
        self.next_episode += 1;
        let c = self.cfg;
        Some((spec, epsilon(c.eps_start, c.eps_decay, c.eps_min, done)))
    }

    /// Episodes finished so far.
    pub fn episodes_done(&self) -> u64 {
        self.stats.episodes()
    }

    /// `n` more environment steps entered learning.
    pub fn count_steps(&mut self, n: u64) {
        self.stats.env_steps += n;
    }

    /// Records a finished episode (curve, progress), validates `policy` when it is time,
    /// and checkpoints it. `updates`: the learner's updates so far; `extra`: appended to
    /// the progress bar's message.
    pub fn finish(&mut self, episode: Finished<'_>, updates: u64, policy: &P, extra: &str) {
        let wall = self.progress.elapsed_s();
        let row = self.stats.record(
            episode.label,
            episode.outcome,
            episode.steps,
            episode.episode_return,
            episode.epsilon,
            updates,
            wall,
        );
        self.progress.show(row, self.cfg.episodes, extra, false);
        let n = self.stats.episodes();
        let validated = self.validation.keep_best(
            self.cfg.validation_due(n),
            n,
            policy,
            P::into_policy,
            &self.progress,
            &mut self.best,
        );
        if let Some(row) = self.stats.rows.last_mut() {
            row.validation = validated.as_ref().map(|v| v.score);
        }
        if let Some(v) = validated {
            self.last_validation = Some((n, v));
        }
        (self.checkpoint)(n, self.stats.env_steps, policy);
    }
}

/// What a training run produced.
#[derive(Debug)]
pub struct Trained<P> {
    /// The policy to ship: the best validated one (or the last without validation).
    pub chosen: P,
    /// The policy at the end of training.
    pub last: P,
    pub stats: Stats,
    pub updates: u64,
    /// The episode count and validation of the chosen policy.
    pub best: Option<(u64, Validated)>,
    /// The episode count and result of the last validation.
    pub last_validation: Option<(u64, Validated)>,
    pub interrupted: bool,
    pub wall_s: f64,
}

/// Runs `algorithm` for `cfg.episodes` episodes drawn from `mix`. `stop` (Ctrl-C) ends
/// it early with what it has; `quiet`: no progress bar.
pub fn train<A: Algorithm>(
    algorithm: &mut A,
    cfg: &LoopConfig,
    mix: &mut Mix,
    validation: &Validation,
    stop: &AtomicBool,
    quiet: bool,
    checkpoint: Checkpoint<'_, A::Policy>,
) -> Trained<A::Policy> {
    let mut session = Session {
        cfg,
        mix,
        validation,
        checkpoint,
        next_episode: 0,
        stats: Stats::default(),
        progress: Progress::new(A::NAME, cfg.episodes, quiet),
        best: None,
        last_validation: None,
    };
    let mut interrupted = false;
    if cfg.episodes > 0 {
        for lane in 0..algorithm.lanes() {
            if let Some((spec, eps)) = session.next_episode() {
                algorithm.begin(lane, spec, eps);
            }
        }
        loop {
            algorithm.act();
            algorithm.update(&mut session);
            if stop.load(Ordering::Relaxed) {
                interrupted = true;
                break;
            }
            if session.stats.episodes() >= cfg.episodes {
                break;
            }
        }
    }
    let wall_s = session.progress.elapsed_s();
    if let Some(row) = session.stats.rows.last() {
        session.progress.show(row, cfg.episodes, "", true);
    }
    session.progress.finish();
    let last = algorithm.policy().clone();
    let (chosen, best) = match session.best {
        Some((n, score, p)) => (p, Some((n, score))),
        None => (last.clone(), None),
    };
    Trained {
        chosen,
        last,
        stats: session.stats,
        updates: algorithm.updates(),
        best,
        last_validation: session.last_validation,
        interrupted,
        wall_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episodes::StartParams;
    use crate::ql::{Ql, QlConfig};

    fn run(episodes: u64, stop: bool) -> Trained<floe_policy::qtable::QTable> {
        let mut cfg = QlConfig::default();
        cfg.schedule.episodes = episodes;
        cfg.schedule.validate_every = 0;
        let list = ["paper-case1,paper-case2".to_string()];
        let mut mix = Mix::parse(&list, 1, StartParams::default()).unwrap();
        let none = Validation::new(Vec::new(), 0, 0);
        let stop = AtomicBool::new(stop);
        let mut checkpoints = 0;
        let t = train(
            &mut Ql::new(&cfg),
            &cfg.schedule,
            &mut mix,
            &none,
            &stop,
            true,
            &mut |_, _, _| checkpoints += 1,
        );
        assert_eq!(checkpoints, t.stats.episodes());
        t
    }

    /// Computed with Q-learning's own loop before the shared one (the episode lengths;
    /// the table's file was byte-identical): the same seed must keep giving the same
    /// episodes and table.
    #[test]
    fn a_short_run_is_pinned() {
        let t = run(12, false);
        assert_eq!(t.stats.episodes(), 12);
        assert!(!t.interrupted);
        let steps: Vec<u64> = t.stats.rows.iter().map(|r| r.steps).collect();
        let sum: f32 = (0..t.chosen.n_states()).flat_map(|s| t.chosen.q(s)).sum();
        let pinned = [530, 145, 326, 68, 1, 140, 207, 515, 314, 504, 65, 118];
        assert_eq!(steps, pinned);
        assert_eq!(sum.to_bits(), 0xc34c_776f);
        assert_eq!(t.stats.env_steps, steps.iter().sum::<u64>());
        assert_eq!(t.updates, t.stats.env_steps);
    }

    #[test]
    fn validation_is_due_every_n_from_the_start_episode_and_at_the_end() {
        let cfg = LoopConfig {
            episodes: 2300,
            validate_every: 500,
            validate_from: 1000,
            ..QlConfig::default().schedule
        };
        let due: Vec<u64> = (1..=2300).filter(|&n| cfg.validation_due(n)).collect();
        assert_eq!(due, vec![1000, 1500, 2000, 2300]);
        let off = LoopConfig {
            validate_every: 0,
            ..cfg
        };
        assert!(!(1..=2300).any(|n| off.validation_due(n)));
    }

    #[test]
    fn ctrl_c_ends_the_run_after_the_round() {
        let t = run(5, true);
        assert!(t.interrupted);
        assert_eq!(t.stats.episodes(), 0);
    }
}
