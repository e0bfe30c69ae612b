//! `floe-topic` (run as `floe topic`): list, info, echo, hz, delay and bw on live topics.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Args, Parser, Subcommand};
use floe_runtime::Shutdown;
use serde_json::{Value, json};
use shared_types::iceoryx2::node::NodeView;
use shared_types::iceoryx2::prelude::*;
use shared_types::iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;
use shared_types::{FloeNode, Ipc, Namespace, ServiceInfo, ServicePath, Topic, monotonic_ns, qos};

use base64::Engine as _;
use floe_topic::render::{field_names, hexdump, human, pick};
use floe_topic::stats::{Arrivals, Values, human_bytes};
use floe_topic::tap::{self, RawTap, SampleView, Tap, TapError};
use floe_topic::{out, out_line};

#[derive(Parser)]
#[command(
    name = "floe topic",
    version,
    about = "Inspect live floe topics without disturbing the stack",
    long_about = "Inspect live floe topics without disturbing the stack: a tap takes one of the spare \
subscriber slots every topic keeps, polls (no wake-up events for the publishers to send) and, \
when it falls behind, loses its oldest samples (counted as missed) instead of holding anyone up."
)]
struct Cli {
    /// Namespace of the stack (default: $FLOE_NS, else "default").
    #[arg(long, global = true)]
    ns: Option<String>,
    /// Run at normal priority. By default a tap runs in the idle scheduling class, so it only
    /// uses CPU time the stack leaves (under full load it then loses samples, counted as
    /// missed, rather than slowing the stack).
    #[arg(long, global = true)]
    no_idle: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone)]
struct TapOpts {
    /// The topic (scan, wheel_ticks, ground_truth, episode, grid, trajectory_occupancy,
    /// pose_estimate, odom, goal, action, wheel_cmd, estop).
    topic: String,
    /// Wait for the topic to appear instead of failing when it does not exist.
    #[arg(long)]
    wait: bool,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// Poll period of the tap, milliseconds.
    #[arg(long, default_value_t = 1.0)]
    poll_ms: f64,
}

#[derive(Args, Clone)]
struct StatOpts {
    #[command(flatten)]
    tap: TapOpts,
    /// Samples in the sliding window.
    #[arg(long, default_value_t = 100)]
    window: usize,
    /// Seconds between reports.
    #[arg(long, default_value_t = 1.0)]
    interval: f64,
    /// One JSON object per report.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Every floe topic of the namespace: type and version, size, publishers, subscribers.
    List {
        /// Every namespace, not just one.
        #[arg(long)]
        all_ns: bool,
        /// Also measure each topic's rate (taps every topic for --rate-window seconds).
        #[arg(long)]
        rate: bool,
        /// Seconds to measure rates over.
        #[arg(long, default_value_t = 1.0)]
        rate_window: f64,
        /// JSON array instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// One topic: its type, size, QoS, and the processes that have it open.
    Info {
        /// The topic.
        topic: String,
        /// JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Print samples as they arrive, decoded.
    Echo {
        #[command(flatten)]
        tap: TapOpts,
        /// Stop after this many samples.
        #[arg(long, short = 'n')]
        count: Option<u64>,
        /// One JSON object per line.
        #[arg(long)]
        json: bool,
        /// Print only this field (dotted path: ranges, header.stamp_ns, ranges.180).
        #[arg(long)]
        field: Option<String>,
        /// Print the raw payload bytes (works for any type, even one this build does not know).
        #[arg(long)]
        raw: bool,
    },
    /// Rate of a topic: samples per second, min/max/std of the period over a window.
    Hz(StatOpts),
    /// Age of each sample when it arrives, from its header stamp (and from its origin scan).
    Delay(StatOpts),
    /// Bandwidth of a topic.
    Bw(StatOpts),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let ns = match Namespace::from_arg_or_env(cli.ns.as_deref()) {
        Ok(ns) => ns,
        Err(e) => return fail(e),
    };
    let shutdown = Shutdown::install();
    if !cli.no_idle && !floe_topic::become_idle() {
        eprintln!("floe topic: warning: cannot switch to the idle scheduling class");
    }
    let node = match tap::tap_node("floe-topic", ns) {
        Ok(n) => n,
        Err(e) => return fail(e),
    };
    let result = match cli.command {
        Command::List {
            all_ns,
            rate,
            rate_window,
            json,
        } => list(
            &node,
            ns,
            all_ns,
            rate.then_some(rate_window),
            json,
            &shutdown,
        ),
        Command::Info { topic, json } => info(&node, ns, &topic, json),
        Command::Echo {
            tap,
            count,
            json,
            field,
            raw,
        } => echo(
            &node,
            ns,
            &tap,
            count,
            json,
            field.as_deref(),
            raw,
            &shutdown,
        ),
        Command::Hz(o) => stat(&node, ns, &o, Kind::Hz, &shutdown),
        Command::Delay(o) => stat(&node, ns, &o, Kind::Delay, &shutdown),
        Command::Bw(o) => stat(&node, ns, &o, Kind::Bw, &shutdown),
    };
    match result {
        Ok(code) => code,
        Err(e) => fail(e),
    }
}

fn fail(e: impl std::fmt::Display) -> ExitCode {
    eprintln!("floe topic: error: {e}");
    ExitCode::FAILURE
}

type Res = Result<ExitCode, String>;

fn parse_topic(name: &str) -> Result<Topic, String> {
    name.parse::<Topic>().map_err(|e| e.to_string())
}

// ---------------------------------------------------------------- list

fn known_type(s: &ServiceInfo) -> Option<Topic> {
    s.topic
        .parse::<Topic>()
        .ok()
        .filter(|t| t.type_name() == s.type_name)
}

fn list(
    node: &FloeNode,
    ns: Namespace,
    all_ns: bool,
    rate_window: Option<f64>,
    json: bool,
    shutdown: &Shutdown,
) -> Res {
    let services = node
        .list_services((!all_ns).then_some(&ns))
        .map_err(|e| e.to_string())?;
    let rates = match rate_window {
        Some(w) if !services.is_empty() => measure_rates(node, &services, w, shutdown)?,
        _ => vec![None; services.len()],
    };
    if json {
        let arr: Vec<Value> = services
            .iter()
            .zip(&rates)
            .map(|(s, r)| {
                let mut v = json!({
                    "namespace": s.namespace,
                    "topic": s.topic,
                    "type": s.type_name,
                    "known": known_type(s).is_some(),
                    "payload_size": s.payload_size,
                    "publishers": s.ports.map(|p| p.publishers),
                    "subscribers": s.ports.map(|p| p.subscribers),
                    "nodes": s.nodes,
                });
                if rate_window.is_some() {
                    v["rate_hz"] = r.map_or(Value::Null, Value::from);
                }
                v
            })
            .collect();
        out_line(&Value::Array(arr).to_string());
        return Ok(ExitCode::SUCCESS);
    }
    if services.is_empty() {
        let msg = if all_ns {
            "no floe topics in any namespace: no floe stack is running".to_owned()
        } else {
            let others: Vec<String> = node
                .list_services(None)
                .map_err(|e| e.to_string())?
                .into_iter()
                .map(|s| s.namespace)
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect();
            if others.is_empty() {
                format!(
                    "no floe topics in namespace \"{ns}\": nothing is running (no floe stack runs in any namespace)"
                )
            } else {
                format!(
                    "no floe topics in namespace \"{ns}\": nothing is running there (namespaces with topics: {}; pass --ns or --all-ns)",
                    others.join(", ")
                )
            }
        };
        out_line(&msg);
        return Ok(ExitCode::SUCCESS);
    }
    let mut rows = vec![{
        let mut h = vec![];
        if all_ns {
            h.push("NAMESPACE".to_owned());
        }
        h.extend(["TOPIC", "TYPE", "SIZE", "PUB", "SUB"].map(String::from));
        if rate_window.is_some() {
            h.push("RATE".into());
        }
        h
    }];
    for (s, r) in services.iter().zip(&rates) {
        let mut row = vec![];
        if all_ns {
            row.push(s.namespace.clone());
        }
        let ty = if known_type(s).is_some() {
            s.type_name.clone()
        } else {
            format!("{} (unknown to this build)", s.type_name)
        };
        row.push(s.topic.clone());
        row.push(ty);
        row.push(format!("{} B", s.payload_size));
        row.push(s.ports.map_or("?".into(), |p| p.publishers.to_string()));
        row.push(s.ports.map_or("?".into(), |p| p.subscribers.to_string()));
        if rate_window.is_some() {
            row.push(r.map_or("-".into(), |hz| format!("{hz:.1} Hz")));
        }
        rows.push(row);
    }
    out(&table(&rows));
    Ok(ExitCode::SUCCESS)
}

fn table(rows: &[Vec<String>]) -> String {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..cols)
        .map(|c| {
            rows.iter()
                .filter_map(|r| r.get(c))
                .map(String::len)
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = String::new();
    for r in rows {
        let line: Vec<String> = r
            .iter()
            .enumerate()
            .map(|(c, x)| format!("{x:w$}", w = widths[c]))
            .collect();
        s.push_str(line.join("  ").trim_end());
        s.push('\n');
    }
    s
}

/// Taps every listed topic for `window_s` and returns each one's rate (`None`: fewer than two
/// samples, or a type unknown to this build).
fn measure_rates(
    node: &FloeNode,
    services: &[ServiceInfo],
    window_s: f64,
    shutdown: &Shutdown,
) -> Result<Vec<Option<f64>>, String> {
    if !(window_s.is_finite() && window_s > 0.0 && window_s <= 3600.0) {
        return Err(format!(
            "--rate-window must be within (0, 3600] s, got {window_s}"
        ));
    }
    type RateTap = (Box<dyn Tap>, Arrivals, bool);
    let mut taps: Vec<Option<RateTap>> = services
        .iter()
        .map(|s| {
            let topic = known_type(s)?;
            let ns = Namespace::new(&s.namespace).ok()?;
            let t = tap::open_typed(node, ServicePath { ns, topic }, true).ok()?;
            Some((t, Arrivals::new(100_000), true))
        })
        .collect();
    let end = Instant::now() + Duration::from_secs_f64(window_s);
    while Instant::now() < end && !shutdown.requested() {
        for (t, a, first) in taps.iter_mut().flatten() {
            let now = monotonic_ns();
            let n = t
                .drain(&mut |_| a.push(now, 0))
                .map_err(|e| e.to_string())?;
            if n > 0 && std::mem::take(first) {
                // the first batch may hold the topic's history (samples published before
                // the tap connected): only its newest sample is a fresh arrival
                *a = Arrivals::new(100_000);
                a.push(now, 0);
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(taps
        .iter()
        .map(|t| t.as_ref().and_then(|(_, a, _)| a.rate()).map(|r| r.rate_hz))
        .collect())
}

// ---------------------------------------------------------------- info

fn info(node: &FloeNode, ns: Namespace, topic: &str, json: bool) -> Res {
    let topic = parse_topic(topic)?;
    let path = ServicePath { ns, topic };
    let found = tap::find_service(node, path).map_err(|e| e.to_string())?;
    let q = qos(topic);
    let Some(s) = found else {
        return Err(TapError::NoSuchTopic { path }.to_string());
    };
    let nodes = service_nodes(node, path);
    let known = known_type(&s).is_some();
    if json {
        let v = json!({
            "service": path.to_string(),
            "namespace": s.namespace,
            "topic": s.topic,
            "type": s.type_name,
            "known": known,
            "expected_type": topic.type_name(),
            "payload_size": s.payload_size,
            "publishers": s.ports.map(|p| p.publishers),
            "subscribers": s.ports.map(|p| p.subscribers),
            "nodes": nodes.iter().map(|(n, pid)| json!({"name": n, "pid": pid})).collect::<Vec<_>>(),
            "qos": {
                "subscriber_buffer": q.subscriber_buffer,
                "history": q.history,
                "max_publishers": q.max_publishers,
                "max_subscribers": q.max_subscribers,
                "safe_overflow": q.safe_overflow,
            },
        });
        out_line(&v.to_string());
        return Ok(ExitCode::SUCCESS);
    }
    let mut text = format!("Service: {path}\nType: {}", s.type_name);
    if !known {
        text.push_str(&format!(
            " (unknown to this build, which knows {}; `echo --raw` shows the bytes)",
            topic.type_name()
        ));
    }
    text.push_str(&format!(
        "\nPayload size: {} bytes\nPublishers: {}\nSubscribers: {}\n",
        s.payload_size,
        s.ports.map_or("?".into(), |p| p.publishers.to_string()),
        s.ports.map_or("?".into(), |p| p.subscribers.to_string()),
    ));
    text.push_str(&format!(
        "QoS: buffer {} per subscriber, history {}, up to {} publishers and {} subscribers, safe overflow {}\n",
        q.subscriber_buffer,
        q.history,
        q.max_publishers,
        q.max_subscribers,
        if q.safe_overflow { "on" } else { "off" }
    ));
    text.push_str(&format!("Nodes ({}):\n", nodes.len()));
    for (n, pid) in &nodes {
        text.push_str(&format!("  {n} (pid {pid})\n"));
    }
    out(&text);
    Ok(ExitCode::SUCCESS)
}

/// Names and process ids of the nodes that have the service open (this one excluded).
fn service_nodes(node: &FloeNode, path: ServicePath) -> Vec<(String, String)> {
    let Ok(name) = ServiceName::new(&path.to_string()) else {
        return vec![];
    };
    let Ok(Some(details)) = Ipc::details(&name, node.config(), MessagingPattern::PublishSubscribe)
    else {
        return vec![];
    };
    if !matches!(
        details.static_details.messaging_pattern(),
        StaticPattern::PublishSubscribe(_)
    ) {
        return vec![];
    }
    let own = *node.iox().id();
    let mut out: Vec<(String, String)> = details
        .dynamic_details
        .map(|d| d.nodes)
        .unwrap_or_default()
        .iter()
        .filter_map(|n| match n {
            NodeState::Alive(v) if *v.id() != own => Some(v.details().as_ref().map_or_else(
                || ("?".to_owned(), "?".to_owned()),
                |d| {
                    (
                        d.name().as_str().to_owned(),
                        format!("{:?}", d.process_id())
                            .trim_start_matches("ProcessId(")
                            .trim_end_matches(')')
                            .to_owned(),
                    )
                },
            )),
            NodeState::Dead(_) => Some(("(dead node)".to_owned(), "-".to_owned())),
            _ => None,
        })
        .collect();
    out.sort();
    out
}

// ---------------------------------------------------------------- taps

/// Opens the tap for a tool, waiting for the topic with `--wait`.
fn open_tap(
    node: &FloeNode,
    ns: Namespace,
    o: &TapOpts,
    raw: bool,
    shutdown: &Shutdown,
) -> Result<Option<Box<dyn Tap>>, String> {
    let topic = parse_topic(&o.topic)?;
    if !(o.poll_ms.is_finite() && o.poll_ms > 0.0 && o.poll_ms <= 1000.0) {
        return Err(format!(
            "--poll-ms must be within (0, 1000], got {}",
            o.poll_ms
        ));
    }
    if let Some(d) = o.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(format!("--duration must be positive, got {d}"));
    }
    let path = ServicePath { ns, topic };
    let mut announced = false;
    let give_up = o
        .duration
        .map(|d| Instant::now() + Duration::from_secs_f64(d));
    loop {
        let r: Result<Box<dyn Tap>, TapError> = if raw {
            RawTap::open(node, path).map(|t| Box::new(t) as Box<dyn Tap>)
        } else {
            tap::open_typed(node, path, true)
        };
        match r {
            Ok(t) => return Ok(Some(t)),
            Err(TapError::NoSuchTopic { .. }) if o.wait => {
                if !announced {
                    eprintln!("floe topic: waiting for topic {path} to appear");
                    announced = true;
                }
                if shutdown.requested() {
                    return Ok(None);
                }
                if give_up.is_some_and(|g| Instant::now() >= g) {
                    return Err(format!(
                        "topic {path} did not appear within --duration {} s",
                        o.duration.unwrap_or(0.0)
                    ));
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => return Err(e.to_string()),
        }
    }
}

/// Polls `tap` until `sink` says stop, the duration ends or Ctrl-C; `tick` runs every
/// `interval` (for reports). Returns whether it ended because of the sink.
fn pump(
    tap: &mut dyn Tap,
    o: &TapOpts,
    shutdown: &Shutdown,
    interval: Option<Duration>,
    skip_history: bool,
    sink: &mut dyn FnMut(&dyn SampleView, u64) -> bool,
    tick: &mut dyn FnMut(&dyn Tap) -> bool,
) -> Result<bool, String> {
    let start = Instant::now();
    let end = o.duration.map(|d| start + Duration::from_secs_f64(d));
    let poll = Duration::from_secs_f64(o.poll_ms * 1e-3);
    let mut next_tick = interval.map(|i| start + i);
    let mut first = skip_history;
    loop {
        let mut stop = false;
        if first {
            // The first batch may hold the topic's history (published before the tap
            // connected, delivered with the next fresh sample): statistics start after it.
            first = tap.drain(&mut |_| ()).map_err(|e| e.to_string())? == 0;
        } else {
            tap.drain(&mut |s| {
                if !stop {
                    stop = !sink(s, monotonic_ns());
                }
            })
            .map_err(|e| e.to_string())?;
        }
        if stop {
            return Ok(true);
        }
        let now = Instant::now();
        if let (Some(t), Some(i)) = (next_tick, interval)
            && now >= t
        {
            if !tick(tap) {
                return Ok(true);
            }
            next_tick = Some(t + i);
        }
        if shutdown.requested() || end.is_some_and(|e| now >= e) {
            return Ok(false);
        }
        std::thread::sleep(poll);
    }
}

// ---------------------------------------------------------------- echo

#[allow(clippy::too_many_arguments)]
fn echo(
    node: &FloeNode,
    ns: Namespace,
    o: &TapOpts,
    count: Option<u64>,
    json: bool,
    field: Option<&str>,
    raw: bool,
    shutdown: &Shutdown,
) -> Res {
    if count == Some(0) {
        return Err("--count must be at least 1".into());
    }
    if raw && field.is_some() {
        return Err("--field needs decoded samples; it cannot be combined with --raw".into());
    }
    let Some(mut tap) = open_tap(node, ns, o, raw, shutdown)? else {
        return Ok(ExitCode::from(130));
    };
    let mut printed = 0u64;
    let mut bad_field: Option<String> = None;
    let mut closed = false;
    let type_name = tap.type_name();
    let mut sink = |s: &dyn SampleView, _now: u64| -> bool {
        let ok = if let Some(bytes) = s.bytes() {
            if json {
                out_line(
                    &json!({
                        "type": type_name,
                        "size": bytes.len(),
                        "header": floe_topic::codec::header_json(&s.header()),
                        "bytes": base64::engine::general_purpose::STANDARD.encode(bytes),
                    })
                    .to_string(),
                )
            } else {
                out(&format!(
                    "{type_name}, {} bytes:\n{}---\n",
                    bytes.len(),
                    hexdump(bytes)
                ))
            }
        } else {
            let Some(v) = s.json() else { return false };
            let v = match field {
                Some(f) => match pick(&v, f) {
                    Some(x) => x.clone(),
                    None => {
                        bad_field = Some(format!(
                            "no field {f:?} in {type_name} (fields: {})",
                            field_names(&v).join(", ")
                        ));
                        return false;
                    }
                },
                None => v,
            };
            if json {
                out_line(&v.to_string())
            } else {
                out(&format!("{}---\n", human(&v)))
            }
        };
        if !ok {
            closed = true;
            return false;
        }
        printed += 1;
        count.is_none_or(|c| printed < c)
    };
    pump(
        tap.as_mut(),
        o,
        shutdown,
        None,
        false,
        &mut sink,
        &mut |_| true,
    )?;
    if let Some(e) = bad_field {
        return Err(e);
    }
    if !closed && tap.missed() > 0 {
        eprintln!(
            "floe topic: {} samples printed, {} missed (lost to a full buffer while the tap lagged)",
            printed,
            tap.missed()
        );
    }
    if count.is_some_and(|c| printed < c) && !closed && !shutdown.requested() {
        return Err(format!(
            "only {printed} of {} samples arrived within --duration",
            count.unwrap_or(0)
        ));
    }
    Ok(if shutdown.requested() {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

// ---------------------------------------------------------------- hz, delay, bw

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Hz,
    Delay,
    Bw,
}

fn stat(node: &FloeNode, ns: Namespace, o: &StatOpts, kind: Kind, shutdown: &Shutdown) -> Res {
    if o.window < 2 {
        return Err("--window must be at least 2".into());
    }
    if !(o.interval.is_finite() && o.interval >= 0.01) {
        return Err(format!(
            "--interval must be at least 0.01 s, got {}",
            o.interval
        ));
    }
    let Some(mut tap) = open_tap(node, ns, &o.tap, false, shutdown)? else {
        return Ok(ExitCode::from(130));
    };
    let size = tap.payload_size();
    struct State {
        arrivals: Arrivals,
        age: Values,
        origin_age: Values,
        fresh: u64,
    }
    let state = std::cell::RefCell::new(State {
        arrivals: Arrivals::new(o.window),
        age: Values::new(o.window),
        origin_age: Values::new(o.window),
        fresh: 0,
    });
    let mut sink = |s: &dyn SampleView, now: u64| -> bool {
        let h = s.header();
        let mut st = state.borrow_mut();
        st.arrivals.push_seq(now, size, h.seq);
        st.age.push(now.saturating_sub(h.stamp_ns) as f64 * 1e-9);
        st.origin_age
            .push(now.saturating_sub(h.origin_stamp_ns) as f64 * 1e-9);
        st.fresh += 1;
        true
    };
    let json = o.json;
    let path = tap.path();
    let mut tick = |tap: &dyn Tap| -> bool {
        let mut st = state.borrow_mut();
        let State {
            arrivals,
            age,
            origin_age,
            fresh,
        } = &mut *st;
        let fresh = std::mem::take(fresh);
        let missed = tap.missed();
        if fresh == 0 {
            let line = if json {
                json!({"topic": path.topic.name(), "samples": tap.received(), "missed": missed, "new": 0}).to_string()
            } else if tap.received() == 0 {
                format!("no samples on {path} yet")
            } else {
                format!("no new samples on {path}")
            };
            return out_line(&line);
        }
        let line = match kind {
            Kind::Hz => match arrivals.rate() {
                Some(r) => {
                    if json {
                        let mut v = r.to_json();
                        v["topic"] = path.topic.name().into();
                        v["missed"] = missed.into();
                        v.to_string()
                    } else {
                        format!(
                            "average rate: {:.3} Hz\n\tmin: {:.4} s max: {:.4} s std dev: {:.5} s window: {} missed: {missed}",
                            r.rate_hz, r.period_s.min, r.period_s.max, r.period_s.std, r.window
                        )
                    }
                }
                None => return true,
            },
            Kind::Delay => {
                let (Some(a), Some(oa)) = (age.summary(), origin_age.summary()) else {
                    return true;
                };
                if json {
                    json!({
                        "topic": path.topic.name(),
                        "delay_mean_s": a.mean, "delay_min_s": a.min, "delay_max_s": a.max,
                        "delay_std_s": a.std,
                        "origin_delay_mean_s": oa.mean, "origin_delay_max_s": oa.max,
                        "window": a.n, "missed": missed,
                    })
                    .to_string()
                } else {
                    format!(
                        "average delay: {:.6} s\n\tmin: {:.6} s max: {:.6} s std dev: {:.6} s window: {}\n\tfrom the origin scan: average {:.6} s max {:.6} s; missed: {missed}",
                        a.mean, a.min, a.max, a.std, a.n, oa.mean, oa.max
                    )
                }
            }
            Kind::Bw => match arrivals.bandwidth() {
                Some(b) => {
                    if json {
                        json!({
                            "topic": path.topic.name(),
                            "bytes_per_s": b.bytes_per_s,
                            "size_mean": b.size.mean, "size_min": b.size.min, "size_max": b.size.max,
                            "window": b.window, "missed": missed,
                        })
                        .to_string()
                    } else {
                        format!(
                            "{}/s from {} samples\n\tmean: {} min: {} max: {}; missed: {missed}",
                            human_bytes(b.bytes_per_s),
                            b.window,
                            human_bytes(b.size.mean),
                            human_bytes(b.size.min),
                            human_bytes(b.size.max),
                        )
                    }
                }
                None => return true,
            },
        };
        out_line(&line)
    };
    let closed = pump(
        tap.as_mut(),
        &o.tap,
        shutdown,
        Some(Duration::from_secs_f64(o.interval)),
        true,
        &mut sink,
        &mut tick,
    )?;
    Ok(if shutdown.requested() && !closed {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}
