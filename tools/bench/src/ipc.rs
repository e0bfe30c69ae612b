//! One hop between two processes: floe's ports, raw iceoryx2, a Unix domain socket and TCP
//! over loopback, with the same payload bytes, busy-polling and event-driven.
//!
//! Ping-pong: this process sends a message, an echo peer (this binary re-executed with the
//! hidden subcommand [`ECHO_SUBCOMMAND`]) answers with a message of the same size, and the
//! one-way latency of that round trip is half of it. Each message is written once by its
//! sender (every byte, plus the round number in the header); with `read` the receiver also
//! reads every byte of what it received, without it the receiver only looks at the round
//! number, as iceoryx2's own benchmark does.
//!
//! - `floe`: `shared_types::FloeNode` ports exactly as the floe processes use them:
//!   `Publisher::publish_with` (loan, zero, fill, send, notify) for the scans and
//!   `Publisher::publish_overwrite` (no zeroing: how SLAM-lite sends its grid) for the grid,
//!   and `Subscriber::receive`
//!   woken by `shared_types::Waiter` (event: the topic's listener; poll: yield between polls).
//!   Ping on topic `scan` (or `grid`) of one namespace, pong on the same topic of another.
//! - `iceoryx2`: the same sample types and QoS through iceoryx2 directly: `loan_uninit`,
//!   write, `send`; in event mode also `notify` on an event service, the receiver sleeping on
//!   its listener; in poll mode no event service at all.
//! - `uds`, `tcp`: the same bytes over a stream socket (`TCP_NODELAY`): blocking reads in event
//!   mode, non-blocking reads with a yield in between in poll mode.

use core::mem::size_of;
use std::hint::black_box;
use std::io::{ErrorKind, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::process::Stdio;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use floe_runtime::Shutdown;
use serde::Serialize;
use shared_types::iceoryx2::port::listener::{Listener as IoxListener, ListenerWaitError};
use shared_types::iceoryx2::port::notifier::Notifier;
use shared_types::iceoryx2::port::publisher::Publisher as IoxPublisher;
use shared_types::iceoryx2::port::subscriber::Subscriber as IoxSubscriber;
use shared_types::iceoryx2::prelude::{
    LogLevel, Node, NodeBuilder, NodeName, PlacementDefault, ServiceName, SignalHandlingMode,
    ZeroCopySend, set_log_level,
};
use shared_types::{
    FloeNode, Header, Ipc, LaserScan, Namespace, OccupancyGrid, Pod, Publisher, ServicePath,
    Subscriber, Topic, TopicSample, floe_config, qos,
};
use shared_types::{WaitMode, Waiter};

use crate::cli::Budget;
use crate::procs::{self, Proc, TempDir};
use crate::stats::{histogram, quantiles};
use hdrhistogram::Histogram;

/// The hidden first argument that turns `floe-bench` into the echo peer.
pub const ECHO_SUBCOMMAND: &str = "__echo-peer";

/// The round number of the handshake messages.
const HELLO: u64 = 0;
/// The round number that tells the echo peer to exit.
const STOP: u64 = u64::MAX;
/// The echo peer gives up after this long without a message.
const ECHO_IDLE: Duration = Duration::from_secs(30);
/// The longest a round trip may take before the run is declared broken.
const ROUND_TIMEOUT: Duration = Duration::from_secs(5);

/// How the bytes travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Transport {
    Floe,
    Iceoryx2,
    Uds,
    Tcp,
}

impl Transport {
    pub const ALL: [Transport; 4] = [Self::Floe, Self::Iceoryx2, Self::Uds, Self::Tcp];

    pub fn name(self) -> &'static str {
        match self {
            Self::Floe => "floe",
            Self::Iceoryx2 => "iceoryx2",
            Self::Uds => "uds",
            Self::Tcp => "tcp",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }
}

/// How the receiver waits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Poll without sleeping, yielding the CPU between polls (floe's `--busy-poll`).
    Poll,
    /// Sleep until woken (iceoryx2 event / blocking socket read).
    Event,
}

impl Mode {
    pub const ALL: [Mode; 2] = [Self::Poll, Self::Event];

    pub fn name(self) -> &'static str {
        match self {
            Self::Poll => "poll",
            Self::Event => "event",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

/// The three message sizes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Payload {
    /// [`Scan24`]: the 24 policy beams as a scan, 232 bytes.
    Scan24,
    /// [`LaserScan`]: the 360-beam scan, 1480 bytes.
    Scan,
    /// [`OccupancyGrid`]: the SLAM grid, 65592 bytes.
    Grid,
}

impl Payload {
    pub const ALL: [Payload; 3] = [Self::Scan24, Self::Scan, Self::Grid];

    pub fn bytes(self) -> usize {
        match self {
            Self::Scan24 => size_of::<Scan24>(),
            Self::Scan => size_of::<LaserScan>(),
            Self::Grid => size_of::<OccupancyGrid>(),
        }
    }

    /// The sample the bytes are.
    pub fn label(self) -> &'static str {
        match self {
            Self::Scan24 => "Scan24 (24-range scan, bench-only type)",
            Self::Scan => "LaserScan (360 beams)",
            Self::Grid => "OccupancyGrid (256 x 256)",
        }
    }

    pub fn short(self) -> &'static str {
        match self {
            Self::Scan24 => "scan24",
            Self::Scan => "scan",
            Self::Grid => "grid",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.short() == s)
    }

    /// The floe topic the sample travels on (its QoS is used for every iceoryx2 row too).
    pub fn topic(self) -> Topic {
        match self {
            Self::Scan24 | Self::Scan => Topic::Scan,
            Self::Grid => Topic::Grid,
        }
    }
}

/// A 24-range scan (the policy's beams) with intensities, in floe's sample layout: the
/// ~200-byte case. Bench-only: it travels on the `scan` topic of the benchmark's own
/// namespaces, which floe's ports allow for a type that names that topic.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::bench::Scan24::v1")]
pub struct Scan24 {
    pub header: Header,
    pub angle_min: f32,
    pub angle_increment: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: [f32; 24],
    pub intensities: [f32; 24],
}

const _: () = assert!(size_of::<Scan24>() == 232 && align_of::<Scan24>() == 8);

impl TopicSample for Scan24 {
    const TYPE_NAME: &'static str = "floe::bench::Scan24::v1";
    const TOPIC: Option<Topic> = Some(Topic::Scan);
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

// SAFETY: headers (u64), f32 and arrays of f32, no padding (232 = 24 + 16 + 192), align 8.
unsafe impl Pod for Scan24 {}

/// Samples at least this large go out through `Publisher::publish_overwrite`, as SLAM-lite
/// sends its grid; smaller ones through `publish_with`, as the other processes send theirs.
pub const OVERWRITE_FROM_BYTES: usize = 4096;

/// Writes every byte of `*p` (the round number's low byte) and the round number into the
/// header's `stamp_ns`: the payload written once.
fn fill_in_place<T: TopicSample>(p: *mut T, round: u64) {
    // SAFETY: `p` points to memory for one `T` (a loan or a `&mut T`); every byte pattern is a
    // valid `T` (`Pod`), so after `write_bytes` the value is initialised and may be borrowed.
    unsafe {
        core::ptr::write_bytes(p.cast::<u8>(), round as u8, size_of::<T>());
        (*p).header_mut().stamp_ns = round;
    }
}

/// Reads every byte of `v` (as 64-bit words).
fn checksum<T: TopicSample>(v: &T) -> u64 {
    const { assert!(size_of::<T>().is_multiple_of(8) && align_of::<T>() >= 8) };
    // SAFETY: `T` is `Pod` (no padding, any bytes valid), its size a multiple of 8 and its
    // alignment at least 8 (asserted above), so it reads as u64 words; the slice
    // covers exactly the bytes of `*v`, which live as long as the borrow.
    let words =
        unsafe { core::slice::from_raw_parts((v as *const T).cast::<u64>(), size_of::<T>() / 8) };
    words.iter().fold(0u64, |a, &w| a.wrapping_add(w))
}

fn checksum_bytes(b: &[u8]) -> u64 {
    b.chunks_exact(8)
        .map(|c| u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .fold(0u64, u64::wrapping_add)
}

type Res<T> = Result<T, String>;

/// One side of a ping-pong.
trait Endpoint {
    /// Sends one message carrying `round`, every byte written once.
    fn send(&mut self, round: u64) -> Res<()>;
    /// The round of the next message; `None` when `until` passed first.
    fn recv(&mut self, until: Instant, stop: &Shutdown) -> Res<Option<u64>>;
}

fn interrupted<T>(stop: &Shutdown) -> Res<Option<T>> {
    if stop.requested() {
        Err("interrupted".into())
    } else {
        Ok(None)
    }
}

/// floe's own ports.
struct FloeEnd<T: TopicSample> {
    tx: Publisher<T>,
    rx: Subscriber<T>,
    waiter: Waiter,
    read: bool,
    _node: FloeNode,
}

fn floe_end<T: TopicSample>(
    rx: ServicePath,
    tx: ServicePath,
    mode: Mode,
    read: bool,
) -> Res<FloeEnd<T>> {
    let e = |e: &dyn std::error::Error| e.to_string();
    let node = FloeNode::builder("floe-bench")
        .namespace(rx.ns)
        .create()
        .map_err(|x| e(&x))?;
    let sub = node.subscriber_at::<T>(rx).map_err(|x| e(&x))?;
    let listener = node.listener_at(rx).map_err(|x| e(&x))?;
    let publisher = node.publisher_at::<T>(tx).map_err(|x| e(&x))?;
    let wait = match mode {
        Mode::Poll => WaitMode::BusyPoll,
        Mode::Event => WaitMode::Event,
    };
    Ok(FloeEnd {
        tx: publisher,
        rx: sub,
        waiter: Waiter::new(listener, wait),
        read,
        _node: node,
    })
}

impl<T: TopicSample> Endpoint for FloeEnd<T> {
    fn send(&mut self, round: u64) -> Res<()> {
        // As the processes send: the 64 KiB grid overwritten in place, smaller samples zeroed
        // and then filled.
        let sent = if size_of::<T>() >= OVERWRITE_FROM_BYTES {
            self.tx
                .publish_overwrite(|s| fill_in_place(s as *mut T, round))
        } else {
            self.tx.publish_with(|s| fill_in_place(s as *mut T, round))
        };
        sent.map(|_| ()).map_err(|e| e.to_string())
    }

    fn recv(&mut self, until: Instant, stop: &Shutdown) -> Res<Option<u64>> {
        loop {
            if let Some(s) = self.rx.receive().map_err(|e| e.to_string())? {
                if self.read {
                    black_box(checksum::<T>(&s));
                }
                return Ok(Some(s.header().stamp_ns));
            }
            let now = Instant::now();
            if now >= until || stop.requested() {
                return interrupted(stop);
            }
            self.waiter
                .wait((until - now).min(Duration::from_millis(50)))
                .map_err(|e| e.to_string())?;
        }
    }
}

/// iceoryx2 directly, with floe's configuration and QoS.
struct RawEnd<T: TopicSample> {
    tx: IoxPublisher<Ipc, T, ()>,
    rx: IoxSubscriber<Ipc, T, ()>,
    notifier: Option<Notifier<Ipc>>,
    listener: Option<IoxListener<Ipc>>,
    read: bool,
    _node: Node<Ipc>,
}

/// A bare iceoryx2 node with floe's configuration (the baseline bypasses floe's ports).
fn raw_node(name: &str) -> Res<Node<Ipc>> {
    let cfg = floe_config(None).map_err(|e| e.to_string())?;
    let name = NodeName::new(name).map_err(|e| format!("{e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| format!("cannot create an iceoryx2 node: {e}"))
}

fn raw_end<T: TopicSample>(
    rx: &str,
    tx: &str,
    topic: Topic,
    mode: Mode,
    read: bool,
) -> Res<RawEnd<T>> {
    let node = raw_node("floe-bench-raw")?;
    let q = qos(topic);
    let service_name =
        |s: &str| ServiceName::new(s).map_err(|e| format!("bad service name {s:?}: {e:?}"));
    let pubsub = |s: &str| -> Res<_> {
        q.apply(
            node.service_builder(&service_name(s)?)
                .publish_subscribe::<T>(),
        )
        .open_or_create()
        .map_err(|e| format!("cannot open {s}: {e}"))
    };
    let event = |s: &str| -> Res<_> {
        node.service_builder(&service_name(s)?)
            .event()
            .max_notifiers(q.max_publishers)
            .max_listeners(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .open_or_create()
            .map_err(|e| format!("cannot open the event service {s}: {e}"))
    };
    let rx_sub = pubsub(rx)?
        .subscriber_builder()
        .create()
        .map_err(|e| format!("cannot subscribe to {rx}: {e}"))?;
    let (notifier, listener) = match mode {
        Mode::Poll => (None, None),
        Mode::Event => {
            let l = event(rx)?
                .listener_builder()
                .create()
                .map_err(|e| format!("cannot listen on {rx}: {e}"))?;
            let n = event(tx)?
                .notifier_builder()
                .create()
                .map_err(|e| format!("cannot notify on {tx}: {e}"))?;
            (Some(n), Some(l))
        }
    };
    let tx_pub = pubsub(tx)?
        .publisher_builder()
        .create()
        .map_err(|e| format!("cannot publish on {tx}: {e}"))?;
    Ok(RawEnd {
        tx: tx_pub,
        rx: rx_sub,
        notifier,
        listener,
        read,
        _node: node,
    })
}

impl<T: TopicSample> Endpoint for RawEnd<T> {
    fn send(&mut self, round: u64) -> Res<()> {
        let mut s = self.tx.loan_uninit().map_err(|e| format!("loan: {e}"))?;
        fill_in_place(s.payload_mut().as_mut_ptr(), round);
        // SAFETY: `fill_in_place` wrote every byte of the payload.
        let s = unsafe { s.assume_init() };
        s.send().map_err(|e| format!("send: {e}"))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(|e| format!("notify: {e}"))?;
        }
        Ok(())
    }

    fn recv(&mut self, until: Instant, stop: &Shutdown) -> Res<Option<u64>> {
        loop {
            if let Some(s) = self.rx.receive().map_err(|e| format!("receive: {e}"))? {
                if self.read {
                    black_box(checksum::<T>(s.payload()));
                }
                return Ok(Some(s.payload().header().stamp_ns));
            }
            let now = Instant::now();
            if now >= until || stop.requested() {
                return interrupted(stop);
            }
            match &self.listener {
                // at least a microsecond: iceoryx2 0.10 blocks for good on a zero socket timeout
                Some(l) => match l.timed_wait(
                    |_| (),
                    (until - now)
                        .min(Duration::from_millis(50))
                        .max(shared_types::MIN_TIMED_WAIT),
                ) {
                    Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                    Err(e) => return Err(format!("wait: {e}")),
                },
                None => std::thread::yield_now(),
            }
        }
    }
}

/// A stream socket carrying the same bytes.
struct StreamEnd<S: Read + Write> {
    sock: S,
    tx: Vec<u8>,
    rx: Vec<u8>,
    rx_len: usize,
    poll: bool,
    read: bool,
}

fn is_retry(k: ErrorKind) -> bool {
    matches!(
        k,
        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
    )
}

impl<S: Read + Write> StreamEnd<S> {
    fn new(sock: S, bytes: usize, mode: Mode, read: bool) -> Self {
        Self {
            sock,
            tx: vec![0; bytes],
            rx: vec![0; bytes],
            rx_len: 0,
            poll: mode == Mode::Poll,
            read,
        }
    }
}

impl<S: Read + Write> Endpoint for StreamEnd<S> {
    fn send(&mut self, round: u64) -> Res<()> {
        self.tx.fill(round as u8);
        self.tx[..8].copy_from_slice(&round.to_le_bytes());
        let deadline = Instant::now() + ROUND_TIMEOUT;
        let mut off = 0;
        while off < self.tx.len() {
            match self.sock.write(&self.tx[off..]) {
                Ok(0) => return Err("the peer closed the socket".into()),
                Ok(n) => off += n,
                Err(e) if is_retry(e.kind()) => {
                    if Instant::now() > deadline {
                        return Err("socket write timed out".into());
                    }
                    if self.poll {
                        std::thread::yield_now();
                    }
                }
                Err(e) => return Err(format!("socket write: {e}")),
            }
        }
        Ok(())
    }

    fn recv(&mut self, until: Instant, stop: &Shutdown) -> Res<Option<u64>> {
        loop {
            match self.sock.read(&mut self.rx[self.rx_len..]) {
                Ok(0) => return Err("the peer closed the socket".into()),
                Ok(n) => {
                    self.rx_len += n;
                    if self.rx_len == self.rx.len() {
                        self.rx_len = 0;
                        if self.read {
                            black_box(checksum_bytes(&self.rx));
                        }
                        let mut r = [0u8; 8];
                        r.copy_from_slice(&self.rx[..8]);
                        return Ok(Some(u64::from_le_bytes(r)));
                    }
                }
                Err(e) if is_retry(e.kind()) => {
                    if Instant::now() >= until || stop.requested() {
                        return interrupted(stop);
                    }
                    if self.poll {
                        std::thread::yield_now();
                    }
                }
                Err(e) => return Err(format!("socket read: {e}")),
            }
        }
    }
}

/// A stream socket the bench measures (Unix or TCP).
trait Socket: Read + Write + Sized + 'static {
    /// Its name in messages.
    const NAME: &'static str;
    fn set_nonblocking(&self, on: bool) -> std::io::Result<()>;
    fn set_timeouts(&self, timeout: Option<Duration>) -> std::io::Result<()>;
    /// Sends small messages at once (TCP's Nagle off; nothing for a Unix socket).
    fn send_at_once(&self) -> std::io::Result<()>;
}

/// `Socket` for a std stream type: its own methods, under `name`.
macro_rules! impl_socket {
    ($stream:ty, $name:literal, |$s:ident| $send_at_once:expr) => {
        impl Socket for $stream {
            const NAME: &'static str = $name;
            fn set_nonblocking(&self, on: bool) -> std::io::Result<()> {
                <$stream>::set_nonblocking(self, on)
            }
            fn set_timeouts(&self, t: Option<Duration>) -> std::io::Result<()> {
                self.set_read_timeout(t)?;
                self.set_write_timeout(t)
            }
            fn send_at_once(&self) -> std::io::Result<()> {
                let $s = self;
                $send_at_once
            }
        }
    };
}

impl_socket!(UnixStream, "Unix socket", |_s| Ok(()));
impl_socket!(TcpStream, "TCP socket", |s| s.set_nodelay(true));

/// A connected socket set up for `case` (non-blocking to poll, short timeouts to block) as
/// the bench's end of a stream of `T`.
fn stream_end<T: TopicSample, S: Socket>(s: S, case: Case) -> Res<Box<dyn Endpoint>> {
    let e = |e: std::io::Error| format!("cannot configure the {}: {e}", S::NAME);
    s.send_at_once().map_err(e)?;
    match case.mode {
        Mode::Poll => s.set_nonblocking(true).map_err(e)?,
        Mode::Event => {
            s.set_nonblocking(false).map_err(e)?;
            s.set_timeouts(Some(Duration::from_millis(50))).map_err(e)?;
        }
    }
    Ok(Box::new(StreamEnd::new(
        s,
        size_of::<T>(),
        case.mode,
        case.read,
    )))
}

/// One measured case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub transport: Transport,
    pub mode: Mode,
    pub payload: Payload,
    pub read: bool,
}

/// Every case, ordered so that the four transports of one (payload, mode, read) run back to
/// back (what is compared is measured under the same conditions).
pub fn all_cases() -> Vec<Case> {
    let mut v = Vec::new();
    for payload in Payload::ALL {
        for mode in Mode::ALL {
            for read in [false, true] {
                for transport in Transport::ALL {
                    v.push(Case {
                        transport,
                        mode,
                        payload,
                        read,
                    });
                }
            }
        }
    }
    v
}

/// One row of the `ipc` table and JSON array.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IpcRow {
    pub transport: Transport,
    pub mode: Mode,
    pub payload_bytes: usize,
    /// The sample the bytes are.
    pub payload: &'static str,
    /// Whether the receiver read every byte (`false`: written once by the sender, not read,
    /// as iceoryx2's own benchmark measures).
    pub read: bool,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
    /// Measured round trips (each gives one one-way latency: the round trip / 2).
    pub round_trips: u64,
}

impl IpcRow {
    /// The row of `case` from its histogram of one-way latencies (ns).
    pub fn new(case: Case, h: &Histogram<u64>) -> Self {
        let q = quantiles(h);
        Self {
            transport: case.transport,
            mode: case.mode,
            payload_bytes: case.payload.bytes(),
            payload: case.payload.label(),
            read: case.read,
            p50_us: q.p50_us,
            p99_us: q.p99_us,
            p999_us: q.p999_us,
            max_us: q.max_us,
            mean_us: q.mean_us,
            round_trips: q.samples,
        }
    }

    pub fn is(&self, transport: Transport, mode: Mode, payload: Payload, read: bool) -> bool {
        self.transport == transport
            && self.mode == mode
            && self.payload_bytes == payload.bytes()
            && self.read == read
    }
}

static CASE_ID: AtomicU32 = AtomicU32::new(0);

/// How many round trips one measurement makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rounds {
    pub warmup: u32,
    pub measured: u32,
}

/// Measures one case with an echo peer started from `exe`: the one-way latencies (half of
/// each measured round trip), nanoseconds.
pub fn run_case(
    case: Case,
    rounds: Rounds,
    exe: &Path,
    tmp: &TempDir,
    stop: &Shutdown,
) -> Res<Histogram<u64>> {
    match case.payload {
        Payload::Scan24 => run_typed::<Scan24>(case, rounds, exe, tmp, stop),
        Payload::Scan => run_typed::<LaserScan>(case, rounds, exe, tmp, stop),
        Payload::Grid => run_typed::<OccupancyGrid>(case, rounds, exe, tmp, stop),
    }
}

fn echo_args(case: Case, a: &str, b: &str) -> Vec<String> {
    vec![
        ECHO_SUBCOMMAND.into(),
        case.transport.name().into(),
        case.payload.short().into(),
        case.mode.name().into(),
        if case.read { "read" } else { "noread" }.into(),
        a.into(),
        b.into(),
    ]
}

fn names(tag: &str) -> (String, String) {
    (format!("bench-{tag}-ping"), format!("bench-{tag}-pong"))
}

fn floe_paths(case: Case, tag: &str) -> Res<(ServicePath, ServicePath)> {
    let (a, b) = names(tag);
    let ns = |s: &str| Namespace::new(s).map_err(|e| e.to_string());
    let topic = case.payload.topic();
    Ok((
        ServicePath { ns: ns(&a)?, topic },
        ServicePath { ns: ns(&b)?, topic },
    ))
}

fn accept_within<L, S: Socket>(accept: L, peer: &mut Proc, stderr: &Path, stop: &Shutdown) -> Res<S>
where
    L: Fn() -> std::io::Result<S>,
{
    let what = S::NAME;
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        match accept() {
            Ok(s) => return Ok(s),
            Err(e) if e.kind() == ErrorKind::WouldBlock => {}
            Err(e) => return Err(format!("cannot accept the {what} connection: {e}")),
        }
        if let Ok(Some(st)) = peer.wait_timeout(Duration::ZERO, Some(stop)) {
            return Err(peer_failed(st, stderr));
        }
        if stop.requested() {
            return Err("interrupted".into());
        }
        if Instant::now() > deadline {
            return Err(format!(
                "the echo peer did not connect over {what} within 10 s"
            ));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn peer_failed(st: floe_launch::process::ExitDesc, stderr: &Path) -> String {
    format!(
        "the echo peer exited ({st}){}",
        procs::last_line(stderr).map_or(String::new(), |l| format!(": {l}"))
    )
}

fn run_typed<T: TopicSample>(
    case: Case,
    rounds: Rounds,
    exe: &Path,
    tmp: &TempDir,
    stop: &Shutdown,
) -> Res<Histogram<u64>> {
    let k = CASE_ID.fetch_add(1, Ordering::Relaxed);
    let tag = format!("{}-{k}", std::process::id());
    let stderr = tmp.path().join(format!("echo-{k}.err"));
    let spawn =
        |a: &str, b: &str| procs::spawn(exe, echo_args(case, a, b), Stdio::null(), Some(&stderr));
    // The ports of this side exist before the peer starts; sockets listen before it connects.
    let (mut ep, mut peer): (Box<dyn Endpoint>, Proc) = match case.transport {
        Transport::Floe => {
            let (ping, pong) = floe_paths(case, &tag)?;
            let ep = floe_end::<T>(pong, ping, case.mode, case.read)?;
            let peer = spawn(&ping.ns.to_string(), &pong.ns.to_string())?;
            (Box::new(ep), peer)
        }
        Transport::Iceoryx2 => {
            let (a, b) = names(&tag);
            let (ping, pong) = (format!("floe-bench/{a}"), format!("floe-bench/{b}"));
            let ep = raw_end::<T>(&pong, &ping, case.payload.topic(), case.mode, case.read)?;
            let peer = spawn(&ping, &pong)?;
            (Box::new(ep), peer)
        }
        Transport::Uds => {
            let path = tmp.path().join(format!("uds-{k}.sock"));
            let listener = UnixListener::bind(&path)
                .map_err(|e| format!("cannot bind {}: {e}", path.display()))?;
            listener
                .set_nonblocking(true)
                .map_err(|e| format!("cannot configure {}: {e}", path.display()))?;
            let mut peer = spawn(&path.display().to_string(), "-")?;
            let accept = || listener.accept().map(|(s, _)| s);
            let s = accept_within(accept, &mut peer, &stderr, stop)?;
            let _ = std::fs::remove_file(&path);
            (stream_end::<T, _>(s, case)?, peer)
        }
        Transport::Tcp => {
            let listener = TcpListener::bind("127.0.0.1:0")
                .map_err(|e| format!("cannot listen on 127.0.0.1: {e}"))?;
            let addr = listener
                .local_addr()
                .map_err(|e| format!("cannot read the TCP address: {e}"))?;
            listener
                .set_nonblocking(true)
                .map_err(|e| format!("cannot configure the TCP listener: {e}"))?;
            let mut peer = spawn(&addr.to_string(), "-")?;
            let accept = || listener.accept().map(|(s, _)| s);
            let s = accept_within(accept, &mut peer, &stderr, stop)?;
            (stream_end::<T, _>(s, case)?, peer)
        }
    };

    // Handshake: until the peer's ports are connected, a ping may go nowhere.
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        ep.send(HELLO)?;
        if ep.recv(Instant::now() + Duration::from_millis(20), stop)? == Some(HELLO) {
            break;
        }
        if let Ok(Some(st)) = peer.wait_timeout(Duration::ZERO, Some(stop)) {
            return Err(peer_failed(st, &stderr));
        }
        if Instant::now() > deadline {
            return Err("the echo peer did not answer within 15 s".into());
        }
    }
    // Answers to the handshake's extra pings.
    while ep
        .recv(Instant::now() + Duration::from_millis(30), stop)?
        .is_some()
    {}

    let mut h = histogram();
    let total = u64::from(rounds.warmup) + u64::from(rounds.measured);
    for i in 0..total {
        let round = i + 1;
        let t0 = Instant::now();
        ep.send(round)?;
        loop {
            match ep.recv(t0 + ROUND_TIMEOUT, stop)? {
                Some(r) if r == round => break,
                Some(_) => {} // a late answer to an earlier round
                None => {
                    return Err(match peer.wait_timeout(Duration::ZERO, None) {
                        Ok(Some(st)) => peer_failed(st, &stderr),
                        _ => format!("no answer to round trip {round} within 5 s"),
                    });
                }
            }
        }
        let rtt = t0.elapsed().as_nanos() as u64;
        if i >= u64::from(rounds.warmup) {
            h.saturating_record((rtt / 2).max(1));
        }
    }
    // Let the peer see the STOP before this side's ports go away.
    ep.send(STOP)?;
    if peer
        .wait_timeout(Duration::from_secs(5), Some(stop))?
        .is_none()
    {
        peer.stop(Duration::from_secs(2));
    }
    drop(ep);
    Ok(h)
}

/// The echo peer: `floe-bench __echo-peer TRANSPORT PAYLOAD MODE read|noread A B`. Receives
/// on A (or the socket), answers every message with one of the same size on B, exits on
/// the STOP round, on SIGINT or after 30 s without a message.
pub fn echo_main(args: &[String], stop: &Shutdown) -> Res<()> {
    let [t, p, m, r, a, b] = args else {
        return Err(format!(
            "{ECHO_SUBCOMMAND} takes TRANSPORT PAYLOAD MODE read|noread A B (it is started by floe-bench itself)"
        ));
    };
    let transport = Transport::parse(t).ok_or_else(|| format!("unknown transport {t:?}"))?;
    let payload = Payload::parse(p).ok_or_else(|| format!("unknown payload {p:?}"))?;
    let mode = Mode::parse(m).ok_or_else(|| format!("unknown mode {m:?}"))?;
    let read = match r.as_str() {
        "read" => true,
        "noread" => false,
        _ => return Err(format!("expected read or noread, got {r:?}")),
    };
    if std::env::var_os(shared_types::LOG_LEVEL_ENV).is_none() {
        set_log_level(LogLevel::Warn);
    }
    let case = Case {
        transport,
        mode,
        payload,
        read,
    };
    match payload {
        Payload::Scan24 => echo_typed::<Scan24>(case, a, b, stop),
        Payload::Scan => echo_typed::<LaserScan>(case, a, b, stop),
        Payload::Grid => echo_typed::<OccupancyGrid>(case, a, b, stop),
    }
}

fn echo_typed<T: TopicSample>(case: Case, a: &str, b: &str, stop: &Shutdown) -> Res<()> {
    let mut ep: Box<dyn Endpoint> = match case.transport {
        Transport::Floe => {
            let ns = |s: &str| Namespace::new(s).map_err(|e| e.to_string());
            let topic = case.payload.topic();
            let ping = ServicePath { ns: ns(a)?, topic };
            let pong = ServicePath { ns: ns(b)?, topic };
            Box::new(floe_end::<T>(ping, pong, case.mode, case.read)?)
        }
        Transport::Iceoryx2 => Box::new(raw_end::<T>(
            a,
            b,
            case.payload.topic(),
            case.mode,
            case.read,
        )?),
        Transport::Uds => {
            let s = UnixStream::connect(a).map_err(|e| format!("cannot connect to {a}: {e}"))?;
            stream_end::<T, _>(s, case)?
        }
        Transport::Tcp => {
            let s = TcpStream::connect(a).map_err(|e| format!("cannot connect to {a}: {e}"))?;
            stream_end::<T, _>(s, case)?
        }
    };
    loop {
        match ep.recv(Instant::now() + ECHO_IDLE, stop)? {
            None => return Err(format!("no message for {} s", ECHO_IDLE.as_secs())),
            Some(STOP) => return Ok(()),
            Some(r) => ep.send(r)?,
        }
    }
}

/// What a floe hop pays beyond raw iceoryx2's in poll mode, measured in one process.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HopCosts {
    /// `Notifier::notify` to one listener, then that listener's `try_wait`: what every floe
    /// publish and its receiver pay (floe notifies on every send so event-driven peers wake).
    pub notify_and_drain_ns: f64,
    /// `Listener::try_wait` with nothing pending: what floe's busy-poll `Waiter` pays on every
    /// poll to keep the event queue drained. Most of it is iceoryx2 resetting one counter per
    /// possible event id (256 with the default `event_id_max_value` of 255).
    pub try_wait_empty_ns: f64,
    /// The same on an event service created with `event_id_max_value(0)` (floe only ever
    /// notifies event id 0): what that one-line change in `shared_types::ipc` would save.
    pub try_wait_empty_ns_one_event_id: f64,
    /// `std::thread::yield_now()` with nothing else to run: every poll of every transport.
    pub yield_ns: f64,
}

fn median_ns(batches: u32, per_batch: u32, mut f: impl FnMut() -> Res<()>) -> Res<f64> {
    let mut v = Vec::with_capacity(batches as usize);
    for _ in 0..batches {
        let t = Instant::now();
        for _ in 0..per_batch {
            f()?;
        }
        v.push(t.elapsed().as_nanos() as f64 / f64::from(per_batch));
    }
    Ok(crate::stats::median(&v).unwrap_or(0.0))
}

/// Measures [`HopCosts`] on an event service of floe's configuration and QoS.
pub fn hop_costs() -> Res<HopCosts> {
    let node = raw_node("floe-bench-costs")?;
    let q = qos(Topic::Scan);
    let open = |tag: &str, max_id: Option<usize>| -> Res<_> {
        let service = format!("floe-bench/{}/costs-{tag}", std::process::id());
        let mut b = node
            .service_builder(
                &ServiceName::new(&service).map_err(|e| format!("bad service name: {e:?}"))?,
            )
            .event()
            .max_notifiers(q.max_publishers)
            .max_listeners(q.max_subscribers)
            .max_nodes(q.max_nodes);
        if let Some(m) = max_id {
            b = b.event_id_max_value(m);
        }
        b.open_or_create()
            .map_err(|e| format!("cannot open the event service {service}: {e}"))
    };
    let one_id = open("one", Some(0))?
        .listener_builder()
        .create()
        .map_err(|e| format!("cannot listen: {e}"))?;
    let service = "the cost-measuring event service";
    let event = open("floe", None)?;
    let listener = event
        .listener_builder()
        .create()
        .map_err(|e| format!("cannot listen on {service}: {e}"))?;
    let notifier = event
        .notifier_builder()
        .create()
        .map_err(|e| format!("cannot notify on {service}: {e}"))?;
    let drain = || {
        listener
            .try_wait(|_| ())
            .map(|_| ())
            .map_err(|e| format!("try_wait: {e}"))
    };
    let notify_and_drain_ns = median_ns(9, 5_000, || {
        notifier.notify().map_err(|e| format!("notify: {e}"))?;
        drain()
    })?;
    let try_wait_empty_ns = median_ns(9, 5_000, drain)?;
    let try_wait_empty_ns_one_event_id = median_ns(9, 5_000, || {
        one_id
            .try_wait(|_| ())
            .map(|_| ())
            .map_err(|e| format!("try_wait: {e}"))
    })?;
    let yield_ns = median_ns(9, 5_000, || {
        std::thread::yield_now();
        Ok(())
    })?;
    Ok(HopCosts {
        notify_and_drain_ns,
        try_wait_empty_ns,
        try_wait_empty_ns_one_event_id,
        yield_ns,
    })
}

/// Measures the single floe hop of the 1.5 KB scan in `mode` (the pipeline's baseline when the
/// `ipc` section did not run).
pub fn floe_scan_hop(
    mode: Mode,
    budget: &Budget,
    exe: &Path,
    tmp: &TempDir,
    stop: &Shutdown,
) -> Res<IpcRow> {
    let case = Case {
        transport: Transport::Floe,
        mode,
        payload: Payload::Scan,
        read: false,
    };
    let rounds = Rounds {
        warmup: budget.warmup,
        measured: budget.rounds,
    };
    Ok(IpcRow::new(case, &run_case(case, rounds, exe, tmp, stop)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_sizes_are_the_real_samples() {
        assert_eq!(Payload::Scan24.bytes(), 232);
        assert_eq!(Payload::Scan.bytes(), 1480);
        assert_eq!(Payload::Grid.bytes(), 65592);
    }

    #[test]
    fn names_round_trip() {
        for t in Transport::ALL {
            assert_eq!(Transport::parse(t.name()), Some(t));
        }
        for m in Mode::ALL {
            assert_eq!(Mode::parse(m.name()), Some(m));
        }
        for p in Payload::ALL {
            assert_eq!(Payload::parse(p.short()), Some(p));
        }
        assert_eq!(Transport::parse("dds"), None);
    }

    #[test]
    fn every_case_once_and_transports_adjacent() {
        let cases = all_cases();
        assert_eq!(cases.len(), 4 * 2 * 3 * 2);
        for chunk in cases.chunks(4) {
            let t: Vec<_> = chunk.iter().map(|c| c.transport).collect();
            assert_eq!(t, Transport::ALL);
            assert!(chunk.iter().all(|c| c.payload == chunk[0].payload
                && c.mode == chunk[0].mode
                && c.read == chunk[0].read));
        }
    }

    #[test]
    fn fill_writes_every_byte_and_the_round() {
        let mut s = LaserScan::default();
        fill_in_place(&mut s as *mut LaserScan, 0x0102_0304_0506_0707);
        assert_eq!(s.header.stamp_ns, 0x0102_0304_0506_0707);
        assert_eq!(s.ranges[359].to_bits(), 0x0707_0707);
        let words = size_of::<LaserScan>() as u64 / 8;
        // header: seq and origin are 0x07.., stamp is the round; the rest 0x0707...
        let fill = 0x0707_0707_0707_0707u64;
        let want = fill
            .wrapping_mul(words - 1)
            .wrapping_add(0x0102_0304_0506_0707);
        assert_eq!(checksum(&s), want);
    }

    #[test]
    fn socket_checksum_reads_words() {
        let b = [1u8, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0];
        assert_eq!(checksum_bytes(&b), 3);
    }

    #[test]
    fn echo_refuses_bad_arguments() {
        let stop = Shutdown::manual();
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        assert!(echo_main(&s(&["floe"]), &stop).is_err());
        let e = echo_main(&s(&["dds", "scan", "poll", "read", "a", "b"]), &stop).unwrap_err();
        assert!(e.contains("dds"), "{e}");
        let e = echo_main(&s(&["uds", "scan", "poll", "maybe", "a", "b"]), &stop).unwrap_err();
        assert!(e.contains("maybe"), "{e}");
    }

    /// A short in-process ping-pong over a socket pair and over floe's ports, without a
    /// second process (the endpoints are the same code the benchmark runs).
    #[test]
    fn endpoints_round_trip_in_process() {
        let stop = Shutdown::manual();
        let (a, b) = UnixStream::pair().unwrap();
        a.set_timeouts(Some(Duration::from_millis(50))).unwrap();
        b.set_timeouts(Some(Duration::from_millis(50))).unwrap();
        let mut x = StreamEnd::new(a, 1480, Mode::Event, true);
        let mut y = StreamEnd::new(b, 1480, Mode::Event, true);
        let until = || Instant::now() + Duration::from_secs(5);
        x.send(7).unwrap();
        assert_eq!(y.recv(until(), &stop).unwrap(), Some(7));
        y.send(8).unwrap();
        assert_eq!(x.recv(until(), &stop).unwrap(), Some(8));
        assert_eq!(
            x.recv(Instant::now() + Duration::from_millis(10), &stop)
                .unwrap(),
            None
        );

        let case = Case {
            transport: Transport::Floe,
            mode: Mode::Event,
            payload: Payload::Scan24,
            read: true,
        };
        let tag = format!("{}-unit", std::process::id());
        let (ping, pong) = floe_paths(case, &tag).unwrap();
        let mut p = floe_end::<Scan24>(pong, ping, Mode::Event, true).unwrap();
        let mut q = floe_end::<Scan24>(ping, pong, Mode::Event, true).unwrap();
        p.send(41).unwrap();
        assert_eq!(q.recv(until(), &stop).unwrap(), Some(41));
        q.send(42).unwrap();
        assert_eq!(p.recv(until(), &stop).unwrap(), Some(42));
    }
}
