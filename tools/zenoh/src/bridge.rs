//! The bridge: a namespace's topics to Zenoh, and checked commands back.
//!
//! **Export** (a robot's bridge, `floe bridge --ns robot1`): every topic of the namespace is
//! tapped (a spare subscriber slot, polled, never a back-pressure on the stack: a tap that
//! lags loses its oldest samples, counted) and each sample goes out on
//! `floe/<ns>/<topic>` as its bytes ([`crate::key`]), at most at the topic's `--rate`. Zenoh
//! publishers drop rather than block when the network is congested. Commands sent by other
//! sessions on `floe/<ns>/cmd/goal` and `floe/<ns>/cmd/estop` are taken in, checked
//! ([`crate::check::ImportGate`]), restamped with this machine's clock and published into
//! the namespace, as `floe goal` would (late subscribers get them too); the bridge then
//! exports them again as the robot's state, for every viewer. Nothing else is taken in.
//!
//! **Mirror** (a laptop's bridge, `floe bridge --ns here --mirror robot1`): every topic of
//! `floe/robot1/*` is taken in, checked for its type and size (and the commands for their
//! values), and published into the local namespace byte for byte, header included, so that
//! `floe view`, `floe map` or `floe topic` run against a remote robot as if it were local.
//! The local namespace's goal and e-stop go out to `floe/robot1/cmd/...` (never dropped on a
//! congested link, the e-stop first), where the robot's bridge checks them again; what the
//! mirror took in itself never goes back out.
//!
//! An exporting bridge answers queries on `floe/<ns>/@bridge` with what it exports
//! ([`BridgeInfo`]), which `floe topic list --zenoh` shows.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use serde::{Deserialize, Serialize};
use shared_types::{
    FloeNode, Header, Namespace, OpenError, Publisher, RawTap, SendError, ServicePath,
    TapOpenError, Topic, TopicSample, TopicVisitor, monotonic_ns,
};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::{Locality, Sample};

use crate::check::{self, ImportGate, Refusal, Refusals};
use crate::key;
use crate::rate::{Rates, Throttle};

/// How a bridge runs.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// The local namespace.
    pub ns: Namespace,
    /// Mirror this remote namespace into `ns` instead of exporting `ns`.
    pub mirror: Option<Namespace>,
    /// The topics to export (every topic when empty; a mirror exports only the commands).
    pub topics: Vec<Topic>,
    /// Export rates.
    pub rates: Rates,
    /// Take in the command topics (an exporting bridge).
    pub import: bool,
    /// The imports' highest rate per topic, Hz.
    pub max_import_hz: f64,
    /// How often the taps are polled.
    pub poll: Duration,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// The wall clock's offset against the monotonic clock here, nanoseconds (told to
    /// remote recorders, whose files then carry this machine's times).
    pub unix_at_monotonic_zero_ns: u64,
}

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The node could not be created.
    #[error("{0}")]
    Node(#[from] shared_types::NodeCreateError),
    /// A publisher could not be opened.
    #[error("{0}")]
    Open(#[from] OpenError),
    /// A tap could not be opened.
    #[error("{0}")]
    Tap(TapOpenError),
    /// Zenoh refused a declaration.
    #[error("cannot declare {what} {key} in Zenoh: {error}")]
    Declare {
        /// Publisher, subscriber, queryable.
        what: &'static str,
        /// The key expression.
        key: String,
        /// Zenoh's words.
        error: String,
    },
    /// The mirrored namespace is the local one.
    #[error("--mirror {0} is the bridge's own namespace: mirror into another one (--ns)")]
    MirrorItself(Namespace),
}

/// One exported topic, as [`BridgeInfo`] tells it.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ExportInfo {
    /// The topic.
    pub topic: String,
    /// Its type name (empty until the topic exists).
    pub type_name: String,
    /// Its payload size, bytes.
    pub size: usize,
    /// Publishers in the namespace.
    pub publishers: usize,
    /// Subscribers in the namespace (the bridge's tap included).
    pub subscribers: usize,
    /// The export rate limit, Hz, if any.
    pub rate_hz: Option<f64>,
    /// Samples sent to Zenoh.
    pub sent: u64,
}

/// What an exporting bridge answers on `floe/<ns>/@bridge`.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct BridgeInfo {
    /// The namespace.
    pub namespace: String,
    /// The machine's host name.
    pub host: String,
    /// The bridge's process id.
    pub pid: u32,
    /// The Zenoh id of its session.
    pub zid: String,
    /// The topics it imports.
    pub imports: Vec<String>,
    /// The wall-clock time of the machine's monotonic zero, nanoseconds since the epoch.
    pub unix_at_monotonic_zero_ns: u64,
    /// Per topic.
    pub topics: Vec<ExportInfo>,
}

/// Counts of one exported topic.
#[derive(Debug, Default, Clone, Serialize)]
pub struct ExportCounts {
    /// Samples sent to Zenoh.
    pub sent: u64,
    /// Samples dropped by the rate limit.
    pub throttled: u64,
    /// Samples the tap lost (the bridge lagged behind the stack).
    pub missed: u64,
    /// Samples Zenoh refused to send.
    pub failed: u64,
}

/// What a run of the bridge did (`floe bridge --json` prints it at exit).
#[derive(Debug, Default, Clone, Serialize)]
pub struct BridgeReport {
    /// The local namespace.
    pub namespace: String,
    /// The mirrored namespace, if a mirror.
    pub mirror: Option<String>,
    /// Seconds it ran.
    pub seconds: f64,
    /// Exported topics.
    pub exported: BTreeMap<String, ExportCounts>,
    /// Samples taken in, per topic.
    pub imported: BTreeMap<String, u64>,
    /// Samples refused, per kind.
    pub refused: BTreeMap<String, u64>,
}

/// A publisher of a topic chosen at run time, fed with bytes.
trait Forward {
    /// Publishes `bytes` as they are (header included).
    fn forward(&self, bytes: &[u8]) -> Result<usize, SendError>;
    /// Publishes `bytes` with a fresh header (this machine's clock, this port's sequence).
    fn restamped(&self, bytes: &[u8]) -> Result<usize, SendError>;
    /// The port's iceoryx2 id.
    fn id(&self) -> u128;
    /// Connects subscribers that appeared since and hands them the history.
    fn update_connections(&self) -> Result<(), SendError>;
}

impl<T: TopicSample> Forward for Publisher<T> {
    fn forward(&self, bytes: &[u8]) -> Result<usize, SendError> {
        Publisher::forward(self, bytes)
    }
    fn restamped(&self, bytes: &[u8]) -> Result<usize, SendError> {
        let Some(mut sample) = T::from_bytes(bytes) else {
            return Err(SendError::Size {
                path: self.path(),
                type_name: T::TYPE_NAME,
                expected: size_of::<T>(),
                found: bytes.len(),
            });
        };
        *sample.header_mut() = Header::now();
        self.publish(&sample)
    }
    fn id(&self) -> u128 {
        Publisher::id(self)
    }
    fn update_connections(&self) -> Result<(), SendError> {
        Publisher::update_connections(self)
    }
}

struct OpenForward<'a> {
    node: &'a FloeNode,
    path: ServicePath,
}

impl TopicVisitor for OpenForward<'_> {
    type Output = Result<Box<dyn Forward>, OpenError>;
    fn visit<T: TopicSample>(self, _: Topic) -> Self::Output {
        Ok(Box::new(self.node.publisher_at::<T>(self.path)?))
    }
}

/// A sample from Zenoh, as the subscriber's callback hands it to the loop.
struct Arrived {
    key: String,
    type_name: Option<String>,
    bytes: Vec<u8>,
}

/// The callback side of the imports: a bounded queue; a full queue drops and counts.
#[derive(Clone)]
struct Inbox {
    tx: SyncSender<Arrived>,
    dropped: Arc<AtomicU64>,
}

impl Inbox {
    fn put(&self, sample: Sample) {
        let arrived = Arrived {
            key: sample.key_expr().as_str().to_owned(),
            type_name: key::type_name(sample.encoding()),
            bytes: sample.payload().to_bytes().into_owned(),
        };
        if let Err(TrySendError::Full(_)) = self.tx.try_send(arrived) {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Arrived samples queued at most, before the loop takes them.
const INBOX_CAPACITY: usize = 256;

struct Export {
    topic: Topic,
    /// Where it goes in Zenoh.
    key: String,
    /// Commands (a mirror's goal and e-stop to the robot): never dropped on a congested
    /// link, the e-stop at the highest priority.
    command: bool,
    tap: Option<RawTap>,
    publisher: Option<zenoh::pubsub::Publisher<'static>>,
    throttle: Option<Throttle>,
    rate_hz: Option<f64>,
    counts: ExportCounts,
    /// A throttled topic's newest sample not sent yet, and its publisher.
    newest: Vec<u8>,
    newest_from: Option<u128>,
    /// Samples the throttle dropped since the last one sent.
    dropped: u64,
    receive_logged: bool,
    send_logged: bool,
}

impl Export {
    /// Sends what arrived on the tap (a throttled topic: its newest sample, when due).
    fn pump(&mut self, own_ids: &[u128]) {
        let (Some(tap), Some(publisher)) = (self.tap.as_ref(), self.publisher.as_ref()) else {
            return;
        };
        loop {
            let sample = match tap.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(err) => {
                    if !self.receive_logged {
                        eprintln!("floe bridge: warning: {err}");
                        self.receive_logged = true;
                    }
                    break;
                }
            };
            let from = sample.publisher_id();
            if own_ids.contains(&from) {
                continue;
            }
            if self.throttle.is_some() {
                // keep only the newest (its buffer is reused: no allocation once warm)
                if self.newest_from.is_some() {
                    self.dropped += 1;
                    self.counts.throttled += 1;
                }
                self.newest.clear();
                self.newest.extend_from_slice(&sample);
                self.newest_from = Some(from);
                continue;
            }
            let sent = send(publisher, &sample, from, 0);
            note_send(&mut self.counts, &mut self.send_logged, &self.key, sent);
        }
        if let (Some(t), Some(from)) = (self.throttle.as_mut(), self.newest_from)
            && t.admit(monotonic_ns())
        {
            let sent = send(publisher, &self.newest, from, self.dropped);
            self.newest_from = None;
            self.dropped = 0;
            note_send(&mut self.counts, &mut self.send_logged, &self.key, sent);
        }
        self.counts.missed = tap.missed();
    }
}

/// Counts a send, and logs the first failure.
fn note_send(counts: &mut ExportCounts, logged: &mut bool, key: &str, result: zenoh::Result<()>) {
    match result {
        Ok(()) => counts.sent += 1,
        Err(err) => {
            counts.failed += 1;
            if !*logged {
                eprintln!(
                    "floe bridge: warning: cannot send {key} to Zenoh: {} (further failures are counted)",
                    crate::session::error_text(&err)
                );
                *logged = true;
            }
        }
    }
}

/// Puts one sample's bytes with its [`Provenance`](key::Provenance) attachment.
fn send(
    publisher: &zenoh::pubsub::Publisher<'static>,
    bytes: &[u8],
    from: u128,
    dropped: u64,
) -> zenoh::Result<()> {
    let provenance = key::Provenance {
        publisher: from,
        dropped,
    };
    publisher
        .put(bytes.to_vec())
        .attachment(provenance.to_bytes().to_vec())
        .wait()
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .unwrap_or_default()
}

/// Runs the bridge on `session` until `shutdown` or the duration; `started` is called once
/// every declaration is made.
pub fn run(
    session: &zenoh::Session,
    opts: &BridgeOptions,
    shutdown: &Shutdown,
    started: &mut dyn FnMut(),
) -> Result<BridgeReport, BridgeError> {
    let ns = opts.ns;
    if opts.mirror == Some(ns) {
        return Err(BridgeError::MirrorItself(ns));
    }
    // the namespace whose keys this bridge speaks
    let remote = opts.mirror.unwrap_or(ns);
    let node = floe_topic::tap::tap_node("floe-zenoh", ns)?;
    let declare_err = |what: &'static str, key: &str| {
        let key = key.to_owned();
        move |e: zenoh::Error| BridgeError::Declare {
            what,
            key,
            error: crate::session::error_text(&e),
        }
    };

    // what goes out
    let mut exported: Vec<Topic> = match (opts.mirror, opts.topics.is_empty()) {
        (Some(_), _) => check::IMPORTED.to_vec(),
        (None, true) => Topic::all().to_vec(),
        (None, false) => opts.topics.clone(),
    };
    exported.sort();
    exported.dedup();
    let mut exports: Vec<Export> = exported
        .iter()
        .map(|&topic| {
            // the commands are never rate-limited
            let rate_hz = opts.rates.hz(topic).filter(|_| !topic.is_control_input());
            let command = opts.mirror.is_some();
            Export {
                topic,
                key: if command {
                    key::command_key(&remote, topic)
                } else {
                    key::topic_key(&remote, topic)
                },
                command,
                tap: None,
                publisher: None,
                throttle: rate_hz.map(Throttle::new),
                rate_hz,
                counts: ExportCounts::default(),
                newest: Vec::new(),
                newest_from: None,
                dropped: 0,
                receive_logged: false,
                send_logged: false,
            }
        })
        .collect();

    // what comes in
    let (tx, rx): (SyncSender<Arrived>, Receiver<Arrived>) =
        std::sync::mpsc::sync_channel(INBOX_CAPACITY);
    let inbox = Inbox {
        tx,
        dropped: Arc::new(AtomicU64::new(0)),
    };
    let import_keys: Vec<String> = match opts.mirror {
        Some(m) => vec![key::namespace_topics(&m)],
        None if opts.import => check::IMPORTED
            .iter()
            .map(|&t| key::command_key(&ns, t))
            .collect(),
        None => Vec::new(),
    };
    let mut subscribers = Vec::new();
    for k in &import_keys {
        let inbox = inbox.clone();
        let sub = session
            .declare_subscriber(k.clone())
            // what this session sends itself never comes back in
            .allowed_origin(Locality::Remote)
            .callback(move |s| inbox.put(s))
            .wait()
            .map_err(declare_err("a subscriber on", k))?;
        subscribers.push(sub);
    }
    let mut forwards: BTreeMap<Topic, Box<dyn Forward>> = BTreeMap::new();
    let imported_topics: Vec<Topic> = match opts.mirror {
        Some(_) => Topic::all().to_vec(),
        None if opts.import => check::IMPORTED.to_vec(),
        None => Vec::new(),
    };
    for &topic in &imported_topics {
        let path = ServicePath { ns, topic };
        forwards.insert(
            topic,
            shared_types::Topic::visit(topic, OpenForward { node: &node, path })?,
        );
    }
    // A mirror sends back only what others published in its namespace, never what it took
    // in itself (that would echo every sample between the two bridges). A robot's bridge
    // does export what it took in: the goal a laptop set is the robot's goal, for every
    // viewer to see; the robot's own Zenoh subscribers never receive it (remote origin only).
    let own_ids: Vec<u128> = if opts.mirror.is_some() {
        forwards.values().map(|f| f.id()).collect()
    } else {
        Vec::new()
    };

    // what this bridge tells
    let info = Arc::new(Mutex::new(String::new()));
    let _queryable = if opts.mirror.is_none() {
        let info = Arc::clone(&info);
        let k = key::bridge_key(&ns);
        let reply_key = k.clone();
        Some(
            session
                .declare_queryable(k.clone())
                .callback(move |query| {
                    let text = info.lock().map(|s| s.clone()).unwrap_or_default();
                    // on the bridge's own key (the query's may hold wildcards); a querier
                    // that went away is no concern of the bridge
                    let _ = query.reply(reply_key.clone(), text).wait();
                })
                .wait()
                .map_err(declare_err("a queryable on", &k))?,
        )
    } else {
        None
    };

    let mut report = BridgeReport {
        namespace: ns.to_string(),
        mirror: opts.mirror.map(|m| m.to_string()),
        ..BridgeReport::default()
    };
    let mut gate = ImportGate::new(opts.max_import_hz);
    let mut refusals = Refusals::default();
    let mut imported: BTreeMap<Topic, u64> = BTreeMap::new();
    let mut publish_failed: std::collections::BTreeSet<Topic> = Default::default();
    let zid = session.zid().to_string();
    let host = hostname();
    let start = Instant::now();
    let end = opts.duration.map(|d| start + d);
    let mut next_open = start;
    let mut next_info = start;
    let mut next_connect = start;
    started();
    loop {
        let now = Instant::now();
        if now >= next_open {
            next_open = now + Duration::from_millis(500);
            for e in exports.iter_mut().filter(|e| e.tap.is_none()) {
                open_export(&node, session, ns, e)?;
            }
        }
        // exports
        for e in exports.iter_mut() {
            e.pump(&own_ids);
        }
        // late subscribers get the history of what was imported (a restarted drive sees
        // a latched e-stop), as `floe goal` gives it to them
        if Instant::now() >= next_connect {
            next_connect = Instant::now() + Duration::from_millis(100);
            for f in forwards.values() {
                if let Err(e) = f.update_connections() {
                    eprintln!("floe bridge: warning: {e}");
                }
            }
        }
        // imports: wait for the first (this is the bridge's only wait), then take them all
        let wait = if end.is_some_and(|e| Instant::now() >= e) || shutdown.requested() {
            Duration::ZERO
        } else {
            opts.poll
        };
        let mut first = Some(wait);
        loop {
            let arrived = match first.take() {
                Some(w) if !w.is_zero() => match rx.recv_timeout(w) {
                    Ok(a) => a,
                    Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => break,
                },
                _ => match rx.try_recv() {
                    Ok(a) => a,
                    Err(_) => break,
                },
            };
            let result = import_one(&arrived, opts.mirror.is_some(), &mut gate, &forwards);
            match result {
                Ok((topic, Ok(_))) => *imported.entry(topic).or_default() += 1,
                Ok((topic, Err(e))) => {
                    if publish_failed.insert(topic) {
                        eprintln!(
                            "floe bridge: warning: cannot publish an imported {topic}: {e} (further failures are not logged)"
                        );
                    }
                }
                Err(why) => {
                    if refusals.count(&why) {
                        eprintln!(
                            "floe bridge: refused a sample on {}: {why} (further refusals of this kind are counted, not logged)",
                            arrived.key
                        );
                    }
                }
            }
        }
        let dropped = inbox.dropped.swap(0, Ordering::Relaxed);
        if refusals.count_many(&Refusal::Backlog, dropped) {
            eprintln!(
                "floe bridge: refused {dropped} samples: {} (further refusals of this kind are counted, not logged)",
                Refusal::Backlog
            );
        }
        if opts.mirror.is_none() && Instant::now() >= next_info {
            next_info = Instant::now() + Duration::from_secs(1);
            let text = describe(&node, ns, &exports, &host, &zid, opts);
            if let Ok(mut slot) = info.lock() {
                *slot = text;
            }
        }
        if shutdown.requested() || end.is_some_and(|e| Instant::now() >= e) {
            break;
        }
    }
    drop(subscribers);
    report.seconds = start.elapsed().as_secs_f64();
    for e in &exports {
        report
            .exported
            .insert(e.topic.name().to_owned(), e.counts.clone());
    }
    report.imported = imported
        .into_iter()
        .map(|(t, n)| (t.name().to_owned(), n))
        .collect();
    report.refused = refusals
        .counts()
        .iter()
        .map(|(k, n)| ((*k).to_owned(), *n))
        .collect();
    Ok(report)
}

/// Opens the tap of an exported topic once its service exists, and its Zenoh publisher
/// with the type name the service carries.
fn open_export(
    node: &FloeNode,
    session: &zenoh::Session,
    ns: Namespace,
    e: &mut Export,
) -> Result<(), BridgeError> {
    let path = ServicePath { ns, topic: e.topic };
    let tap = match node.raw_tap(path) {
        Ok(t) => t,
        Err(TapOpenError::NoSuchTopic { .. }) => return Ok(()),
        Err(err) => return Err(BridgeError::Tap(err)),
    };
    let (congestion, priority) = match (e.command, e.topic) {
        // a command is never dropped; stopping goes first
        (true, Topic::EStop) => (CongestionControl::Block, Priority::RealTime),
        (true, _) => (CongestionControl::Block, Priority::InteractiveHigh),
        // a congested link drops samples: the bridge never waits for the network
        (false, _) => (CongestionControl::Drop, Priority::Data),
    };
    let publisher = session
        .declare_publisher(e.key.clone())
        .encoding(key::encoding(tap.type_name()))
        .congestion_control(congestion)
        .priority(priority)
        .express(true)
        .wait()
        .map_err(|err| BridgeError::Declare {
            what: "a publisher on",
            key: e.key.clone(),
            error: crate::session::error_text(&err),
        })?;
    e.tap = Some(tap);
    e.publisher = Some(publisher);
    Ok(())
}

/// Checks one arrived sample and publishes it; returns its topic and how the publishing went.
fn import_one(
    arrived: &Arrived,
    mirror: bool,
    gate: &mut ImportGate,
    forwards: &BTreeMap<Topic, Box<dyn Forward>>,
) -> Result<(Topic, Result<usize, SendError>), Refusal> {
    let word = key::split_key(&arrived.key).map_or(arrived.key.as_str(), |(_, t)| t);
    let topic: Topic = word
        .parse()
        .map_err(|_| Refusal::UnknownTopic(word.to_owned()))?;
    let type_name = arrived.type_name.as_deref();
    let forward = forwards.get(&topic).ok_or(Refusal::NotImported(topic))?;
    let sent = if mirror {
        check::check_type(topic, type_name, arrived.bytes.len())?;
        check::check_values(topic, &arrived.bytes)?;
        forward.forward(&arrived.bytes)
    } else {
        gate.admit(topic, type_name, &arrived.bytes, monotonic_ns())?;
        forward.restamped(&arrived.bytes)
    };
    Ok((topic, sent))
}

/// The bridge's description as JSON.
fn describe(
    node: &FloeNode,
    ns: Namespace,
    exports: &[Export],
    host: &str,
    zid: &str,
    opts: &BridgeOptions,
) -> String {
    let services = node.list_services(Some(&ns)).unwrap_or_default();
    let topics = exports
        .iter()
        .map(|e| {
            let service = services.iter().find(|s| s.topic == e.topic.name());
            let ports = service.and_then(|s| s.ports);
            ExportInfo {
                topic: e.topic.name().to_owned(),
                type_name: service.map(|s| s.type_name.clone()).unwrap_or_default(),
                size: service.map_or(0, |s| s.payload_size),
                publishers: ports.map_or(0, |p| p.publishers),
                subscribers: ports.map_or(0, |p| p.subscribers),
                rate_hz: e.rate_hz,
                sent: e.counts.sent,
            }
        })
        .collect();
    let info = BridgeInfo {
        namespace: ns.to_string(),
        host: host.to_owned(),
        pid: std::process::id(),
        zid: zid.to_owned(),
        imports: if opts.import {
            check::IMPORTED
                .iter()
                .map(|t| t.name().to_owned())
                .collect()
        } else {
            Vec::new()
        },
        unix_at_monotonic_zero_ns: opts.unix_at_monotonic_zero_ns,
        topics,
    };
    serde_json::to_string(&info).unwrap_or_default()
}
