//! `floe train`: trains a DQN or a Q table in-process on the sim library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Parser, ValueEnum};
use floe_learn::episodes::{Mix, StartParams};
use floe_learn::run::{Score, Validation, save_policy, sibling, write_curve_csv, write_curve_png};
use floe_learn::trainer::{self, Algorithm, LoopConfig};
use floe_learn::{dqn, ql};
use floe_policy::file::{LoadedPolicy, TrainingInfo};
use floe_policy::train::Loss;
use serde::Serialize;
use serde_json::{Map, Value};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Algo {
    Dqn,
    Ql,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Keep {
    Best,
    Last,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ShapingArg {
    Geodesic,
    Euclidean,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LossArg {
    Huber,
    Mse,
}

#[derive(Parser, Debug)]
#[command(
    name = "floe-train",
    version,
    about = "Train a DQN (the paper's Algorithm 2) or a Q table (Algorithm 1) in-process, with progress, a learning curve and checkpoints",
    after_help = "Ctrl-C stops training and saves what it has.\n\
                  Reproduce the shipped policies:\n  floe train --algo dqn --out policies/dqn.floepol\n  floe train --algo ql --out policies/ql.floepol"
)]
struct Args {
    /// dqn or ql.
    #[arg(long)]
    algo: Algo,
    /// Comma-separated mix: built-in names, random:SEED, files, `random` (the generator); `name*W` weights an entry.
    #[arg(long, default_value = "paper-case1,paper-case2,random")]
    scenario: Vec<String>,
    /// Episodes to train (default: dqn 3000, ql 20000).
    #[arg(long)]
    episodes: Option<u64>,
    /// Training seed: the same seed gives the same policy.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The policy file to write (default: ALGO.floepol).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Learning-curve CSV (default: next to --out, STEM.curve.csv; the PNG beside it).
    #[arg(long)]
    curve: Option<PathBuf>,
    /// Write a checkpoint (STEM.ckpt.floepol next to --out) every this many episodes; 0: never.
    #[arg(long, default_value_t = 250)]
    checkpoint_every: u64,
    /// What --out gets: the best-validated policy, or the last one.
    #[arg(long, value_enum, default_value = "best")]
    keep: Keep,
    /// Also keep every checkpoint as DIR/epN.floepol.
    #[arg(long)]
    checkpoint_dir: Option<PathBuf>,
    /// Validate greedily through the in-process stack every this many episodes and ship the best (0: ship the last).
    #[arg(long)]
    validate_every: Option<u64>,
    /// Seeds per fixed training scenario in each validation.
    #[arg(long, default_value_t = 10)]
    validation_seeds: usize,
    /// Seeds on each of 4 pool worlds in each validation (when the mix has `random`).
    #[arg(long, default_value_t = 3)]
    validation_world_seeds: usize,
    /// Generated worlds the `random` entry draws from.
    #[arg(long, default_value_t = 500)]
    world_pool: usize,
    /// Probability that an episode starts at a random point of the shortest path.
    #[arg(long, default_value_t = 0.5)]
    on_path: f32,
    /// Progress reward: geodesic (training-only potential-based shaping, see README) or euclidean (the paper's Eq. 15 as is).
    #[arg(long, value_enum, default_value = "geodesic")]
    shaping: ShapingArg,
    /// Discount factor.
    #[arg(long, default_value_t = 0.99)]
    gamma: f32,
    /// Epsilon decay per episode (default: dqn 0.99, ql 0.999).
    #[arg(long)]
    eps_decay: Option<f32>,
    /// Epsilon floor.
    #[arg(long, default_value_t = 0.05)]
    eps_min: f32,
    /// DQN: Adam's learning rate.
    #[arg(long, default_value_t = 2.5e-4)]
    lr: f32,
    /// DQN: replay capacity (transitions).
    #[arg(long, default_value_t = 1_000_000)]
    replay: usize,
    /// DQN: transitions in the replay before updates start.
    #[arg(long, default_value_t = 64)]
    train_start: usize,
    /// DQN: updates between target-network copies.
    #[arg(long, default_value_t = 2000)]
    target_update: u64,
    /// DQN: TD loss.
    #[arg(long, value_enum, default_value = "huber")]
    loss: LossArg,
    /// DQN: plain DQN targets instead of Double DQN.
    #[arg(long)]
    no_double: bool,
    /// DQN: rewards are scaled by this for learning.
    #[arg(long, default_value_t = 0.1)]
    reward_scale: f32,
    /// DQN: threads (1 or 2; same result).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// QL: learning rate alpha.
    #[arg(long, default_value_t = 0.1)]
    alpha: f32,
    /// No progress line.
    #[arg(long)]
    quiet: bool,
    /// Print a JSON summary on stdout at the end.
    #[arg(long)]
    json: bool,
}

/// Writes the rolling checkpoint, and `DIR/ep<N>.floepol` with `--checkpoint-dir`.
fn checkpoint(
    args: &Args,
    ckpt: &std::path::Path,
    n: u64,
    env_steps: u64,
    policy: LoadedPolicy,
    hyper: &Map<String, Value>,
) -> Result<(), String> {
    let info = TrainingInfo {
        seed: args.seed,
        episodes: n,
        env_steps,
        scenarios: args.scenario.clone(),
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
        )?;
    }
    save_policy(ckpt, policy, hyper.clone(), info, m)
}

fn shaping(s: ShapingArg) -> floe_learn::shaping::Shaping {
    match s {
        ShapingArg::Geodesic => floe_learn::shaping::Shaping::Geodesic,
        ShapingArg::Euclidean => floe_learn::shaping::Shaping::Euclidean,
    }
}

fn check(name: &str, v: f32, lo: f32, hi: f32) -> Result<(), String> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(format!("--{name} must be in [{lo}, {hi}], got {v}"))
    }
}

fn run(args: Args, stop: Arc<AtomicBool>) -> Result<(), String> {
    check("gamma", args.gamma, 0.0, 1.0)?;
    check("eps-min", args.eps_min, 0.0, 1.0)?;
    check("on-path", args.on_path, 0.0, 1.0)?;
    check("lr", args.lr, 1e-9, 1.0)?;
    check("alpha", args.alpha, 1e-6, 1.0)?;
    check("reward-scale", args.reward_scale, 1e-6, 1e6)?;
    if let Some(d) = args.eps_decay {
        check("eps-decay", d, 0.0, 1.0)?;
    }
    if !(1..=2).contains(&args.threads) {
        return Err(format!("--threads must be 1 or 2, got {}", args.threads));
    }
    let algo_name = match args.algo {
        Algo::Dqn => "dqn",
        Algo::Ql => "ql",
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{algo_name}.floepol")));
    let episodes = args.episodes.unwrap_or(match args.algo {
        Algo::Dqn => 3000,
        Algo::Ql => 20_000,
    });
    if episodes == 0 {
        return Err("--episodes must be at least 1 (0 would write an untrained policy)".into());
    }
    let start = StartParams {
        on_path: args.on_path,
        ..StartParams::default()
    };
    let mut mix = Mix::parse(&args.scenario, args.world_pool, start)?;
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
                episodes,
                seed: args.seed,
                gamma: args.gamma,
                learning_rate: args.lr,
                train_start: args.train_start,
                replay_capacity: args.replay,
                eps_decay: args.eps_decay.unwrap_or(0.99),
                eps_min: args.eps_min,
                target_update: args.target_update,
                loss: match args.loss {
                    LossArg::Huber => Loss::Huber,
                    LossArg::Mse => Loss::Mse,
                },
                double: !args.no_double,
                reward_scale: args.reward_scale,
                threads: args.threads,
                validate_every: args.validate_every.unwrap_or(100),
                validation_seeds: args.validation_seeds,
                shaping: shaping(args.shaping),
                ..dqn::DqnConfig::default()
            };
            let mut algo = dqn::Dqn::new(&cfg);
            let run = Run {
                args: &args,
                out: &out,
                hyper: cfg.hyperparameters(),
                loop_cfg: cfg.loop_config(),
                reports_updates: true,
            };
            run.train(&mut algo, &mut mix, &validation, &stop)
        }
        Algo::Ql => {
            let cfg = ql::QlConfig {
                episodes,
                seed: args.seed,
                alpha: args.alpha,
                gamma: args.gamma,
                eps_decay: args.eps_decay.unwrap_or(0.999),
                eps_min: args.eps_min,
                validate_every: args.validate_every.unwrap_or(500),
                validation_seeds: args.validation_seeds,
                shaping: shaping(args.shaping),
                ..ql::QlConfig::default()
            };
            let mut algo = ql::Ql::new(&cfg);
            let run = Run {
                args: &args,
                out: &out,
                hyper: cfg.hyperparameters(),
                loop_cfg: cfg.loop_config(),
                reports_updates: false,
            };
            run.train(&mut algo, &mut mix, &validation, &stop)
        }
    }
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
    ) -> Result<(), String> {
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
                let r = checkpoint(args, &ckpt, n, steps, A::saved(policy.clone()), hyper);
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
            selected_at_episode: t.best.map(|b| b.0),
            env_steps_at_selection: t
                .best
                .filter(|_| self.reports_updates)
                .and_then(|b| at_selection(b.0))
                .map(|r| r.env_steps),
            wall_s_at_selection: t
                .best
                .filter(|_| self.reports_updates)
                .and_then(|b| at_selection(b.0))
                .map(|r| r.wall_s),
            validation: t.best.map(|b| b.1),
            kept: match args.keep {
                Keep::Best => "best",
                Keep::Last => "last",
            },
            final_success_rate_100: last.map(|r| r.success_rate_100),
            final_mean_return_100: last.map(|r| r.mean_return_100),
        };
        let metrics_map = match serde_json::to_value(&metrics) {
            Ok(Value::Object(m)) => m,
            _ => return Err("cannot serialise the training metrics".into()),
        };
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
            A::saved(policy),
            self.hyper.clone(),
            info.clone(),
            metrics_map,
        )?;
        write_curve_csv(&curve_csv, &t.stats.rows)?;
        write_curve_png(&curve_png, &t.stats.rows)?;
        eprintln!(
            "{}wrote {} ({} episodes, {} env steps), curve {} and {}",
            if t.interrupted { "interrupted: " } else { "" },
            self.out.display(),
            info.episodes,
            info.env_steps,
            curve_csv.display(),
            curve_png.display()
        );
        if args.json {
            let summary = Summary {
                algo: A::NAME,
                out: self.out.display().to_string(),
                episodes: info.episodes,
                env_steps: info.env_steps,
                metrics: &metrics,
            };
            let v = serde_json::to_value(&summary).map_err(|e| e.to_string())?;
            println!("{v}");
        }
        Ok(())
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || {
            if stop.swap(true, Ordering::SeqCst) {
                // A second Ctrl-C: leave at once.
                std::process::exit(130);
            }
        });
    }
    let interrupted = stop.clone();
    match run(args, stop) {
        Ok(()) if interrupted.load(Ordering::SeqCst) => ExitCode::from(130),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("floe-train: error: {e}");
            ExitCode::FAILURE
        }
    }
}
