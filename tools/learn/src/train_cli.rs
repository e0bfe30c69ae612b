//! The command line of `floe train` ([`Args`]) and its checks ([`Args::check`]).
//!
//! ```
//! use clap::Parser;
//! use floe_learn::train_cli::{Algo, Args};
//! let args = Args::parse_from(["floe-train", "--algo", "ql", "--gamma", "2"]);
//! assert_eq!(args.algo, Algo::Ql);
//! assert_eq!(args.check().unwrap_err().to_string(), "--gamma must be in [0, 1], got 2");
//! ```

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use floe_policy::train::Loss;

use crate::dqn::DqnConfig;
use crate::ql::QlConfig;
use crate::shaping::Shaping;
use crate::trainer::LoopConfig;
use crate::training::TrainError;

// The value enums carry no doc comments: clap would show them in `--help`.

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Algo {
    Dqn,
    Ql,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Keep {
    Best,
    Last,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ShapingArg {
    Geodesic,
    Euclidean,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LossArg {
    Huber,
    Mse,
}

#[derive(Parser, Debug)]
#[command(
    name = "floe-train",
    version,
    about = "Train a DQN (the paper's Algorithm 2) or a Q table (Algorithm 1) in-process, with progress, a learning curve and checkpoints",
    after_help = "Ctrl-C stops training and saves what it has.\n\
                  Reproduce the shipped policies:\n  floe train --algo dqn --out policies/dqn.floepol\n  floe train --algo ql --validation-seeds 8 --validation-world-seeds 8 --out policies/ql.floepol"
)]
pub struct Args {
    /// dqn or ql.
    #[arg(long)]
    pub algo: Algo,
    /// Comma-separated mix: built-in names, random:SEED, files, `random` (the generator); `name*W` weights an entry (default: dqn paper-case1*3,paper-case2*3,club-room,hallway,hallway-payload,random*2; ql paper-case1,paper-case2,random).
    #[arg(long, value_delimiter = ',')]
    pub scenario: Option<Vec<String>>,
    /// Episodes to train (default: dqn 6000, ql 20000).
    #[arg(long)]
    pub episodes: Option<u64>,
    /// Training seed: the same seed gives the same policy.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The policy file to write (default: ALGO.floepol).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Learning-curve CSV (default: next to --out, STEM.curve.csv; the PNG beside it).
    #[arg(long)]
    pub curve: Option<PathBuf>,
    /// Only draw the learning-curve PNG of an earlier run from its CSV (beside it), then exit.
    #[arg(long, value_name = "CSV")]
    pub redraw_curve: Option<PathBuf>,
    /// Write a checkpoint (STEM.ckpt.floepol next to --out) every this many episodes; 0: never.
    #[arg(long, default_value_t = 250)]
    pub checkpoint_every: u64,
    /// What --out gets: the best-validated policy, or the last one.
    #[arg(long, value_enum, default_value = "best")]
    pub keep: Keep,
    /// Also keep every checkpoint as DIR/epN.floepol.
    #[arg(long)]
    pub checkpoint_dir: Option<PathBuf>,
    /// Validate greedily through the in-process stack every this many episodes and ship the best (0: ship the last).
    #[arg(long)]
    pub validate_every: Option<u64>,
    /// No validation before this many episodes; the last episode is always validated (default: dqn 4000, ql 0).
    #[arg(long)]
    pub validate_from: Option<u64>,
    /// Seeds per fixed training scenario in each validation.
    #[arg(long, default_value_t = 10)]
    pub validation_seeds: usize,
    /// Seeds on each of 4 pool worlds in each validation (when the mix has `random`).
    #[arg(long, default_value_t = 3)]
    pub validation_world_seeds: usize,
    /// Generated worlds the `random` entry draws from.
    #[arg(long, default_value_t = 500)]
    pub world_pool: usize,
    /// Probability that an episode starts at a random point of the shortest path.
    #[arg(long, default_value_t = 0.5)]
    pub on_path: f32,
    /// Progress reward: geodesic (training-only potential-based shaping, see README) or euclidean (the paper's Eq. 15 as is).
    #[arg(long, value_enum, default_value = "geodesic")]
    pub shaping: ShapingArg,
    /// Discount factor.
    #[arg(long, default_value_t = 0.99)]
    pub gamma: f32,
    /// Epsilon decay per episode (default: dqn 0.998, ql 0.999).
    #[arg(long)]
    pub eps_decay: Option<f32>,
    /// Epsilon floor.
    #[arg(long, default_value_t = 0.05)]
    pub eps_min: f32,
    /// DQN: Adam's learning rate.
    #[arg(long, default_value_t = 2.5e-4)]
    pub lr: f32,
    /// DQN: the learning rate falls linearly to this fraction of --lr by the last episode (1: constant).
    #[arg(long, default_value_t = DqnConfig::default().lr_final)]
    pub lr_final: f32,
    /// DQN: validate and ship a moving average of the network's weights, moved by this fraction per update (0: the network itself).
    #[arg(long, default_value_t = 0.0)]
    pub average: f32,
    /// DQN: replay capacity (transitions).
    #[arg(long, default_value_t = 1_000_000)]
    pub replay: usize,
    /// DQN: transitions in the replay before updates start.
    #[arg(long, default_value_t = 64)]
    pub train_start: usize,
    /// DQN: updates between target-network copies.
    #[arg(long, default_value_t = 2000)]
    pub target_update: u64,
    /// DQN: TD loss.
    #[arg(long, value_enum, default_value = "huber")]
    pub loss: LossArg,
    /// DQN: plain DQN targets instead of Double DQN.
    #[arg(long)]
    pub no_double: bool,
    /// DQN: the trainer's shield replaces a choice whose trajectory would meet an obstacle (the simulator's ground truth), as the deployed shield does: off, explore (random choices only) or all.
    #[arg(long, value_enum, default_value = "off")]
    pub train_shield: crate::dqn::TrainShield,
    /// DQN: how far ahead the trainer's shield looks, seconds (0.1 to 10, in steps of 0.1 s).
    #[arg(long, default_value_t = sim::trajectory::HORIZON_S)]
    pub train_shield_horizon: f32,
    /// DQN: a choice the trainer's shield replaces is also filed as a terminal transition with this penalty (200 is a collision's; 0: not filed).
    #[arg(long, default_value_t = 0.0)]
    pub train_shield_penalty: f32,
    /// DQN: rewards are scaled by this for learning.
    #[arg(long, default_value_t = 0.1)]
    pub reward_scale: f32,
    /// DQN: environments stepping together (an even number, 2 to 64); one update of 64 per round of their steps.
    #[arg(long, default_value_t = DqnConfig::default().envs)]
    pub envs: usize,
    /// DQN: steps of each return (1: the paper's one-step target).
    #[arg(long, default_value_t = DqnConfig::default().n_step)]
    pub n_step: usize,
    /// DQN: threads (1 or 2; same result).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// QL: learning rate alpha.
    #[arg(long, default_value_t = 0.1)]
    pub alpha: f32,
    /// No progress line.
    #[arg(long)]
    pub quiet: bool,
    /// Print a JSON summary on stdout at the end.
    #[arg(long)]
    pub json: bool,
}

impl Args {
    /// Checks the numeric flags' ranges.
    pub fn check(&self) -> Result<(), TrainError> {
        check("gamma", self.gamma, 0.0, 1.0)?;
        check("eps-min", self.eps_min, 0.0, 1.0)?;
        check("on-path", self.on_path, 0.0, 1.0)?;
        check("lr", self.lr, 1e-9, 1.0)?;
        check("alpha", self.alpha, 1e-6, 1.0)?;
        check("lr-final", self.lr_final, 0.0, 1.0)?;
        check("average", self.average, 0.0, 1.0)?;
        check("train-shield-horizon", self.train_shield_horizon, 0.1, 10.0)?;
        check("train-shield-penalty", self.train_shield_penalty, 0.0, 1e4)?;
        check("reward-scale", self.reward_scale, 1e-6, 1e6)?;
        if let Some(d) = self.eps_decay {
            check("eps-decay", d, 0.0, 1.0)?;
        }
        if !(1..=2).contains(&self.threads) {
            return Err(TrainError::Threads(self.threads));
        }
        if !(2..=crate::dqn::MAX_ENVS).contains(&self.envs) || !self.envs.is_multiple_of(2) {
            return Err(TrainError::Envs(self.envs));
        }
        if !(1..=crate::dqn::MAX_N_STEP).contains(&self.n_step) {
            return Err(TrainError::NStep(self.n_step));
        }
        Ok(())
    }

    /// The algorithm's name, as in file names and the summary.
    pub fn algo_name(&self) -> &'static str {
        match self.algo {
            Algo::Dqn => "dqn",
            Algo::Ql => "ql",
        }
    }

    /// `--out`, by default `ALGO.floepol`.
    pub fn out_path(&self) -> PathBuf {
        self.out
            .clone()
            .unwrap_or_else(|| PathBuf::from(format!("{}.floepol", self.algo_name())))
    }

    /// The defaults that depend on `--algo`.
    pub fn defaults(&self) -> AlgoDefaults {
        match self.algo {
            Algo::Dqn => AlgoDefaults::of(DQN_MIX, &DqnConfig::default().schedule),
            Algo::Ql => AlgoDefaults::of(
                "paper-case1,paper-case2,random",
                &QlConfig::default().schedule,
            ),
        }
    }

    /// `--episodes` or the algorithm's default; at least 1.
    pub fn episodes(&self) -> Result<u64, TrainError> {
        let episodes = self.episodes.unwrap_or(self.defaults().episodes);
        if episodes == 0 {
            return Err(TrainError::NoEpisodes);
        }
        Ok(episodes)
    }

    /// `--scenario` or the algorithm's default mix, one entry per item.
    pub fn scenarios(&self) -> Vec<String> {
        match &self.scenario {
            Some(list) => list.clone(),
            None => self
                .defaults()
                .scenario
                .split(',')
                .map(str::to_string)
                .collect(),
        }
    }

    /// `--eps-decay` or the algorithm's default.
    pub fn eps_decay(&self) -> f32 {
        self.eps_decay.unwrap_or(self.defaults().eps_decay)
    }

    /// `--validate-every` or the algorithm's default.
    pub fn validate_every(&self) -> u64 {
        self.validate_every
            .unwrap_or(self.defaults().validate_every)
    }

    /// `--validate-from` or the algorithm's default.
    pub fn validate_from(&self) -> u64 {
        self.validate_from.unwrap_or(self.defaults().validate_from)
    }
}

/// The DQN's default training mix: the paper's two cases weighted three times, the other
/// built-in scenarios once, and the random-world generator twice.
pub const DQN_MIX: &str = "paper-case1*3,paper-case2*3,club-room,hallway,hallway-payload,random*2";

/// What `floe train` uses where a flag is not given, per algorithm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlgoDefaults {
    pub scenario: &'static str,
    pub episodes: u64,
    pub eps_decay: f32,
    pub validate_every: u64,
    pub validate_from: u64,
}

impl AlgoDefaults {
    /// A mix and the loop settings of an algorithm's default configuration.
    fn of(scenario: &'static str, schedule: &LoopConfig) -> Self {
        Self {
            scenario,
            episodes: schedule.episodes,
            eps_decay: schedule.eps_decay,
            validate_every: schedule.validate_every,
            validate_from: schedule.validate_from,
        }
    }
}

impl Keep {
    /// `best` or `last`, as the policy file's metrics say.
    pub fn name(self) -> &'static str {
        match self {
            Keep::Best => "best",
            Keep::Last => "last",
        }
    }
}

impl From<ShapingArg> for Shaping {
    fn from(s: ShapingArg) -> Self {
        match s {
            ShapingArg::Geodesic => Shaping::Geodesic,
            ShapingArg::Euclidean => Shaping::Euclidean,
        }
    }
}

impl From<LossArg> for Loss {
    fn from(l: LossArg) -> Self {
        match l {
            LossArg::Huber => Loss::Huber,
            LossArg::Mse => Loss::Mse,
        }
    }
}

fn check(name: &'static str, value: f32, lo: f32, hi: f32) -> Result<(), TrainError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(TrainError::OutOfRange {
            name,
            lo,
            hi,
            value,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn parse(extra: &[&str]) -> Args {
        Args::parse_from(["floe-train", "--algo", "dqn"].iter().chain(extra))
    }

    #[test]
    fn the_command_line_is_consistent() {
        Args::command().debug_assert();
    }

    #[test]
    fn ranges_are_checked() {
        assert!(parse(&[]).check().is_ok());
        for bad in [
            ["--gamma", "1.5"],
            ["--eps-min=-0.1", "--quiet"],
            ["--on-path", "NaN"],
            ["--lr", "0"],
            ["--alpha", "2"],
            ["--reward-scale", "0"],
            ["--eps-decay", "1.1"],
        ] {
            assert!(
                matches!(parse(&bad).check(), Err(TrainError::OutOfRange { .. })),
                "{bad:?}"
            );
        }
        let e = parse(&["--threads", "3"]).check().unwrap_err();
        assert_eq!(e.to_string(), "--threads must be 1 or 2, got 3");
    }

    #[test]
    fn defaults_depend_on_the_algorithm() {
        let help = Args::command().render_long_help().to_string();
        assert!(help.contains(DQN_MIX), "the help names the DQN's mix");
        let dqn = parse(&[]);
        assert_eq!(dqn.episodes().unwrap(), 6000);
        assert_eq!(dqn.scenarios().len(), 6);
        assert_eq!(dqn.scenarios()[0], "paper-case1*3");
        assert_eq!(
            (dqn.eps_decay(), dqn.validate_every(), dqn.validate_from()),
            (0.998, 500, 4000)
        );
        assert_eq!((dqn.envs, dqn.n_step, dqn.lr_final), (16, 5, 0.1));
        assert_eq!(parse(&[]).out_path(), PathBuf::from("dqn.floepol"));
        let ql = Args::parse_from(["floe-train", "--algo", "ql"]);
        assert_eq!((ql.episodes().unwrap(), ql.algo_name()), (20_000, "ql"));
        assert_eq!(ql.scenarios(), ["paper-case1", "paper-case2", "random"]);
        assert_eq!(
            (ql.eps_decay(), ql.validate_every(), ql.validate_from()),
            (0.999, 500, 0)
        );
        let mine = parse(&["--scenario", "hallway,random*2", "--validate-from", "7"]);
        assert_eq!(mine.scenarios(), ["hallway", "random*2"]);
        assert_eq!(mine.validate_from(), 7);
        assert!(matches!(
            parse(&["--episodes", "0"]).episodes(),
            Err(TrainError::NoEpisodes)
        ));
        assert_eq!(Shaping::from(ShapingArg::Euclidean), Shaping::Euclidean);
        assert_eq!(Keep::Last.name(), "last");
    }
}
