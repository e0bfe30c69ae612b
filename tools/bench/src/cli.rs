//! The command line: `floe bench [ipc|pipeline|sim|policy|train|all] [--json] [--quick]`.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};

/// The figures to measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Section {
    /// One hop between two processes: floe, raw iceoryx2, Unix socket, TCP.
    Ipc,
    /// The four real processes: lockstep ticks per second, realtime end-to-end latency,
    /// resident memory and heap allocations per tick.
    Pipeline,
    /// `Env::step` against the bare ray casts of the same scans.
    Sim,
    /// One DQN forward pass (and the training step, once the trainer exists).
    Policy,
    /// Environment steps per second on one and two cores.
    Train,
    /// Everything above.
    All,
    /// The live view's cost: `floe view` and one Foxglove client against the stack at
    /// realtime x1, interleaved episodes with and without (about a minute; not part of
    /// `all`, needs `floe-view` next to `floe-bench`).
    View,
    /// The Zenoh bridge's cost: latency of two bridges over loopback TCP beside one
    /// iceoryx2 hop, throughput where it starts to drop, CPU exporting every topic at
    /// realtime x1 (about a minute; not part of `all`, needs `floe-zenoh` next to
    /// `floe-bench`).
    Bridge,
}

impl Section {
    /// Whether running `self` includes `part`.
    pub fn includes(self, part: Section) -> bool {
        self == part || (self == Section::All && part != Section::View && part != Section::Bridge)
    }
}

#[derive(Parser, Debug, Clone)]
#[command(
    name = "floe-bench",
    version,
    about = "floe's performance figures side by side with their baselines, in one run",
    long_about = "floe's performance figures side by side with their baselines, in one run.\n\n\
        Prints a table with the machine it ran on; --json writes the same figures as JSON to \
        stdout (the table then goes to stderr), --out FILE writes the JSON to a file. Build \
        release first: cargo build --release -p floe-bench -p floe-sim -p floe-drive \
        -p floe-slam -p floe-policy"
)]
pub struct Args {
    /// Which figures to measure.
    #[arg(value_enum, default_value_t = Section::All)]
    pub section: Section,
    /// Write the results as JSON to stdout (the table goes to stderr).
    #[arg(long)]
    pub json: bool,
    /// Fewer round trips, episodes and seconds: finishes in under a minute.
    #[arg(long)]
    pub quick: bool,
    /// Also write the JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also draw the results into DIR: latency.png (IPC percentiles per transport and
    /// payload, log scale) and lockstep.png (ticks/s per mode against the one-process bound).
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
    /// Where floe-sim, floe-drive, floe-slam and floe-policy are (default: next to floe-bench).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
    /// Measured round trips per IPC case (default 10000 in 5 passes, with --quick 2000 in one).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(10..=10_000_000))]
    pub rounds: Option<u32>,
}

/// How much of everything a run does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Measured round trips per IPC case, over all passes.
    pub rounds: u32,
    /// Passes over all IPC cases (each measures `rounds / passes` round trips per case, so a
    /// burst of load from other users of the machine spreads over all cases).
    pub passes: u32,
    /// Round trips before measuring.
    pub warmup: u32,
    /// Lockstep episodes per run (the first one is not timed).
    pub lockstep_episodes: u32,
    /// Lockstep runs per mode, event and poll interleaved; the median run is reported.
    pub lockstep_runs: u32,
    /// Simulated seconds of each realtime run.
    pub realtime_sim_s: f64,
    /// Realtime speed factor.
    pub realtime_speed: f64,
    /// `Env::step` calls in the sim figure.
    pub sim_steps: u32,
    /// Full scans cast in the 360-beam figure.
    pub scan360: u32,
    /// Batches of forward passes (the median batch is reported).
    pub forward_batches: u32,
    /// Wall seconds of each `Env::step`-only throughput measurement.
    pub train_seconds: f64,
    /// Episodes of each `floe-train` run.
    pub train_episodes: u32,
}

impl Budget {
    pub fn new(quick: bool, rounds: Option<u32>) -> Self {
        let mut b = if quick {
            Budget {
                rounds: 2_000,
                passes: 1,
                warmup: 200,
                lockstep_episodes: 3,
                lockstep_runs: 1,
                realtime_sim_s: 20.0,
                realtime_speed: 20.0,
                sim_steps: 40_000,
                scan360: 1_000,
                forward_batches: 9,
                train_seconds: 0.5,
                train_episodes: 12,
            }
        } else {
            Budget {
                rounds: 10_000,
                passes: 5,
                warmup: 300,
                lockstep_episodes: 12,
                lockstep_runs: 5,
                realtime_sim_s: 150.0,
                realtime_speed: 20.0,
                sim_steps: 300_000,
                scan360: 5_000,
                forward_batches: 31,
                train_seconds: 2.0,
                train_episodes: 80,
            }
        };
        if let Some(r) = rounds {
            b.rounds = r;
            b.warmup = (r / 10).clamp(10, 300);
            b.passes = b.passes.min(r / 10).max(1);
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Args, clap::Error> {
        Args::try_parse_from(std::iter::once("floe-bench").chain(args.iter().copied()))
    }

    #[test]
    fn defaults_to_all_and_a_table() {
        let a = parse(&[]).unwrap();
        assert_eq!(a.section, Section::All);
        assert!(!a.json && !a.quick);
        assert!(a.out.is_none() && a.rounds.is_none());
    }

    #[test]
    fn sections_and_flags_parse() {
        let a = parse(&["ipc", "--json", "--quick", "--out", "x.json"]).unwrap();
        assert_eq!(a.section, Section::Ipc);
        assert!(a.json && a.quick);
        assert_eq!(a.out.as_deref(), Some(std::path::Path::new("x.json")));
        for (s, want) in [
            ("pipeline", Section::Pipeline),
            ("sim", Section::Sim),
            ("policy", Section::Policy),
            ("train", Section::Train),
            ("all", Section::All),
            ("view", Section::View),
            ("bridge", Section::Bridge),
        ] {
            assert_eq!(parse(&[s]).unwrap().section, want);
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        for bad in [
            &["warp"][..],
            &["--rounds", "abc"],
            &["--rounds", "5"],
            &["--frobnicate"],
            &["ipc", "sim"],
            &["--out"],
        ] {
            let e = parse(bad).unwrap_err();
            assert_ne!(e.kind(), clap::error::ErrorKind::DisplayHelp, "{bad:?}");
        }
    }

    #[test]
    fn all_includes_every_section() {
        for s in [
            Section::Ipc,
            Section::Pipeline,
            Section::Sim,
            Section::Policy,
            Section::Train,
        ] {
            assert!(Section::All.includes(s));
            assert!(s.includes(s));
        }
        assert!(!Section::Ipc.includes(Section::Sim));
        // the view runs a minute at realtime x1: only when asked for
        assert!(!Section::All.includes(Section::View) && Section::View.includes(Section::View));
        assert!(!Section::All.includes(Section::Bridge));
    }

    #[test]
    fn quick_is_smaller_and_rounds_override() {
        let (q, f) = (Budget::new(true, None), Budget::new(false, None));
        assert!(q.rounds < f.rounds && q.lockstep_episodes < f.lockstep_episodes);
        assert!(q.lockstep_episodes >= 2, "one episode is untimed");
        let r = Budget::new(true, Some(50_000));
        assert_eq!((r.rounds, r.warmup, r.passes), (50_000, 300, 1));
        let f = Budget::new(false, Some(20));
        assert_eq!((f.rounds, f.passes), (20, 2));
    }
}
