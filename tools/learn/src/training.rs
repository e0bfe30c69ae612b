//! `floe train` itself: [`run`] checks the [`Args`], builds the scenario mix and the
//! validation set, trains either algorithm through [`trainer::train`] with rolling
//! checkpoints, and writes the policy file (best-validated or last), the learning curve
//! (CSV and PNG) and the summary. Fails with a [`TrainError`].
//!
//! ```
//! use floe_learn::training::TrainError;
//! assert_eq!(
//!     TrainError::Threads(3).to_string(),
//!     "--threads must be 1 or 2, got 3"
//! );
//! ```

use std::path::Path;
use std::sync::atomic::AtomicBool;

use floe_policy::file::{LoadedPolicy, TrainingInfo};
use serde::Serialize;
use serde_json::{Map, Value};

use crate::episodes::{Mix, StartParams};
use crate::run::{
    Score, Validation, read_curve_csv, save_policy, sibling, write_curve_csv, write_curve_png,
};
use crate::train_cli::{Algo, Args, Keep};
use crate::trainer::{self, Algorithm, Learned, LoopConfig};
use crate::{dqn, ql};

/// Why `floe train` failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// A numeric flag out of its range.
    #[error("--{name} must be in [{lo}, {hi}], got {value}")]
    OutOfRange {
        /// The flag, without `--`.
        name: &'static str,
        /// Lowest allowed value.
        lo: f32,
        /// Highest allowed value.
        hi: f32,
        /// The value given.
        value: f32,
    },
    /// `--threads` neither 1 nor 2.
    #[error("--threads must be 1 or 2, got {0}")]
    Threads(usize),
    /// `--envs` odd or out of range.
    #[error("--envs must be an even number from 2 to {max}, got {0}", max = crate::dqn::MAX_ENVS)]
    Envs(usize),
    /// `--n-step` out of range.
    #[error("--n-step must be from 1 to {max}, got {0}", max = crate::dqn::MAX_N_STEP)]
    NStep(usize),
    /// `--episodes 0`.
    #[error("--episodes must be at least 1 (0 would write an untrained policy)")]
    NoEpisodes,
    /// The `--scenario` mix could not be built.
    #[error("{0}")]
    Scenarios(String),
    /// A policy file, checkpoint or learning curve could not be written.
    #[error("{0}")]
    Output(String),
    /// The metrics did not serialise to a JSON object.
    #[error("cannot serialise the training metrics")]
    Metrics,
    /// The summary did not serialise.
    #[error("{0}")]
    Summary(serde_json::Error),
}

/// Writes the rolling checkpoint, and `DIR/ep<N>.floepol` with `--checkpoint-dir`.
fn checkpoint(
    args: &Args,
    ckpt: &std::path::Path,
    n: u64,
    env_steps: u64,
    policy: LoadedPolicy,
    hyper: &Map<String, Value>,
) -> Result<(), TrainError> {
    let info = TrainingInfo {
        seed: args.seed,
        episodes: n,
        env_steps,
        scenarios: args.scenarios(),
    };
    let mut m = Map::new();
    m.insert("checkpoint".into(), Value::Bool(true));
    if let Some(dir) = &args.checkpoint_dir {
        let path = dir.join(format!("ep{n}.floepol"));
        save_policy(
            &path,
            policy.clone(),
            hyper.clone(),
            info.clone(),
            m.clone(),
        )
        .map_err(TrainError::Output)?;
    }
    save_policy(ckpt, policy, hyper.clone(), info, m).map_err(TrainError::Output)
}

/// Trains as `args` say until done or `stop` (Ctrl-C), then writes the policy file, the
/// learning curve and, with `--json`, the summary on stdout.
pub fn run(args: &Args, stop: &AtomicBool) -> Result<(), TrainError> {
    if let Some(csv) = &args.redraw_curve {
        let rows = read_curve_csv(csv).map_err(TrainError::Output)?;
        let png = csv.with_extension("png");
        let algo = match args.algo {
            Algo::Dqn => "dqn",
            Algo::Ql => "ql",
        };
        write_curve_png(&png, algo, None, &rows).map_err(TrainError::Output)?;
        eprintln!(
            "drew {} ({} rows of {})",
            png.display(),
            rows.len(),
            csv.display()
        );
        return Ok(());
    }
    args.check()?;
    let out = args.out_path();
    let episodes = args.episodes()?;
    let start = StartParams {
        on_path: args.on_path,
        ..StartParams::default()
    };
    let mut mix =
        Mix::parse(&args.scenarios(), args.world_pool, start).map_err(TrainError::Scenarios)?;
    let started = std::time::Instant::now();
    // QL learns on one thread, but nothing else needs the second core while this runs.
    mix.prepare_pool(match args.algo {
        Algo::Dqn => args.threads,
        Algo::Ql => 2,
    });
    if mix.has_generator() && !args.quiet {
        eprintln!(
            "prepared the {} pool worlds in {:.1} s",
            args.world_pool,
            started.elapsed().as_secs_f64()
        );
    }
    // Validation: the fixed scenarios of the mix, and a few of the generator's worlds.
    let mut val_scenarios: Vec<_> = mix
        .fixed()
        .iter()
        .map(|p| (p.scenario.clone(), args.validation_seeds))
        .collect();
    if mix.has_generator() {
        for k in 0..4 {
            val_scenarios.push((mix.world(k).scenario.clone(), args.validation_world_seeds));
        }
    }
    let validation = Validation::weighted(val_scenarios, args.seed);

    match args.algo {
        Algo::Dqn => {
            let cfg = dqn::DqnConfig {
                schedule: LoopConfig {
                    episodes,
                    seed: args.seed,
                    eps_decay: args.eps_decay(),
                    eps_min: args.eps_min,
                    validate_every: args.validate_every(),
                    validate_from: args.validate_from(),
                    ..dqn::DqnConfig::default().schedule
                },
                gamma: args.gamma,
                learning_rate: args.lr,
                train_start: args.train_start,
                replay_capacity: args.replay,
                target_update: args.target_update,
                loss: args.loss.into(),
                double: !args.no_double,
                reward_scale: args.reward_scale,
                threads: args.threads,
                validation_seeds: args.validation_seeds,
                shaping: args.shaping.into(),
                envs: args.envs,
                n_step: args.n_step,
                lr_final: args.lr_final,
                average: args.average,
                shield: args.train_shield,
                shield_horizon_s: args.train_shield_horizon,
                shield_penalty: args.train_shield_penalty,
                ..dqn::DqnConfig::default()
            };
            let mut algo = dqn::Dqn::new(&cfg);
            let run = Run {
                args,
                out: &out,
                hyper: cfg.hyperparameters(),
                loop_cfg: cfg.schedule,
                reports_updates: true,
            };
            run.train(&mut algo, &mut mix, &validation, stop)
        }
        Algo::Ql => {
            let cfg = ql::QlConfig {
                schedule: LoopConfig {
                    episodes,
                    seed: args.seed,
                    eps_decay: args.eps_decay(),
                    eps_min: args.eps_min,
                    validate_every: args.validate_every(),
                    validate_from: args.validate_from(),
                    ..ql::QlConfig::default().schedule
                },
                alpha: args.alpha,
                gamma: args.gamma,
                validation_seeds: args.validation_seeds,
                shaping: args.shaping.into(),
            };
            let mut algo = ql::Ql::new(&cfg);
            let run = Run {
                args,
                out: &out,
                hyper: cfg.hyperparameters(),
                loop_cfg: cfg.schedule,
                reports_updates: false,
            };
            run.train(&mut algo, &mut mix, &validation, stop)
        }
    }
}

/// What `floe train` prints at the end: the validation of the policy it wrote, scenario
/// by scenario (`None` without one: validation off, or `--keep last` and the last
/// episode not validated, after Ctrl-C).
pub fn final_table<P>(t: &trainer::Trained<P>, keep: Keep) -> Option<String> {
    let (n, v) = match keep {
        Keep::Best => t.best.as_ref()?,
        Keep::Last => t
            .last_validation
            .as_ref()
            .filter(|(n, _)| *n == t.stats.episodes())?,
    };
    Some(format!(
        "validation of the written policy (after episode {n}; training-range seeds, in-process stack with SLAM-lite and the shield):\n{}",
        v.table()
    ))
}

/// The policy file's `metrics` (and the `--json` summary's): what the run measured.
#[derive(Debug, Serialize)]
struct Metrics {
    wall_s: f64,
    /// DQN only: learner updates.
    #[serde(skip_serializing_if = "Option::is_none")]
    updates: Option<u64>,
    env_steps_per_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    updates_per_s: Option<f64>,
    interrupted: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    selected_at_episode: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    env_steps_at_selection: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    wall_s_at_selection: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    validation: Option<Score>,
    kept: &'static str,
    final_success_rate_100: Option<f32>,
    final_mean_return_100: Option<f32>,
}

/// The `--json` summary on stdout.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    algo: &'static str,
    out: String,
    episodes: u64,
    env_steps: u64,
    #[serde(flatten)]
    metrics: &'a Metrics,
}

/// One training run of either algorithm: the shared loop, then the policy file, the
/// curve and the summary.
struct Run<'a> {
    args: &'a Args,
    out: &'a Path,
    hyper: Map<String, Value>,
    loop_cfg: LoopConfig,
    /// Whether the algorithm's update count is worth reporting (the table's is its steps).
    reports_updates: bool,
}

impl Run<'_> {
    fn train<A: Algorithm>(
        mut self,
        algo: &mut A,
        mix: &mut Mix,
        validation: &Validation,
        stop: &AtomicBool,
    ) -> Result<(), TrainError> {
        let args = self.args;
        self.hyper
            .insert("on_path_start".into(), Value::from(args.on_path));
        self.hyper
            .insert("world_pool".into(), Value::from(args.world_pool as u64));
        let ckpt = sibling(self.out, "ckpt.floepol");
        let mut save_err = None;
        let hyper = &self.hyper;
        let mut on_ckpt = |n: u64, steps: u64, policy: &A::Policy| {
            if args.checkpoint_every > 0 && n.is_multiple_of(args.checkpoint_every) {
                let r = checkpoint(args, &ckpt, n, steps, policy.clone().into_saved(), hyper);
                if let Err(e) = r {
                    save_err.get_or_insert(e);
                }
            }
        };
        let t = trainer::train(
            algo,
            &self.loop_cfg,
            mix,
            validation,
            stop,
            args.quiet,
            &mut on_ckpt,
        );
        if let Some(e) = save_err {
            return Err(e);
        }
        let info = TrainingInfo {
            seed: args.seed,
            episodes: t.stats.episodes(),
            env_steps: t.stats.env_steps,
            scenarios: mix.names().to_vec(),
        };
        let wall = t.wall_s.max(1e-9);
        let at_selection = |n: u64| t.stats.rows.get((n as usize).wrapping_sub(1));
        let last = t.stats.rows.last();
        let metrics = Metrics {
            wall_s: t.wall_s,
            updates: self.reports_updates.then_some(t.updates),
            env_steps_per_s: t.stats.env_steps as f64 / wall,
            updates_per_s: self.reports_updates.then_some(t.updates as f64 / wall),
            interrupted: t.interrupted,
            selected_at_episode: t.best.as_ref().map(|b| b.0),
            env_steps_at_selection: t
                .best
                .as_ref()
                .filter(|_| self.reports_updates)
                .and_then(|b| at_selection(b.0))
                .map(|r| r.env_steps),
            wall_s_at_selection: t
                .best
                .as_ref()
                .filter(|_| self.reports_updates)
                .and_then(|b| at_selection(b.0))
                .map(|r| r.wall_s),
            validation: t.best.as_ref().map(|b| b.1.score),
            kept: args.keep.name(),
            final_success_rate_100: last.map(|r| r.success_rate_100),
            final_mean_return_100: last.map(|r| r.mean_return_100),
        };
        let metrics_map = match serde_json::to_value(&metrics) {
            Ok(Value::Object(m)) => m,
            _ => return Err(TrainError::Metrics),
        };
        let table = final_table(&t, args.keep);
        let policy = match args.keep {
            Keep::Best => t.chosen,
            Keep::Last => t.last,
        };
        let curve_csv = args
            .curve
            .clone()
            .unwrap_or_else(|| sibling(self.out, "curve.csv"));
        let curve_png = curve_csv.with_extension("png");
        save_policy(
            self.out,
            policy.into_saved(),
            self.hyper.clone(),
            info.clone(),
            metrics_map,
        )
        .map_err(TrainError::Output)?;
        write_curve_csv(&curve_csv, &t.stats.rows).map_err(TrainError::Output)?;
        write_curve_png(&curve_png, A::NAME, Some(args.seed), &t.stats.rows)
            .map_err(TrainError::Output)?;
        eprintln!(
            "{}wrote {} ({} episodes, {} env steps), curve {} and {}",
            if t.interrupted { "interrupted: " } else { "" },
            self.out.display(),
            info.episodes,
            info.env_steps,
            curve_csv.display(),
            curve_png.display()
        );
        if let Some(text) = &table {
            eprint!("{text}");
        }
        if args.json {
            let summary = Summary {
                algo: A::NAME,
                out: self.out.display().to_string(),
                episodes: info.episodes,
                env_steps: info.env_steps,
                metrics: &metrics,
            };
            let v = serde_json::to_value(&summary).map_err(TrainError::Summary)?;
            // A closed stdout (`| head`) ends the run quietly.
            floe_runtime::say!("{v}");
        }
        Ok(())
    }
}
