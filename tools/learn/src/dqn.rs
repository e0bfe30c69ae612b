//! Deep Q-learning, the paper's Algorithm 2 (its network, actions, observation, batch and
//! gamma), with a learner made to be fast and reproducible: several environments, n-step
//! returns, Double DQN targets, and two threads that compute the same numbers as one.
//!
//! The environments are split into two *halves*, each with half of every minibatch.
//! Every *round*:
//!
//! 1. phase A, in parallel (one thread per half): the half computes the gradient of the TD
//!    loss on its 32 of the 64 transitions drawn last round (targets from the target
//!    network, the online network picking the next action), and steps each of its
//!    environments once with the online network, epsilon-greedy;
//! 2. phase B: Adam steps on the sum of the two half gradients (added in half order, as
//!    they are read), the second thread taking layer 2's weights (4,096 of the 6,341
//!    parameters) while thread 0 steps the other layers and files the round's transitions
//!    into the replay ring (environment order); then, on thread 0 alone, the target network
//!    is copied every `target_update` updates, finished episodes are recorded and
//!    replaced, and the next minibatch is drawn.
//!
//! So `envs` environment steps make one update of 64 (with `update_every` 1), and the
//! result does not depend on the thread count or on timing: the same seed gives the same
//! network, bit for bit (`--threads 1` computes the same thing on one core): every
//! parameter's Adam update depends on its own gradient and moments alone. The second
//! thread lives for the whole run: the half it works on and a handle to the shared
//! networks and replay go to it and come back every round, and so do the boxes of layer 2
//! (moves, no copies), so phase B owns everything again.
//!
//! An environment's transitions carry *n-step returns*: from the observation at step t,
//! the discounted rewards of steps t..t+n and the observation at t+n, whose value is
//! discounted by `gamma^n` (fewer steps, and no bootstrap, when the episode ends first).
//!
//! The *trainer's shield* (off by default, [`TrainShield`]) replaces a choice whose
//! trajectory would meet an obstacle, as the deployed shield does, before the environment
//! steps; with a penalty the replaced choice is also filed as a terminal transition. It
//! runs in phase A, in each half's own environments, so it changes nothing of the above.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::thread::JoinHandle;

use floe_policy::mlp::{HiddenWeights, Mlp};
use floe_policy::shield::{ShieldParams, choose};
use floe_policy::train::{Adam, AdamStep, BATCH, Loss, Workspace, slices, slices_mut, td_grad};
use serde_json::{Map, Value, json};
use sim::env::Env;
use sim::episode::Outcome;
use sim::observation::OBS_LEN;
use sim::robot::N_ACTIONS;
use sim::trajectory::{HORIZON_S, Trajectories};

use crate::episodes::EpisodeSpec;
use crate::replay::{Replay, Transition};
use crate::shaping::{Shaper, Shaping};
use sim::rng::SeedableRng;

use crate::trainer::{Algorithm, Finished, LoopConfig, Session};
use crate::{SplitMix64, below, mix, unit};

const HALVES: usize = 2;
const HALF: usize = BATCH / HALVES;

/// The trainer's shield's trajectories are sampled every 0.1 s, as SLAM-lite's are.
const TRAJECTORY_STEP_S: f32 = 0.1;
/// The trainer's shield tests every third sample pose (0.3 s apart) and the last one: a
/// third of the cost, at the price that a thin wall end or a person's edge can fall
/// between two tested poses of a hard turn.
const SHIELD_STRIDE: usize = 3;

/// The most environments (`--envs`) and the longest n-step return (`--n-step`).
pub const MAX_ENVS: usize = 64;
pub const MAX_N_STEP: usize = 16;

/// Which of the learner's choices the trainer's shield may replace (see
/// [`DqnConfig::shield`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrainShield {
    /// None: the network learns without a shield (the deployed shield is still on in
    /// validation and evaluation).
    Off,
    /// Only the exploring (random) choices, so that exploration seldom ends an episode in
    /// a wall; the network's own choices still meet their outcome. A replaced random
    /// choice becomes the network's best free one.
    Explore,
    /// Every choice, as deployed.
    All,
}

impl TrainShield {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Explore => "explore",
            Self::All => "all",
        }
    }

    /// Whether a choice (`explore`: a random one) may be replaced.
    pub fn replaces(self, explore: bool) -> bool {
        match self {
            Self::Off => false,
            Self::Explore => explore,
            Self::All => true,
        }
    }
}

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
    /// Rounds (one step of every environment each) per update.
    pub update_every: u64,
    /// Environments stepping together, an even number in `2..=MAX_ENVS`.
    pub envs: usize,
    /// Steps in each return, `1..=MAX_N_STEP` (1: the paper's one-step target).
    pub n_step: usize,
    /// The learning rate falls linearly with the finished episodes to this fraction of
    /// `learning_rate` at the last one (1: constant, the paper's).
    pub lr_final: f32,
    /// The validated and shipped network is an exponential moving average of the online
    /// network's weights, updated by this fraction every update (0: the online network
    /// itself, the paper's).
    pub average: f32,
    /// The trainer's shield: which chosen actions whose trajectory would meet an obstacle
    /// (the simulator's ground truth, [`sim::world::World::blocked_actions`]) are replaced
    /// as the deployed shield replaces them, the replacement being what the environment
    /// steps and the replay files.
    pub shield: TrainShield,
    /// How far ahead the trainer's shield looks, seconds (the deployed shield: 3 s).
    pub shield_horizon_s: f32,
    /// With the trainer's shield: a replaced choice is also filed as a terminal transition
    /// with this penalty (200 is a collision's; 0: not filed).
    pub shield_penalty: f32,
}

impl Default for DqnConfig {
    fn default() -> Self {
        Self {
            schedule: LoopConfig {
                episodes: 6000,
                seed: 1,
                eps_start: 1.0,
                eps_decay: 0.998,
                eps_min: 0.05,
                validate_every: 500,
                validate_from: 4000,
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
            envs: 16,
            n_step: 5,
            lr_final: 0.1,
            average: 0.0,
            shield: TrainShield::Off,
            shield_horizon_s: HORIZON_S,
            shield_penalty: 0.0,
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
            "envs": self.envs,
            "n_step": self.n_step,
            "learning_rate_final_fraction": self.lr_final,
            "weight_average_rate": self.average,
            "env_steps_per_update": self.envs as u64 * self.update_every.max(1),
            "validation_seeds": self.validation_seeds,
            "progress_shaping": self.shaping.as_str(),
            "training_shield": self.shield.as_str(),
            "training_shield_horizon_s": self.shield_horizon_s,
            "training_shield_penalty": self.shield_penalty,
        }))
    }

    /// The learning rate after `done` of the run's episodes.
    pub fn learning_rate_at(&self, done: u64) -> f32 {
        let total = self.schedule.episodes.max(1) as f32;
        let progress = (done as f32 / total).clamp(0.0, 1.0);
        self.learning_rate * (1.0 - progress * (1.0 - self.lr_final))
    }

    fn envs_per_half(&self) -> usize {
        (self.envs / HALVES).clamp(1, MAX_ENVS / HALVES)
    }
}

/// What both threads read in phase A and thread 0 alone changes in phase B.
struct Shared {
    online: Mlp,
    target: Mlp,
    replay: Replay,
    batch: [usize; BATCH],
    has_batch: bool,
    /// The five actions' trajectories, for the trainer's shield.
    trajectories: Trajectories,
}

/// The last `n` steps of an environment whose return is not complete yet.
struct NStep {
    /// Steps in a return, `1..=MAX_N_STEP`.
    n: usize,
    gamma: f32,
    /// (observation, action, learner's reward), oldest first; at most `n` long.
    steps: VecDeque<([f32; OBS_LEN], u8, f32)>,
}

impl NStep {
    fn new(n: usize, gamma: f32) -> Self {
        let n = n.clamp(1, MAX_N_STEP);
        Self {
            n,
            gamma,
            steps: VecDeque::with_capacity(n + 1),
        }
    }

    /// Files a step that led to `next` (terminal if `done`) and emits the transitions it
    /// completes, oldest first: one once `n` steps are pending, all of them at the end.
    fn push(
        &mut self,
        step: ([f32; OBS_LEN], u8, f32),
        next: &[f32; OBS_LEN],
        done: bool,
        out: &mut Vec<Transition>,
    ) {
        self.steps.push_back(step);
        while !self.steps.is_empty() && (done || self.steps.len() >= self.n) {
            let mut ret = 0.0f32;
            let mut discount = 1.0f32;
            for (_, _, r) in &self.steps {
                ret += discount * r;
                discount *= self.gamma;
            }
            if let Some((obs, action, _)) = self.steps.pop_front() {
                out.push(Transition {
                    obs,
                    next_obs: *next,
                    reward: ret,
                    discount: if done { 0.0 } else { discount },
                    action,
                });
            }
        }
    }
}

/// One environment and its episode.
struct Slot {
    env: Env,
    shaper: Shaper,
    label: String,
    obs: [f32; OBS_LEN],
    rng: SplitMix64,
    epsilon: f32,
    ep_return: f32,
    ep_steps: u64,
    nstep: NStep,
    /// Transitions completed by this round's step, for the replay.
    out: Vec<Transition>,
    /// Whether the slot has stepped this round (it has an episode).
    stepped: bool,
    finished: Option<Outcome>,
}

/// The environments and the minibatch half one thread works on.
struct Half {
    index: usize,
    slots: Vec<Slot>,
    ws: Workspace<HALF>,
    ws_next: Workspace<HALF>,
    grads: Mlp,
    has_grad: bool,
    loss: f32,
    /// Choices the trainer's shield replaced in this half's environments.
    replaced: u64,
}

impl Half {
    fn new(index: usize) -> Self {
        Self {
            index,
            slots: Vec::new(),
            ws: Workspace::new(),
            ws_next: Workspace::new(),
            grads: Mlp::zeros(),
            has_grad: false,
            loss: 0.0,
            replaced: 0,
        }
    }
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

/// Phase A for one half: its half gradient, then one step of each of its environments.
fn phase_a(cfg: &DqnConfig, shared: &Shared, half: &mut Half) {
    half.has_grad = false;
    if shared.has_batch {
        let idx = &shared.batch[half.index * HALF..(half.index + 1) * HALF];
        let tr = |j: usize| shared.replay.get(idx[j]);
        half.ws_next.load(|j| &tr(j).next_obs);
        let q_target = *half.ws_next.forward(&shared.target);
        let q_online = if cfg.double {
            Some(*half.ws_next.forward(&shared.online))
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
            targets[j] = t.reward + t.discount * next;
        }
        half.ws.load(|j| &tr(j).obs);
        half.ws.forward(&shared.online);
        half.grads.zero();
        half.loss = td_grad(&mut half.ws, &actions, &targets, cfg.loss, BATCH);
        half.ws.backward(&shared.online, &mut half.grads);
        half.has_grad = true;
    }
    for slot in &mut half.slots {
        slot.stepped = false;
        if slot.finished.is_some() {
            continue; // no next episode: the run is ending
        }
        let explore = unit(&mut slot.rng) < slot.epsilon;
        let mut scores = None;
        let mut penalised = None;
        let mut action = if explore {
            below(&mut slot.rng, N_ACTIONS)
        } else {
            let q = shared.online.forward(&slot.obs);
            scores = Some(q);
            argmax(&q)
        };
        if cfg.shield.replaces(explore) {
            let blocked = slot
                .env
                .world()
                .blocked_actions(&shared.trajectories, SHIELD_STRIDE);
            if blocked & (1 << action) != 0 {
                half.replaced += 1;
                if cfg.shield_penalty > 0.0 {
                    // The choice is filed as if it had ended the episode with the penalty
                    // (no bootstrap): the network learns to need the shield less.
                    penalised = Some(Transition {
                        obs: slot.obs,
                        next_obs: slot.obs,
                        reward: -cfg.shield_penalty * cfg.reward_scale,
                        discount: 0.0,
                        action: action as u8,
                    });
                }
                // With every action blocked, the priorities all tie at 1 and `choose` takes
                // the best-scoring action: the ground truth has no degrees of occupancy to
                // find the deployed shield's least bad sweep by. That choice still counts
                // as replaced (and is penalised).
                let q = scores.unwrap_or_else(|| shared.online.forward(&slot.obs));
                let priority =
                    std::array::from_fn(|a| f32::from(u8::from(blocked & (1 << a) != 0)));
                action = choose(&q, &priority, Some(ShieldParams::default())).0;
            }
        }
        let step = slot.env.step(action);
        let reward = slot.shaper.reward(&slot.env, &step) * cfg.reward_scale;
        slot.out.clear();
        let filed = (slot.obs, action as u8, reward);
        slot.nstep.push(filed, &step.obs, step.done, &mut slot.out);
        if let Some(t) = penalised {
            // after the step's own transitions, in the same order on one or two threads
            slot.out.push(t);
        }
        slot.ep_return += step.reward;
        slot.ep_steps += 1;
        slot.obs = step.obs;
        slot.stepped = true;
        slot.finished = step.done.then_some(step.outcome);
    }
}

/// Adam's step on layer 2's weights (4,096 of the 6,341 parameters), which the second thread
/// takes in phase B while thread 0 steps the other layers and files the round's transitions.
/// Its boxes trade places with the networks' own (pointer swaps, nothing is copied):
/// [`Layer2::exchange`] before the hand-over and again after it.
struct Layer2 {
    step: Option<AdamStep>,
    weights: Box<HiddenWeights>,
    m: Box<HiddenWeights>,
    v: Box<HiddenWeights>,
    grads: [Box<HiddenWeights>; HALVES],
}

impl Layer2 {
    fn new() -> Self {
        let zeros = || Box::new(HiddenWeights::zeros());
        Self {
            step: None,
            weights: zeros(),
            m: zeros(),
            v: zeros(),
            grads: [zeros(), zeros()],
        }
    }

    /// Swaps layer 2 of the online network, of Adam's moments and of the halves' gradients
    /// with the job's boxes.
    fn exchange(&mut self, online: &mut Mlp, adam: &mut Adam, halves: &mut [Box<Half>; HALVES]) {
        let (m, v) = adam.moments_mut();
        std::mem::swap(&mut self.weights, &mut online.w2);
        std::mem::swap(&mut self.m, &mut m.w2);
        std::mem::swap(&mut self.v, &mut v.w2);
        for (mine, half) in self.grads.iter_mut().zip(halves) {
            std::mem::swap(mine, &mut half.grads.w2);
        }
    }

    fn apply(&mut self) {
        if let Some(step) = self.step.take() {
            let [g0, g1] = &self.grads;
            let (p, m, v) = (&mut self.weights, &mut self.m, &mut self.v);
            apply_summed(
                step,
                p.as_mut_slice(),
                m.as_mut_slice(),
                v.as_mut_slice(),
                g0.as_slice(),
                g1.as_slice(),
            );
        }
    }
}

/// Where layer 2's weights are among [`slices`].
const LAYER2_SLICE: usize = 2;

/// Adam's `step` on parameters `p` with the gradient `g0 + g1` (the halves' sum, in half
/// order: the same numbers as summing into a buffer first).
fn apply_summed(
    step: AdamStep,
    p: &mut [f32],
    m: &mut [f32],
    v: &mut [f32],
    g0: &[f32],
    g1: &[f32],
) {
    let n = p.len();
    let (g0, g1) = (&g0[..n], &g1[..n]);
    step.apply(p, m, v, |k| g0[k] + g1[k]);
}

/// Adam's `step` on every layer of `online` but, with `skip_layer2`, layer 2's weights.
fn adam_layers(
    step: AdamStep,
    online: &mut Mlp,
    adam: &mut Adam,
    grads: [&Mlp; HALVES],
    skip_layer2: bool,
) {
    let (m, v) = adam.moments_mut();
    let layers = slices_mut(online)
        .into_iter()
        .zip(slices_mut(m))
        .zip(slices_mut(v))
        .zip(slices(grads[0]).into_iter().zip(slices(grads[1])));
    for (i, (((p, m), v), (g0, g1))) in layers.enumerate() {
        if !(skip_layer2 && i == LAYER2_SLICE) {
            apply_summed(step, p, m, v, g0, g1);
        }
    }
}

/// What the second thread is given: a half for phase A (with a handle on the shared state),
/// or layer 2's share of phase B.
enum Job {
    PhaseA(Box<Half>, Arc<Shared>),
    Layer2(Box<Layer2>),
}

/// What the second thread gives back (having dropped its handle on the shared state, so
/// that phase B owns it).
enum Done {
    PhaseA(Box<Half>),
    Layer2(Box<Layer2>),
}

/// The second thread: phase A's half 1, and layer 2 of Adam's step in phase B.
struct Worker {
    to: Option<SyncSender<Job>>,
    from: Receiver<Done>,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    fn spawn(cfg: DqnConfig) -> Self {
        let (to, inbox) = sync_channel::<Job>(1);
        let (outbox, from) = sync_channel::<Done>(1);
        let thread = std::thread::Builder::new()
            .name("dqn-worker".into())
            .spawn(move || {
                while let Ok(job) = recv_spinning(&inbox) {
                    let done = match job {
                        Job::PhaseA(mut half, shared) => {
                            phase_a(&cfg, &shared, &mut half);
                            drop(shared);
                            Done::PhaseA(half)
                        }
                        Job::Layer2(mut layer2) => {
                            layer2.apply();
                            Done::Layer2(layer2)
                        }
                    };
                    if outbox.send(done).is_err() {
                        break;
                    }
                }
            })
            .ok();
        Self {
            to: Some(to),
            from,
            thread,
        }
    }

    /// Hands `job` over and waits for it to come back (while the caller's `meanwhile`
    /// runs), or `None` if the thread is gone.
    fn run<R>(&self, job: Job, meanwhile: impl FnOnce() -> R) -> Option<(Done, R)> {
        let sent = self.to.as_ref().map(|to| to.send(job));
        let r = meanwhile();
        match (sent, recv_spinning(&self.from)) {
            (Some(Ok(())), Ok(done)) => Some((done, r)),
            _ => None,
        }
    }

    /// Whether the thread was started.
    fn is_running(&self) -> bool {
        self.thread.is_some()
    }
}

/// Receives, polling for up to about a millisecond before blocking. Blocking at once
/// costs a wake-up per hand-over, and on a virtual machine waking an idle vCPU can take
/// as long as the half round itself; the other side's part of a round is much shorter
/// than the spin (phase B, or the other half), and a long pause (a validation) ends up
/// blocking.
fn recv_spinning<T>(rx: &Receiver<T>) -> Result<T, std::sync::mpsc::RecvError> {
    let start = std::time::Instant::now();
    loop {
        match rx.try_recv() {
            Ok(v) => return Ok(v),
            Err(TryRecvError::Disconnected) => return Err(std::sync::mpsc::RecvError),
            Err(TryRecvError::Empty) if start.elapsed() < SPIN => std::hint::spin_loop(),
            Err(TryRecvError::Empty) => return rx.recv(),
        }
    }
}

/// How long [`recv_spinning`] polls.
const SPIN: std::time::Duration = std::time::Duration::from_millis(1);

impl Drop for Worker {
    fn drop(&mut self) {
        self.to = None; // ends the worker's loop
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Thread 0's first part of phase B: Adam's `step` (if any) on the online network, but layer
/// 2's weights with `skip_layer2` (the second thread has them), and the round's transitions
/// into the replay ring (environment order), which needs no network.
fn step_and_file(
    step: Option<AdamStep>,
    shared: &mut Shared,
    adam: &mut Adam,
    halves: &mut [Box<Half>; HALVES],
    skip_layer2: bool,
) {
    if let Some(step) = step {
        let grads = [&halves[0].grads, &halves[1].grads];
        adam_layers(step, &mut shared.online, adam, grads, skip_layer2);
    }
    for slot in halves.iter_mut().flat_map(|h| h.slots.iter_mut()) {
        if slot.stepped {
            for t in slot.out.drain(..) {
                shared.replay.push(t);
            }
        }
    }
}

/// The network validated and shipped: the weights' moving average with `average > 0`,
/// else the online network.
fn shipped<'a>(cfg: &DqnConfig, averaged: &'a Mlp, online: &'a Mlp) -> &'a Mlp {
    if cfg.average > 0.0 { averaged } else { online }
}

/// Deep Q-learning as an [`Algorithm`] of the shared loop: phase A in
/// [`Algorithm::act`], phase B in [`Algorithm::update`].
pub struct Dqn<'c> {
    cfg: &'c DqnConfig,
    shared: Arc<Shared>,
    adam: Adam,
    /// The moving average of the online network (with `average > 0`).
    averaged: Mlp,
    updates: u64,
    halves: [Box<Half>; HALVES],
    /// Stands in for half 1 while the worker has it (allocated once).
    placeholder: Option<Box<Half>>,
    /// Layer 2's share of Adam's step, for the worker (allocated once).
    layer2: Option<Box<Layer2>>,
    worker: Option<Worker>,
    batch_rng: SplitMix64,
    loss_ema: f32,
    round: u64,
}

impl<'c> Dqn<'c> {
    /// Choices the trainer's shield has replaced so far (0 with it off).
    pub fn shield_replacements(&self) -> u64 {
        self.halves.iter().map(|h| h.replaced).sum()
    }

    /// A fresh learner: the online and target networks seeded from `cfg.schedule.seed`.
    pub fn new(cfg: &'c DqnConfig) -> Self {
        let net = Mlp::new_seeded(mix(cfg.schedule.seed, 0x0E7));
        let averaged = net.clone();
        Self {
            cfg,
            shared: Arc::new(Shared {
                target: net.clone(),
                online: net,
                replay: Replay::new(cfg.replay_capacity),
                batch: [0; BATCH],
                has_batch: false,
                trajectories: Trajectories::new(cfg.shield_horizon_s, TRAJECTORY_STEP_S),
            }),
            adam: Adam::new(cfg.learning_rate),
            averaged,
            updates: 0,
            halves: [Box::new(Half::new(0)), Box::new(Half::new(1))],
            placeholder: (cfg.threads >= 2).then(|| Box::new(Half::new(1))),
            layer2: (cfg.threads >= 2).then(|| Box::new(Layer2::new())),
            worker: (cfg.threads >= 2).then(|| Worker::spawn(cfg.clone())),
            batch_rng: SplitMix64::seed_from_u64(mix(cfg.schedule.seed, 0xBA7C)),
            loss_ema: 0.0,
            round: 0,
        }
    }
}

impl Algorithm for Dqn<'_> {
    type Policy = Mlp;
    const NAME: &'static str = "dqn";

    fn lanes(&self) -> usize {
        self.cfg.envs_per_half() * HALVES
    }

    fn begin(&mut self, lane: usize, spec: EpisodeSpec, epsilon: f32) {
        let per_half = self.cfg.envs_per_half();
        let (h, k) = (lane / per_half, lane % per_half);
        let mut env = Env::new(spec.scenario);
        let obs = env.reset(spec.seed);
        let shaper = Shaper::new(self.cfg.shaping, spec.prepared.field.clone(), &env);
        let half = &mut self.halves[h.min(HALVES - 1)];
        if let Some(s) = half.slots.get_mut(k) {
            // Keep the slot's buffers and stream; replace the episode.
            s.env = env;
            s.shaper = shaper;
            s.label = spec.label;
            s.obs = obs;
            s.epsilon = epsilon;
            s.ep_return = 0.0;
            s.ep_steps = 0;
            s.finished = None;
            return;
        }
        let nstep = NStep::new(self.cfg.n_step, self.cfg.gamma);
        half.slots.push(Slot {
            env,
            shaper,
            label: spec.label,
            obs,
            // Lanes 0 and 1 keep the streams of the two-lane learner before `--envs`.
            rng: SplitMix64::seed_from_u64(mix(self.cfg.schedule.seed ^ 0xAC7, lane as u64)),
            epsilon,
            ep_return: 0.0,
            ep_steps: 0,
            out: Vec::with_capacity(nstep.n),
            nstep,
            stepped: false,
            finished: None,
        });
    }

    /// Phase A: both halves' gradients and steps, half 1 on the second thread with
    /// `threads: 2` (the same numbers either way).
    fn act(&mut self) {
        let cfg = self.cfg;
        let [h0, h1] = &mut self.halves;
        match (&self.worker, self.placeholder.take()) {
            (Some(w), Some(stand_in)) if w.is_running() => {
                let sent = std::mem::replace(h1, stand_in);
                let shared = &self.shared;
                match w.run(Job::PhaseA(sent, shared.clone()), || {
                    phase_a(cfg, shared, h0)
                }) {
                    Some((Done::PhaseA(back), ())) => {
                        self.placeholder = Some(std::mem::replace(h1, back));
                    }
                    // The worker is gone (it panicked): nothing sensible is left to do.
                    _ => panic!("the DQN's second thread stopped"),
                }
            }
            (_, stand_in) => {
                self.placeholder = stand_in;
                phase_a(cfg, &self.shared, h0);
                phase_a(cfg, &self.shared, h1);
            }
        }
    }

    /// Phase B: layer 2 of Adam's step on the second thread with `threads: 2`.
    fn update(&mut self, session: &mut Session<'_, Mlp>) {
        let cfg = self.cfg;
        let updating = self.halves.iter().all(|h| h.has_grad);
        if updating && cfg.lr_final != 1.0 {
            self.adam.lr = cfg.learning_rate_at(session.episodes_done());
        }
        let step = updating.then(|| self.adam.next_step());
        let shared = Arc::get_mut(&mut self.shared).expect("phase B owns the networks");
        let worker = self.worker.as_ref().filter(|w| w.is_running());
        match (step, worker, self.layer2.take()) {
            (Some(step), Some(w), Some(mut job)) => {
                job.step = Some(step);
                job.exchange(&mut shared.online, &mut self.adam, &mut self.halves);
                let (adam, halves) = (&mut self.adam, &mut self.halves);
                let thread0 = || step_and_file(Some(step), shared, adam, halves, true);
                let Some((Done::Layer2(back), ())) = w.run(Job::Layer2(job), thread0) else {
                    panic!("the DQN's second thread stopped");
                };
                job = back;
                job.exchange(&mut shared.online, &mut self.adam, &mut self.halves);
                self.layer2 = Some(job);
            }
            (step, _, job) => {
                self.layer2 = job;
                step_and_file(step, shared, &mut self.adam, &mut self.halves, false);
            }
        }
        if updating {
            self.updates += 1;
            if self.updates.is_multiple_of(cfg.target_update.max(1)) {
                shared.target.copy_from(&shared.online);
            }
            if cfg.average > 0.0 {
                self.averaged.lerp_towards(&shared.online, cfg.average);
            }
            let loss = self.halves[0].loss + self.halves[1].loss;
            self.loss_ema = 0.999 * self.loss_ema + 0.001 * loss;
        }
        let per_half = cfg.envs_per_half();
        let replaced = self.shield_replacements();
        for lane in 0..per_half * HALVES {
            let (h, k) = (lane / per_half, lane % per_half);
            let Some(slot) = self.halves[h].slots.get_mut(k) else {
                continue;
            };
            if !slot.stepped {
                continue;
            }
            slot.stepped = false;
            session.count_steps(1);
            if let Some(outcome) = slot.finished {
                let mut extra = format!("  loss {:.4}  updates {}", self.loss_ema, self.updates);
                if self.cfg.shield != TrainShield::Off {
                    extra.push_str(&format!("  shield replaced {replaced}"));
                }
                let finished = Finished {
                    label: &slot.label,
                    outcome,
                    steps: slot.ep_steps,
                    episode_return: slot.ep_return,
                    epsilon: slot.epsilon,
                };
                let policy = shipped(cfg, &self.averaged, &self.shared.online);
                session.finish(finished, self.updates, policy, &extra);
                if let Some((spec, eps)) = session.next_episode() {
                    self.begin(lane, spec, eps);
                }
            }
        }
        self.round += 1;
        let round_due = self.round.is_multiple_of(cfg.update_every.max(1));
        let train_start = cfg.train_start.max(1);
        let batch_rng = &mut self.batch_rng;
        let shared = Arc::get_mut(&mut self.shared).expect("phase B owns the batch");
        shared.has_batch = false;
        if shared.replay.len() >= train_start && round_due {
            for k in 0..BATCH {
                shared.batch[k] = below(batch_rng, shared.replay.len());
            }
            shared.has_batch = true;
        }
    }

    fn policy(&self) -> &Mlp {
        shipped(self.cfg, &self.averaged, &self.shared.online)
    }

    fn updates(&self) -> u64 {
        self.updates
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(n: usize) -> DqnConfig {
        DqnConfig {
            gamma: 0.5,
            n_step: n,
            ..DqnConfig::default()
        }
    }

    fn obs(v: f32) -> [f32; OBS_LEN] {
        [v; OBS_LEN]
    }

    #[test]
    fn n_step_returns_discount_the_next_n_rewards() {
        let c = cfg(3);
        let mut ns = NStep::new(3, c.gamma);
        let mut out = Vec::new();
        // Steps 0 and 1 complete nothing; step 2 completes step 0's 3-step return.
        ns.push((obs(0.0), 0, 1.0), &obs(1.0), false, &mut out);
        ns.push((obs(1.0), 1, 2.0), &obs(2.0), false, &mut out);
        assert!(out.is_empty());
        ns.push((obs(2.0), 2, 4.0), &obs(3.0), false, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].obs, obs(0.0));
        assert_eq!(out[0].next_obs, obs(3.0));
        assert_eq!(out[0].reward, 1.0 + 0.5 * 2.0 + 0.25 * 4.0);
        assert_eq!(out[0].discount, 0.125);
        assert_eq!(out[0].action, 0);
        // The episode ends: the two pending steps get shorter returns, no bootstrap.
        out.clear();
        ns.push((obs(3.0), 3, 8.0), &obs(4.0), true, &mut out);
        let got: Vec<(f32, f32, f32, u8)> = out
            .iter()
            .map(|t| (t.obs[0], t.reward, t.discount, t.action))
            .collect();
        assert_eq!(
            got,
            vec![
                (1.0, 2.0 + 0.5 * 4.0 + 0.25 * 8.0, 0.0, 1),
                (2.0, 4.0 + 0.5 * 8.0, 0.0, 2),
                (3.0, 8.0, 0.0, 3),
            ]
        );
        assert!(ns.steps.is_empty());
    }

    #[test]
    fn the_learning_rate_falls_linearly_to_its_final_fraction() {
        let mut c = cfg(1);
        c.schedule.episodes = 1000;
        c.learning_rate = 1e-3;
        c.lr_final = 0.1;
        assert_eq!(c.learning_rate_at(0), 1e-3);
        assert!((c.learning_rate_at(500) - 0.55e-3).abs() < 1e-9);
        assert!((c.learning_rate_at(1000) - 1e-4).abs() < 1e-9);
        assert!(
            (c.learning_rate_at(5000) - 1e-4).abs() < 1e-9,
            "clamped past the end"
        );
        c.lr_final = 1.0;
        assert_eq!(c.learning_rate_at(700), 1e-3);
    }

    #[test]
    fn layer2_is_the_slice_the_second_thread_steps() {
        let net = Mlp::new_seeded(1);
        assert_eq!(slices(&net)[LAYER2_SLICE].as_ptr(), net.w2.as_ptr());
        assert_eq!(
            slices(&net)[LAYER2_SLICE].len(),
            HiddenWeights::zeros().len()
        );
    }

    #[test]
    fn one_step_is_the_papers_target() {
        let c = cfg(1);
        let mut ns = NStep::new(1, c.gamma);
        let mut out = Vec::new();
        ns.push((obs(0.0), 4, 3.0), &obs(1.0), false, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].reward, out[0].discount), (3.0, 0.5));
        out.clear();
        ns.push((obs(1.0), 4, -2.0), &obs(2.0), true, &mut out);
        assert_eq!((out[0].reward, out[0].discount), (-2.0, 0.0));
    }
}
