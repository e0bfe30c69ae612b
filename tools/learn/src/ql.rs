//! Tabular Q-learning, the paper's Algorithm 1, on `floe_policy::qtable`'s discretisation
//! (`floe-ql-front5x3-bearing8-dist2-v1`, 3888 states) of the same observation.
//!
//! `Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))`, no bootstrapping from a
//! terminal `s'`; the table starts at zero (Algorithm 1's initialisation), actions are
//! epsilon-greedy with ties broken at random. Defaults: alpha 0.1, gamma 0.99, epsilon
//! 1.0 times 0.999 per episode down to 0.05 (a table needs longer exploration than the
//! network: the floor is reached after ~3000 episodes), 20 000 episodes. Validation and
//! best-policy selection are the DQN's.

use floe_policy::qtable::{QTable, state_index};
use serde_json::{Map, Value, json};
use sim::env::Env;
use sim::episode::Outcome;
use sim::robot::N_ACTIONS;

use crate::episodes::EpisodeSpec;
use crate::shaping::{Shaper, Shaping};
use sim::rng::SeedableRng;

use crate::trainer::{Algorithm, Finished, LoopConfig, Session};
use crate::{SplitMix64, below, mix, unit};

/// Q-learning's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct QlConfig {
    /// Episodes, seed, epsilon schedule and validation period: the shared loop's part.
    pub schedule: LoopConfig,
    pub alpha: f32,
    pub gamma: f32,
    pub validation_seeds: usize,
    pub shaping: Shaping,
}

impl Default for QlConfig {
    fn default() -> Self {
        Self {
            schedule: LoopConfig {
                episodes: 20_000,
                seed: 1,
                eps_start: 1.0,
                eps_decay: 0.999,
                eps_min: 0.05,
                validate_every: 500,
                validate_from: 0,
            },
            alpha: 0.1,
            gamma: 0.99,
            validation_seeds: 6,
            shaping: Shaping::Geodesic,
        }
    }
}

impl QlConfig {
    pub fn hyperparameters(&self) -> Map<String, Value> {
        self.schedule.hyperparameters(json!({
            "alpha": self.alpha,
            "gamma": self.gamma,
            "initial_q": 0.0,
            "validation_seeds": self.validation_seeds,
            "progress_shaping": self.shaping.as_str(),
        }))
    }
}

fn greedy(q: &[f32; N_ACTIONS], rng: &mut SplitMix64) -> usize {
    let m = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let ties = q.iter().filter(|&&v| v == m).count();
    let mut k = below(rng, ties.max(1));
    for (a, &v) in q.iter().enumerate() {
        if v == m {
            if k == 0 {
                return a;
            }
            k -= 1;
        }
    }
    0
}

/// The one lane's episode in progress.
struct Episode {
    env: Env,
    shaper: Shaper,
    label: String,
    state: usize,
    epsilon: f32,
    ep_return: f32,
    steps: u64,
    finished: Option<Outcome>,
}

/// Tabular Q-learning as an [`Algorithm`] of the shared loop: one lane, the table updated
/// after every step.
pub struct Ql<'c> {
    cfg: &'c QlConfig,
    table: QTable,
    rng: SplitMix64,
    episode: Option<Episode>,
    /// Table updates so far (one per environment step).
    updates: u64,
}

impl<'c> Ql<'c> {
    /// A zero table and the exploration stream seeded from `cfg.schedule.seed`.
    pub fn new(cfg: &'c QlConfig) -> Self {
        Self {
            cfg,
            table: QTable::new(0.0),
            rng: SplitMix64::seed_from_u64(mix(cfg.schedule.seed, 0x7AB1E)),
            episode: None,
            updates: 0,
        }
    }
}

impl Algorithm for Ql<'_> {
    type Policy = QTable;
    const NAME: &'static str = "ql";

    fn lanes(&self) -> usize {
        1
    }

    fn begin(&mut self, _lane: usize, spec: EpisodeSpec, epsilon: f32) {
        let mut env = Env::new(spec.scenario);
        let state = state_index(&env.reset(spec.seed));
        let shaper = Shaper::new(self.cfg.shaping, spec.prepared.field.clone(), &env);
        self.episode = Some(Episode {
            env,
            shaper,
            label: spec.label,
            state,
            epsilon,
            ep_return: 0.0,
            steps: 0,
            finished: None,
        });
    }

    /// Acts epsilon-greedily, steps, and applies the Q-learning update at once.
    fn act(&mut self) {
        let Some(ep) = self.episode.as_mut().filter(|e| e.finished.is_none()) else {
            return;
        };
        let s = ep.state;
        let q = self.table.q(s);
        let a = if unit(&mut self.rng) < ep.epsilon {
            below(&mut self.rng, N_ACTIONS)
        } else {
            greedy(&q, &mut self.rng)
        };
        let st = ep.env.step(a);
        let s2 = state_index(&st.obs);
        let next = if st.done {
            0.0
        } else {
            self.table
                .q(s2)
                .iter()
                .copied()
                .fold(f32::NEG_INFINITY, f32::max)
        };
        if let Some(row) = self.table.q_mut(s) {
            let r = ep.shaper.reward(&ep.env, &st);
            row[a] += self.cfg.alpha * (r + self.cfg.gamma * next - row[a]);
        }
        self.updates += 1;
        ep.ep_return += st.reward;
        ep.steps += 1;
        ep.state = s2;
        ep.finished = st.done.then_some(st.outcome);
    }

    fn update(&mut self, session: &mut Session<'_, QTable>) {
        let Some(ep) = self.episode.as_mut() else {
            return;
        };
        session.count_steps(1);
        if let Some(outcome) = ep.finished {
            let finished = Finished {
                label: &ep.label,
                outcome,
                steps: ep.steps,
                episode_return: ep.ep_return,
                epsilon: ep.epsilon,
            };
            session.finish(finished, self.updates, &self.table, "");
            match session.next_episode() {
                Some((spec, eps)) => self.begin(0, spec, eps),
                None => self.episode = None,
            }
        }
    }

    fn policy(&self) -> &QTable {
        &self.table
    }

    fn updates(&self) -> u64 {
        self.updates
    }
}
