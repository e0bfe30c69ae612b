//! The streaming decoder of the host side: bytes in, in any chunking, events out.
//!
//! Before a scan it hunts for `A5 5A` response descriptors and collects single-reply
//! payloads; a `MEASUREMENT` (0x81) or `MEASUREMENT_CAPSULED` (0x82) multiple-reply
//! descriptor switches it to decoding standard nodes or express capsules until
//! [`Decoder::expect_response`] (after `STOP`).
//!
//! Re-synchronisation: every frame is checked byte by byte as it grows (a node's start
//! bits and check bit, a capsule's sync nibbles, a descriptor's `A5 5A`); a failed check,
//! or a capsule's checksum, drops the frame's first byte and re-checks the rest, so a
//! frame embedded in garbage is found at the first offset where it is consistent. What
//! was dropped is counted in [`Counters`]; no byte stream panics.
//!
//! Express capsules give their samples one capsule late: a capsule's angles interpolate
//! between its start angle and the next capsule's. A capsule is not paired with a
//! successor that arrives after bytes were lost and more than 1.5 capsule spans later
//! (its samples would be spread over the gap); such capsules are counted as unpaired.
//!
//! ```
//! use floe_devices::rplidar::decode::{Decoder, Event};
//! use floe_devices::rplidar::protocol::{answer, Descriptor, Node, SendMode};
//!
//! let mut bytes = Descriptor { len: 5, mode: SendMode::Multiple, data_type: answer::MEASUREMENT }
//!     .encode()
//!     .to_vec();
//! bytes.push(0x00); // garbage
//! bytes.extend(Node { quality: 10, start: true, angle_q6: 64, distance_q2: 400 }.encode());
//! let mut decoder = Decoder::new();
//! let mut samples = Vec::new();
//! decoder.feed(&bytes, |e| if let Event::Samples(s) = e { samples.extend_from_slice(s) });
//! assert_eq!(samples.len(), 1);
//! assert_eq!((samples[0].angle_deg, samples[0].distance_mm), (1.0, 100.0));
//! assert_eq!(decoder.counters().skipped_bytes, 1);
//! ```

use super::protocol::{
    CAPSULE_LEN, CAPSULE_SAMPLES, Capsule, CapsuleError, DESCRIPTOR_LEN, Descriptor, NODE_LEN,
    Node, Sample, SendMode, answer, capsule_byte0_ok, capsule_byte1_ok, node_byte0_ok,
    node_byte1_ok,
};

/// The longest single-reply payload kept; longer payloads are skipped.
pub const MAX_PAYLOAD: usize = 64;

/// What the decoder found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event<'a> {
    /// A response descriptor.
    Descriptor(Descriptor),
    /// A single reply's payload (its descriptor came just before).
    Response {
        /// The reply's descriptor.
        descriptor: Descriptor,
        /// The payload.
        payload: &'a [u8],
    },
    /// A single reply longer than [`MAX_PAYLOAD`] was skipped.
    OversizedResponse(Descriptor),
    /// Samples: one for a standard node, 32 for an express capsule.
    Samples(&'a [Sample]),
}

/// What the decoder counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Response descriptors found.
    pub descriptors: u64,
    /// Valid standard nodes.
    pub nodes: u64,
    /// Valid express capsules.
    pub capsules: u64,
    /// Samples emitted.
    pub samples: u64,
    /// Standard-node candidates that failed the start-bit or check-bit test.
    pub bad_nodes: u64,
    /// Capsule candidates whose sync nibbles were wrong.
    pub sync_failures: u64,
    /// Capsule candidates whose checksum was wrong.
    pub checksum_failures: u64,
    /// Capsules dropped without a successor to interpolate towards.
    pub capsules_unpaired: u64,
    /// Bytes dropped while re-synchronising (or in an unsupported reply).
    pub skipped_bytes: u64,
}

impl std::ops::AddAssign for Counters {
    /// Adds another decoder's counts (a driver that made a new decoder per attempt).
    fn add_assign(&mut self, o: Counters) {
        self.descriptors += o.descriptors;
        self.nodes += o.nodes;
        self.capsules += o.capsules;
        self.samples += o.samples;
        self.bad_nodes += o.bad_nodes;
        self.sync_failures += o.sync_failures;
        self.checksum_failures += o.checksum_failures;
        self.capsules_unpaired += o.capsules_unpaired;
        self.skipped_bytes += o.skipped_bytes;
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// Hunting for a descriptor.
    Descriptor,
    /// Collecting a single reply's payload.
    Payload(Descriptor),
    /// Skipping an oversized single reply: bytes left.
    Skip(u32),
    Standard,
    Express,
    /// A multiple reply this decoder does not know: everything is skipped.
    Unsupported,
}

const BUF: usize = CAPSULE_LEN;

/// The streaming decoder. Fixed size; no allocation.
#[derive(Clone, Debug)]
pub struct Decoder {
    mode: Mode,
    buf: [u8; BUF],
    len: usize,
    samples: [Sample; CAPSULE_SAMPLES],
    payload: [u8; MAX_PAYLOAD],
    prev: Option<Capsule>,
    /// Angle span of the last paired capsule, q6 degrees.
    prev_span_q6: Option<u32>,
    /// Bytes were dropped since the cached capsule.
    lost_since_prev: bool,
    counters: Counters,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder::new()
    }
}

impl Decoder {
    /// A decoder hunting for a response descriptor.
    pub fn new() -> Decoder {
        Decoder {
            mode: Mode::Descriptor,
            buf: [0; BUF],
            len: 0,
            samples: [Sample::default(); CAPSULE_SAMPLES],
            payload: [0; MAX_PAYLOAD],
            prev: None,
            prev_span_q6: None,
            lost_since_prev: false,
            counters: Counters::default(),
        }
    }

    /// A decoder already in a scan (as if the scan's descriptor had been seen): for
    /// streams recorded without their handshake.
    pub fn scanning(express: bool) -> Decoder {
        let mut d = Decoder::new();
        d.mode = if express {
            Mode::Express
        } else {
            Mode::Standard
        };
        d
    }

    /// Back to hunting for a descriptor, dropping any partial frame (after `STOP`, or
    /// before a request).
    pub fn expect_response(&mut self) {
        self.mode = Mode::Descriptor;
        self.len = 0;
        self.prev = None;
        self.prev_span_q6 = None;
        self.lost_since_prev = false;
    }

    /// Whether the decoder is in a scan (standard or express).
    pub fn is_scanning(&self) -> bool {
        matches!(self.mode, Mode::Standard | Mode::Express)
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Feeds bytes, calling `on_event` for each event.
    pub fn feed(&mut self, bytes: &[u8], mut on_event: impl FnMut(Event<'_>)) {
        for &b in bytes {
            if let Some(e) = self.push(b) {
                on_event(e);
            }
        }
    }

    /// Feeds one byte; at most one event results.
    pub fn push(&mut self, byte: u8) -> Option<Event<'_>> {
        match self.mode {
            Mode::Payload(d) => {
                if let Some(slot) = self.payload.get_mut(self.len) {
                    *slot = byte;
                }
                self.len += 1;
                if self.len as u64 >= u64::from(d.len) {
                    let n = self.len.min(MAX_PAYLOAD);
                    self.len = 0;
                    self.mode = Mode::Descriptor;
                    return Some(Event::Response {
                        descriptor: d,
                        payload: self.payload.get(..n).unwrap_or(&[]),
                    });
                }
                None
            }
            Mode::Skip(left) => {
                self.counters.skipped_bytes += 1;
                self.mode = if left <= 1 {
                    Mode::Descriptor
                } else {
                    Mode::Skip(left - 1)
                };
                None
            }
            Mode::Unsupported => {
                self.counters.skipped_bytes += 1;
                None
            }
            Mode::Descriptor | Mode::Standard | Mode::Express => self.push_framed(byte),
        }
    }

    fn frame_len(&self) -> usize {
        match self.mode {
            Mode::Standard => NODE_LEN,
            Mode::Express => CAPSULE_LEN,
            _ => DESCRIPTOR_LEN,
        }
    }

    /// Whether byte `i` of a frame is consistent (the checks that need only that byte).
    fn byte_ok(&self, i: usize, b: u8) -> bool {
        match (self.mode, i) {
            (Mode::Standard, 0) => node_byte0_ok(b),
            (Mode::Standard, 1) => node_byte1_ok(b),
            (Mode::Express, 0) => capsule_byte0_ok(b),
            (Mode::Express, 1) => capsule_byte1_ok(b),
            (Mode::Descriptor, 0) => b == 0xA5,
            (Mode::Descriptor, 1) => b == 0x5A,
            _ => true,
        }
    }

    fn count_bad_candidate(&mut self) {
        match self.mode {
            Mode::Standard => self.counters.bad_nodes += 1,
            Mode::Express => self.counters.sync_failures += 1,
            _ => {}
        }
    }

    /// Drops the first buffered byte, then more until the buffered prefix is consistent.
    fn resync(&mut self) {
        self.drop_first();
        while self.len > 0 && !self.prefix_ok() {
            self.count_bad_candidate();
            self.drop_first();
        }
    }

    fn drop_first(&mut self) {
        if self.len > 0 {
            self.buf.copy_within(1..self.len, 0);
            self.len -= 1;
            self.counters.skipped_bytes += 1;
            self.lost_since_prev = true;
        }
    }

    fn prefix_ok(&self) -> bool {
        let n = self.len.min(2);
        (0..n).all(|i| self.buf.get(i).is_some_and(|&b| self.byte_ok(i, b)))
    }

    fn push_framed(&mut self, byte: u8) -> Option<Event<'_>> {
        let Some(slot) = self.buf.get_mut(self.len) else {
            // Cannot happen (frames are emptied when full); recover rather than panic.
            self.len = 0;
            return None;
        };
        *slot = byte;
        self.len += 1;
        if !self.byte_ok(self.len - 1, byte) {
            self.count_bad_candidate();
            self.resync();
            return None;
        }
        if self.len < self.frame_len() {
            return None;
        }
        match self.mode {
            Mode::Standard => {
                let mut b = [0u8; NODE_LEN];
                b.copy_from_slice(self.buf.get(..NODE_LEN).unwrap_or(&[0; NODE_LEN]));
                self.len = 0;
                let node = Node::parse(&b)?;
                self.counters.nodes += 1;
                self.counters.samples += 1;
                self.samples[0] = node.sample();
                Some(Event::Samples(self.samples.get(..1).unwrap_or(&[])))
            }
            Mode::Express => {
                let mut b = [0u8; CAPSULE_LEN];
                b.copy_from_slice(&self.buf);
                match Capsule::parse(&b) {
                    Ok(c) => {
                        self.len = 0;
                        self.counters.capsules += 1;
                        self.on_capsule(c)
                    }
                    Err(e) => {
                        match e {
                            CapsuleError::Checksum => self.counters.checksum_failures += 1,
                            CapsuleError::Sync => self.counters.sync_failures += 1,
                        }
                        self.resync();
                        None
                    }
                }
            }
            _ => {
                let mut b = [0u8; DESCRIPTOR_LEN];
                b.copy_from_slice(
                    self.buf
                        .get(..DESCRIPTOR_LEN)
                        .unwrap_or(&[0; DESCRIPTOR_LEN]),
                );
                self.len = 0;
                let d = Descriptor::parse(&b)?;
                self.counters.descriptors += 1;
                self.mode = match (d.mode, d.data_type) {
                    (SendMode::Single, _) if d.len == 0 => Mode::Descriptor,
                    (SendMode::Single, _) if d.len as usize > MAX_PAYLOAD => {
                        self.mode = Mode::Skip(d.len);
                        return Some(Event::OversizedResponse(d));
                    }
                    (SendMode::Single, _) => Mode::Payload(d),
                    (SendMode::Multiple, answer::MEASUREMENT) => Mode::Standard,
                    (SendMode::Multiple, answer::MEASUREMENT_CAPSULED) => Mode::Express,
                    _ => Mode::Unsupported,
                };
                self.prev = None;
                self.prev_span_q6 = None;
                self.lost_since_prev = false;
                Some(Event::Descriptor(d))
            }
        }
    }

    fn on_capsule(&mut self, c: Capsule) -> Option<Event<'_>> {
        let lost = std::mem::replace(&mut self.lost_since_prev, false);
        let prev = self.prev.replace(c);
        if c.start {
            // The first capsule of a scan: nothing before it belongs to it.
            if prev.is_some() {
                self.counters.capsules_unpaired += 1;
            }
            self.prev_span_q6 = None;
            return None;
        }
        let p = prev?;
        let full = super::protocol::ANGLE_360_Q6;
        let span = (u32::from(c.start_angle_q6) + full - u32::from(p.start_angle_q6) % full) % full;
        if lost && self.prev_span_q6.is_some_and(|s| span * 2 > s * 3) {
            self.counters.capsules_unpaired += 1;
            return None;
        }
        self.prev_span_q6 = Some(span);
        self.samples = p.samples(c.start_angle_q6);
        self.counters.samples += CAPSULE_SAMPLES as u64;
        Some(Event::Samples(&self.samples))
    }
}

#[cfg(test)]
mod tests {
    use super::super::protocol::{Cabin, DeviceInfo};
    use super::*;

    fn collect(d: &mut Decoder, bytes: &[u8]) -> (Vec<Sample>, Vec<Descriptor>, Vec<Vec<u8>>) {
        let (mut s, mut ds, mut ps) = (Vec::new(), Vec::new(), Vec::new());
        d.feed(bytes, |e| match e {
            Event::Samples(x) => s.extend_from_slice(x),
            Event::Descriptor(x) => ds.push(x),
            Event::Response { payload, .. } => ps.push(payload.to_vec()),
            Event::OversizedResponse(x) => ds.push(x),
        });
        (s, ds, ps)
    }

    fn capsule(angle_q6: u16, start: bool, base: u16) -> Capsule {
        let mut cabins = [Cabin::default(); 16];
        for (i, c) in cabins.iter_mut().enumerate() {
            *c = Cabin::new([base + 2 * i as u16, base + 2 * i as u16 + 1], [0, 0]);
        }
        Capsule {
            start_angle_q6: angle_q6,
            start,
            cabins,
        }
    }

    #[test]
    fn single_replies_after_garbage_in_any_chunking() {
        let info = DeviceInfo {
            model: 0x28,
            firmware_minor: 1,
            firmware_major: 1,
            hardware: 5,
            serial: [7; 16],
        };
        let mut bytes = b"RP LIDAR System.\r\n".to_vec();
        bytes.extend(
            Descriptor {
                len: 20,
                mode: SendMode::Single,
                data_type: answer::INFO,
            }
            .encode(),
        );
        bytes.extend(info.encode());
        bytes.extend(
            Descriptor {
                len: 3,
                mode: SendMode::Single,
                data_type: answer::HEALTH,
            }
            .encode(),
        );
        bytes.extend([0, 0, 0]);
        for chunk in [1, 2, 7, 100] {
            let mut d = Decoder::new();
            let mut ps = Vec::new();
            let mut ds = Vec::new();
            for c in bytes.chunks(chunk) {
                let (_, a, b) = collect(&mut d, c);
                ds.extend(a);
                ps.extend(b);
            }
            assert_eq!(ds.len(), 2);
            assert_eq!(ps, vec![info.encode().to_vec(), vec![0, 0, 0]]);
            assert_eq!(d.counters().skipped_bytes, 18);
        }
    }

    #[test]
    fn oversized_and_unsupported_replies_are_skipped() {
        let mut d = Decoder::new();
        let mut bytes = Descriptor {
            len: 100,
            mode: SendMode::Single,
            data_type: 0x30,
        }
        .encode()
        .to_vec();
        bytes.extend([0xA5; 100]);
        bytes.extend(
            Descriptor {
                len: 3,
                mode: SendMode::Single,
                data_type: answer::HEALTH,
            }
            .encode(),
        );
        bytes.extend([1, 2, 0]);
        let (_, ds, ps) = collect(&mut d, &bytes);
        assert_eq!(ds.len(), 2);
        assert_eq!(ps, vec![vec![1, 2, 0]]);
        let mut bytes = Descriptor {
            len: 132,
            mode: SendMode::Multiple,
            data_type: 0x84,
        }
        .encode()
        .to_vec();
        bytes.extend([0x55; 300]);
        let (s, _, _) = collect(&mut d, &bytes);
        assert!(s.is_empty() && !d.is_scanning());
        assert_eq!(d.counters().skipped_bytes, 400);
    }

    #[test]
    fn standard_nodes_resync_after_bad_bytes() {
        let mut d = Decoder::scanning(false);
        let n = |i: u16| Node {
            quality: 20,
            start: i == 0,
            angle_q6: i * 64,
            distance_q2: 1000 + i,
        };
        let mut bytes = Vec::new();
        for i in 0..10 {
            bytes.extend(n(i).encode());
            if i == 4 {
                // Both bits of byte 0 set, then a clear check bit: two bad candidates.
                bytes.extend([0x03, 0x02, 0x00]);
            }
        }
        let (s, _, _) = collect(&mut d, &bytes);
        assert_eq!(s.len(), 10);
        assert!(s[0].start && !s[1].start);
        assert_eq!(s[9].distance_mm, 1009.0 / 4.0);
        assert_eq!(d.counters().nodes, 10);
        assert!(d.counters().bad_nodes >= 2);
        assert_eq!(d.counters().skipped_bytes, 3);
    }

    #[test]
    fn express_capsules_interpolate_one_late_and_resync() {
        let mut d = Decoder::new();
        let mut bytes = Descriptor {
            len: 84,
            mode: SendMode::Multiple,
            data_type: answer::MEASUREMENT_CAPSULED,
        }
        .encode()
        .to_vec();
        let step = 32 * 64; // 32 degrees per capsule
        for k in 0..6u16 {
            bytes.extend(capsule((k * step) % (360 * 64), k == 0, 100 * k + 1).encode());
            if k == 2 {
                bytes.extend([0xA1, 0x52, 0x00]); // looks like a sync, fails the checksum
            }
        }
        let (s, ds, _) = collect(&mut d, &bytes);
        assert_eq!(ds.len(), 1);
        assert_eq!(s.len(), 5 * 32, "the last capsule waits for its successor");
        assert!((s[1].angle_deg - 1.0).abs() < 1e-3);
        assert_eq!(s[1].distance_mm, 2.0);
        assert_eq!(s[32].distance_mm, 101.0);
        assert_eq!(d.counters().capsules, 6);
        assert!(d.counters().checksum_failures >= 1);
        assert_eq!(d.counters().capsules_unpaired, 0);
    }

    #[test]
    fn a_lost_capsule_does_not_smear_angles() {
        let mut d = Decoder::scanning(true);
        let step = 32 * 64;
        let mut bytes = Vec::new();
        for k in 0..5u16 {
            let mut c = capsule(k * step, false, 1).encode();
            if k == 3 {
                c[50] ^= 0xFF;
            }
            bytes.extend(c);
        }
        let (s, _, _) = collect(&mut d, &bytes);
        // 0->1, 1->2 paired; 2 lost its successor (3 was corrupt) and 4 is two spans on.
        assert_eq!(s.len(), 2 * 32);
        assert_eq!(d.counters().capsules_unpaired, 1);
    }

    #[test]
    fn expect_response_leaves_the_scan() {
        let mut d = Decoder::scanning(false);
        assert!(d.is_scanning());
        d.push(0x01);
        d.expect_response();
        assert!(!d.is_scanning());
        let (_, ds, ps) = collect(&mut d, &[0xA5, 0x5A, 3, 0, 0, 0, 6, 0, 0, 0]);
        assert_eq!((ds.len(), ps.len()), (1, 1));
    }
}
