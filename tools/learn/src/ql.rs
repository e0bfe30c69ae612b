//! Tabular Q-learning, the paper's Algorithm 1, on `floe_policy::qtable`'s discretisation
//! (`floe-ql-front5x3-bearing8-dist2-v1`, 3888 states) of the same observation.
//!
//! `Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))`, no bootstrapping from a
//! terminal `s'`; the table starts at zero (Algorithm 1's initialisation), actions are
//! epsilon-greedy with ties broken at random. Defaults: alpha 0.1, gamma 0.99, epsilon
//! 1.0 times 0.999 per episode down to 0.05 (a table needs longer exploration than the
//! network: the floor is reached after ~3000 episodes), 20 000 episodes. Validation and
//! best-policy selection are the DQN's.

use std::sync::atomic::{AtomicBool, Ordering};

use floe_policy::Policy;
use floe_policy::qtable::{QTable, state_index};
use serde_json::{Map, Value, json};
use sim::env::Env;
use sim::robot::N_ACTIONS;

use crate::episodes::Mix;
use crate::run::{Progress, Score, Stats, Validation};
use crate::shaping::{Shaper, Shaping};
use sim::rng::SeedableRng;

use crate::{SplitMix64, below, epsilon, mix, unit};

/// Q-learning's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct QlConfig {
    pub episodes: u64,
    pub seed: u64,
    pub alpha: f32,
    pub gamma: f32,
    pub eps_start: f32,
    pub eps_decay: f32,
    pub eps_min: f32,
    pub validate_every: u64,
    pub validation_seeds: usize,
    pub shaping: Shaping,
}

impl Default for QlConfig {
    fn default() -> Self {
        Self {
            episodes: 20_000,
            seed: 1,
            alpha: 0.1,
            gamma: 0.99,
            eps_start: 1.0,
            eps_decay: 0.999,
            eps_min: 0.05,
            validate_every: 500,
            validation_seeds: 6,
            shaping: Shaping::Geodesic,
        }
    }
}

impl QlConfig {
    pub fn hyperparameters(&self) -> Map<String, Value> {
        json!({
            "alpha": self.alpha,
            "gamma": self.gamma,
            "epsilon_start": self.eps_start,
            "epsilon_decay_per_episode": self.eps_decay,
            "epsilon_min": self.eps_min,
            "initial_q": 0.0,
            "validate_every": self.validate_every,
            "validation_seeds": self.validation_seeds,
            "progress_shaping": self.shaping.as_str(),
        })
        .as_object()
        .cloned()
        .unwrap_or_default()
    }
}

/// A trained table.
#[derive(Debug)]
pub struct TrainedQl {
    pub table: QTable,
    pub last: QTable,
    pub stats: Stats,
    pub best: Option<(u64, Score)>,
    pub interrupted: bool,
    pub wall_s: f64,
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

/// Trains a Q table.
pub fn train(
    cfg: &QlConfig,
    mix_: &mut Mix,
    validation: &Validation,
    stop: &AtomicBool,
    quiet: bool,
    checkpoint: &mut dyn FnMut(u64, u64, &QTable),
) -> TrainedQl {
    let mut table = QTable::new(0.0);
    let mut rng = SplitMix64::seed_from_u64(mix(cfg.seed, 0x7AB1E));
    let mut stats = Stats::default();
    let mut progress = Progress::new(quiet);
    let mut best: Option<(u64, Score, QTable)> = None;
    let mut interrupted = false;
    for episode in 0..cfg.episodes {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let eps = epsilon(cfg.eps_start, cfg.eps_decay, cfg.eps_min, episode);
        let spec = mix_.episode(cfg.seed, episode);
        let mut env = Env::new(spec.scenario);
        let mut s = state_index(&env.reset(spec.seed));
        let mut shaper = Shaper::new(cfg.shaping, spec.prepared.field.clone(), &env);
        let (mut ret, mut steps) = (0.0f32, 0u64);
        let outcome = loop {
            let q = table.q(s);
            let a = if unit(&mut rng) < eps {
                below(&mut rng, N_ACTIONS)
            } else {
                greedy(&q, &mut rng)
            };
            let st = env.step(a);
            let s2 = state_index(&st.obs);
            let next = if st.done {
                0.0
            } else {
                table
                    .q(s2)
                    .iter()
                    .copied()
                    .fold(f32::NEG_INFINITY, f32::max)
            };
            if let Some(row) = table.q_mut(s) {
                let r = shaper.reward(&env, &st);
                row[a] += cfg.alpha * (r + cfg.gamma * next - row[a]);
            }
            ret += st.reward;
            steps += 1;
            s = s2;
            if st.done {
                break st.outcome;
            }
        };
        stats.env_steps += steps;
        let row = stats
            .record(
                &spec.label,
                outcome,
                steps,
                ret,
                eps,
                stats.env_steps,
                progress.elapsed_s(),
            )
            .clone();
        progress.show("ql", &row, cfg.episodes, "", false);
        let n = stats.episodes();
        validation.keep_best(
            cfg.validate_every,
            n,
            &table,
            Policy::QTable,
            quiet,
            &mut best,
        );
        checkpoint(n, stats.env_steps, &table);
    }
    if let Some(row) = stats.rows.last() {
        progress.show("ql", row, cfg.episodes, "", true);
    }
    let wall_s = progress.elapsed_s();
    let (chosen, best) = match best {
        Some((n, score, t)) => (t, Some((n, score))),
        None => (table.clone(), None),
    };
    TrainedQl {
        table: chosen,
        last: table,
        stats,
        best,
        interrupted,
        wall_s,
    }
}
