//! `floe-replay` (run as `floe replay`): publishes the topics of an MCAP recording again.
//!
//! Samples go out in log-time order at the recorded pace (times `--speed`; a gap longer than
//! `--max-gap` of wall-clock time is shortened to it, and said so), each decoded from its JSON
//! message straight into a shared-memory loan and checked as the stack's processes would take
//! it ([`floe_bag::check`]: a refused sample is skipped and counted). The contents are the
//! recorded ones, stamps included (`--restamp` moves the stamps to the replay's own clock, for
//! `floe topic delay` or processes that compare stamps with the clock); only `header.seq` is
//! the replaying publisher's own, as for every floe publisher.
//!
//! A file cut short (a recorder that was killed) is replayed up to its last complete chunk; a
//! damaged file up to the damage, then replay fails with one line saying where it stopped.
//! Into a namespace where the stack's topics already have publishers (a running stack),
//! replay refuses: recorded wheel commands and odometry would steer the live robot;
//! `--force` replays only the topics no floe process subscribes to ([`floe_bag::live`]).

use std::any::Any;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use floe_runtime::Shutdown;
use serde_json::{Value, json};
use shared_types::{FloeNode, Publisher, ServicePath, Topic, monotonic_ns};

use floe_bag::check::{Refused, check_grid_message, check_sample};
use floe_bag::live::{is_stack_input, live_publishers};
use floe_bag::{RecordedMessage, Recording, read_recording};
use floe_topic::codec::{self, Codec, CodecVisitor};

#[derive(Parser, Debug)]
#[command(
    name = "floe replay",
    version,
    about = "Publish the topics of an MCAP recording again, in a namespace",
    allow_negative_numbers = true
)]
struct Args {
    /// The MCAP file (written by `floe record`).
    file: PathBuf,
    /// Only these topics (default: every recorded floe topic).
    topics: Vec<String>,
    // --ns: the namespace to publish in
    #[command(flatten)]
    ns: floe_runtime::NamespaceArg,
    /// Playback speed factor (2 = twice as fast), 0.001 to 1000.
    #[arg(long, default_value = "1", value_parser = floe_runtime::speed_factor)]
    speed: f64,
    /// Longest wall-clock wait between two messages, seconds: a longer gap in the recording
    /// (a recorder left running overnight, a damaged log time) is shortened to it.
    #[arg(long, default_value = "5", value_parser = floe_runtime::seconds)]
    max_gap: Duration,
    /// Rewrite the stamps (stamp_ns, origin_stamp_ns) onto the replay's clock.
    #[arg(long)]
    restamp: bool,
    /// Seconds to wait before the first sample (for subscribers to connect), 0 to 3600.
    #[arg(long, default_value = "0.2", value_parser = pause)]
    delay: Duration,
    /// Seconds to keep the publishers after the last sample (for subscribers to drain), 0 to
    /// 3600.
    #[arg(long, default_value = "0.5", value_parser = pause)]
    linger: Duration,
    /// Replay into a namespace where a stack runs: only the topics no floe process
    /// subscribes to (the grid); the others would steer the live robot and are skipped.
    #[arg(long)]
    force: bool,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// A pause of 0 to 3600 seconds.
fn pause(s: &str) -> Result<Duration, String> {
    floe_runtime::number_in(s, 0.0, 3600.0, "seconds").map(Duration::from_secs_f64)
}

/// Why one recorded message was not published.
enum Skip {
    /// Its JSON is not a sample of the topic.
    Undecodable(String),
    /// A floe process would refuse the sample.
    Refused(Refused),
    /// The publisher failed.
    NotSent(String),
}

impl Skip {
    fn kind(&self) -> &'static str {
        match self {
            Skip::Undecodable(_) => "undecodable",
            Skip::Refused(_) => "refused",
            Skip::NotSent(_) => "unsent",
        }
    }

    fn reason(&self) -> String {
        match self {
            Skip::Undecodable(e) | Skip::NotSent(e) => e.clone(),
            Skip::Refused(e) => e.to_string(),
        }
    }
}

/// A publisher of one topic that takes JSON messages.
trait JsonPublisher {
    /// Publishes the decoded message; `restamp(own, t)` maps each stamp `t` of it, `own`
    /// being the sample's own `header.stamp_ns` as recorded.
    fn publish(&self, json: &[u8], restamp: &dyn Fn(u64, u64) -> u64) -> Result<(), Skip>;
}

struct Typed<T: Codec>(Publisher<T>, Topic);

impl<T: Codec> JsonPublisher for Typed<T> {
    fn publish(&self, json: &[u8], restamp: &dyn Fn(u64, u64) -> u64) -> Result<(), Skip> {
        let topic = self.1;
        if topic == Topic::Grid {
            check_grid_message(json).map_err(Skip::Refused)?;
        }
        let mut s = self
            .0
            .loan()
            .map_err(|e| Skip::NotSent(e.to_string()))?
            .zeroed();
        // decoded and checked, then written into the loan; a refused message is dropped unsent
        *s = T::from_json_slice(json).map_err(|e| Skip::Undecodable(e.to_string()))?;
        check_sample(topic, &*s as &dyn Any).map_err(Skip::Refused)?;
        let h = s.header_mut();
        let own = h.stamp_ns;
        h.stamp_ns = restamp(own, own);
        h.origin_stamp_ns = restamp(own, h.origin_stamp_ns);
        s.send()
            .map(|_| ())
            .map_err(|e| Skip::NotSent(e.to_string()))
    }
}

struct Open<'a> {
    node: &'a FloeNode,
    path: ServicePath,
}

impl CodecVisitor for Open<'_> {
    type Output = Result<Box<dyn JsonPublisher>, String>;
    fn visit<T: Codec>(self, topic: Topic) -> Self::Output {
        let p = self
            .node
            .publisher_at::<T>(self.path)
            .map_err(|e| e.to_string())?;
        Ok(Box::new(Typed(p, topic)))
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    floe_runtime::tool_main("floe replay", |shutdown| {
        run(&args, shutdown).map_err(anyhow::Error::msg)
    })
}

/// The largest recording replay reads (it holds the file and its messages in memory).
const MAX_FILE_BYTES: u64 = 4 << 30;

/// Reads every replayable message of the file, sorted by log time.
fn read(args: &Args, wanted: &[Topic]) -> Result<Recording, String> {
    use std::io::Read as _;
    let path = &args.file;
    let cannot = |e: std::io::Error| format!("cannot read {}: {e}", path.display());
    let file = std::fs::File::open(path).map_err(cannot)?;
    let len = file.metadata().map_err(cannot)?.len();
    // a device or a pipe would be read without end
    if !file.metadata().map_err(cannot)?.is_file() {
        return Err(format!("{} is not a regular file", path.display()));
    }
    if len > MAX_FILE_BYTES {
        return Err(format!(
            "{} has {len} bytes; replay reads recordings of up to {MAX_FILE_BYTES} bytes",
            path.display()
        ));
    }
    let mut bytes = Vec::new();
    // at most the length it had when opened, even if it grows meanwhile
    file.take(len).read_to_end(&mut bytes).map_err(cannot)?;
    read_recording(&bytes, wanted).map_err(|e| format!("{}: {e}", path.display()))
}

/// When each message goes out: its offset from the first, in wall-clock nanoseconds, with
/// every gap longer than `max_gap` shortened to it.
struct Schedule {
    offsets_ns: Vec<u64>,
    shortened: u64,
    longest_gap_ns: u64,
}

fn schedule(msgs: &[RecordedMessage], speed: f64, max_gap: Duration) -> Schedule {
    let first = msgs.first().map_or(0, |m| m.log_time);
    let max_gap_ns = u64::try_from(max_gap.as_nanos()).unwrap_or(u64::MAX);
    // `as` saturates: a log time far in the future is u64::MAX, not a panic
    let scaled = |t: u64| ((t - first) as f64 / speed) as u64;
    let (mut removed, mut prev, mut shortened, mut longest) = (0u64, 0u64, 0u64, 0u64);
    let offsets_ns = msgs
        .iter()
        .map(|m| {
            let at = scaled(m.log_time);
            let gap = at.saturating_sub(prev);
            if gap > max_gap_ns {
                removed += gap - max_gap_ns;
                shortened += 1;
                longest = longest.max(gap);
            }
            prev = at;
            at.saturating_sub(removed)
        })
        .collect();
    Schedule {
        offsets_ns,
        shortened,
        longest_gap_ns: longest,
    }
}

fn names(topics: impl IntoIterator<Item = Topic>) -> String {
    topics
        .into_iter()
        .map(Topic::name)
        .collect::<Vec<_>>()
        .join(", ")
}

fn run(args: &Args, shutdown: &Shutdown) -> Result<ExitCode, String> {
    let ns = args.ns.namespace().map_err(|e| e.to_string())?;
    let wanted: Vec<Topic> = args
        .topics
        .iter()
        .map(|t| t.parse::<Topic>().map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let Recording {
        messages: mut msgs,
        warnings,
        stopped,
    } = read(args, &wanted)?;
    for w in &warnings {
        eprintln!("floe replay: warning: {w}");
    }
    let file = args.file.display();
    let damage = match stopped {
        Some(s) if s.problem.is_cut_short() => {
            eprintln!("floe replay: warning: {file}: {s}; replaying the messages before it");
            None
        }
        other => other,
    };
    if msgs.is_empty() {
        let none = format!(
            "{file} holds no floe messages to replay{}",
            if wanted.is_empty() {
                ""
            } else {
                " on the chosen topics"
            }
        );
        return Err(match damage {
            Some(d) => format!("{file}: {d}; it holds no floe messages to replay before it"),
            None => none,
        });
    }

    let node = floe_topic::tap::tap_node("floe-replay", ns).map_err(|e| e.to_string())?;
    // a stack running in the namespace must not be steered by recorded commands
    let topics: BTreeSet<Topic> = msgs.iter().map(|m| m.topic).collect();
    let topics: Vec<Topic> = topics.into_iter().collect();
    let live = live_publishers(&node, &topics).map_err(|e| e.to_string())?;
    let mut not_replayed: Vec<Topic> = Vec::new();
    if !live.is_empty() {
        if !args.force {
            let who: Vec<String> = live
                .iter()
                .map(|l| format!("{} ({})", l.topic, l.processes()))
                .collect();
            return Err(format!(
                "namespace {ns} is live: {} already published there by {}; replaying would steer the running stack (--force replays only the topics no floe process subscribes to)",
                names(live.iter().map(|l| l.topic)),
                who.join("; ")
            ));
        }
        not_replayed = topics
            .iter()
            .copied()
            .filter(|t| is_stack_input(*t))
            .collect();
        msgs.retain(|m| !is_stack_input(m.topic));
        eprintln!(
            "floe replay: namespace {ns} is live: not replaying {} (floe processes subscribe to them)",
            names(not_replayed.iter().copied())
        );
        if msgs.is_empty() {
            return Err(format!(
                "namespace {ns} is live and {file} holds only topics floe processes subscribe to; nothing to replay"
            ));
        }
    }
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
    let speed = args.speed;
    let plan = schedule(&msgs, speed, args.max_gap);
    eprintln!(
        "floe replay: {} messages on {} topics into namespace {ns} at {speed}x",
        msgs.len(),
        publishers.len(),
    );
    if plan.shortened > 0 {
        eprintln!(
            "floe replay: shortening {} gaps longer than {} s to {} s (the longest: {:.1} s)",
            plan.shortened,
            args.max_gap.as_secs_f64(),
            args.max_gap.as_secs_f64(),
            plan.longest_gap_ns as f64 * 1e-9
        );
    }
    sleep_until(Instant::now() + args.delay, shutdown);

    let start = Instant::now();
    let start_ns = monotonic_ns();
    let mut sent: BTreeMap<Topic, u64> = BTreeMap::new();
    let mut bad: BTreeMap<(Topic, &'static str), (u64, String)> = BTreeMap::new();
    let mut interrupted = false;
    for (m, &offset_ns) in msgs.iter().zip(&plan.offsets_ns) {
        if !sleep_until(start + Duration::from_nanos(offset_ns), shutdown) {
            interrupted = true;
            break;
        }
        // onto the replay's clock: the message's own slot, other stamps kept relative to the
        // sample's own stamp (log times are wall-clock, stamps monotonic: never mixed)
        let base = start_ns.saturating_add(offset_ns);
        let restamp_fn = |own: u64, t: u64| -> u64 {
            if t >= own {
                base.saturating_add(((t - own) as f64 / speed) as u64)
            } else {
                base.saturating_sub(((own - t) as f64 / speed) as u64)
            }
        };
        let identity = |_: u64, t: u64| t;
        let restamp: &dyn Fn(u64, u64) -> u64 = if args.restamp { &restamp_fn } else { &identity };
        match publishers[&m.topic].publish(&m.data, restamp) {
            Ok(()) => *sent.entry(m.topic).or_default() += 1,
            Err(skip) => {
                let entry = bad
                    .entry((m.topic, skip.kind()))
                    .or_insert((0, skip.reason()));
                entry.0 += 1;
            }
        }
    }
    if !interrupted {
        sleep_until(Instant::now() + args.linger, shutdown);
    }
    for ((t, kind), (n, e)) in &bad {
        eprintln!("floe replay: warning: skipped {n} {kind} {t} messages (first: {e})");
    }
    let total: u64 = sent.values().sum();
    if args.json {
        let mut skipped: BTreeMap<&str, u64> = BTreeMap::new();
        let mut refused: BTreeMap<&str, u64> = BTreeMap::new();
        for ((t, kind), (n, _)) in &bad {
            *skipped.entry(t.name()).or_default() += n;
            if *kind == "refused" {
                *refused.entry(t.name()).or_default() += n;
            }
        }
        let v = json!({
            "file": file.to_string(),
            "namespace": ns.as_str(),
            "published": sent.iter().map(|(t, n)| (t.name().to_owned(), Value::from(*n))).collect::<serde_json::Map<_, _>>(),
            "skipped": skipped,
            "refused": refused,
            "not_replayed_live_topics": not_replayed.iter().map(|t| t.name()).collect::<Vec<_>>(),
            "shortened_gaps": plan.shortened,
            "damaged": damage.as_ref().map(|d| d.to_string()),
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
    if interrupted {
        return Ok(ExitCode::from(130));
    }
    match damage {
        Some(d) => Err(format!(
            "{file}: {d}; replayed the {total} messages before it"
        )),
        None => Ok(ExitCode::SUCCESS),
    }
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
