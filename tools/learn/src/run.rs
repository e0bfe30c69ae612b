//! The pieces of the shared training loop ([`crate::trainer`]): episode statistics over
//! the last 100 episodes, the progress bar, the learning curve (CSV and PNG), validation
//! on held-out training seeds through the in-process stack (shield and SLAM-lite on, as
//! deployed), and writing the policy file.

use std::collections::VecDeque;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use floe_pipeline::{InProcessStack, StackOptions};
use floe_policy::Policy;
use floe_policy::file::{LoadedPolicy, PolicyFile, TrainingInfo};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{Serialize, Serializer};
use serde_json::{Map, Value};
use sim::episode::Outcome;
use sim::scenario::Scenario;

use crate::TRAIN_SEED_BIT;

/// One finished training episode, as the learning curve records it.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveRow {
    pub episode: u64,
    pub scenario: String,
    pub outcome: Outcome,
    pub steps: u64,
    pub episode_return: f32,
    pub epsilon: f32,
    pub mean_return_100: f32,
    pub success_rate_100: f32,
    pub env_steps: u64,
    pub updates: u64,
    pub wall_s: f64,
}

/// The sliding window and the curve.
#[derive(Debug, Default)]
pub struct Stats {
    window: VecDeque<(f32, bool)>,
    pub rows: Vec<CurveRow>,
    pub env_steps: u64,
}

impl Stats {
    /// Records an episode; returns its row.
    #[allow(clippy::too_many_arguments)]
    pub fn record(
        &mut self,
        scenario: &str,
        outcome: Outcome,
        steps: u64,
        episode_return: f32,
        epsilon: f32,
        updates: u64,
        wall_s: f64,
    ) -> &CurveRow {
        self.window
            .push_back((episode_return, outcome == Outcome::Goal));
        if self.window.len() > 100 {
            self.window.pop_front();
        }
        let n = self.window.len() as f32;
        let mean = self.window.iter().map(|w| w.0).sum::<f32>() / n;
        let success = self.window.iter().filter(|w| w.1).count() as f32 / n;
        self.rows.push(CurveRow {
            episode: self.rows.len() as u64 + 1,
            scenario: scenario.to_string(),
            outcome,
            steps,
            episode_return,
            epsilon,
            mean_return_100: mean,
            success_rate_100: success,
            env_steps: self.env_steps,
            updates,
            wall_s,
        });
        self.rows.last().expect("just pushed")
    }

    pub fn episodes(&self) -> u64 {
        self.rows.len() as u64
    }
}

/// The progress bar on stderr: an indicatif bar redrawn in place on a terminal, a plain
/// line every 10 s otherwise (logs).
#[derive(Debug)]
pub struct Progress {
    algo: &'static str,
    /// The bar, on a terminal unless quiet.
    bar: Option<ProgressBar>,
    last: Option<Instant>,
    start: Instant,
    quiet: bool,
}

impl Progress {
    /// For a run of `algo` over `total` episodes.
    pub fn new(algo: &'static str, total: u64, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template("{prefix} [{bar:24}] {msg}") {
                bar.set_style(style.progress_chars("##-"));
            }
            bar.set_prefix(algo);
            bar
        });
        Self {
            algo,
            bar,
            last: None,
            start: Instant::now(),
            quiet,
        }
    }

    pub fn elapsed_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Shows `row` if it is time (or `force`).
    pub fn show(&mut self, row: &CurveRow, total: u64, extra: &str, force: bool) {
        if self.quiet {
            return;
        }
        let every = if self.bar.is_some() { 0.25 } else { 10.0 };
        if !force && self.last.is_some_and(|t| t.elapsed().as_secs_f64() < every) {
            return;
        }
        self.last = Some(Instant::now());
        let wall = self.elapsed_s().max(1e-9);
        let message = format!(
            "episode {}/{total}  eps {:.3}  mean return(100) {:8.1}  success(100) {:5.1}%  env steps {}  {:.0} steps/s{extra}",
            row.episode,
            row.epsilon,
            row.mean_return_100,
            100.0 * row.success_rate_100,
            row.env_steps,
            row.env_steps as f64 / wall,
        );
        match &self.bar {
            Some(bar) => {
                bar.set_position(row.episode.min(total));
                bar.set_message(message);
            }
            None => {
                // The bar as text, for logs.
                let width = 24usize;
                let filled = ((row.episode as f64 / total.max(1) as f64) * width as f64) as usize;
                let bar: String = (0..width)
                    .map(|i| if i < filled.min(width) { '#' } else { '-' })
                    .collect();
                eprintln!("{} [{bar}] {message}", self.algo);
            }
        }
    }

    /// A line of its own (above the bar on a terminal), unless quiet.
    pub fn println(&self, line: &str) {
        if self.quiet {
            return;
        }
        match &self.bar {
            Some(bar) => bar.println(line),
            None => eprintln!("\n{line}"),
        }
    }

    /// Leaves the bar's last state on the terminal, and ends its line.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
            eprintln!();
        }
    }
}

/// `policies/dqn.floepol` -> `policies/dqn.<suffix>`.
pub fn sibling(out: &Path, suffix: &str) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "policy".into());
    out.with_file_name(format!("{stem}.{suffix}"))
}

/// Writes the learning curve as CSV.
pub fn write_curve_csv(path: &Path, rows: &[CurveRow]) -> Result<(), String> {
    let mut s = String::from(
        "episode,scenario,outcome,steps,return,epsilon,mean_return_100,success_rate_100,env_steps,updates,wall_s\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{:.3},{:.4},{:.3},{:.3},{},{},{:.2}\n",
            r.episode,
            r.scenario,
            r.outcome,
            r.steps,
            r.episode_return,
            r.epsilon,
            r.mean_return_100,
            r.success_rate_100,
            r.env_steps,
            r.updates,
            r.wall_s
        ));
    }
    write_file(path, s.as_bytes())
}

/// Writes a file, creating its directory; one-line error naming it.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    std::fs::write(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The learning curve as a PNG (no text rendering is available, so the legend is in
/// the CSV's header and the README): x is the episode; blue is the mean return over the
/// last 100 episodes (scaled from [-250, 250] to the plot's height), green the success
/// rate over the last 100 (0 to 1), grey epsilon (0 to 1); faint grid lines at every
/// tenth of each axis.
pub fn write_curve_png(path: &Path, rows: &[CurveRow]) -> Result<(), String> {
    let (w, h) = (10.0f32, 5.0f32);
    let mut pic = viz::Picture::new(w, h, 80.0).map_err(|e| e.to_string())?;
    let grid = viz::Rgba(225, 225, 225, 255);
    for i in 0..=10 {
        let x = w * i as f32 / 10.0;
        let y = h * i as f32 / 10.0;
        pic.path(
            &[
                sim::geometry::Vec2::new(x, 0.0),
                sim::geometry::Vec2::new(x, h),
            ],
            grid,
            1.0,
        );
        pic.path(
            &[
                sim::geometry::Vec2::new(0.0, y),
                sim::geometry::Vec2::new(w, y),
            ],
            grid,
            1.0,
        );
    }
    let axis = viz::Rgba::BLACK;
    pic.path(
        &[
            sim::geometry::Vec2::new(0.0, h),
            sim::geometry::Vec2::new(0.0, 0.0),
            sim::geometry::Vec2::new(w, 0.0),
        ],
        axis,
        2.0,
    );
    // the zero-return line
    pic.dashed_path(
        &[
            sim::geometry::Vec2::new(0.0, h * 0.5),
            sim::geometry::Vec2::new(w, h * 0.5),
        ],
        viz::Rgba::BLUE.with_alpha(120),
        1.0,
    );
    let n = rows.len().max(2) as f32;
    let step = (rows.len() / 2000).max(1);
    let series = |f: &dyn Fn(&CurveRow) -> f32| -> Vec<sim::geometry::Vec2> {
        rows.iter()
            .enumerate()
            .step_by(step)
            .map(|(i, r)| {
                sim::geometry::Vec2::new(w * i as f32 / (n - 1.0), h * f(r).clamp(0.0, 1.0))
            })
            .collect()
    };
    pic.path(&series(&|r| r.epsilon), viz::Rgba::GREY, 1.5);
    pic.path(
        &series(&|r| (r.mean_return_100 + 250.0) / 500.0),
        viz::Rgba::BLUE,
        2.0,
    );
    pic.path(&series(&|r| r.success_rate_100), viz::Rgba::GREEN, 2.0);
    let png = pic.encode_png().map_err(|e| e.to_string())?;
    write_file(path, &png)
}

/// A held-out check of a policy through the in-process stack (SLAM-lite and the shield,
/// as deployed) on the training scenarios, with training-range seeds.
#[derive(Debug, Clone)]
pub struct Validation {
    /// (scenario, its shortest path, its seeds).
    sets: Vec<(Scenario, f32, Vec<u64>)>,
}

/// A validation's result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Score {
    pub success_rate: f32,
    /// Mean path length over the shortest path, successful episodes (NaN if none).
    pub path_ratio: f32,
    pub episodes: usize,
}

impl Score {
    /// Higher is better: success, less a penalty for detours.
    pub fn value(&self) -> f32 {
        let detour = if self.path_ratio.is_finite() {
            (self.path_ratio - 1.0).max(0.0)
        } else {
            1.0
        };
        self.success_rate - 0.5 * detour
    }
}

impl Serialize for Score {
    /// `{episodes, success_rate, path_ratio_mean}`, the ratio null without a success.
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct ScoreJson {
            episodes: usize,
            success_rate: f32,
            path_ratio_mean: Option<f32>,
        }
        ScoreJson {
            episodes: self.episodes,
            success_rate: self.success_rate,
            path_ratio_mean: self.path_ratio.is_finite().then_some(self.path_ratio),
        }
        .serialize(serializer)
    }
}

impl Validation {
    /// The trainers' periodic check: after every `every` episodes (0: never) validates
    /// `policy` (wrapped by `as_policy`), reports the score on `progress`, and keeps it in
    /// `best` if it scores at least as well as the best so far (a later tie wins).
    pub fn keep_best<P: Clone>(
        &self,
        every: u64,
        episodes: u64,
        policy: &P,
        as_policy: impl FnOnce(P) -> Policy,
        progress: &Progress,
        best: &mut Option<(u64, Score, P)>,
    ) {
        if every == 0 || !episodes.is_multiple_of(every) || self.is_empty() {
            return;
        }
        let score = self.run(&as_policy(policy.clone()));
        progress.println(&format!(
            "validation after {episodes} episodes: success {:.1}%, path ratio {:.3} (score {:.3})",
            100.0 * score.success_rate,
            score.path_ratio,
            score.value()
        ));
        if best.as_ref().is_none_or(|b| score.value() >= b.1.value()) {
            *best = Some((episodes, score, policy.clone()));
        }
    }

    /// `seeds_per_scenario` seeds (training range, never evaluation seeds) on each of
    /// `scenarios`.
    pub fn new(scenarios: Vec<Scenario>, seeds_per_scenario: usize, train_seed: u64) -> Self {
        Self::weighted(
            scenarios
                .into_iter()
                .map(|s| (s, seeds_per_scenario))
                .collect(),
            train_seed,
        )
    }

    /// Each scenario with its own number of seeds.
    pub fn weighted(scenarios: Vec<(Scenario, usize)>, train_seed: u64) -> Self {
        let sets = scenarios
            .into_iter()
            .filter(|(_, n)| *n > 0)
            .filter_map(|(s, n)| {
                let len = sim::path::shortest_path(&s)?.length_m;
                let seeds = (0..n as u64)
                    .map(|k| TRAIN_SEED_BIT | crate::mix(train_seed ^ 0x7A11D, k))
                    .collect();
                Some((s, len, seeds))
            })
            .collect();
        Self { sets }
    }

    pub fn is_empty(&self) -> bool {
        self.sets.is_empty()
    }

    /// Runs every (scenario, seed) greedily, on two threads.
    pub fn run(&self, policy: &Policy) -> Score {
        let jobs: Vec<(usize, u64)> = self
            .sets
            .iter()
            .enumerate()
            .flat_map(|(i, set)| set.2.iter().map(move |&s| (i, s)))
            .collect();
        let run_part = |part: &[(usize, u64)]| -> Vec<(bool, f32)> {
            let mut stacks: Vec<Option<InProcessStack>> =
                (0..self.sets.len()).map(|_| None).collect();
            part.iter()
                .map(|&(i, seed)| {
                    let stack = stacks[i].get_or_insert_with(|| {
                        InProcessStack::new(
                            self.sets[i].0.clone(),
                            policy.clone(),
                            StackOptions::default(),
                        )
                        .expect("a validated scenario builds a stack")
                    });
                    let run = stack.run_episode(seed, 0);
                    let ok = run.summary.outcome.as_str() == "goal";
                    (ok, run.summary.path_length_m as f32 / self.sets[i].1)
                })
                .collect()
        };
        let (a, b) = jobs.split_at(jobs.len() / 2);
        let results: Vec<(bool, f32)> = std::thread::scope(|s| {
            let h = s.spawn(|| run_part(b));
            let mut r = run_part(a);
            r.extend(h.join().unwrap_or_default());
            r
        });
        let n = results.len().max(1);
        let ok: Vec<f32> = results.iter().filter(|r| r.0).map(|r| r.1).collect();
        Score {
            success_rate: ok.len() as f32 / n as f32,
            path_ratio: if ok.is_empty() {
                f32::NAN
            } else {
                ok.iter().sum::<f32>() / ok.len() as f32
            },
            episodes: results.len(),
        }
    }
}

/// Writes the policy file with its header.
pub fn save_policy(
    out: &Path,
    policy: LoadedPolicy,
    hyper: Map<String, Value>,
    training: TrainingInfo,
    metrics: Map<String, Value>,
) -> Result<(), String> {
    let mut file = PolicyFile::new(policy, hyper, training, crate::now_rfc3339());
    file.header.metrics = metrics;
    let bytes = file.to_bytes().map_err(|e| e.to_string())?;
    write_file(out, &bytes)
}
