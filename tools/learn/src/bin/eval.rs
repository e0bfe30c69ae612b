//! `floe eval`: the paper's tables, measured.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use floe_learn::eval::{EvalConfig, run};

#[derive(Parser, Debug)]
#[command(
    name = "floe-eval",
    version,
    about = "Evaluate policies x scenarios x seeds: success, collision and timeout rates, path length and ratio, simulated time, decision time; report.md, report.json and trajectory pictures",
    after_help = "Scenario `random` is the random-world generator: episode i runs on world random:<seed+i>.\n\
                  Example: floe eval --scenarios paper-case1,paper-case2 --policies dqn,ql,dwa --episodes 100 --out eval"
)]
struct Args {
    /// Scenarios (comma-separated): built-in names, random:SEED, files, or `random`.
    #[arg(long, value_delimiter = ',', default_value = "paper-case1,paper-case2")]
    scenarios: Vec<String>,
    /// Policies (comma-separated): dqn, ql (the shipped ones), dwa, or policy files.
    #[arg(long, value_delimiter = ',', default_value = "dqn,ql,dwa")]
    policies: Vec<String>,
    /// Episodes per scenario and policy.
    #[arg(long, default_value_t = 100)]
    episodes: u32,
    /// First evaluation seed (episode i uses seed + i); training never uses seeds below 2^63.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Run exactly the seeds listed in FILE, in order (commas, spaces or newlines between
    /// them, `#` comments), instead of --seed and --episodes.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["seed", "episodes"])]
    seeds_file: Option<PathBuf>,
    /// Output directory (report.md, report.json, one picture per scenario).
    #[arg(long, default_value = "eval")]
    out: PathBuf,
    /// Run every episode through the four real processes in lockstep.
    #[arg(long)]
    ipc: bool,
    /// Where floe-sim, floe-drive, floe-slam and floe-policy are (default: next to this binary).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Evaluate without the safety shield.
    #[arg(long)]
    no_shield: bool,
    /// Threads for in-process evaluation.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Print report.json's rows on stdout.
    #[arg(long)]
    json: bool,
    /// No per-row lines on stderr.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let bin_dir = args.bin_dir.clone().unwrap_or_else(|| {
        std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(|d| d.to_path_buf()))
            .unwrap_or_else(|| PathBuf::from("."))
    });
    let seed_list = match args
        .seeds_file
        .as_deref()
        .map(floe_learn::eval::read_seeds_file)
    {
        None => None,
        Some(Ok(list)) => Some(list),
        Some(Err(e)) => {
            eprintln!("floe-eval: error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let cfg = EvalConfig {
        scenarios: args
            .scenarios
            .iter()
            .filter(|s| !s.is_empty())
            .cloned()
            .collect(),
        policies: args
            .policies
            .iter()
            .filter(|s| !s.is_empty())
            .cloned()
            .collect(),
        episodes: args.episodes,
        seed: args.seed,
        seed_list,
        out: args.out.clone(),
        ipc: args.ipc,
        shield: !args.no_shield,
        jobs: args.jobs,
        bin_dir,
        quiet: args.quiet,
    };
    if cfg.scenarios.is_empty() || cfg.policies.is_empty() {
        eprintln!("floe-eval: error: --scenarios and --policies need at least one entry each");
        return ExitCode::FAILURE;
    }
    match run(&cfg) {
        Ok(rows) => {
            if args.json {
                floe_runtime::say!("{}", serde_json::to_string(&rows).unwrap_or_default());
            }
            if !args.quiet {
                eprintln!("wrote {}", cfg.out.join("report.md").display());
            }
            if let Err(e) = floe_runtime::output::finish() {
                eprintln!("floe-eval: error: cannot write the output: {e}");
                return ExitCode::FAILURE;
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("floe-eval: error: {e}");
            ExitCode::FAILURE
        }
    }
}
