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

use floe_policy::mlp::Mlp;
use floe_policy::train::{Adam, BATCH, Loss, Workspace, td_grad};
use serde_json::{Map, Value, json};
use sim::env::Env;
use sim::episode::Outcome;
use sim::observation::OBS_LEN;
use sim::robot::N_ACTIONS;

use crate::episodes::EpisodeSpec;
use crate::replay::{Replay, Transition};
use crate::shaping::{Shaper, Shaping};
use sim::rng::SeedableRng;

use crate::trainer::{Algorithm, Finished, LoopConfig, Session};
use crate::{SplitMix64, below, mix, unit};

const LANES: usize = 2;
const HALF: usize = BATCH / LANES;

/// The DQN's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct DqnConfig {
    /// Episodes, seed, epsilon schedule and validation period: the shared loop's part.
    pub schedule: LoopConfig,
    pub gamma: f32,
    pub learning_rate: f32,
    /// Updates start once the replay holds this many transitions.
    pub train_start: usize,
    pub replay_capacity: usize,
    /// Learner updates between copies of the online network into the target network.
    pub target_update: u64,
    pub loss: Loss,
    pub double: bool,
    /// Rewards are multiplied by this before learning (the policy is unchanged by it).
    pub reward_scale: f32,
    /// 1 or 2 threads (same result).
    pub threads: usize,
    pub validation_seeds: usize,
    pub shaping: Shaping,
    /// Lockstep rounds (two environment steps each) per update: 1 is one update of 64
    /// every two environment steps.
    pub update_every: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            schedule: LoopConfig {
                episodes: 3000,
                seed: 1,
                eps_start: 1.0,
                eps_decay: 0.99,
                eps_min: 0.05,
                validate_every: 100,
            },
            gamma: 0.99,
            learning_rate: 2.5e-4,
            train_start: 64,
            replay_capacity: 1_000_000,
            target_update: 2000,
            loss: Loss::Huber,
            double: true,
            reward_scale: 0.1,
            threads: 2,
            validation_seeds: 6,
            shaping: Shaping::Geodesic,
            update_every: 1,
        }
    }
}

impl DqnConfig {
    /// The hyper-parameters for the policy file's header.
    pub fn hyperparameters(&self) -> Map<String, Value> {
        self.schedule.hyperparameters(json!({
            "gamma": self.gamma,
            "learning_rate": self.learning_rate,
            "optimizer": "adam",
            "batch": BATCH,
            "train_start": self.train_start,
            "replay_capacity": self.replay_capacity,
            "target_update_every_updates": self.target_update,
            "loss": self.loss.as_str(),
            "double_dqn": self.double,
            "reward_scale": self.reward_scale,
            "env_steps_per_update": LANES as u64 * self.update_every.max(1),
            "validation_seeds": self.validation_seeds,
            "progress_shaping": self.shaping.as_str(),
        }))
    }
}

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

/// Deep Q-learning as an [`Algorithm`] of the shared loop: two lanes, phase A in
/// [`Algorithm::act`], phase B in [`Algorithm::update`].
pub struct Dqn<'c> {
    cfg: &'c DqnConfig,
    learner: Learner,
    /// Created by the first [`Algorithm::begin`] of each lane; kept (with its buffers and
    /// its exploration stream) from episode to episode.
    lanes: Vec<Lane>,
    batch_rng: SplitMix64,
    loss_ema: f32,
    round: u64,
}

impl<'c> Dqn<'c> {
    /// A fresh learner: the online and target networks seeded from `cfg.schedule.seed`.
    pub fn new(cfg: &'c DqnConfig) -> Self {
        let net = Mlp::new_seeded(mix(cfg.schedule.seed, 0x0E7));
        Self {
            cfg,
            learner: Learner {
                target: net.clone(),
                online: net,
                adam: Adam::new(cfg.learning_rate),
                replay: Replay::new(cfg.replay_capacity),
                batch: [0; BATCH],
                has_batch: false,
                updates: 0,
                gsum: Mlp::zeros(),
            },
            lanes: Vec::with_capacity(LANES),
            batch_rng: SplitMix64::seed_from_u64(mix(cfg.schedule.seed, 0xBA7C)),
            loss_ema: 0.0,
            round: 0,
        }
    }
}

impl Algorithm for Dqn<'_> {
    type Policy = Mlp;
    const NAME: &'static str = "dqn";
    const LANES: usize = LANES;

    fn begin(&mut self, lane: usize, spec: EpisodeSpec, epsilon: f32) {
        let mut env = Env::new(spec.scenario);
        let obs = env.reset(spec.seed);
        let shaper = Shaper::new(self.cfg.shaping, spec.prepared.field.clone(), &env);
        if let Some(l) = self.lanes.get_mut(lane) {
            // Keep the lane's buffers and stream; replace the episode.
            l.env = env;
            l.shaper = shaper;
            l.label = spec.label;
            l.obs = obs;
            l.epsilon = epsilon;
            l.ep_return = 0.0;
            l.ep_steps = 0;
            return;
        }
        self.lanes.push(Lane {
            env,
            shaper,
            label: spec.label,
            obs,
            rng: SplitMix64::seed_from_u64(mix(self.cfg.schedule.seed ^ 0xAC7, lane as u64)),
            epsilon,
            ep_return: 0.0,
            ep_steps: 0,
            pending: None,
            finished: None,
            ws: Workspace::new(),
            ws_next: Workspace::new(),
            grads: Mlp::zeros(),
            has_grad: false,
            loss: 0.0,
        });
    }

    /// Phase A: every lane's half gradient and step, lane 1 on a second thread with
    /// `threads: 2` (the same numbers either way).
    fn act(&mut self) {
        let (cfg, learner) = (self.cfg, &self.learner);
        match self.lanes.as_mut_slice() {
            [a, b] if cfg.threads >= 2 => std::thread::scope(|s| {
                s.spawn(|| phase_a(cfg, learner, b, 1));
                phase_a(cfg, learner, a, 0);
            }),
            lanes => {
                for (i, lane) in lanes.iter_mut().enumerate() {
                    phase_a(cfg, learner, lane, i);
                }
            }
        }
    }

    /// Phase B.
    fn update(&mut self, session: &mut Session<'_, Mlp>) {
        let cfg = self.cfg;
        let l = &mut self.learner;
        if self.lanes.len() == LANES && self.lanes.iter().all(|x| x.has_grad) {
            l.gsum.copy_from(&self.lanes[0].grads);
            l.gsum.add_assign(&self.lanes[1].grads);
            l.adam.step(&mut l.online, &l.gsum);
            l.updates += 1;
            self.loss_ema =
                0.999 * self.loss_ema + 0.001 * (self.lanes[0].loss + self.lanes[1].loss);
            if l.updates.is_multiple_of(cfg.target_update.max(1)) {
                l.target.copy_from(&l.online);
            }
        }
        for i in 0..self.lanes.len() {
            let l = &mut self.learner;
            let lane = &mut self.lanes[i];
            if let Some(t) = lane.pending.take() {
                l.replay.push(t);
                session.count_steps(1);
            }
            if let Some(outcome) = lane.finished.take() {
                let extra = format!("  loss {:.4}  updates {}", self.loss_ema, l.updates);
                let finished = Finished {
                    label: &lane.label,
                    outcome,
                    steps: lane.ep_steps,
                    episode_return: lane.ep_return,
                    epsilon: lane.epsilon,
                };
                session.finish(finished, l.updates, &l.online, &extra);
                if let Some((spec, eps)) = session.next_episode() {
                    self.begin(i, spec, eps);
                }
            }
        }
        let l = &mut self.learner;
        self.round += 1;
        l.has_batch = false;
        if l.replay.len() >= cfg.train_start.max(1)
            && self.round.is_multiple_of(cfg.update_every.max(1))
        {
            for k in 0..BATCH {
                l.batch[k] = below(&mut self.batch_rng, l.replay.len());
            }
            l.has_batch = true;
        }
    }

    fn policy(&self) -> &Mlp {
        &self.learner.online
    }

    fn updates(&self) -> u64 {
        self.learner.updates
    }
}
