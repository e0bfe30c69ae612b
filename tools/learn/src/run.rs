//! The pieces of the shared training loop ([`crate::trainer`]): episode statistics over
//! the last 100 episodes, the progress bar, the learning curve (CSV and chart), validation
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
    /// The validation run after this episode, if one was.
    pub validation: Option<Score>,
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
            validation: None,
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

/// The learning curve CSV's columns.
pub const CURVE_COLUMNS: &str = "episode,scenario,outcome,steps,return,epsilon,mean_return_100,success_rate_100,env_steps,updates,wall_s,validation_success,validation_path_ratio";

/// Writes the learning curve as CSV (the validation columns empty where none ran).
pub fn write_curve_csv(path: &Path, rows: &[CurveRow]) -> Result<(), String> {
    let mut s = format!("{CURVE_COLUMNS}\n");
    for r in rows {
        let (vs, vr) = match r.validation {
            Some(v) => (
                format!("{:.3}", v.success_rate),
                if v.path_ratio.is_finite() {
                    format!("{:.4}", v.path_ratio)
                } else {
                    String::new()
                },
            ),
            None => (String::new(), String::new()),
        };
        s.push_str(&format!(
            "{},{},{},{},{:.3},{:.4},{:.3},{:.3},{},{},{:.2},{vs},{vr}\n",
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

/// Reads a learning curve CSV written by [`write_curve_csv`] (or by an earlier floe, without
/// the validation columns). Errors name the file, line and column.
pub fn read_curve_csv(path: &Path) -> Result<Vec<CurveRow>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| h.trim() == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| {
            format!(
                "{}:1: no column {name} (not a learning curve CSV)",
                path.display()
            )
        })
    };
    let [
        episode,
        scenario,
        outcome,
        steps,
        ret,
        eps,
        mean,
        success,
        env_steps,
        updates,
        wall,
    ] = [
        "episode",
        "scenario",
        "outcome",
        "steps",
        "return",
        "epsilon",
        "mean_return_100",
        "success_rate_100",
        "env_steps",
        "updates",
        "wall_s",
    ]
    .map(need);
    let (episode, scenario, outcome, steps, ret, eps, mean, success, env_steps, updates, wall) = (
        episode?, scenario?, outcome?, steps?, ret?, eps?, mean?, success?, env_steps?, updates?,
        wall?,
    );
    let (vsuccess, vratio) = (col("validation_success"), col("validation_path_ratio"));
    let mut rows = Vec::new();
    for (n, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let fields: Vec<&str> = line.split(',').collect();
        let at = |i: usize, name: &str| -> Result<&str, String> {
            fields
                .get(i)
                .map(|f| f.trim())
                .ok_or_else(|| format!("{}:{}: missing field {name}", path.display(), n + 2))
        };
        let bad = |name: &str, v: &str| {
            format!("{}:{}: {name}: cannot read {v:?}", path.display(), n + 2)
        };
        let int = |i: usize, name: &str| -> Result<u64, String> {
            let v = at(i, name)?;
            v.parse().map_err(|_| bad(name, v))
        };
        let real = |i: usize, name: &str| -> Result<f64, String> {
            let v = at(i, name)?;
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(name, v))
        };
        // Returns within +-1e9 and rates within [0, 1], as f32 (what the curve holds): a value
        // out of range is the file's fault, not the picture's.
        let single = |i: usize, name: &str, lo: f32, hi: f32| -> Result<f32, String> {
            let v = at(i, name)?;
            v.parse::<f32>()
                .ok()
                .filter(|x| x.is_finite() && (lo..=hi).contains(x))
                .ok_or_else(|| bad(name, v))
        };
        let outcome = match at(outcome, "outcome")? {
            "goal" => Outcome::Goal,
            "collision" => Outcome::Collision,
            "timeout" => Outcome::Timeout,
            "running" => Outcome::Running,
            v => return Err(bad("outcome", v)),
        };
        let validation = match vsuccess.and_then(|i| fields.get(i)).map(|f| f.trim()) {
            None | Some("") => None,
            Some(v) => Some(Score {
                success_rate: v
                    .parse::<f32>()
                    .ok()
                    .filter(|x| (0.0..=1.0).contains(x))
                    .ok_or_else(|| bad("validation_success", v))?,
                path_ratio: vratio
                    .and_then(|i| fields.get(i))
                    .and_then(|f| f.trim().parse::<f32>().ok())
                    .unwrap_or(f32::NAN),
                episodes: 0,
            }),
        };
        rows.push(CurveRow {
            episode: int(episode, "episode")?,
            scenario: at(scenario, "scenario")?.to_string(),
            outcome,
            steps: int(steps, "steps")?,
            episode_return: single(ret, "return", -1e9, 1e9)?,
            epsilon: single(eps, "epsilon", 0.0, 1.0)?,
            mean_return_100: single(mean, "mean_return_100", -1e9, 1e9)?,
            success_rate_100: single(success, "success_rate_100", 0.0, 1.0)?,
            env_steps: int(env_steps, "env_steps")?,
            updates: int(updates, "updates")?,
            wall_s: real(wall, "wall_s")?,
            validation,
        });
    }
    Ok(rows)
}

/// Writes a file, creating its directory; one-line error naming it.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    std::fs::write(path, bytes).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The learning curve as a chart: episodes on x; the top panel the success rate over the
/// last 100 episodes, epsilon and the validation results (0 to 1), the bottom panel the
/// mean return over the last 100 episodes.
pub fn curve_chart(algo: &str, seed: Option<u64>, rows: &[CurveRow]) -> viz::chart::LineChart {
    use viz::chart::{LineChart, Panel, Series};
    // At most about 2000 points a series: a long run's curve stays light.
    let step = (rows.len() / 2000).max(1);
    let series = |f: &dyn Fn(&CurveRow) -> f32| -> Vec<(f64, f64)> {
        rows.iter()
            .step_by(step)
            .chain(rows.last())
            .map(|r| (r.episode as f64, f64::from(f(r))))
            .collect()
    };
    let validation: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| {
            r.validation
                .map(|v| (r.episode as f64, f64::from(v.success_rate)))
        })
        .collect();
    let last = rows.last();
    let episodes = last.map_or(0, |r| r.episode);
    // In f64: f32 returns near its limits would overflow the padding.
    let (lo, hi) = rows
        .iter()
        .map(|r| f64::from(r.mean_return_100))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo.is_finite() {
        let pad = ((hi - lo) * 0.08).max(1.0);
        (lo - pad, hi + pad)
    } else {
        (-1.0, 1.0)
    };
    let mut top = vec![
        Series::line(
            "success rate, last 100 episodes",
            viz::Rgba::GREEN,
            2.0,
            series(&|r| r.success_rate_100),
        ),
        Series::dashed(
            "epsilon (exploration)",
            viz::Rgba::GREY,
            1.5,
            series(&|r| r.epsilon),
        ),
    ];
    top.push(Series::markers(
        "validation success (held-out training seeds)",
        viz::Rgba::ORANGE,
        validation,
    ));
    LineChart {
        title: format!(
            "{} learning curve{}: {} episodes",
            algo.to_uppercase(),
            seed.map_or(String::new(), |s| format!(", training seed {s}")),
            viz::chart::number(episodes as f64)
        ),
        subtitle: last.map(|r| {
            let mut mix: Vec<&str> = Vec::new();
            for r in rows {
                if !mix.contains(&r.scenario.as_str()) {
                    mix.push(&r.scenario);
                }
            }
            format!(
                "on {}: {} env steps, {} updates, {:.0} s of training; last 100 episodes: success {:.0} %, mean return {:.1}",
                mix.join(", "),
                viz::chart::number(r.env_steps as f64),
                viz::chart::number(r.updates as f64),
                r.wall_s,
                100.0 * r.success_rate_100,
                r.mean_return_100
            )
        }),
        x_desc: "episode".into(),
        x_range: 0.0..(episodes.max(1) as f64),
        panels: vec![
            Panel {
                y_desc: "rate (0 to 1)".into(),
                y_range: 0.0..1.05,
                series: top,
            },
            Panel {
                y_desc: "return".into(),
                y_range: lo..hi,
                series: vec![Series::line(
                    "mean return, last 100 episodes",
                    viz::Rgba::BLUE,
                    2.0,
                    series(&|r| r.mean_return_100),
                )],
            },
        ],
        panel_size: (900, 300),
    }
}

/// Draws the learning curve ([`curve_chart`]) as a PNG.
pub fn write_curve_png(
    path: &Path,
    algo: &str,
    seed: Option<u64>,
    rows: &[CurveRow],
) -> Result<viz::Rendered, String> {
    let r = curve_chart(algo, seed, rows)
        .render()
        .map_err(|e| e.to_string())?;
    r.save(path).map_err(|e| e.to_string())?;
    Ok(r)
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
    /// The score of (reached the goal, path ratio) episodes.
    pub fn of(episodes: impl Iterator<Item = (bool, f32)>) -> Self {
        let (mut n, mut ok, mut ratio_sum) = (0usize, 0usize, 0.0f32);
        for (goal, ratio) in episodes {
            n += 1;
            if goal {
                ok += 1;
                ratio_sum += ratio;
            }
        }
        Score {
            success_rate: ok as f32 / n.max(1) as f32,
            path_ratio: if ok == 0 {
                f32::NAN
            } else {
                ratio_sum / ok as f32
            },
            episodes: n,
        }
    }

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
    /// The trainers' periodic check: when `due`, validates `policy` (wrapped by
    /// `as_policy`) after `episodes` episodes, reports the score on `progress`, and keeps
    /// it in `best` if it scores at least as well as the best so far (a later tie wins).
    pub fn keep_best<P: Clone>(
        &self,
        due: bool,
        episodes: u64,
        policy: &P,
        as_policy: impl FnOnce(P) -> Policy,
        progress: &Progress,
        best: &mut Option<(u64, Validated, P)>,
    ) -> Option<Validated> {
        if !due || self.is_empty() {
            return None;
        }
        let validated = self.run(&as_policy(policy.clone()));
        let score = validated.score;
        progress.println(&format!(
            "validation after {episodes} episodes: success {:.1}%, path ratio {:.3} (score {:.3})",
            100.0 * score.success_rate,
            score.path_ratio,
            score.value()
        ));
        if best
            .as_ref()
            .is_none_or(|b| score.value() >= b.1.score.value())
        {
            *best = Some((episodes, validated.clone(), policy.clone()));
        }
        Some(validated)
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

    /// Runs every (scenario, seed) greedily, on two threads: the score over all of
    /// them, and scenario by scenario.
    ///
    /// The two threads take the next job from one queue, the scenarios with the longest
    /// shortest paths first (their episodes are the longest), so that neither waits for
    /// the other at the end; the results go back in (scenario, seed) order, so the score
    /// does not depend on which thread ran what.
    pub fn run(&self, policy: &Policy) -> Validated {
        let jobs: Vec<(usize, u64)> = self
            .sets
            .iter()
            .enumerate()
            .flat_map(|(i, set)| set.2.iter().map(move |&s| (i, s)))
            .collect();
        let mut queue: Vec<usize> = (0..jobs.len()).collect();
        queue.sort_by(|&a, &b| self.sets[jobs[b].0].1.total_cmp(&self.sets[jobs[a].0].1));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let run_queue = || -> Vec<(usize, bool, f32)> {
            let mut stacks: Vec<Option<InProcessStack>> =
                (0..self.sets.len()).map(|_| None).collect();
            let mut done = Vec::new();
            loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&j) = queue.get(k) else {
                    return done;
                };
                let (i, seed) = jobs[j];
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
                done.push((j, ok, run.summary.path_length_m as f32 / self.sets[i].1));
            }
        };
        let mut by_job: Vec<(usize, bool, f32)> = std::thread::scope(|s| {
            let other = s.spawn(run_queue);
            let mut r = run_queue();
            r.extend(other.join().unwrap_or_default());
            r
        });
        by_job.sort_by_key(|r| r.0);
        // (set, reached the goal, path ratio), in job order.
        let results: Vec<(usize, bool, f32)> = by_job
            .iter()
            .map(|&(j, ok, ratio)| (jobs[j].0, ok, ratio))
            .collect();
        let sets = self
            .sets
            .iter()
            .enumerate()
            .map(|(i, set)| SetScore {
                scenario: set.0.name.clone(),
                score: Score::of(results.iter().filter(|r| r.0 == i).map(|r| (r.1, r.2))),
            })
            .collect();
        Validated {
            score: Score::of(results.iter().map(|r| (r.1, r.2))),
            sets,
        }
    }
}

/// A validation: the score over all its episodes, and per scenario.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Validated {
    pub score: Score,
    pub sets: Vec<SetScore>,
}

/// One validation scenario's score.
#[derive(Debug, Clone, PartialEq)]
pub struct SetScore {
    pub scenario: String,
    pub score: Score,
}

impl Validated {
    /// A Markdown table: one row per scenario (several pool worlds of a name are one
    /// row each), then all of them.
    pub fn table(&self) -> String {
        let mut t =
            String::from("| scenario | episodes | success | path ratio |\n|---|---|---|---|\n");
        let row = |t: &mut String, name: &str, s: &Score| {
            let ratio = if s.path_ratio.is_finite() {
                format!("{:.3}", s.path_ratio)
            } else {
                "-".into()
            };
            let rate = 100.0 * s.success_rate;
            t.push_str(&format!(
                "| {name} | {} | {rate:.1} % | {ratio} |\n",
                s.episodes
            ));
        };
        for set in &self.sets {
            row(&mut t, &set.scenario, &set.score);
        }
        row(&mut t, "all", &self.score);
        t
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scores_combine_and_tabulate() {
        let a = Score::of([(true, 1.1), (false, 9.0), (true, 1.3), (true, 1.2)].into_iter());
        assert_eq!((a.episodes, a.success_rate), (4, 0.75));
        assert!((a.path_ratio - 1.2).abs() < 1e-6);
        let none = Score::of([(false, 1.0)].into_iter());
        assert!(none.path_ratio.is_nan() && none.success_rate == 0.0);
        assert_eq!(Score::of(std::iter::empty()).episodes, 0);
        let v = Validated {
            score: a,
            sets: vec![
                SetScore {
                    scenario: "paper-case1".into(),
                    score: a,
                },
                SetScore {
                    scenario: "hallway".into(),
                    score: none,
                },
            ],
        };
        let table = v.table();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 5, "{table}");
        assert_eq!(lines[2], "| paper-case1 | 4 | 75.0 % | 1.200 |");
        assert_eq!(lines[3], "| hallway | 1 | 0.0 % | - |");
        assert!(lines[4].starts_with("| all | 4 |"));
    }

    fn rows() -> Vec<CurveRow> {
        let mut stats = Stats::default();
        for i in 0..250u64 {
            let outcome = if i % 3 == 0 {
                Outcome::Goal
            } else {
                Outcome::Collision
            };
            stats.env_steps += 100;
            stats.record(
                "paper-case1",
                outcome,
                100,
                i as f32 - 100.0,
                0.99f32.powi(i as i32),
                i * 10,
                i as f64 * 0.1,
            );
            if (i + 1) % 100 == 0 {
                stats.rows.last_mut().unwrap().validation = Some(Score {
                    success_rate: 0.5,
                    path_ratio: 1.1,
                    episodes: 20,
                });
            }
        }
        stats.rows
    }

    #[test]
    fn the_curve_round_trips_through_its_csv() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.curve.csv");
        let rows = rows();
        write_curve_csv(&path, &rows).unwrap();
        let back = read_curve_csv(&path).unwrap();
        assert_eq!(back.len(), rows.len());
        assert_eq!(back[99].validation.map(|v| v.success_rate), Some(0.5));
        assert!(back[98].validation.is_none());
        assert_eq!(back[249].env_steps, rows[249].env_steps);
        assert_eq!(back[249].outcome, rows[249].outcome);
        assert!((back[249].epsilon - rows[249].epsilon).abs() < 1e-4);
        // a file of an earlier floe, without the validation columns, still reads
        let old = dir.path().join("old.csv");
        std::fs::write(&old, "episode,scenario,outcome,steps,return,epsilon,mean_return_100,success_rate_100,env_steps,updates,wall_s\n4,random,collision,145,-197.703,0.9703,-189.963,0.000,1324,630,0.14\n").unwrap();
        assert_eq!(read_curve_csv(&old).unwrap().len(), 1);
        std::fs::write(&old, "episode,scenario,outcome,steps,return,epsilon,mean_return_100,success_rate_100,env_steps,updates,wall_s\n4,random,crashed,145,-1,0.9,-1,0,1,1,0.1\n").unwrap();
        let e = read_curve_csv(&old).unwrap_err();
        assert!(
            e.ends_with("old.csv:2: outcome: cannot read \"crashed\""),
            "{e}"
        );
        std::fs::write(&old, "a,b\n").unwrap();
        assert!(
            read_curve_csv(&old)
                .unwrap_err()
                .contains(":1: no column episode")
        );
    }

    #[test]
    fn the_curve_has_labelled_panels_a_legend_and_its_size() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("x.curve.png");
        let r = write_curve_png(&png, "dqn", Some(3), &rows()).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(viz::png_size(&bytes), Some((r.width, r.height)));
        assert!(
            r.width > 900 && r.height > 600,
            "{} x {}",
            r.width,
            r.height
        );
        assert_eq!(
            r.legend,
            [
                "success rate, last 100 episodes",
                "epsilon (exploration)",
                "validation success (held-out training seeds)",
                "mean return, last 100 episodes",
            ]
        );
        let chart = curve_chart("dqn", Some(3), &rows());
        assert_eq!(
            chart.title,
            "DQN learning curve, training seed 3: 250 episodes"
        );
        assert_eq!(
            chart.panels[0].series[2].points.len(),
            2,
            "two validations marked"
        );
        // without validations the legend does not list them
        let mut bare = rows();
        bare.iter_mut().for_each(|r| r.validation = None);
        let legend: Vec<String> = curve_chart("ql", None, &bare)
            .legend()
            .into_iter()
            .map(|e| e.label)
            .collect();
        assert!(
            !legend.iter().any(|l| l.starts_with("validation")),
            "{legend:?}"
        );
    }
}
