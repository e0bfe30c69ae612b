//! The live view: taps on a namespace's topics, the conversion `floe record` uses, and the
//! Foxglove SDK's WebSocket server.
//!
//! The view is a tap like the inspector's: spare subscriber slots, polled, never a
//! back-pressure on the stack (a full tap loses its oldest samples, counted), the idle
//! scheduling class. Messages go only to channels a client subscribed to; the SDK queues
//! them per client and drops the oldest when a client cannot keep up. The 64 KiB grid is sent
//! at most `grid_hz` times a second.

use std::collections::BTreeMap;
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use floe_bag::convert::{Channel, Converter, SceneGeometry, WallClock, derived_channels, to_bytes};
use floe_bag::{MESSAGE_ENCODING, SCHEMA_ENCODING};
use floe_runtime::Shutdown;
use floe_runtime::latency::{Latency, LatencySummary};
use floe_topic::tap::{self, Tap, TapError};
use foxglove::websocket::{Capability, Client, ClientChannel, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema};
use serde::Serialize;
use shared_types::{
    Goal, Header, Namespace, OccupancyGrid, Publisher, ServicePath, Topic, monotonic_ns,
};

use crate::goal::{GoalGate, MapBounds, Refusal, parse_goal};

/// How `floe view` runs.
#[derive(Debug, Clone)]
pub struct ViewOptions {
    /// The namespace to show.
    pub ns: Namespace,
    /// The address to listen on.
    pub host: String,
    /// The port (0: any free port).
    pub port: u16,
    /// The topics to serve (all of them when empty).
    pub topics: Vec<Topic>,
    /// The grid's highest rate, Hz.
    pub grid_hz: f64,
    /// Accept goals from clients.
    pub allow_publish: bool,
    /// The goals' highest rate, Hz.
    pub max_goal_hz: f64,
    /// The scene's robot and goal region.
    pub geometry: SceneGeometry,
    /// How often the taps are polled.
    pub poll: Duration,
    /// Stop after this long.
    pub duration: Option<Duration>,
}

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// A tap or the goal publisher could not be opened.
    #[error("{0}")]
    Tap(#[from] TapError),
    /// The node could not be created.
    #[error("{0}")]
    Node(#[from] shared_types::NodeCreateError),
    /// The goal publisher could not be opened.
    #[error("cannot publish goals: {0}")]
    GoalPublisher(#[from] shared_types::OpenError),
    /// A Foxglove channel could not be created.
    #[error("cannot create the Foxglove channel {channel}: {error}")]
    Channel {
        /// The channel.
        channel: String,
        /// Why.
        error: foxglove::FoxgloveError,
    },
    /// The WebSocket server could not start.
    #[error("cannot serve on {addr}: {error}")]
    Serve {
        /// The address.
        addr: String,
        /// Why.
        error: foxglove::FoxgloveError,
    },
    /// No topic was left to serve.
    #[error("no topic left to serve")]
    NoTopics,
}

/// A goal message from a client, as the server's listener hands it to the loop.
#[derive(Debug)]
struct ClientGoal {
    client: u32,
    topic: String,
    encoding: String,
    payload: Vec<u8>,
}

struct GoalListener {
    tx: mpsc::Sender<ClientGoal>,
}

impl ServerListener for GoalListener {
    fn on_message_data(&self, client: Client, channel: &ClientChannel, payload: &[u8]) {
        let goal = ClientGoal {
            client: client.id().into(),
            topic: channel.topic.clone(),
            encoding: channel.encoding.clone(),
            payload: payload.to_vec(),
        };
        // the loop is gone only while the view shuts down
        let _ = self.tx.send(goal);
    }
}

/// Counts of one Foxglove channel.
#[derive(Debug, Default, Clone, Serialize)]
pub struct ChannelCounts {
    /// Messages handed to the server.
    pub sent: u64,
    /// Samples the tap lost (the view lagged behind the stack).
    pub missed: u64,
}

/// What a run of the view did (`floe view --json` prints it at exit).
#[derive(Debug, Default, Clone, Serialize)]
pub struct ViewReport {
    /// The namespace.
    pub namespace: String,
    /// The URL clients connected to.
    pub url: String,
    /// Seconds it ran.
    pub seconds: f64,
    /// Per channel.
    pub channels: BTreeMap<String, ChannelCounts>,
    /// Goals from clients that reached the goal topic.
    pub goals_published: u64,
    /// Refused goals per kind.
    pub goals_refused: BTreeMap<String, u64>,
    /// From a sample's stamp to its message handed to the server (scans), microseconds.
    pub scan_stamp_to_send_us: LatencySummary,
}

/// The WebSocket URL of a server on `host:port`.
pub fn ws_url(host: &str, port: u16) -> String {
    let host = if host == "0.0.0.0" || host == "::" {
        "localhost"
    } else {
        host
    };
    format!("ws://{host}:{port}")
}

/// Whether `host` lets other machines connect.
pub fn binds_beyond_loopback(host: &str) -> bool {
    !(host == "localhost" || host.starts_with("127.") || host == "::1")
}

/// Runs the view until `shutdown` or the duration; `started(url)` is called once it serves.
pub fn run(
    opts: &ViewOptions,
    shutdown: &Shutdown,
    started: &mut dyn FnMut(&str),
) -> Result<ViewReport, ViewError> {
    let ns = opts.ns;
    let mut topics = if opts.topics.is_empty() {
        Topic::all().to_vec()
    } else {
        opts.topics.clone()
    };
    topics.sort();
    topics.dedup();
    let node = tap::tap_node("floe-view", ns)?;
    let mut taps: Vec<(Topic, Box<dyn Tap>)> = Vec::new();
    for &topic in &topics {
        match tap::open_typed(&node, ServicePath { ns, topic }, false) {
            Ok(t) => taps.push((topic, t)),
            Err(e @ TapError::UnknownType { .. }) => {
                eprintln!("floe view: warning: not serving {topic}: {e}")
            }
            Err(e) => return Err(e.into()),
        }
    }
    let served: Vec<Topic> = taps.iter().map(|(t, _)| *t).collect();
    if served.is_empty() {
        return Err(ViewError::NoTopics);
    }
    // goals are checked against the map: tap the grid for its bounds even if not served
    let mut bounds_tap = (opts.allow_publish && !served.contains(&Topic::Grid))
        .then(|| {
            tap::open_typed(
                &node,
                ServicePath {
                    ns,
                    topic: Topic::Grid,
                },
                false,
            )
        })
        .transpose()?;
    let goal_publisher: Option<Publisher<Goal>> = opts
        .allow_publish
        .then(|| node.publisher::<Goal>())
        .transpose()?;

    let ctx = Context::new();
    let mut channels: BTreeMap<Channel, Arc<RawChannel>> = BTreeMap::new();
    let all = served.iter().map(|t| Channel::Topic(*t));
    for channel in all.chain(derived_channels(&served)) {
        let spec = channel.spec(&ns);
        let raw = ctx
            .channel_builder(spec.mcap_topic.clone())
            .message_encoding(MESSAGE_ENCODING)
            .schema(Schema::new(
                spec.schema_name.clone(),
                SCHEMA_ENCODING,
                spec.schema.to_string().into_bytes(),
            ))
            .metadata(spec.metadata.clone())
            .build_raw()
            .map_err(|error| ViewError::Channel {
                channel: spec.mcap_topic.clone(),
                error,
            })?;
        channels.insert(channel, raw);
    }

    let (tx, rx) = mpsc::channel();
    let mut server = ctx
        .websocket_server()
        .name(format!("floe view ({ns})"))
        .bind(opts.host.clone(), opts.port)
        // a slow client loses its oldest messages; the view never waits for it
        .message_backlog_size(256);
    if opts.allow_publish {
        server = server
            .capabilities([Capability::ClientPublish])
            .supported_encodings([MESSAGE_ENCODING])
            .listener(Arc::new(GoalListener { tx }));
    }
    let handle = server.start_blocking().map_err(|error| ViewError::Serve {
        addr: format!("{}:{}", opts.host, opts.port),
        error,
    })?;
    let url = ws_url(&opts.host, handle.port());
    started(&url);

    let clock = WallClock::now();
    let mut converter = Converter::new(clock, opts.geometry.clone());
    let mut report = ViewReport {
        namespace: ns.to_string(),
        url,
        ..ViewReport::default()
    };
    let mut counts: BTreeMap<Channel, u64> = BTreeMap::new();
    let mut latency = Latency::new();
    let mut bounds: Option<MapBounds> = None;
    let mut gate = GoalGate::new(opts.max_goal_hz);
    let grid_period = Duration::from_secs_f64(1.0 / opts.grid_hz);
    let mut grid_sent: Option<Instant> = None;
    let start = Instant::now();
    let end = opts.duration.map(|d| start + d);
    loop {
        let grid_due = grid_sent.is_none_or(|t| t.elapsed() >= grid_period);
        let mut grid_logged = false;
        for (topic, tap) in taps.iter_mut() {
            let topic = *topic;
            tap.drain(&mut |s| {
                let Some(sample) = s.sample() else { return };
                if let Some(g) = sample.downcast_ref::<OccupancyGrid>() {
                    bounds = MapBounds::of(g);
                }
                let wanted = |c: Channel| {
                    let subscribed = channels.get(&c).is_some_and(|ch| ch.has_sinks());
                    subscribed && (c != Channel::Topic(Topic::Grid) || grid_due)
                };
                converter.convert_wanted(topic, sample, &wanted, &mut |m| {
                    let Some(ch) = channels.get(&m.channel) else {
                        return;
                    };
                    ch.log_with_meta(
                        &to_bytes(&m.json),
                        PartialMetadata {
                            log_time: Some(m.log_time),
                        },
                    );
                    *counts.entry(m.channel).or_default() += 1;
                    if m.channel == Channel::Topic(Topic::Scan) {
                        let h = s.header();
                        latency.record_ns(monotonic_ns().saturating_sub(h.stamp_ns));
                    }
                    grid_logged |= m.channel == Channel::Topic(Topic::Grid);
                });
            })?;
        }
        if grid_logged {
            grid_sent = Some(Instant::now());
        }
        if let Some(t) = bounds_tap.as_mut() {
            t.drain(&mut |s| {
                if let Some(g) = s.sample().and_then(|s| s.downcast_ref::<OccupancyGrid>()) {
                    bounds = MapBounds::of(g);
                }
            })?;
        }
        while let Ok(goal) = rx.try_recv() {
            let admitted = goal_publisher
                .as_ref()
                .ok_or(Refusal::PublishingDisabled)
                .and_then(|p| {
                    let c = parse_goal(&goal.topic, &goal.encoding, &goal.payload)?;
                    let (x, y) = gate.admit(c, bounds, start.elapsed().as_secs_f64())?;
                    Ok((p, x, y))
                });
            match admitted {
                Ok((p, x, y)) => match p.publish(&Goal::at(Header::now(), x, y)) {
                    Ok(_) => {
                        report.goals_published += 1;
                        eprintln!(
                            "floe view: goal ({x:.2}, {y:.2}) from client {} on {}",
                            goal.client, goal.topic
                        );
                    }
                    Err(e) => eprintln!("floe view: warning: cannot publish the goal: {e}"),
                },
                Err(why) => {
                    // the count says whether this kind was logged already
                    let refused = report
                        .goals_refused
                        .entry(why.kind().to_owned())
                        .or_default();
                    *refused += 1;
                    if *refused == 1 {
                        eprintln!(
                            "floe view: refused a goal from client {} on {}: {why} (further refusals of this kind are counted, not logged)",
                            goal.client, goal.topic
                        );
                    }
                }
            }
        }
        if shutdown.requested() || end.is_some_and(|e| Instant::now() >= e) {
            break;
        }
        // a tool's poll period, not a stack's tick: the stack never waits on the view
        std::thread::sleep(opts.poll);
    }
    let _ = handle.stop();
    report.seconds = start.elapsed().as_secs_f64();
    for (channel, raw) in &channels {
        let missed = match channel {
            Channel::Topic(t) => taps
                .iter()
                .find(|(topic, _)| topic == t)
                .map_or(0, |(_, tap)| tap.missed()),
            _ => 0,
        };
        report.channels.insert(
            raw.topic().to_owned(),
            ChannelCounts {
                sent: counts.get(channel).copied().unwrap_or(0),
                missed,
            },
        );
    }
    report.scan_stamp_to_send_us = latency.summary();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_and_binds() {
        assert_eq!(ws_url("127.0.0.1", 8765), "ws://127.0.0.1:8765");
        assert_eq!(ws_url("0.0.0.0", 8765), "ws://localhost:8765");
        assert!(binds_beyond_loopback("0.0.0.0") && binds_beyond_loopback("192.168.1.5"));
        assert!(!binds_beyond_loopback("127.0.0.1") && !binds_beyond_loopback("localhost"));
    }
}
