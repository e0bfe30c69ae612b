//! `floe record`: floe topics into an MCAP file Foxglove opens. The recorder reads its
//! samples from a [`TapSource`]: the local shared memory ([`LocalTaps`]), or a remote robot
//! through its Zenoh bridge (`floe record --zenoh`, in `floe-zenoh`).
//!
//! The recorder taps the topics like `floe topic echo` does (a spare subscriber slot,
//! polling, never slowing a publisher; samples lost while it lagged are counted). Every
//! second the current chunk is closed and flushed, so a recorder that is killed outright
//! leaves a file whose samples up to the last second are readable (`floe replay` reads it;
//! `mcap recover` restores its index); Ctrl-C, SIGTERM or `--duration` close it with the
//! summary and indexes.
//!
//! The summary counts the messages that reached the file: a message counts once the flush
//! after it succeeded. When writing fails (a full disk), the recorder stops, says how many
//! messages were written and how many did not reach the file, and exits non-zero.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use serde_json::{Value, json};
use shared_types::{FloeNode, Namespace, ServicePath, Topic, monotonic_ns};

use crate::convert::{self, Channel, Converter, SceneGeometry, WallClock};
use crate::{RecordingWriter, mcap_error_text};
use floe_topic::tap::{self, Tap, TapError};

/// Where a recording's samples come from.
pub trait TapSource {
    /// The namespace recorded.
    fn namespace(&self) -> Namespace;
    /// A typed tap on `topic` (the service may not exist yet).
    fn open(&mut self, topic: Topic) -> Result<Box<dyn Tap>, TapError>;
    /// The wall clock of the host whose monotonic clock stamped the samples.
    fn clock(&self) -> WallClock;
}

/// The samples of a namespace on this machine.
pub struct LocalTaps {
    node: FloeNode,
    ns: Namespace,
}

impl LocalTaps {
    /// Taps on namespace `ns`, through a node named `name`.
    pub fn new(name: &str, ns: Namespace) -> Result<Self, String> {
        let node = tap::tap_node(name, ns).map_err(|e| e.to_string())?;
        Ok(Self { node, ns })
    }
}

impl TapSource for LocalTaps {
    fn namespace(&self) -> Namespace {
        self.ns
    }
    fn open(&mut self, topic: Topic) -> Result<Box<dyn Tap>, TapError> {
        let ns = self.ns;
        tap::open_typed(&self.node, ServicePath { ns, topic }, false)
    }
    fn clock(&self) -> WallClock {
        WallClock::now()
    }
}

/// The options of `floe record` (the namespace comes with the [`TapSource`]).
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    /// Topics to record (scan, grid, ...); or --all.
    pub topics: Vec<String>,
    /// Record every floe topic.
    #[arg(long, short = 'a')]
    pub all: bool,
    /// The MCAP file to write.
    #[arg(long, short = 'o')]
    pub output: PathBuf,
    /// Overwrite the file if it exists.
    #[arg(long, short = 'f')]
    pub force: bool,
    /// Stop after this many seconds (0.001 to 31536000).
    #[arg(long, value_parser = floe_runtime::seconds)]
    pub duration: Option<Duration>,
    /// Poll period of the taps, milliseconds (0.001 to 1000).
    #[arg(long, default_value = "1", value_parser = poll_ms)]
    pub poll_ms: f64,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// The scenario whose robot and goal tolerance the `/scene` channel draws (a built-in
    /// name, random:SEED or a TOML file; default: the paper's robot, 0.35 m).
    #[arg(long)]
    pub scenario: Option<String>,
    /// Run at normal priority. By default the recorder runs in the idle scheduling class, so
    /// it only uses CPU time the stack leaves (on a saturated machine it then loses samples,
    /// counted as missed, rather than slowing the stack).
    #[arg(long)]
    pub no_idle: bool,
}

/// A poll period of 0.001 to 1000 ms.
fn poll_ms(s: &str) -> Result<f64, String> {
    floe_runtime::number_in(s, 0.001, 1000.0, "ms")
}

/// Messages of one destination: those in the file (written and flushed), and those handed
/// to the writer since the last flush (lost if the next flush fails).
#[derive(Default)]
struct Counts {
    written: u64,
    pending: u64,
}

impl Counts {
    /// The pending messages reached the file.
    fn flushed(&mut self) {
        self.written += std::mem::take(&mut self.pending);
    }
}

struct Recorded {
    topic: Topic,
    tap: Box<dyn Tap>,
    counts: Counts,
}

fn mcap_err(path: &std::path::Path) -> impl Fn(mcap::McapError) -> String + '_ {
    move |e| format!("cannot write {}: {}", path.display(), mcap_error_text(&e))
}

/// Records until Ctrl-C, `--duration` or a failure; the summary goes to stdout (`--json`) or
/// stderr.
pub fn run(
    args: &RecordArgs,
    source: &mut dyn TapSource,
    shutdown: &Shutdown,
) -> Result<(), String> {
    let ns = source.namespace();
    let mut topics: Vec<Topic> = if args.all {
        if !args.topics.is_empty() {
            return Err("pass topics or --all, not both".into());
        }
        Topic::all().to_vec()
    } else {
        if args.topics.is_empty() {
            return Err("name the topics to record (e.g. `floe record -o run.mcap scan grid`), or pass --all".into());
        }
        args.topics
            .iter()
            .map(|t| t.parse::<Topic>().map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?
    };
    topics.sort();
    topics.dedup();
    if args.output.exists() && !args.force {
        return Err(format!(
            "{} exists; pass --force to overwrite it",
            args.output.display()
        ));
    }

    let geometry = match &args.scenario {
        Some(name) => {
            SceneGeometry::of(&sim::scenario::Scenario::load(name).map_err(|e| e.to_string())?)
        }
        None => SceneGeometry::default(),
    };
    if !args.no_idle && !floe_topic::become_idle() {
        eprintln!("floe record: warning: cannot switch to the idle scheduling class");
    }
    let mut taps = Vec::new();
    for &topic in &topics {
        match source.open(topic) {
            Ok(t) => taps.push((topic, t)),
            Err(e @ TapError::UnknownType { .. }) => {
                eprintln!("floe record: warning: not recording {topic}: {e}")
            }
            Err(e) => return Err(e.to_string()),
        }
    }
    if taps.is_empty() {
        return Err("no topic left to record".into());
    }

    let file = File::create(&args.output)
        .map_err(|e| format!("cannot create {}: {e}", args.output.display()))?;
    let me = mcap_err(&args.output);
    // log times: the stamps on the clock of the machine that took them; publish times:
    // when this recorder received them, on this machine's clock
    let clock = source.clock();
    let receive_clock = WallClock::now();
    let mut converter = Converter::new(clock, geometry);
    let recorded: Vec<Topic> = taps.iter().map(|(t, _)| *t).collect();
    let mut writer = RecordingWriter::create(
        BufWriter::with_capacity(1 << 20, file),
        &ns,
        &recorded,
        clock.offset_ns(),
    )
    .map_err(&me)?;
    let mut channels: Vec<Recorded> = taps
        .into_iter()
        .map(|(topic, tap)| Recorded {
            topic,
            tap,
            counts: Counts::default(),
        })
        .collect();
    eprintln!(
        "floe record: recording {} topics of namespace {ns} to {} (Ctrl-C to stop)",
        channels.len(),
        args.output.display()
    );

    let start = Instant::now();
    // a year at most (the parser's bound): no overflow
    let end = args.duration.map(|d| start + d);
    let poll = Duration::from_secs_f64(args.poll_ms * 1e-3);
    let mut last_flush = Instant::now();
    let mut batch: Vec<(u64, Channel, u32, u64, Vec<u8>)> = Vec::new();
    let mut derived: std::collections::BTreeMap<Channel, Counts> =
        convert::derived_channels(&recorded)
            .into_iter()
            .map(|c| (c, Counts::default()))
            .collect();
    let mut failure: Option<String> = None;
    loop {
        for c in channels.iter_mut() {
            let topic = c.topic;
            let r = c.tap.drain(&mut |s| {
                let now = receive_clock.wall_ns(monotonic_ns());
                let Some(sample) = s.sample() else { return };
                converter.convert(topic, sample, &mut |m| {
                    let bytes = convert::to_bytes(&m.json);
                    batch.push((m.log_time, m.channel, m.sequence, now, bytes));
                });
            });
            match r {
                Ok(_) => {}
                Err(e) => {
                    failure = Some(e.to_string());
                    break;
                }
            }
        }
        // one poll round in stamp order (each topic is in order already)
        batch.sort_by_key(|m| (m.0, m.1));
        for (log_time, channel, sequence, publish_time, data) in batch.drain(..) {
            let written = writer
                .write_to(channel, sequence, log_time, publish_time, &data)
                .map(|recorded| {
                    let counts = match channel {
                        Channel::Topic(topic) => channels
                            .iter_mut()
                            .find(|c| c.topic == topic)
                            .map(|c| &mut c.counts),
                        _ => derived.get_mut(&channel),
                    };
                    if let (true, Some(counts)) = (recorded, counts) {
                        counts.pending += 1;
                    }
                });
            if let Err(e) = written {
                failure = Some(me(e));
                break;
            }
        }
        if failure.is_some() {
            break;
        }
        if last_flush.elapsed() >= Duration::from_secs(1) {
            // closes the chunk: everything so far survives a kill
            if let Err(e) = writer.flush() {
                failure = Some(me(e));
                break;
            }
            for c in channels.iter_mut() {
                c.counts.flushed();
            }
            derived.values_mut().for_each(Counts::flushed);
            last_flush = Instant::now();
        }
        if shutdown.requested() || end.is_some_and(|e| Instant::now() >= e) {
            break;
        }
        std::thread::sleep(poll);
    }
    let finished = writer.finish().map(|_| ()).map_err(&me);
    // after a failed write the writer fails to finish too: then nothing pending counts
    if finished.is_ok() {
        for c in channels.iter_mut() {
            c.counts.flushed();
        }
        derived.values_mut().for_each(Counts::flushed);
    }
    // what was handed to the writer but never reached the file
    let lost: u64 = channels.iter().map(|c| c.counts.pending).sum::<u64>()
        + derived.values().map(|c| c.pending).sum::<u64>();
    let summary = json!({
        "file": args.output.display().to_string(),
        "namespace": ns.as_str(),
        "seconds": start.elapsed().as_secs_f64(),
        "topics": channels.iter().map(|c| (c.topic.name().to_owned(), json!({
            "messages": c.counts.written,
            "missed": c.tap.missed(),
            "not_written": c.counts.pending,
        }))).collect::<serde_json::Map<String, Value>>(),
        "derived_tf_messages": derived.get(&Channel::Tf).map_or(0, |c| c.written),
        "derived_scene_messages": derived.get(&Channel::Scene).map_or(0, |c| c.written),
        "not_written": lost,
        "error": failure.clone().or_else(|| finished.clone().err()),
    });
    if args.json {
        floe_topic::out_line(&summary.to_string());
    } else {
        let total: u64 = channels.iter().map(|c| c.counts.written).sum();
        let missed: u64 = channels.iter().map(|c| c.tap.missed()).sum();
        eprintln!(
            "floe record: wrote {total} messages ({missed} missed) of {} topics to {} in {:.1} s{}",
            channels.len(),
            args.output.display(),
            start.elapsed().as_secs_f64(),
            if lost > 0 {
                format!("; {lost} more did not reach the file")
            } else {
                String::new()
            }
        );
    }
    if let Some(e) = failure {
        return Err(e);
    }
    finished
}
