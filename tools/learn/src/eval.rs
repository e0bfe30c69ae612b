//! `floe eval`: policies x scenarios x seeds, measured.
//!
//! Episode `i` of a (scenario, policy) pair runs with seed `seed + i` (what
//! `floe-sim --seed seed+i --episodes 1` runs, and `InProcessStack::run_episode(seed, i)`).
//! The scenario `random` means the generator: episode `i` runs on world
//! `random:<seed + i>`, so `--episodes 100` is 100 worlds.
//!
//! In-process (the default) every episode goes through `floe_pipeline::InProcessStack`,
//! the four processes' step functions composed tick for tick (SLAM-lite and the safety
//! shield included, as deployed), on `--jobs` threads. With `--ipc` every episode starts
//! the four real binaries in lockstep under a namespace of their own and reads
//! `floe-sim`'s JSON summary and trajectory: the same seeds give the same results.
//!
//! Per row: rates over all episodes; path length, path ratio (path length over the
//! scenario's shortest feasible path) and simulated time over the *successful* episodes
//! (the paper's Table 3 reports the runs that reached the target); decision time (the
//! observation, the policy and the shield, per tick) as p50/p99 over every decision
//! (in-process only: through IPC it is the end-to-end latency that is measured).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use floe_launch::stack::{Node, Stack, StackError, Stderr};
use floe_pipeline::{InProcessStack, StackOptions};
use floe_policy::Policy;
use floe_policy::shield::ShieldParams;
use serde::Serialize;
use sim::geometry::Vec2;
use sim::scenario::Scenario;

use crate::run::write_file;

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    pub scenarios: Vec<String>,
    pub policies: Vec<String>,
    pub episodes: u32,
    pub seed: u64,
    /// An exact list of seeds (`--seeds-file`): episode i uses `seed_list[i]`, and `episodes`
    /// and `seed` are not used.
    pub seed_list: Option<Vec<u64>>,
    pub out: PathBuf,
    pub ipc: bool,
    pub shield: bool,
    pub jobs: usize,
    /// Where the floe binaries are (for `--ipc`).
    pub bin_dir: PathBuf,
    pub quiet: bool,
}

impl EvalConfig {
    /// The seed of episode `i`: `seed + i`, or the list's i-th.
    pub fn episode_seed(&self, i: u32) -> u64 {
        match &self.seed_list {
            Some(list) => list.get(i as usize).copied().unwrap_or(0),
            None => self.seed.wrapping_add(i as u64),
        }
    }

    /// Episodes per scenario and policy.
    pub fn episode_count(&self) -> u32 {
        self.seed_list
            .as_ref()
            .map_or(self.episodes, |l| l.len() as u32)
    }

    /// Every episode's seed, in order.
    pub fn seeds(&self) -> Vec<u64> {
        (0..self.episode_count())
            .map(|i| self.episode_seed(i))
            .collect()
    }
}

/// At most this many seeds in a `--seeds-file`.
pub const MAX_SEEDS: usize = 100_000;

/// Reads a `--seeds-file`: seeds separated by commas, spaces or newlines, `#` starting a
/// comment. Errors name the file and line: a token that is not a seed, a seed listed twice,
/// no seed at all, more than [`MAX_SEEDS`].
pub fn read_seeds_file(path: &Path) -> Result<Vec<u64>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut seeds = Vec::new();
    let mut first_line = std::collections::HashMap::new();
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let body = line.split('#').next().unwrap_or("");
        for token in body.split(|c: char| c == ',' || c.is_whitespace()) {
            if token.is_empty() {
                continue;
            }
            let seed: u64 = token.parse().map_err(|_| {
                format!(
                    "{}:{line_no}: cannot read seed {token:?} (a whole number from 0 to 2^64-1)",
                    path.display()
                )
            })?;
            if let Some(first) = first_line.insert(seed, line_no) {
                return Err(format!(
                    "{}:{line_no}: seed {seed} is listed twice (first on line {first})",
                    path.display()
                ));
            }
            if seeds.len() == MAX_SEEDS {
                return Err(format!(
                    "{}:{line_no}: more than {MAX_SEEDS} seeds",
                    path.display()
                ));
            }
            seeds.push(seed);
        }
    }
    if seeds.is_empty() {
        return Err(format!("{}: lists no seed", path.display()));
    }
    Ok(seeds)
}

/// Seeds as a reader wants them: "0..99" for a run of consecutive seeds, the list when it
/// is short, else the first and last few with the count.
pub fn seeds_text(seeds: &[u64]) -> String {
    match seeds {
        [] => "none".into(),
        [one] => one.to_string(),
        _ if seeds.windows(2).all(|w| w[1] == w[0].wrapping_add(1)) => {
            format!("{}..{}", seeds[0], seeds[seeds.len() - 1])
        }
        _ if seeds.len() <= 12 => seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", "),
        _ => format!(
            "{}, {}, {}, ..., {} ({} seeds)",
            seeds[0],
            seeds[1],
            seeds[2],
            seeds[seeds.len() - 1],
            seeds.len()
        ),
    }
}

/// One episode's result.
#[derive(Debug, Clone)]
pub struct EpisodeResult {
    pub world: String,
    pub seed: u64,
    pub outcome: String,
    pub path_length_m: f64,
    pub shortest_m: f64,
    pub sim_time_s: f64,
    pub ticks: u64,
    pub min_clearance_m: f64,
    pub decision_ns: Vec<u32>,
    pub e2e_p50_us: Option<f64>,
    pub trajectory: Vec<Vec2>,
}

/// One row of the report (a scenario x policy pair).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub scenario: String,
    pub policy: String,
    pub mode: &'static str,
    pub shield: bool,
    pub episodes: usize,
    pub first_seed: u64,
    pub success_rate: f64,
    pub collision_rate: f64,
    pub timeout_rate: f64,
    /// Successful episodes.
    pub path_length_m_mean: Option<f64>,
    pub path_length_m_std: Option<f64>,
    pub path_ratio_mean: Option<f64>,
    pub path_ratio_max: Option<f64>,
    pub shortest_path_m_mean: f64,
    pub sim_time_s_mean: Option<f64>,
    pub min_clearance_m_mean: f64,
    pub decision_us_p50: Option<f64>,
    pub decision_us_p99: Option<f64>,
    pub e2e_latency_us_p50: Option<f64>,
    pub wall_s: f64,
    /// Per episode: (seed, outcome, path length) for cross-checks.
    #[serde(skip)]
    pub results: Vec<EpisodeResult>,
}

/// A policy to evaluate: its report name, the policy, and the `--policy` argument for
/// `floe-policy`.
#[derive(Debug, Clone)]
pub struct PolicySel {
    pub name: String,
    pub policy: Policy,
    pub arg: String,
}

/// Resolves `dqn`, `ql`, `dwa` (built in) or a policy file.
pub fn resolve_policy(s: &str) -> Result<PolicySel, String> {
    let policy = floe_policy::load_policy(s).map_err(|e| e.to_string())?;
    let (name, arg) = if floe_policy::BUILTIN_POLICIES.contains(&s) {
        (s.to_string(), s.to_string())
    } else {
        let p = Path::new(s);
        let name = p
            .file_stem()
            .map(|x| x.to_string_lossy().into_owned())
            .unwrap_or_else(|| s.to_string());
        let abs = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        (name, abs.display().to_string())
    };
    Ok(PolicySel { name, policy, arg })
}

/// A scenario to evaluate on.
#[derive(Debug, Clone)]
pub enum ScenarioSel {
    Fixed {
        scenario: Box<Scenario>,
        shortest_m: f64,
        /// What the processes are given as `--scenario`: the argument as typed, a file as an
        /// absolute path (so `--ipc` runs the same world as in-process).
        arg: String,
    },
    Random,
}

impl ScenarioSel {
    pub fn parse(s: &str) -> Result<Self, String> {
        if s == "random" {
            return Ok(Self::Random);
        }
        let scenario = Scenario::load(s).map_err(|e| e.to_string())?;
        let shortest_m = sim::path::shortest_path(&scenario)
            .ok_or_else(|| format!("scenario {s} has no feasible route from start to goal"))?
            .length_m as f64;
        let path = std::path::Path::new(s);
        let arg = match std::fs::canonicalize(path) {
            Ok(abs) if path.is_file() && abs.to_str().is_some() => {
                abs.to_string_lossy().into_owned()
            }
            _ => s.to_owned(),
        };
        Ok(Self::Fixed {
            scenario: Box::new(scenario),
            shortest_m,
            arg,
        })
    }

    /// The world of the episode seeded `seed`, its label in the report, its `--scenario`
    /// argument for the processes and its shortest path.
    pub fn world(&self, seed: u64) -> (Scenario, String, String, f64) {
        match self {
            Self::Fixed {
                scenario,
                shortest_m,
                arg,
            } => (
                scenario.as_ref().clone(),
                scenario.name.clone(),
                arg.clone(),
                *shortest_m,
            ),
            Self::Random => {
                let ws = seed;
                let s = sim::random_world::generate(ws);
                let len = sim::path::shortest_path(&s).map_or(f64::NAN, |p| p.length_m as f64);
                (s, format!("random:{ws}"), format!("random:{ws}"), len)
            }
        }
    }
}

/// Runs one episode in-process.
pub fn run_in_process(
    scenario: &Scenario,
    world: &str,
    shortest_m: f64,
    policy: &Policy,
    seed: u64,
    shield: bool,
) -> Result<EpisodeResult, String> {
    let options = StackOptions {
        shield: shield.then(ShieldParams::default),
        ..StackOptions::default()
    };
    let stack = InProcessStack::new(scenario.clone(), policy.clone(), options)?;
    let run = stack.run_episode(seed, 0);
    Ok(EpisodeResult {
        world: world.to_string(),
        seed,
        outcome: run.summary.outcome.to_string(),
        path_length_m: run.summary.path_length_m,
        shortest_m,
        sim_time_s: run.summary.sim_time_s,
        ticks: run.summary.ticks,
        min_clearance_m: run.summary.min_clearance_m,
        decision_ns: run.decision_ns,
        e2e_p50_us: None,
        trajectory: run.trajectory.iter().map(|p| p.position()).collect(),
    })
}

/// Runs one episode through the four real processes in lockstep (a [`Stack`] of its own:
/// fresh namespace, everything stopped and cleaned up when it ends, also on error).
pub fn run_ipc(
    bin_dir: &Path,
    world: &str,
    scenario_arg: &str,
    shortest_m: f64,
    policy_arg: &str,
    seed: u64,
    shield: bool,
) -> Result<EpisodeResult, String> {
    let context = |e: StackError| format!("{world} seed {seed} through the processes: {e}");
    let mut stack = Stack::builder("eval")
        .bin_dir(bin_dir)
        .scenario(scenario_arg)
        .policy(policy_arg)
        .args(Node::Policy, (!shield).then_some("--no-shield"))
        .stderr(Stderr::Files)
        .sim_timeout(Duration::from_secs(900))
        .start()
        .map_err(context)?;
    let run = stack.run_lockstep(seed, 1).map_err(context)?;
    stack.stop();
    let summary = run.summary();
    Ok(EpisodeResult {
        world: world.to_string(),
        seed,
        outcome: summary.outcome.to_string(),
        path_length_m: summary.path_length_m,
        shortest_m,
        sim_time_s: summary.sim_time_s,
        ticks: summary.ticks,
        min_clearance_m: summary.min_clearance_m,
        decision_ns: Vec::new(),
        e2e_p50_us: Some(summary.e2e_latency_us.p50),
        trajectory: run.trajectory.iter().map(|r| Vec2::new(r.x, r.y)).collect(),
    })
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn std_dev(v: &[f64]) -> Option<f64> {
    let m = mean(v)?;
    Some((v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt())
}

fn quantile_us(sorted_ns: &[u32], q: f64) -> Option<f64> {
    if sorted_ns.is_empty() {
        return None;
    }
    let i = ((sorted_ns.len() - 1) as f64 * q).round() as usize;
    Some(sorted_ns[i] as f64 / 1000.0)
}

/// Aggregates episodes into a row.
pub fn aggregate(
    scenario: &str,
    policy: &str,
    cfg: &EvalConfig,
    results: Vec<EpisodeResult>,
    wall_s: f64,
) -> Row {
    let n = results.len().max(1) as f64;
    let rate = |o: &str| results.iter().filter(|r| r.outcome == o).count() as f64 / n;
    let ok: Vec<&EpisodeResult> = results.iter().filter(|r| r.outcome == "goal").collect();
    let lengths: Vec<f64> = ok.iter().map(|r| r.path_length_m).collect();
    let ratios: Vec<f64> = ok
        .iter()
        .map(|r| r.path_length_m / r.shortest_m)
        .filter(|x| x.is_finite())
        .collect();
    let times: Vec<f64> = ok.iter().map(|r| r.sim_time_s).collect();
    let mut ns: Vec<u32> = results
        .iter()
        .flat_map(|r| r.decision_ns.iter().copied())
        .collect();
    ns.sort_unstable();
    let e2e: Vec<f64> = results.iter().filter_map(|r| r.e2e_p50_us).collect();
    let shortest: Vec<f64> = results
        .iter()
        .map(|r| r.shortest_m)
        .filter(|x| x.is_finite())
        .collect();
    Row {
        scenario: scenario.to_string(),
        policy: policy.to_string(),
        mode: if cfg.ipc { "ipc" } else { "in-process" },
        shield: cfg.shield,
        episodes: results.len(),
        first_seed: cfg.episode_seed(0),
        success_rate: rate("goal"),
        collision_rate: rate("collision"),
        timeout_rate: rate("timeout"),
        path_length_m_mean: mean(&lengths),
        path_length_m_std: std_dev(&lengths),
        path_ratio_mean: mean(&ratios),
        path_ratio_max: ratios.iter().copied().reduce(f64::max),
        shortest_path_m_mean: mean(&shortest).unwrap_or(f64::NAN),
        sim_time_s_mean: mean(&times),
        min_clearance_m_mean: mean(
            &results
                .iter()
                .map(|r| r.min_clearance_m)
                .collect::<Vec<_>>(),
        )
        .unwrap_or(f64::NAN),
        decision_us_p50: quantile_us(&ns, 0.5),
        decision_us_p99: quantile_us(&ns, 0.99),
        e2e_latency_us_p50: mean(&e2e),
        wall_s,
        results,
    }
}

/// Evaluates one (scenario, policy) pair.
pub fn evaluate_pair(
    cfg: &EvalConfig,
    scen_name: &str,
    sel: &ScenarioSel,
    pol: &PolicySel,
) -> Result<Row, String> {
    let t0 = Instant::now();
    let jobs = if cfg.ipc { 1 } else { cfg.jobs.clamp(1, 16) };
    let run_one = |i: u32| -> Result<EpisodeResult, String> {
        let seed = cfg.episode_seed(i);
        let (scenario, world, arg, shortest) = sel.world(seed);
        if cfg.ipc {
            run_ipc(
                &cfg.bin_dir,
                &world,
                &arg,
                shortest,
                &pol.arg,
                seed,
                cfg.shield,
            )
        } else {
            run_in_process(&scenario, &world, shortest, &pol.policy, seed, cfg.shield)
        }
    };
    let mut results: Vec<Option<Result<EpisodeResult, String>>> =
        (0..cfg.episode_count()).map(|_| None).collect();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..jobs)
            .map(|j| {
                let run_one = &run_one;
                s.spawn(move || {
                    (0..cfg.episode_count())
                        .filter(|i| *i as usize % jobs == j)
                        .map(|i| (i, run_one(i)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            for (i, r) in h.join().unwrap_or_default() {
                results[i as usize] = Some(r);
            }
        }
    });
    let results: Vec<EpisodeResult> = results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("an evaluation thread failed".into())))
        .collect::<Result<_, _>>()?;
    Ok(aggregate(
        scen_name,
        &pol.name,
        cfg,
        results,
        t0.elapsed().as_secs_f64(),
    ))
}

/// The paper's Table 3 values, for the report.
const PAPER: [(&str, &str, f64, f64); 4] = [
    ("paper-case1", "QL", 17.758, 12.314),
    ("paper-case1", "DQL", 17.129, 7.927),
    ("paper-case2", "QL", 18.416, 14.637),
    ("paper-case2", "DQL", 17.235, 8.324),
];

fn opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "-".into(),
    }
}

/// The file names of a scenario's three pictures: the trajectories, the outcome rates and
/// the path ratios.
pub fn picture_names(scenario: &str) -> [String; 3] {
    let safe: String = scenario
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    [
        format!("{safe}.png"),
        format!("{safe}.outcomes.png"),
        format!("{safe}.path-ratio.png"),
    ]
}

/// The Markdown report.
pub fn report_md(cfg: &EvalConfig, rows: &[Row]) -> String {
    let mut s = String::new();
    let mode = if cfg.ipc {
        "through the four real processes in lockstep (--ipc)"
    } else {
        "in-process (the four processes' step functions composed, bit-for-bit the lockstep stack)"
    };
    s.push_str("# floe eval\n\n");
    s.push_str(&format!(
        "{} episodes per scenario and policy, seeds {}, {mode}; safety shield {}.\n\n",
        cfg.episode_count(),
        seeds_text(&cfg.seeds()),
        if cfg.shield { "on" } else { "off" }
    ));
    let mut scenarios: Vec<&str> = Vec::new();
    let mut policies: Vec<&str> = Vec::new();
    for r in rows {
        if !scenarios.contains(&r.scenario.as_str()) {
            scenarios.push(&r.scenario);
        }
        if !policies.contains(&r.policy.as_str()) {
            policies.push(&r.policy);
        }
    }
    let find = |sc: &str, p: &str| rows.iter().find(|r| r.scenario == sc && r.policy == p);
    s.push_str("## Table 3, measured\n\nDistance travelled (m) and simulated time to the goal (s), means over the successful episodes; success rate in brackets.\n\n");
    s.push_str("| No. | Algorithm |");
    for sc in &scenarios {
        s.push_str(&format!(" {sc} distance (m) | {sc} time (s) |"));
    }
    s.push_str("\n|---|---|");
    for _ in &scenarios {
        s.push_str("---|---|");
    }
    s.push('\n');
    for (i, p) in policies.iter().enumerate() {
        s.push_str(&format!("| {} | {p} |", i + 1));
        for sc in &scenarios {
            match find(sc, p) {
                Some(r) => s.push_str(&format!(
                    " {} ({:.0} %) | {} |",
                    opt(r.path_length_m_mean, 3),
                    100.0 * r.success_rate,
                    opt(r.sim_time_s_mean, 1)
                )),
                None => s.push_str(" - | - |"),
            }
        }
        s.push('\n');
    }
    let paper_cols: Vec<&str> = scenarios
        .iter()
        .copied()
        .filter(|sc| PAPER.iter().any(|p| p.0 == *sc))
        .collect();
    if !paper_cols.is_empty() {
        s.push_str("\nThe paper's Table 3 (ROS-Gazebo; its \"run time\" is not explained):\n\n| Algorithm |");
        for sc in &paper_cols {
            s.push_str(&format!(" {sc} distance (m) | {sc} run time (s) |"));
        }
        s.push_str("\n|---|");
        for _ in &paper_cols {
            s.push_str("---|---|");
        }
        s.push('\n');
        for alg in ["QL", "DQL"] {
            s.push_str(&format!("| {alg} |"));
            for sc in &paper_cols {
                if let Some(p) = PAPER.iter().find(|p| p.0 == *sc && p.1 == alg) {
                    s.push_str(&format!(" {:.3} | {:.3} |", p.2, p.3));
                }
            }
            s.push('\n');
        }
    }
    s.push_str("\n## Rates\n\nPath ratio: path length over the shortest feasible path, successful episodes. Decision: observation + policy + shield per tick (in-process).\n\n");
    s.push_str("| scenario | policy | episodes | success | collision | timeout | path (m) | shortest (m) | path ratio mean | path ratio max | sim time (s) | min clearance (m) | decision p50 (us) | decision p99 (us) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {:.1} % | {:.1} % | {:.1} % | {} | {:.3} | {} | {} | {} | {:.3} | {} | {} |\n",
            r.scenario,
            r.policy,
            r.episodes,
            100.0 * r.success_rate,
            100.0 * r.collision_rate,
            100.0 * r.timeout_rate,
            opt(r.path_length_m_mean, 3),
            r.shortest_path_m_mean,
            opt(r.path_ratio_mean, 3),
            opt(r.path_ratio_max, 3),
            opt(r.sim_time_s_mean, 1),
            r.min_clearance_m_mean,
            opt(r.decision_us_p50, 2),
            opt(r.decision_us_p99, 2),
        ));
    }
    s.push_str("\n## Pictures\n\nFor each scenario: the trajectories (the paper's Figure 10; the first episode of each policy solid, the next nine on the same world faint, the shortest feasible path dashed), the outcome rates per policy, and the path ratio of every successful episode per policy.\n\n");
    for sc in &scenarios {
        let [traj, outcomes, ratio] = picture_names(sc);
        s.push_str(&format!(
            "### {sc}\n\n![{sc}: trajectories]({traj})\n\n![{sc}: outcomes]({outcomes}) ![{sc}: path ratio]({ratio})\n\n"
        ));
    }
    s
}

/// "0..9", or "4" for one.
/// The seeds of these episodes, as [`seeds_text`] writes them.
fn episode_seeds(episodes: &[&EpisodeResult]) -> String {
    seeds_text(&episodes.iter().map(|e| e.seed).collect::<Vec<_>>())
}

/// The seeds of a row's episodes.
fn row_seeds(r: &Row) -> String {
    seeds_text(&r.results.iter().map(|e| e.seed).collect::<Vec<_>>())
}

/// Each policy's success rate, "dqn 100 %, ql 95 %".
fn success_line(rows: &[&Row]) -> String {
    rows.iter()
        .map(|r| format!("{} {:.0} %", r.policy, 100.0 * r.success_rate))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Draws a scenario's three pictures into `dir`; returns them (for their legends).
pub fn pictures(
    sel: &ScenarioSel,
    cfg: &EvalConfig,
    name: &str,
    rows: &[&Row],
    dir: &Path,
) -> Result<Vec<viz::Rendered>, String> {
    let [traj, outcomes, ratio] = picture_names(name);
    let drawn = [
        trajectory_picture(sel, cfg, name, rows)?,
        outcome_chart(name, rows)?,
        path_ratio_chart(name, rows)?,
    ];
    for (r, file) in drawn.iter().zip([traj, outcomes, ratio]) {
        r.save(&dir.join(file)).map_err(|e| e.to_string())?;
    }
    Ok(drawn.into())
}

fn series_color(i: usize) -> viz::Rgba {
    viz::Rgba::SERIES[i % viz::Rgba::SERIES.len()]
}

/// The scenario with each policy's first ten episodes on its first world (the paper's
/// Figure 10).
pub fn trajectory_picture(
    sel: &ScenarioSel,
    cfg: &EvalConfig,
    name: &str,
    rows: &[&Row],
) -> Result<viz::Rendered, String> {
    let (scenario, world, _, _) = sel.world(cfg.episode_seed(0));
    // 50 px a metre: a 12 m world is 630 px, and the shipped reports stay small.
    let mut pic = viz::Picture::of_scenario(&scenario, 50.0);
    let mut legend = Vec::new();
    let mut first_seed = cfg.episode_seed(0);
    let mut drawn: Vec<&EpisodeResult> = Vec::new();
    let mut collisions = 0;
    // Faint enough to tell ten paths apart, strong enough to see on the floor.
    const FAINT: u8 = 110;
    for (i, r) in rows.iter().enumerate() {
        let c = series_color(i);
        let same_world: Vec<&EpisodeResult> = r
            .results
            .iter()
            .filter(|e| e.world == world)
            .take(10)
            .collect();
        for e in same_world.iter().skip(1) {
            pic.path(&e.trajectory, c.with_alpha(FAINT), 1.5);
        }
        if let Some(e) = same_world.first() {
            pic.path(&e.trajectory, c, 3.0);
        }
        for (k, e) in same_world.iter().enumerate() {
            if let (Some(end), "collision") = (e.trajectory.last(), e.outcome.as_str()) {
                let (size, width) = if k == 0 { (0.4, 3.0) } else { (0.28, 2.0) };
                pic.cross(*end, size, c, width);
                collisions += 1;
            }
        }
        if let Some(e) = same_world.first() {
            first_seed = e.seed;
            if same_world.len() > drawn.len() {
                drawn = same_world.clone();
            }
            legend.push(viz::LegendEntry::line(
                format!("{}, seed {}: {}", r.policy, e.seed, e.outcome),
                c,
                3.0,
            ));
        }
        if same_world.len() > 1 {
            let faint: Vec<&str> = same_world[1..].iter().map(|e| e.outcome.as_str()).collect();
            let goals = faint.iter().filter(|o| **o == "goal").count();
            legend.push(viz::LegendEntry::line(
                format!(
                    "{}, seeds {}: {goals} of {} at the goal",
                    r.policy,
                    episode_seeds(&same_world[1..]),
                    faint.len()
                ),
                c.with_alpha(FAINT),
                1.5,
            ));
        }
    }
    if collisions > 0 {
        legend.push(viz::LegendEntry::new(
            "where an episode collided",
            viz::Mark::Cross {
                color: viz::Rgba::BLACK,
            },
        ));
    }
    if let Some(p) = sim::path::shortest_path(&scenario) {
        pic.dashed_path(&p.points, viz::Rgba::GREY, 1.5);
        legend.push(viz::LegendEntry::dashed(
            format!("shortest feasible path ({:.2} m)", p.length_m),
            viz::Rgba::GREY,
            1.5,
        ));
    }
    legend.extend(viz::scenario_legend(&scenario));
    let shown = if name == "random" {
        format!("world {world}, seed {first_seed}")
    } else {
        format!("seeds {}", episode_seeds(&drawn))
    };
    let all = rows.first().map_or(String::new(), |r| row_seeds(r));
    viz::WorldFigure::new(
        &pic,
        format!(
            "{name}: trajectories ({})",
            rows.iter()
                .map(|r| r.policy.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )
    .subtitle(format!(
        "{shown}; success over seeds {all}: {}",
        success_line(rows)
    ))
    .legend(legend)
    .render()
    .map_err(|e| e.to_string())
}

/// Success, collision and timeout rates per policy.
pub fn outcome_chart(name: &str, rows: &[&Row]) -> Result<viz::Rendered, String> {
    let rate = |f: fn(&Row) -> f64| rows.iter().map(|r| Some(100.0 * f(r))).collect::<Vec<_>>();
    let episodes = rows.first().map_or(0, |r| r.episodes);
    viz::chart::BarChart {
        title: format!("{name}: outcomes per policy"),
        subtitle: Some(format!(
            "{episodes} episodes each, seeds {}",
            rows.first().map_or(String::new(), |r| row_seeds(r))
        )),
        categories: rows.iter().map(|r| r.policy.clone()).collect(),
        groups: vec![
            ("success (goal reached)".into(), viz::Rgba::GREEN),
            ("collision".into(), viz::Rgba::RED),
            ("timeout".into(), viz::Rgba::GREY),
        ],
        values: vec![
            rate(|r| r.success_rate),
            rate(|r| r.collision_rate),
            rate(|r| r.timeout_rate),
        ],
        y_desc: "episodes (%)".into(),
        y_range: 0.0..110.0,
        references: Vec::new(),
        value_label: |v| format!("{v:.0} %"),
        size: (160 + 150 * rows.len() as u32, 360),
    }
    .render()
    .map_err(|e| e.to_string())
}

/// The path ratio of every successful episode, per policy.
pub fn path_ratio_chart(name: &str, rows: &[&Row]) -> Result<viz::Rendered, String> {
    let samples: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            r.results
                .iter()
                .filter(|e| e.outcome == "goal" && e.shortest_m > 0.0)
                .map(|e| e.path_length_m / e.shortest_m)
                .collect()
        })
        .collect();
    viz::chart::BoxChart {
        title: format!("{name}: path ratio per policy"),
        subtitle: Some(format!(
            "path length over the shortest feasible path, successful episodes of seeds {}",
            rows.first().map_or(String::new(), |r| row_seeds(r))
        )),
        categories: rows
            .iter()
            .enumerate()
            .map(|(i, r)| (r.policy.clone(), series_color(i)))
            .collect(),
        samples,
        samples_are: "successful episodes".into(),
        y_desc: "path ratio".into(),
        references: vec![viz::chart::Reference {
            label: "1 = the shortest feasible path".into(),
            value: 1.0,
            style: viz::LineStyle::dashed(viz::Rgba::GREY, 1.5),
        }],
        size: (160 + 150 * rows.len() as u32, 360),
    }
    .render()
    .map_err(|e| e.to_string())
}

/// Runs the whole evaluation and writes the report; returns the rows.
pub fn run(cfg: &EvalConfig) -> Result<Vec<Row>, String> {
    if cfg.episode_count() == 0 {
        return Err("--episodes must be at least 1".into());
    }
    let random = cfg.scenarios.iter().any(|s| s == "random");
    if let Some(s) = cfg
        .seeds()
        .into_iter()
        .find(|s| *s >= crate::TRAIN_SEED_BIT || (random && *s >= crate::TRAIN_WORLD_BASE))
    {
        eprintln!("floe-eval: warning: seed {s} is in the training seed ranges");
    }
    let scenarios: Vec<(String, ScenarioSel)> = cfg
        .scenarios
        .iter()
        .map(|s| Ok((s.clone(), ScenarioSel::parse(s)?)))
        .collect::<Result<_, String>>()?;
    let policies: Vec<PolicySel> = cfg
        .policies
        .iter()
        .map(|p| resolve_policy(p))
        .collect::<Result<_, _>>()?;
    if cfg.ipc {
        for b in ["floe-sim", "floe-drive", "floe-slam", "floe-policy"] {
            if !cfg.bin_dir.join(b).is_file() {
                return Err(format!(
                    "--ipc needs {} (build the workspace, or pass --bin-dir)",
                    cfg.bin_dir.join(b).display()
                ));
            }
        }
    }
    std::fs::create_dir_all(&cfg.out)
        .map_err(|e| format!("cannot create {}: {e}", cfg.out.display()))?;
    let mut rows = Vec::new();
    for (name, sel) in &scenarios {
        for pol in &policies {
            let row = evaluate_pair(cfg, name, sel, pol)?;
            if !cfg.quiet {
                eprintln!(
                    "{name:>14} {:>10}: success {:5.1} %  collision {:5.1} %  timeout {:5.1} %  path ratio {}  sim time {} s  ({:.1} s)",
                    pol.name,
                    100.0 * row.success_rate,
                    100.0 * row.collision_rate,
                    100.0 * row.timeout_rate,
                    opt(row.path_ratio_mean, 3),
                    opt(row.sim_time_s_mean, 1),
                    row.wall_s
                );
            }
            rows.push(row);
        }
        let mine: Vec<&Row> = rows.iter().filter(|r| &r.scenario == name).collect();
        pictures(sel, cfg, name, &mine, &cfg.out)?;
    }
    write_file(&cfg.out.join("report.md"), report_md(cfg, &rows).as_bytes())?;
    let json = serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?;
    write_file(&cfg.out.join("report.json"), json.as_bytes())?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pictures_name_every_policy_they_draw() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = EvalConfig {
            scenarios: vec!["club-room".into()],
            policies: vec!["dqn".into(), "dwa".into()],
            episodes: 3,
            seed: 0,
            seed_list: None,
            out: dir.path().to_path_buf(),
            ipc: false,
            shield: true,
            jobs: 2,
            bin_dir: PathBuf::new(),
            quiet: true,
        };
        let sel = ScenarioSel::parse("club-room").unwrap();
        let rows: Vec<Row> = cfg
            .policies
            .iter()
            .map(|p| evaluate_pair(&cfg, "club-room", &sel, &resolve_policy(p).unwrap()).unwrap())
            .collect();
        let refs: Vec<&Row> = rows.iter().collect();
        let drawn = pictures(&sel, &cfg, "club-room", &refs, dir.path()).unwrap();
        for (r, file) in drawn.iter().zip(picture_names("club-room")) {
            let bytes = std::fs::read(dir.path().join(&file)).unwrap();
            assert_eq!(viz::png_size(&bytes), Some((r.width, r.height)), "{file}");
        }
        let [traj, outcomes, ratios] = [&drawn[0].legend, &drawn[1].legend, &drawn[2].legend];
        for row in &rows {
            let first = &row.results[0];
            let solid = format!("{}, seed 0: {}", row.policy, first.outcome);
            assert!(traj.contains(&solid), "{solid} not in {traj:?}");
            let goals = row.results[1..]
                .iter()
                .filter(|e| e.outcome == "goal")
                .count();
            let faint = format!("{}, seeds 1..2: {goals} of 2 at the goal", row.policy);
            assert!(traj.contains(&faint), "{faint} not in {traj:?}");
            let successes = row.results.iter().filter(|e| e.outcome == "goal").count();
            let in_ratios = ratios
                .iter()
                .any(|l| l.starts_with(&format!("{} (", row.policy)));
            assert_eq!(in_ratios, successes > 0, "{ratios:?}");
        }
        assert!(traj.iter().any(|l| l.starts_with("shortest feasible path")));
        assert!(
            traj.iter().any(|l| l == "table"),
            "club-room's own obstacles: {traj:?}"
        );
        assert_eq!(
            outcomes,
            &["success (goal reached)", "collision", "timeout"]
        );
        let md = report_md(&cfg, &rows);
        for file in picture_names("club-room") {
            assert!(
                md.contains(&format!("({file})")),
                "{file} not linked in the report"
            );
        }
    }

    #[test]
    fn a_seed_list_runs_exactly_those_seeds() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = |seed: u64, seed_list: Option<Vec<u64>>| EvalConfig {
            scenarios: vec!["club-room".into()],
            policies: vec!["dwa".into()],
            episodes: 1,
            seed,
            seed_list,
            out: dir.path().to_path_buf(),
            ipc: false,
            shield: true,
            jobs: 2,
            bin_dir: PathBuf::new(),
            quiet: true,
        };
        let sel = ScenarioSel::parse("club-room").unwrap();
        let dwa = resolve_policy("dwa").unwrap();
        let listed = cfg(0, Some(vec![7, 3]));
        let row = evaluate_pair(&listed, "club-room", &sel, &dwa).unwrap();
        assert_eq!(
            row.results.iter().map(|e| e.seed).collect::<Vec<_>>(),
            [7, 3]
        );
        assert!(
            report_md(&listed, std::slice::from_ref(&row))
                .contains("2 episodes per scenario and policy, seeds 7, 3,")
        );
        // the listed seed 3 is the same episode as --seed 3 --episodes 1, bit for bit
        let single = evaluate_pair(&cfg(3, None), "club-room", &sel, &dwa).unwrap();
        assert_eq!(single.results[0].trajectory, row.results[1].trajectory);
        assert_eq!(single.results[0].outcome, row.results[1].outcome);
    }

    #[test]
    fn seeds_files_and_their_errors() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("seeds.txt");
        std::fs::write(&f, "# the paper's table\n3, 17 4\n\n99  # last\n").unwrap();
        assert_eq!(read_seeds_file(&f).unwrap(), [3, 17, 4, 99]);
        std::fs::write(&f, "1\n2, x3\n").unwrap();
        let e = read_seeds_file(&f).unwrap_err();
        assert!(e.contains("seeds.txt:2: cannot read seed \"x3\""), "{e}");
        std::fs::write(&f, "5\n6 5\n").unwrap();
        let e = read_seeds_file(&f).unwrap_err();
        assert!(
            e.ends_with("seeds.txt:2: seed 5 is listed twice (first on line 1)"),
            "{e}"
        );
        std::fs::write(&f, "# nothing\n").unwrap();
        assert!(read_seeds_file(&f).unwrap_err().ends_with("lists no seed"));
        std::fs::write(&f, "-1\n").unwrap();
        assert!(
            read_seeds_file(&f)
                .unwrap_err()
                .contains(":1: cannot read seed \"-1\"")
        );
        assert_eq!(seeds_text(&[0, 1, 2, 3]), "0..3");
        assert_eq!(seeds_text(&[7, 3]), "7, 3");
        assert_eq!(
            seeds_text(&(0..40).map(|i| i * 2).collect::<Vec<_>>()),
            "0, 2, 4, ..., 78 (40 seeds)"
        );
    }
}
