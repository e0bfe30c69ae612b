//! Deep Q-learning, the paper's Algorithm 2, with Table 2's settings as defaults.
//!
//! Two *lanes*, each an environment and half of every minibatch, advance in lockstep:
//!
//! 1. phase A, in parallel (one thread per lane): the lane computes the gradient of the TD
//!    loss on its 32 of the 64 transitions sampled last round (targets from the target
//!    network; with Double DQN the online network picks the next action), and steps its
//!    environment once with the online network, epsilon-greedy;
//! 2. phase B, on thread 0 alone: the two half gradients are added (in lane order), Adam
//!    steps, the target network is copied every `target_update` updates, both lanes'
//!    transitions enter the replay ring (lane 0 first), finished episodes are recorded and
//!    replaced, and the next minibatch is drawn.
//!
//! So every two environment steps make one update of 64, and the result does not depend
//! on the thread count or on timing: the same seed gives the same network, bit for bit
//! (`--threads 1` computes the same thing on one core).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Barrier, Mutex, RwLock};

use floe_policy::Policy;
use floe_policy::file::{LoadedPolicy, TrainingInfo};
use floe_policy::mlp::Mlp;
use floe_policy::train::{Adam, BATCH, Loss, Workspace, td_grad};
use serde_json::{Map, Value, json};
use sim::env::Env;
use sim::episode::Outcome;
use sim::observation::OBS_LEN;
use sim::robot::N_ACTIONS;

use crate::episodes::Mix;
use crate::replay::{Replay, Transition};
use crate::run::{Progress, Score, Stats, Validation};
use crate::shaping::{Shaper, Shaping};
use sim::rng::SeedableRng;

use crate::{SplitMix64, below, epsilon, mix, unit};

const LANES: usize = 2;
const HALF: usize = BATCH / LANES;

/// The DQN's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DqnConfig {
    pub episodes: u64,
    pub seed: u64,
    pub gamma: f32,
    pub learning_rate: f32,
    /// Updates start once the replay holds this many transitions.
    pub train_start: usize,
    pub replay_capacity: usize,
    pub eps_start: f32,
    pub eps_decay: f32,
    pub eps_min: f32,
    /// Learner updates between copies of the online network into the target network.
    pub target_update: u64,
    pub loss: Loss,
    pub double: bool,
    /// Rewards are multiplied by this before learning (the policy is unchanged by it).
    pub reward_scale: f32,
    /// 1 or 2 threads (same result).
    pub threads: usize,
    /// Validate (and keep the best network) every this many episodes; 0: never.
    pub validate_every: u64,
    pub validation_seeds: usize,
    pub shaping: Shaping,
    /// Lockstep rounds (two environment steps each) per update: 1 is one update of 64
    /// every two environment steps.
    pub update_every: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            episodes: 3000,
            seed: 1,
            gamma: 0.99,
            learning_rate: 2.5e-4,
            train_start: 64,
            replay_capacity: 1_000_000,
            eps_start: 1.0,
            eps_decay: 0.99,
            eps_min: 0.05,
            target_update: 2000,
            loss: Loss::Huber,
            double: true,
            reward_scale: 0.1,
            threads: 2,
            validate_every: 100,
            validation_seeds: 6,
            shaping: Shaping::Geodesic,
            update_every: 1,
        }
    }
}

impl DqnConfig {
    /// The hyper-parameters for the policy file's header.
    pub fn hyperparameters(&self) -> Map<String, Value> {
        let v = json!({
            "gamma": self.gamma,
            "learning_rate": self.learning_rate,
            "optimizer": "adam",
            "batch": BATCH,
            "train_start": self.train_start,
            "replay_capacity": self.replay_capacity,
            "epsilon_start": self.eps_start,
            "epsilon_decay_per_episode": self.eps_decay,
            "epsilon_min": self.eps_min,
            "target_update_every_updates": self.target_update,
            "loss": self.loss.as_str(),
            "double_dqn": self.double,
            "reward_scale": self.reward_scale,
            "env_steps_per_update": LANES as u64 * self.update_every.max(1),
            "validate_every": self.validate_every,
            "validation_seeds": self.validation_seeds,
            "progress_shaping": self.shaping.as_str(),
        });
        v.as_object().cloned().unwrap_or_default()
    }
}

/// What a training run produced.
#[derive(Debug)]
pub struct Trained {
    /// The network to ship: the best validated one (or the last without validation).
    pub net: Mlp,
    /// The network at the end of training.
    pub last: Mlp,
    pub stats: Stats,
    pub updates: u64,
    pub best: Option<(u64, Score)>,
    pub interrupted: bool,
    pub wall_s: f64,
}

/// Checkpoint hook: called with (episodes done, env steps so far, current network) from
/// phase B after every episode.
pub type Checkpoint<'a> = &'a mut dyn FnMut(u64, u64, &Mlp);

struct Learner {
    online: Mlp,
    target: Mlp,
    adam: Adam,
    replay: Replay,
    batch: [usize; BATCH],
    has_batch: bool,
    updates: u64,
    gsum: Mlp,
}

struct Lane {
    env: Env,
    shaper: Shaper,
    label: String,
    obs: [f32; OBS_LEN],
    rng: SplitMix64,
    epsilon: f32,
    ep_return: f32,
    ep_steps: u64,
    pending: Option<Transition>,
    finished: Option<Outcome>,
    ws: Workspace<HALF>,
    ws_next: Workspace<HALF>,
    grads: Mlp,
    has_grad: bool,
    loss: f32,
}

fn argmax(q: &[f32; N_ACTIONS]) -> usize {
    let mut best = 0;
    for a in 1..N_ACTIONS {
        if q[a] > q[best] {
            best = a;
        }
    }
    best
}

fn phase_a(cfg: &DqnConfig, learner: &Learner, lane: &mut Lane, half: usize) {
    lane.has_grad = false;
    if learner.has_batch {
        let idx = &learner.batch[half * HALF..(half + 1) * HALF];
        let tr = |j: usize| learner.replay.get(idx[j]);
        lane.ws_next.load(|j| &tr(j).next_obs);
        let q_target = *lane.ws_next.forward(&learner.target);
        let q_online = if cfg.double {
            Some(*lane.ws_next.forward(&learner.online))
        } else {
            None
        };
        let mut targets = [0.0f32; HALF];
        let mut actions = [0usize; HALF];
        for j in 0..HALF {
            let t = tr(j);
            actions[j] = t.action as usize;
            let col: [f32; N_ACTIONS] = std::array::from_fn(|a| q_target[(a, j)]);
            let next = match &q_online {
                Some(q) => col[argmax(&std::array::from_fn(|a| q[(a, j)]))],
                None => col[argmax(&col)],
            };
            targets[j] = t.reward + if t.done { 0.0 } else { cfg.gamma * next };
        }
        lane.ws.load(|j| &tr(j).obs);
        lane.ws.forward(&learner.online);
        lane.grads.zero();
        lane.loss = td_grad(&mut lane.ws, &actions, &targets, cfg.loss, BATCH);
        lane.ws.backward(&learner.online, &mut lane.grads);
        lane.has_grad = true;
    }
    // Act.
    let action = if unit(&mut lane.rng) < lane.epsilon {
        below(&mut lane.rng, N_ACTIONS)
    } else {
        argmax(&learner.online.forward(&lane.obs))
    };
    let step = lane.env.step(action);
    lane.pending = Some(Transition {
        obs: lane.obs,
        next_obs: step.obs,
        reward: lane.shaper.reward(&lane.env, &step) * cfg.reward_scale,
        action: action as u8,
        done: step.done,
    });
    lane.ep_return += step.reward;
    lane.ep_steps += 1;
    lane.obs = step.obs;
    lane.finished = step.done.then_some(step.outcome);
}

/// Trains a DQN. `stop` (Ctrl-C) ends it early with what it has.
pub fn train(
    cfg: &DqnConfig,
    mix_: &mut Mix,
    validation: &Validation,
    stop: &AtomicBool,
    quiet: bool,
    checkpoint: Checkpoint<'_>,
) -> Trained {
    let net = Mlp::new_seeded(mix(cfg.seed, 0x0E7));
    let learner = RwLock::new(Learner {
        target: net.clone(),
        online: net,
        adam: Adam::new(cfg.learning_rate),
        replay: Replay::new(cfg.replay_capacity),
        batch: [0; BATCH],
        has_batch: false,
        updates: 0,
        gsum: Mlp::zeros(),
    });
    let mut next_episode = 0u64;
    let new_lane = |mix_: &mut Mix, l: usize, next_episode: &mut u64| {
        let spec = mix_.episode(cfg.seed, *next_episode);
        *next_episode += 1;
        let mut env = Env::new(spec.scenario);
        let obs = env.reset(spec.seed);
        let shaper = Shaper::new(cfg.shaping, spec.prepared.field.clone(), &env);
        Lane {
            env,
            shaper,
            label: spec.label,
            obs,
            rng: SplitMix64::seed_from_u64(mix(cfg.seed ^ 0xAC7, l as u64)),
            epsilon: cfg.eps_start,
            ep_return: 0.0,
            ep_steps: 0,
            pending: None,
            finished: None,
            ws: Workspace::new(),
            ws_next: Workspace::new(),
            grads: Mlp::zeros(),
            has_grad: false,
            loss: 0.0,
        }
    };
    let lanes: [Mutex<Lane>; LANES] =
        std::array::from_fn(|l| Mutex::new(new_lane(mix_, l, &mut next_episode)));
    let mut batch_rng = SplitMix64::seed_from_u64(mix(cfg.seed, 0xBA7C));
    let mut stats = Stats::default();
    let mut progress = Progress::new(quiet);
    let mut best: Option<(u64, Score, Mlp)> = None;
    let mut interrupted = false;
    let mut loss_ema = 0.0f32;
    let mut round = 0u64;
    let threads = cfg.threads.clamp(1, 2);
    let barrier = Barrier::new(threads);
    let done = AtomicBool::new(false);

    let mut phase_b = || -> bool {
        let mut guard = learner.write().unwrap_or_else(|e| e.into_inner());
        let l = &mut *guard;
        let mut ln: Vec<_> = lanes
            .iter()
            .map(|m| m.lock().unwrap_or_else(|e| e.into_inner()))
            .collect();
        if ln.iter().all(|x| x.has_grad) {
            l.gsum.copy_from(&ln[0].grads);
            l.gsum.add_assign(&ln[1].grads);
            l.adam.step(&mut l.online, &l.gsum);
            l.updates += 1;
            loss_ema = 0.999 * loss_ema + 0.001 * (ln[0].loss + ln[1].loss);
            if l.updates.is_multiple_of(cfg.target_update.max(1)) {
                l.target.copy_from(&l.online);
            }
        }
        for (i, lane) in ln.iter_mut().enumerate() {
            if let Some(t) = lane.pending.take() {
                l.replay.push(t);
                stats.env_steps += 1;
            }
            if let Some(outcome) = lane.finished.take() {
                let wall = progress.elapsed_s();
                let row = stats
                    .record(
                        &lane.label,
                        outcome,
                        lane.ep_steps,
                        lane.ep_return,
                        lane.epsilon,
                        l.updates,
                        wall,
                    )
                    .clone();
                let extra = format!("  loss {loss_ema:.4}  updates {}", l.updates);
                progress.show("dqn", &row, cfg.episodes, &extra, false);
                let mut fresh = new_lane(mix_, i, &mut next_episode);
                fresh.rng = lane.rng.clone();
                fresh.epsilon =
                    epsilon(cfg.eps_start, cfg.eps_decay, cfg.eps_min, stats.episodes());
                // Keep the lane's buffers; replace the episode.
                lane.env = fresh.env;
                lane.shaper = fresh.shaper;
                lane.label = fresh.label;
                lane.obs = fresh.obs;
                lane.epsilon = fresh.epsilon;
                lane.ep_return = 0.0;
                lane.ep_steps = 0;
                let n = stats.episodes();
                validation.keep_best(
                    cfg.validate_every,
                    n,
                    &l.online,
                    Policy::Dqn,
                    quiet,
                    &mut best,
                );
                checkpoint(n, stats.env_steps, &l.online);
            }
        }
        round += 1;
        l.has_batch = false;
        if l.replay.len() >= cfg.train_start.max(1) && round.is_multiple_of(cfg.update_every.max(1))
        {
            for k in 0..BATCH {
                l.batch[k] = below(&mut batch_rng, l.replay.len());
            }
            l.has_batch = true;
        }
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            return true;
        }
        stats.episodes() >= cfg.episodes
    };

    std::thread::scope(|s| {
        if threads == 2 {
            s.spawn(|| {
                loop {
                    {
                        let l = learner.read().unwrap_or_else(|e| e.into_inner());
                        let mut lane = lanes[1].lock().unwrap_or_else(|e| e.into_inner());
                        phase_a(cfg, &l, &mut lane, 1);
                    }
                    barrier.wait();
                    barrier.wait();
                    if done.load(Ordering::Acquire) {
                        break;
                    }
                }
            });
        }
        loop {
            {
                let l = learner.read().unwrap_or_else(|e| e.into_inner());
                for (i, lane) in lanes
                    .iter()
                    .enumerate()
                    .take(if threads == 2 { 1 } else { LANES })
                {
                    let mut lane = lane.lock().unwrap_or_else(|e| e.into_inner());
                    phase_a(cfg, &l, &mut lane, i);
                }
            }
            barrier.wait();
            let finished = phase_b();
            done.store(finished, Ordering::Release);
            barrier.wait();
            if finished {
                break;
            }
        }
    });
    let wall_s = progress.elapsed_s();
    let l = learner.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(row) = stats.rows.last() {
        progress.show("dqn", row, cfg.episodes, "", true);
    }
    let (net, best) = match best {
        Some((n, score, net)) => (net, Some((n, score))),
        None => (l.online.clone(), None),
    };
    Trained {
        net,
        last: l.online,
        stats,
        updates: l.updates,
        best,
        interrupted,
        wall_s,
    }
}

/// The training info for the policy file's header.
pub fn training_info(cfg: &DqnConfig, mix_: &Mix, t: &Trained) -> TrainingInfo {
    TrainingInfo {
        seed: cfg.seed,
        episodes: t.stats.episodes(),
        env_steps: t.stats.env_steps,
        scenarios: mix_.names().to_vec(),
    }
}

/// The file for a trained DQN.
pub fn loaded(t: &Trained) -> LoadedPolicy {
    LoadedPolicy::Dqn(t.net.clone())
}
