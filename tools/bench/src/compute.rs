//! In-process figures: `Env::step` against the bare ray casts of the same scans, one DQN
//! forward pass, and environment steps per second on one and two cores.

use std::hint::black_box;
use std::time::{Duration, Instant};

use floe_policy::mlp::Mlp;
use serde::Serialize;
use sim::env::Env;
use sim::geometry::{Pose2, Vec2};
use sim::lidar::{LidarParams, SCAN_BEAMS, beam_angle};
use sim::observation::{POLICY_BEAMS, observation};
use sim::rng::{Rng, SeedableRng, SplitMix64};
use sim::scenario::Scenario;
use sim::world::{StaticMap, World};

use crate::cli::Budget;
use crate::stats::median;

/// The scenario of the in-process figures.
pub const SCENARIO: &str = "paper-case1";
/// What the table says about a figure that needs the trainer when it is missing.
pub const NO_TRAINER: &str = "n/a (trainer not built yet)";

/// Rounds of `Env::step` and bare casts that [`sim_figures`] alternates.
const SIM_ROUNDS: usize = 30;

/// `Env::step` (advance, odometry, reward, the 24-beam observation) against the same scans'
/// bare ray casts (the static map's BVH only: no people, noise or bookkeeping).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimFigures {
    pub steps_per_s: f64,
    /// 24-ray scans per second, cast from the poses of the steps above.
    pub scans_per_s_bare: f64,
    /// `World::scan` (360 beams with people and noise, what floe-sim publishes) per second.
    pub scan360_per_s: f64,
    /// 360 bare ray casts from the same poses, per second.
    pub scan360_per_s_bare: f64,
    pub steps: u64,
    pub scenario: &'static str,
    /// Random actions (uniform over the 5), episodes reset when they end.
    pub actions: &'static str,
}

fn cast_bare(map: &StaticMap, pose: Pose2, beams: impl Iterator<Item = usize>, max: f32) -> f32 {
    let o = pose.position();
    let mut acc = 0.0f32;
    for i in beams {
        let a = pose.theta + beam_angle(i);
        acc += map
            .cast_ray(o, Vec2::new(a.cos(), a.sin()), max)
            .unwrap_or(max);
    }
    acc
}

fn load(name: &str) -> Result<Scenario, String> {
    Scenario::load(name).map_err(|e| e.to_string())
}

/// A uniformly random action.
fn action(rng: &mut SplitMix64) -> usize {
    (rng.next_u64() % 5) as usize
}

pub fn sim_figures(b: &Budget) -> Result<SimFigures, String> {
    let scenario = load(SCENARIO)?;
    let max = scenario.lidar.range_max;
    let n = b.sim_steps as usize;

    // In rounds, each `Env::step` run followed by the bare casts from its poses, so that both
    // see the same stretches of a shared machine's speed (one long run of each gave ratios
    // from 1.3x to 1.9x on one machine within minutes).
    let mut env = Env::new(scenario.clone());
    let world = World::new(&scenario, 1);
    let mut rng = SplitMix64::seed_from_u64(7);
    let mut seed = 1u64;
    env.reset(seed);
    let round = n.div_ceil(SIM_ROUNDS).max(1);
    let mut poses: Vec<Pose2> = Vec::with_capacity(round);
    let (mut env_s, mut bare_s) = (0.0, 0.0);
    let mut done = 0;
    while done < n {
        let steps = round.min(n - done);
        poses.clear();
        let t0 = Instant::now();
        for _ in 0..steps {
            let step = env.step(action(&mut rng));
            black_box(&step.obs);
            poses.push(env.world().pose());
            if step.done {
                seed += 1;
                env.reset(seed);
            }
        }
        env_s += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        for p in &poses {
            black_box(cast_bare(
                world.map(),
                black_box(*p),
                POLICY_BEAMS.iter().copied(),
                max,
            ));
        }
        bare_s += t0.elapsed().as_secs_f64();
        done += steps;
    }

    // The full scan floe-sim publishes, against 360 bare rays from the same poses.
    let mut env = Env::new(scenario.clone());
    let mut rng = SplitMix64::seed_from_u64(11);
    let mut seed = 1u64;
    env.reset(seed);
    let mut scan = [0.0f32; SCAN_BEAMS];
    let (mut full, mut bare) = (Duration::ZERO, Duration::ZERO);
    for _ in 0..b.scan360 {
        if env.step(action(&mut rng)).done {
            seed += 1;
            env.reset(seed);
        }
        let t = Instant::now();
        env.world().scan(black_box(&mut scan));
        full += t.elapsed();
        black_box(&scan);
        let pose = env.world().pose();
        let t = Instant::now();
        black_box(cast_bare(env.world().map(), pose, 0..SCAN_BEAMS, max));
        bare += t.elapsed();
    }
    let per_s = |count: f64, s: f64| if s > 0.0 { count / s } else { 0.0 };
    Ok(SimFigures {
        steps_per_s: per_s(n as f64, env_s),
        scans_per_s_bare: per_s(n as f64, bare_s),
        scan360_per_s: per_s(b.scan360 as f64, full.as_secs_f64()),
        scan360_per_s_bare: per_s(b.scan360 as f64, bare.as_secs_f64()),
        steps: n as u64,
        scenario: SCENARIO,
        actions: "uniform random",
    })
}

/// One forward pass of the 28-64-64-5 network and one batch-64 DQN training step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolicyFigures {
    /// Median over batches of the mean time of one `Mlp::forward`.
    pub forward_ns: f64,
    /// Median time of one learner update with `floe_policy::train`: the target network's
    /// forward pass over 64 next states, the online forward pass, the Huber TD gradient, the
    /// backward pass and an Adam step (replay sampling not included).
    pub train_step_us: Option<f64>,
    pub train_step_note: &'static str,
}

/// One DQN learner update on a batch of 64, microseconds (median of batches).
fn train_step_us(batches: u32) -> f64 {
    use floe_policy::train::{Adam, BATCH, Loss, Workspace, td_grad};
    let mut rng = SplitMix64::seed_from_u64(5);
    let mut unit = || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
    let obs: Vec<[f32; 28]> = (0..BATCH)
        .map(|_| std::array::from_fn(|_| unit()))
        .collect();
    let next: Vec<[f32; 28]> = (0..BATCH)
        .map(|_| std::array::from_fn(|_| unit()))
        .collect();
    let rewards: [f32; BATCH] = std::array::from_fn(|_| unit() - 0.5);
    let actions: [usize; BATCH] = std::array::from_fn(|j| j % 5);
    let mut online = Mlp::new_seeded(1);
    let target = Mlp::new_seeded(2);
    let mut ws = Box::new(Workspace::<BATCH>::new());
    let mut ws_next = Box::new(Workspace::<BATCH>::new());
    let mut grads = Mlp::zeros();
    let mut adam = Adam::new(2.5e-4);
    let mut step = || {
        ws_next.load(|j| &next[j]);
        let qn = ws_next.forward(&target);
        let targets: [f32; BATCH] = std::array::from_fn(|j| {
            let best = (0..5).map(|a| qn[(a, j)]).fold(f32::NEG_INFINITY, f32::max);
            rewards[j] + 0.99 * best
        });
        ws.load(|j| &obs[j]);
        ws.forward(&online);
        grads.zero();
        black_box(td_grad(&mut ws, &actions, &targets, Loss::Huber, BATCH));
        ws.backward(&online, &mut grads);
        adam.step(&mut online, &grads);
    };
    const PER_BATCH: u32 = 100;
    for _ in 0..PER_BATCH / 4 {
        step();
    }
    let mut per = Vec::with_capacity(batches as usize);
    for _ in 0..batches {
        let t = Instant::now();
        for _ in 0..PER_BATCH {
            step();
        }
        per.push(t.elapsed().as_secs_f64() * 1e6 / f64::from(PER_BATCH));
    }
    black_box(&online);
    median(&per).unwrap_or(0.0)
}

pub fn policy_figures(b: &Budget) -> PolicyFigures {
    const PER_BATCH: u32 = 20_000;
    let net = Mlp::new_seeded(1);
    let obs = observation(
        &[3.0; 24],
        Pose2::new(1.0, 1.0, 0.2),
        Vec2::new(11.0, 11.0),
        &LidarParams::default(),
    );
    // Warm-up.
    for _ in 0..PER_BATCH {
        black_box(net.forward(black_box(&obs)));
    }
    let mut per_call = Vec::with_capacity(b.forward_batches as usize);
    for _ in 0..b.forward_batches {
        let t = Instant::now();
        for _ in 0..PER_BATCH {
            black_box(net.forward(black_box(&obs)));
        }
        per_call.push(t.elapsed().as_nanos() as f64 / f64::from(PER_BATCH));
    }
    PolicyFigures {
        forward_ns: median(&per_call).unwrap_or(0.0),
        train_step_us: Some(train_step_us(b.forward_batches)),
        train_step_note: "floe_policy::train: target forward (64 next states) + online forward + Huber TD gradient + backward + Adam",
    }
}

/// Training throughput: `floe-train --algo dqn` with `--threads 1` and `--threads 2` when
/// the trainer is built (else `Env::step` alone), and `Env::step` alone with random actions,
/// one `Env` per thread, as the ceiling.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainFigures {
    pub env_steps_per_s_1core: f64,
    pub env_steps_per_s_2core: f64,
    /// Learner updates (batch 64) per second on two cores; `None` without the trainer.
    pub updates_per_s: Option<f64>,
    pub updates_per_s_1core: Option<f64>,
    pub updates_per_s_2core: Option<f64>,
    /// `Env::step` alone (random actions, one `Env` per thread): no learning at all.
    pub env_only_steps_per_s_1core: f64,
    pub env_only_steps_per_s_2core: f64,
    /// Where the figures come from.
    pub source: String,
}

/// Steps per second of `threads` environments stepped in parallel for `seconds`, summed.
pub fn env_steps_per_s(threads: usize, seconds: f64) -> Result<f64, String> {
    let scenario = load(SCENARIO)?;
    let budget = Duration::from_secs_f64(seconds);
    let rates = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let scenario = scenario.clone();
                s.spawn(move || {
                    let mut env = Env::new(scenario);
                    let mut rng = SplitMix64::seed_from_u64(100 + t as u64);
                    let mut seed = 1000 * t as u64;
                    env.reset(seed);
                    let start = Instant::now();
                    let mut steps = 0u64;
                    loop {
                        for _ in 0..256 {
                            let step = env.step(action(&mut rng));
                            black_box(&step.obs);
                            if step.done {
                                seed += 1;
                                env.reset(seed);
                            }
                        }
                        steps += 256;
                        if start.elapsed() >= budget {
                            break;
                        }
                    }
                    steps as f64 / start.elapsed().as_secs_f64()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .map_err(|_| "an environment thread panicked".to_string())
            })
            .collect::<Result<Vec<f64>, String>>()
    })?;
    Ok(rates.iter().sum())
}

/// What one `floe-train --json` run reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainerRun {
    pub env_steps_per_s: f64,
    pub updates_per_s: f64,
    pub env_steps: u64,
    pub updates: u64,
    pub wall_s: f64,
}

/// Parses the JSON summary line of `floe-train --json`.
pub fn parse_trainer(line: &str) -> Result<TrainerRun, String> {
    let v: serde_json::Value = serde_json::from_str(line.trim())
        .map_err(|e| format!("floe-train's summary is not JSON: {e}"))?;
    let f = |k: &str| {
        v.get(k)
            .and_then(serde_json::Value::as_f64)
            .ok_or_else(|| format!("floe-train's summary has no {k}"))
    };
    Ok(TrainerRun {
        env_steps_per_s: f("env_steps_per_s")?,
        updates_per_s: f("updates_per_s")?,
        env_steps: f("env_steps")? as u64,
        updates: f("updates")? as u64,
        wall_s: f("wall_s")?,
    })
}

/// Runs `floe-train --algo dqn` for `episodes` episodes of paper-case1 on `threads` threads
/// (no validation, checkpoints or progress line; the policy goes to `tmp`).
pub fn run_trainer(
    bin: &std::path::Path,
    threads: usize,
    episodes: u32,
    tmp: &crate::procs::TempDir,
    stop: &floe_runtime::Shutdown,
) -> Result<TrainerRun, String> {
    use std::io::Read;
    let out = tmp.path().join(format!("dqn-{threads}.floepol"));
    let err = tmp.path().join(format!("train-{threads}.err"));
    let args = [
        "--algo".to_string(),
        "dqn".into(),
        "--scenario".into(),
        SCENARIO.into(),
        "--episodes".into(),
        episodes.to_string(),
        "--threads".into(),
        threads.to_string(),
        "--validate-every".into(),
        "0".into(),
        "--checkpoint-every".into(),
        "0".into(),
        "--quiet".into(),
        "--json".into(),
        "--out".into(),
        out.display().to_string(),
    ];
    let mut p = crate::procs::spawn(bin, args, std::process::Stdio::piped(), Some(&err))?;
    let mut stdout = p
        .child_mut()
        .and_then(|c| c.stdout.take())
        .ok_or("floe-train has no stdout")?;
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stdout.read_to_string(&mut s);
        s
    });
    let status = p
        .wait_timeout(Duration::from_secs(300), Some(stop))?
        .ok_or("floe-train did not finish within 300 s")?;
    let text = reader.join().unwrap_or_default();
    if !status.success() {
        return Err(format!(
            "floe-train failed ({status}){}",
            crate::procs::last_line(&err).map_or(String::new(), |l| format!(": {l}"))
        ));
    }
    let line = text
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('{'))
        .ok_or("floe-train printed no JSON summary")?;
    parse_trainer(line)
}

pub fn train_figures(
    b: &Budget,
    trainer: Option<&std::path::Path>,
    tmp: &crate::procs::TempDir,
    stop: &floe_runtime::Shutdown,
) -> Result<TrainFigures, String> {
    let env1 = env_steps_per_s(1, b.train_seconds)?;
    let env2 = env_steps_per_s(2, b.train_seconds)?;
    let (s1, s2, u1, u2, source) = match trainer {
        Some(bin) => {
            let one = run_trainer(bin, 1, b.train_episodes, tmp, stop)?;
            let two = run_trainer(bin, 2, b.train_episodes, tmp, stop)?;
            (
                one.env_steps_per_s,
                two.env_steps_per_s,
                Some(one.updates_per_s),
                Some(two.updates_per_s),
                format!(
                    "floe-train --algo dqn with its default learner, {} episodes of {SCENARIO} from scratch ({} and {} env steps), one update of 64 per {:.1} env steps",
                    b.train_episodes,
                    one.env_steps,
                    two.env_steps,
                    one.env_steps as f64 / one.updates.max(1) as f64
                ),
            )
        }
        None => (
            env1,
            env2,
            None,
            None,
            format!(
                "{NO_TRAINER_BIN}: Env::step of sim::env::Env with random actions, one Env per thread"
            ),
        ),
    };
    Ok(TrainFigures {
        env_steps_per_s_1core: s1,
        env_steps_per_s_2core: s2,
        updates_per_s: u2,
        updates_per_s_1core: u1,
        updates_per_s_2core: u2,
        env_only_steps_per_s_1core: env1,
        env_only_steps_per_s_2core: env2,
        source,
    })
}

/// What the table says when `floe-train` is not next to `floe-bench`.
pub const NO_TRAINER_BIN: &str = "floe-train not found (trainer not built)";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trainer_summary_parses() {
        let r = parse_trainer(r#"{"algo":"dqn","env_steps":1424,"env_steps_per_s":5416.2,"updates":680,"updates_per_s":2586.4,"wall_s":0.26}"#).unwrap();
        assert_eq!((r.env_steps, r.updates), (1424, 680));
        assert_eq!(
            (r.env_steps_per_s, r.updates_per_s, r.wall_s),
            (5416.2, 2586.4, 0.26)
        );
        assert!(parse_trainer("{}").unwrap_err().contains("env_steps_per_s"));
        assert!(parse_trainer("wrote x").is_err());
    }

    fn tiny() -> Budget {
        Budget {
            sim_steps: 200,
            scan360: 5,
            forward_batches: 1,
            train_seconds: 0.01,
            ..Budget::new(true, None)
        }
    }

    #[test]
    fn in_process_figures_are_positive() {
        let s = sim_figures(&tiny()).unwrap();
        assert!(s.steps_per_s > 0.0 && s.scans_per_s_bare > 0.0, "{s:?}");
        assert!(s.scan360_per_s > 0.0 && s.scan360_per_s_bare > 0.0, "{s:?}");
        let p = policy_figures(&tiny());
        assert!(p.forward_ns > 0.0);
        assert!(p.train_step_us.is_some_and(|us| us > 0.0));
        assert!(env_steps_per_s(2, 0.01).unwrap() > 0.0);
    }
}
