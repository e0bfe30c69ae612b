//! `floe-replay` (run as `floe replay`): publishes the topics of an MCAP recording again.
//!
//! Samples go out in log-time order at the recorded pace (times `--speed`), each decoded from
//! its JSON message straight into a shared-memory loan. The contents are the recorded ones,
//! stamps included (`--restamp` moves the stamps to the replay's own clock, for `floe topic
//! delay` or processes that compare stamps with the clock); only `header.seq` is the
//! replaying publisher's own, as for every floe publisher. A file cut short (a recorder that
//! was killed) is replayed up to its last complete chunk.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use floe_runtime::Shutdown;
use serde_json::{Value, json};
use shared_types::{FloeNode, Publisher, ServicePath, Topic, monotonic_ns};

use floe_bag::{Recording, read_recording};
use floe_topic::codec::{self, Codec, CodecVisitor};

#[derive(Parser, Debug)]
#[command(
    name = "floe replay",
    version,
    about = "Publish the topics of an MCAP recording again, in a namespace"
)]
struct Args {
    /// The MCAP file (written by `floe record`).
    file: PathBuf,
    /// Only these topics (default: every recorded floe topic).
    topics: Vec<String>,
    // --ns: the namespace to publish in
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
    /// Playback speed factor (2 = twice as fast).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Rewrite the stamps (stamp_ns, origin_stamp_ns) onto the replay's clock.
    #[arg(long)]
    restamp: bool,
    /// Seconds to wait before the first sample (for subscribers to connect).
    #[arg(long, default_value_t = 0.2)]
    delay: f64,
    /// Seconds to keep the publishers after the last sample (for subscribers to drain).
    #[arg(long, default_value_t = 0.5)]
    linger: f64,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// A publisher of one topic that takes JSON messages.
trait JsonPublisher {
    fn publish(&self, json: &[u8], restamp: &dyn Fn(u64) -> u64) -> Result<(), String>;
}

struct Typed<T: Codec>(Publisher<T>);

impl<T: Codec> JsonPublisher for Typed<T> {
    fn publish(&self, json: &[u8], restamp: &dyn Fn(u64) -> u64) -> Result<(), String> {
        let mut s = self.0.loan().map_err(|e| e.to_string())?.zeroed();
        // decoded, then written into the loan; an undecodable message is dropped unsent
        *s = T::from_json_slice(json).map_err(|e| e.to_string())?;
        let h = s.header_mut();
        h.stamp_ns = restamp(h.stamp_ns);
        h.origin_stamp_ns = restamp(h.origin_stamp_ns);
        s.send().map(|_| ()).map_err(|e| e.to_string())
    }
}

struct Open<'a> {
    node: &'a FloeNode,
    path: ServicePath,
}

impl CodecVisitor for Open<'_> {
    type Output = Result<Box<dyn JsonPublisher>, String>;
    fn visit<T: Codec>(self, _: Topic) -> Self::Output {
        let p = self
            .node
            .publisher_at::<T>(self.path)
            .map_err(|e| e.to_string())?;
        Ok(Box::new(Typed(p)))
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::tool_main("floe replay", |shutdown| {
        run(&args, shutdown).map_err(anyhow::Error::msg)
    })
}

/// Reads every replayable message of the file, sorted by log time.
fn read(args: &Args, wanted: &[Topic]) -> Result<Recording, String> {
    let path = &args.file;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    read_recording(&bytes, wanted).map_err(|e| format!("{}: {e}", path.display()))
}

fn run(args: &Args, shutdown: &Shutdown) -> Result<ExitCode, String> {
    let ns = args.ns.namespace().map_err(|e| e.to_string())?;
    if !(args.speed.is_finite() && args.speed > 0.0 && args.speed <= 1000.0) {
        return Err(format!(
            "--speed must be within (0, 1000], got {}",
            args.speed
        ));
    }
    for (name, v) in [("--delay", args.delay), ("--linger", args.linger)] {
        if !(v.is_finite() && (0.0..=3600.0).contains(&v)) {
            return Err(format!("{name} must be within [0, 3600] s, got {v}"));
        }
    }
    let wanted: Vec<Topic> = args
        .topics
        .iter()
        .map(|t| t.parse::<Topic>().map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let Recording {
        messages: msgs,
        warnings,
    } = read(args, &wanted)?;
    for w in &warnings {
        eprintln!("floe replay: warning: {w}");
    }
    if msgs.is_empty() {
        return Err(format!(
            "{} holds no floe messages to replay{}",
            args.file.display(),
            if wanted.is_empty() {
                ""
            } else {
                " on the chosen topics"
            }
        ));
    }
    let node = floe_topic::tap::tap_node("floe-replay", ns).map_err(|e| e.to_string())?;
    let mut publishers: BTreeMap<Topic, Box<dyn JsonPublisher>> = BTreeMap::new();
    for m in &msgs {
        if let std::collections::btree_map::Entry::Vacant(e) = publishers.entry(m.topic) {
            e.insert(codec::visit(
                m.topic,
                Open {
                    node: &node,
                    path: ServicePath { ns, topic: m.topic },
                },
            )?);
        }
    }
    eprintln!(
        "floe replay: {} messages on {} topics into namespace {ns} at {}x",
        msgs.len(),
        publishers.len(),
        args.speed
    );
    sleep_until(
        Instant::now() + Duration::from_secs_f64(args.delay),
        shutdown,
    );

    let first = msgs[0].log_time;
    let start = Instant::now();
    let start_ns = monotonic_ns();
    let speed = args.speed;
    let restamp_fn = |t: u64| -> u64 {
        start_ns.saturating_add((t.saturating_sub(first) as f64 / speed) as u64)
    };
    let identity = |t: u64| t;
    let restamp: &dyn Fn(u64) -> u64 = if args.restamp { &restamp_fn } else { &identity };
    let mut sent: BTreeMap<Topic, u64> = BTreeMap::new();
    let mut bad: BTreeMap<Topic, (u64, String)> = BTreeMap::new();
    let mut interrupted = false;
    for m in &msgs {
        let at =
            start + Duration::from_secs_f64(m.log_time.saturating_sub(first) as f64 * 1e-9 / speed);
        if !sleep_until(at, shutdown) {
            interrupted = true;
            break;
        }
        let result = publishers[&m.topic].publish(&m.data, restamp);
        match result {
            Ok(()) => *sent.entry(m.topic).or_default() += 1,
            Err(e) => {
                let entry = bad.entry(m.topic).or_insert((0, e));
                entry.0 += 1;
            }
        }
    }
    if !interrupted {
        sleep_until(
            Instant::now() + Duration::from_secs_f64(args.linger),
            shutdown,
        );
    }
    for (t, (n, e)) in &bad {
        eprintln!("floe replay: warning: skipped {n} undecodable {t} messages (first: {e})");
    }
    let total: u64 = sent.values().sum();
    if args.json {
        let v = json!({
            "file": args.file.display().to_string(),
            "namespace": ns.as_str(),
            "published": sent.iter().map(|(t, n)| (t.name().to_owned(), Value::from(*n))).collect::<serde_json::Map<_, _>>(),
            "skipped": bad.iter().map(|(t, (n, _))| (t.name().to_owned(), Value::from(*n))).collect::<serde_json::Map<_, _>>(),
            "interrupted": interrupted,
            "seconds": start.elapsed().as_secs_f64(),
        });
        floe_topic::out_line(&v.to_string());
    } else {
        eprintln!(
            "floe replay: published {total} messages in {:.1} s{}",
            start.elapsed().as_secs_f64(),
            if interrupted { " (interrupted)" } else { "" }
        );
    }
    Ok(if interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// Sleeps until `at` unless Ctrl-C comes first; `false` if it did.
fn sleep_until(at: Instant, shutdown: &Shutdown) -> bool {
    loop {
        if shutdown.requested() {
            return false;
        }
        let now = Instant::now();
        if now >= at {
            return true;
        }
        std::thread::sleep((at - now).min(Duration::from_millis(20)));
    }
}
