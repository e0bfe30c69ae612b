//! The tools across the network: taps, listings and commands through a robot's bridge.
//!
//! - [`ZenohTap`] is a [`Tap`] on `floe/<ns>/<topic>`: `floe topic echo / hz / delay / bw
//!   --zenoh` and `floe record --zenoh` run on it exactly as on a local tap (samples of
//!   another type, version or size are refused and counted; gaps in a publisher's
//!   `header.seq` are counted as missed, except the samples the bridge's rate limit dropped,
//!   which its attachment tells).
//! - [`list_bridges`] asks every reachable bridge what it exports (`floe topic list --zenoh`).
//! - [`send_command`] puts one goal or e-stop on its command key `floe/<ns>/cmd/<topic>`,
//!   once a bridge that takes it in is matched (only a bridge exporting that namespace
//!   subscribes there); `floe goal --zenoh`, `floe estop --zenoh`. The bridge may still
//!   refuse it (a value or the rate), and logs why.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use floe_bag::WallClock;
use floe_bag::recorder::TapSource;
use floe_topic::codec::{self, Codec, CodecVisitor};
use floe_topic::tap::{SampleView, Tap, TapError, TypedView};
use serde_json::Value;
use shared_types::{Header, Namespace, Pod, ServicePath, Topic, TopicSample};
use zenoh::Wait;
use zenoh::sample::Sample;

use crate::bridge::BridgeInfo;
use crate::check::{Refusals, check_type};
use crate::key;

/// Samples a remote tap queues before the tool takes them (beyond: the oldest is kept, the
/// newest dropped and counted as missed).
const TAP_CAPACITY: usize = 1024;

type Decoder = fn(&[u8], &mut dyn FnMut(&dyn SampleView)) -> bool;

struct PickDecoder;

impl CodecVisitor for PickDecoder {
    type Output = Decoder;
    fn visit<T: Codec>(self, _: Topic) -> Decoder {
        |bytes, sink| match T::from_bytes(bytes) {
            Some(sample) => {
                sink(&TypedView(&sample));
                true
            }
            None => false,
        }
    }
}

struct Arrived {
    type_name: Option<String>,
    provenance: Option<key::Provenance>,
    bytes: Vec<u8>,
}

struct RawView<'a> {
    header: Header,
    bytes: &'a [u8],
}

impl SampleView for RawView<'_> {
    fn header(&self) -> Header {
        self.header
    }
    fn json(&self) -> Option<Value> {
        None
    }
    fn bytes(&self) -> Option<&[u8]> {
        Some(self.bytes)
    }
    fn sample(&self) -> Option<&dyn std::any::Any> {
        None
    }
}

/// A tap on a remote topic through Zenoh.
pub struct ZenohTap {
    path: ServicePath,
    raw: bool,
    decode: Decoder,
    rx: Receiver<Arrived>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    type_seen: Option<String>,
    received: u64,
    missed: u64,
    /// The last sequence number per publisher (the attachment names it).
    last_seq: std::collections::HashMap<u128, u64>,
    refusals: Refusals,
}

impl ZenohTap {
    /// Subscribes to `floe/<ns>/<topic>`; with `raw`, samples are handed out as bytes
    /// whatever their type.
    pub fn open(
        session: &zenoh::Session,
        path: ServicePath,
        raw: bool,
    ) -> Result<Self, zenoh::Error> {
        let (tx, rx): (SyncSender<Arrived>, Receiver<Arrived>) =
            std::sync::mpsc::sync_channel(TAP_CAPACITY);
        let subscriber = session
            .declare_subscriber(key::topic_key(&path.ns, path.topic))
            .callback(move |s: Sample| {
                let arrived = Arrived {
                    type_name: key::type_name(s.encoding()),
                    provenance: s
                        .attachment()
                        .and_then(|a| key::Provenance::from_bytes(&a.to_bytes())),
                    bytes: s.payload().to_bytes().into_owned(),
                };
                // a full queue: the tool lags; the gap shows in the sequence numbers
                if let Err(TrySendError::Full(_)) = tx.try_send(arrived) {}
            })
            .wait()?;
        Ok(Self {
            path,
            raw,
            decode: codec::visit(path.topic, PickDecoder),
            rx,
            _subscriber: subscriber,
            type_seen: None,
            received: 0,
            missed: 0,
            last_seq: Default::default(),
            refusals: Refusals::default(),
        })
    }

    /// Samples refused (another type, version or size), per kind.
    pub fn refusals(&self) -> &Refusals {
        &self.refusals
    }

    /// Counts a sample and the ones lost before it from the same publisher (less those the
    /// bridge dropped on purpose).
    fn track(&mut self, seq: u64, provenance: Option<key::Provenance>) {
        let p = provenance.unwrap_or_default();
        if let Some(&last) = self.last_seq.get(&p.publisher)
            && seq > last + 1
        {
            self.missed += (seq - last - 1).saturating_sub(p.dropped);
        }
        self.last_seq.insert(p.publisher, seq);
        self.received += 1;
    }
}

impl Tap for ZenohTap {
    fn path(&self) -> ServicePath {
        self.path
    }
    fn type_name(&self) -> String {
        match (&self.type_seen, self.raw) {
            (Some(t), true) => t.clone(),
            _ => self.path.topic.type_name().to_owned(),
        }
    }
    fn payload_size(&self) -> usize {
        self.path.topic.payload_size()
    }
    fn drain(&mut self, sink: &mut dyn FnMut(&dyn SampleView)) -> Result<usize, TapError> {
        let mut n = 0;
        while let Ok(a) = self.rx.try_recv() {
            let header = Header::from_bytes(a.bytes.get(..size_of::<Header>()).unwrap_or(&[]))
                .unwrap_or_default();
            if self.raw {
                self.type_seen = a.type_name.clone();
                self.track(header.seq, a.provenance);
                sink(&RawView {
                    header,
                    bytes: &a.bytes,
                });
                n += 1;
                continue;
            }
            if let Err(why) = check_type(self.path.topic, a.type_name.as_deref(), a.bytes.len()) {
                if self.refusals.count(&why) {
                    eprintln!(
                        "floe topic: refused a sample on {}: {why} (pass --raw to see its bytes)",
                        key::topic_key(&self.path.ns, self.path.topic)
                    );
                }
                continue;
            }
            self.track(header.seq, a.provenance);
            if (self.decode)(&a.bytes, sink) {
                n += 1;
            }
        }
        Ok(n)
    }
    fn received(&self) -> u64 {
        self.received
    }
    fn missed(&self) -> u64 {
        self.missed
    }
}

/// Asks every bridge reachable for what it exports, waiting at most `timeout` for answers;
/// sorted by namespace.
pub fn list_bridges(
    session: &zenoh::Session,
    timeout: Duration,
) -> Result<Vec<BridgeInfo>, zenoh::Error> {
    let replies = session
        .get(key::EVERY_BRIDGE)
        // every bridge answers, not the nearest one, and none is folded into another
        .target(zenoh::query::QueryTarget::All)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout)
        .wait()?;
    let mut found = Vec::new();
    while let Ok(reply) = replies.recv() {
        let Ok(sample) = reply.result() else { continue };
        let bytes = sample.payload().to_bytes();
        match serde_json::from_slice::<BridgeInfo>(&bytes) {
            Ok(info) => found.push(info),
            Err(e) => eprintln!(
                "floe topic: warning: an answer on {} is not a bridge's description: {e}",
                sample.key_expr()
            ),
        }
    }
    found.sort_by(|a, b| (&a.namespace, a.pid).cmp(&(&b.namespace, b.pid)));
    Ok(found)
}

/// The bridge of namespace `ns`, if one answers within `timeout`.
pub fn find_bridge(
    session: &zenoh::Session,
    ns: &Namespace,
    timeout: Duration,
) -> Result<Option<BridgeInfo>, zenoh::Error> {
    let replies = session
        .get(key::bridge_key(ns))
        .target(zenoh::query::QueryTarget::All)
        .timeout(timeout)
        .wait()?;
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result()
            && let Ok(info) = serde_json::from_slice::<BridgeInfo>(&sample.payload().to_bytes())
        {
            return Ok(Some(info));
        }
    }
    Ok(None)
}

/// Puts `sample` on its command key in namespace `ns` once a bridge that takes it in is
/// matched, waiting at most `wait` for one (or until `stop`); returns whether one was. The
/// put is never dropped on a congested link; an e-stop goes at the highest priority.
pub fn send_command<T: TopicSample>(
    session: &zenoh::Session,
    ns: &Namespace,
    sample: &T,
    wait: Duration,
    stop: &floe_runtime::Shutdown,
) -> Result<bool, zenoh::Error> {
    let Some(topic) = T::TOPIC else {
        return Err(format!("{} is not the sample type of a topic", T::TYPE_NAME).into());
    };
    let priority = if topic == Topic::EStop {
        zenoh::qos::Priority::RealTime
    } else {
        zenoh::qos::Priority::InteractiveHigh
    };
    let publisher = session
        .declare_publisher(key::command_key(ns, topic))
        .encoding(key::encoding(T::TYPE_NAME))
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .priority(priority)
        .wait()?;
    let until = Instant::now() + wait;
    let mut matched = publisher.matching_status().wait()?.matching();
    while !matched && Instant::now() < until && !stop.requested() {
        // a command-line tool waiting for the network, not a stack's tick
        std::thread::sleep(Duration::from_millis(20));
        matched = publisher.matching_status().wait()?.matching();
    }
    if matched {
        publisher.put(sample.as_bytes().to_vec()).wait()?;
    }
    publisher.undeclare().wait()?;
    Ok(matched)
}

/// A remote namespace as the source of a recording (`floe record --zenoh`).
pub struct RemoteTaps<'s> {
    session: &'s zenoh::Session,
    ns: Namespace,
    clock: WallClock,
}

impl<'s> RemoteTaps<'s> {
    /// Taps on namespace `ns` through `session`; the recording's wall-clock times use the
    /// robot's clock offset as its bridge tells it (this machine's if no bridge answers).
    pub fn new(session: &'s zenoh::Session, ns: Namespace) -> Self {
        let clock = match find_bridge(session, &ns, Duration::from_secs(2)) {
            Ok(Some(info)) => WallClock::from_offset(info.unix_at_monotonic_zero_ns),
            _ => {
                eprintln!(
                    "floe record: warning: no bridge of namespace {ns} answered; times use this machine's clock"
                );
                WallClock::now()
            }
        };
        Self { session, ns, clock }
    }
}

impl TapSource for RemoteTaps<'_> {
    fn namespace(&self) -> Namespace {
        self.ns
    }
    fn open(&mut self, topic: Topic) -> Result<Box<dyn Tap>, TapError> {
        let path = ServicePath { ns: self.ns, topic };
        ZenohTap::open(self.session, path, false)
            .map(|t| Box::new(t) as Box<dyn Tap>)
            .map_err(|e| {
                TapError::Remote(format!(
                    "cannot subscribe to {}: {}",
                    key::topic_key(&self.ns, topic),
                    crate::session::error_text(&e)
                ))
            })
    }
    fn clock(&self) -> WallClock {
        self.clock
    }
}
