//! Property tests: random and mutated byte streams through the decoder, the emulated
//! device's request parser and the host driver. No panic, and valid frames are found.
//!
//! What "found" can promise: an express capsule has 8 sync bits and an 8-bit checksum, so
//! a false capsule is a 1-in-65,536 event per offset; a standard node has only 2 check
//! bits, so after a corruption the decoder may lock onto a wrong phase that passes the
//! checks by chance (about 1 in 4 per node) and lose a few nodes before it falls back
//! into step. The tests therefore require every untouched frame to be found except the
//! frames within a short window after a corruption (16 nodes, 2 capsules), with a fixed
//! seed so that the chance events are reproducible. (Node data that repeats the node
//! pattern at another offset, e.g. distances whose low bits always pass the start-bit
//! test, can hold a wrong phase indefinitely; the SDK's decoder shares this weakness.)

use std::collections::{HashMap, VecDeque};
use std::io::{self, Read, Write};

use proptest::prelude::*;
use proptest::test_runner::RngSeed;

use super::decode::{Decoder, Event};
use super::device::{EmulatedConfig, EmulatedLidar};
use super::driver::{Dtr, Lidar, LidarConfig, ScanMode};
use super::protocol::{Cabin, Capsule, Node, Sample};
use super::revolution::Revolution;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        rng_seed: RngSeed::Fixed(0x5EED_F10E),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

#[derive(Clone, Debug)]
enum Mutation {
    /// Replace byte `offset % frame_len` of the frame.
    Replace(usize, u8),
    /// Delete byte `offset % frame_len` of the frame.
    Delete(usize),
    /// Insert garbage before the frame.
    Insert(Vec<u8>),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(o, b)| Mutation::Replace(o, b)),
        any::<usize>().prop_map(Mutation::Delete),
        proptest::collection::vec(any::<u8>(), 1..24).prop_map(Mutation::Insert),
    ]
}

/// Builds the stream; returns it and, per frame, whether it must be found.
fn mutate(frames: &[Vec<u8>], muts: &[(usize, Mutation)], window: usize) -> (Vec<u8>, Vec<bool>) {
    let mut by_frame: HashMap<usize, Vec<&Mutation>> = HashMap::new();
    for (i, m) in muts {
        by_frame.entry(i % frames.len()).or_default().push(m);
    }
    let mut must = vec![true; frames.len()];
    let mut out = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        let mut f = f.clone();
        let mut touched = false;
        let mut disturbed = false;
        for m in by_frame.get(&k).into_iter().flatten() {
            match m {
                Mutation::Replace(o, b) => {
                    let o = o % f.len().max(1);
                    if let Some(x) = f.get_mut(o) {
                        touched |= *x != *b;
                        *x = *b;
                    }
                }
                Mutation::Delete(o) => {
                    if !f.is_empty() {
                        f.remove(o % f.len());
                        touched = true;
                    }
                }
                Mutation::Insert(g) => {
                    out.extend_from_slice(g);
                    disturbed = true;
                }
            }
        }
        if touched {
            must[k] = false;
        }
        if touched || disturbed {
            // Garbage before frame k may hide frame k itself; a corrupt frame k, the next.
            let first = if touched { k + 1 } else { k };
            for m in must.iter_mut().skip(first).take(window) {
                *m = false;
            }
        }
        out.extend_from_slice(&f);
    }
    (out, must)
}

fn decode_all(d: &mut Decoder, bytes: &[u8], chunk: usize) -> Vec<Sample> {
    let mut s = Vec::new();
    for c in bytes.chunks(chunk.max(1)) {
        d.feed(c, |e| {
            if let Event::Samples(x) = e {
                s.extend_from_slice(x);
            }
        });
    }
    s
}

fn key(s: &Sample) -> u32 {
    (s.distance_mm * 4.0).round() as u32
}

/// A port whose reads replay chunks, then time out.
struct Replay(VecDeque<Vec<u8>>);
impl Read for Replay {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.0.pop_front() {
            Some(c) => {
                let n = c.len().min(buf.len());
                buf[..n].copy_from_slice(&c[..n]);
                Ok(n)
            }
            None => Err(io::Error::new(io::ErrorKind::TimedOut, "replay done")),
        }
    }
}
impl Write for Replay {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        Ok(b.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}
impl Dtr for Replay {
    fn set_dtr(&mut self, _: bool) -> io::Result<()> {
        Err(io::Error::other("no DTR"))
    }
}

static TICK: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
fn tick() -> u64 {
    TICK.fetch_add(50_000_000, std::sync::atomic::Ordering::Relaxed)
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..3000), chunk in 1usize..300) {
        for mut d in [Decoder::new(), Decoder::scanning(false), Decoder::scanning(true)] {
            let s = decode_all(&mut d, &bytes, chunk);
            let c = d.counters();
            prop_assert_eq!(c.samples as usize, s.len());
            prop_assert!(c.skipped_bytes <= bytes.len() as u64);
        }
        let mut dev = EmulatedLidar::new(EmulatedConfig::default());
        let mut sink = Vec::new();
        for c in bytes.chunks(chunk) {
            let _ = dev.receive(c, 0, &mut sink);
        }
        let _ = dev.poll(1_000_000_000, &mut |b| b.fill(1.0), &mut sink);
    }

    #[test]
    fn the_driver_survives_random_replies(bytes in proptest::collection::vec(any::<u8>(), 0..600), chunk in 1usize..64) {
        let chunks: VecDeque<Vec<u8>> = bytes.chunks(chunk).map(|c| c.to_vec()).collect();
        let mut l = Lidar::new(Replay(chunks.clone()), tick, LidarConfig::default());
        let _ = l.info();
        let _ = l.health();
        let _ = l.accessory_board_pwm();
        let _ = l.start_motor();
        let mut l = Lidar::new(Replay(chunks), tick, LidarConfig::default());
        if l.start_scan(ScanMode::Standard).is_ok() {
            let mut rev = Revolution::new();
            while l.next_revolution(&mut rev).is_ok() {}
        }
    }

    #[test]
    fn standard_nodes_survive_mutations(
        raw in proptest::collection::vec((0u8..64, any::<bool>(), 0u16..23040, 0u16..128), 30..200),
        muts in proptest::collection::vec((any::<usize>(), mutation()), 0..5),
        chunk in 1usize..200,
    ) {
        let nodes: Vec<Node> = raw
            .iter()
            .enumerate()
            .map(|(i, &(quality, start, angle_q6, low))| {
                // Unique per node (the index in the high bits), random low bits.
                Node { quality, start, angle_q6, distance_q2: ((i as u16) << 7) | low }
            })
            .collect();
        let frames: Vec<Vec<u8>> = nodes.iter().map(|n| n.encode().to_vec()).collect();
        let (bytes, must) = mutate(&frames, &muts, 16);
        let mut d = Decoder::scanning(false);
        let found = decode_all(&mut d, &bytes, chunk);
        let mut by_key: HashMap<u32, Vec<Sample>> = HashMap::new();
        for s in &found {
            by_key.entry(key(s)).or_default().push(*s);
        }
        for (n, must) in nodes.iter().zip(&must) {
            if *must {
                let want = n.sample();
                prop_assert!(
                    by_key.get(&u32::from(n.distance_q2)).is_some_and(|v| v.contains(&want)),
                    "node {:?} not found", n
                );
            }
        }
        if muts.is_empty() {
            prop_assert_eq!(found.len(), nodes.len());
        }
    }

    #[test]
    fn express_capsules_survive_mutations(
        offsets in proptest::collection::vec(0u8..64, 32),
        n in 8usize..40,
        first_angle in 0u16..23040,
        muts in proptest::collection::vec((any::<usize>(), mutation()), 0..4),
        chunk in 1usize..300,
    ) {
        let span_q6 = 1843u16; // 28.8 degrees: 32 samples at 0.9 degrees
        let capsules: Vec<Capsule> = (0..n)
            .map(|c| {
                let mut cabins = [Cabin::default(); 16];
                for (i, cab) in cabins.iter_mut().enumerate() {
                    let mm = |j: usize| (1 + c * 32 + 2 * i + j) as u16;
                    *cab = Cabin::new([mm(0), mm(1)], [offsets[2 * i], offsets[2 * i + 1]]);
                }
                let angle = ((u32::from(first_angle) + c as u32 * u32::from(span_q6)) % 23040) as u16;
                Capsule { start_angle_q6: angle, start: c == 0, cabins }
            })
            .collect();
        let frames: Vec<Vec<u8>> = capsules.iter().map(|c| c.encode().to_vec()).collect();
        let (bytes, must) = mutate(&frames, &muts, 2);
        let mut d = Decoder::scanning(true);
        let found = decode_all(&mut d, &bytes, chunk);
        let mut by_key: HashMap<u32, Vec<Sample>> = HashMap::new();
        for s in &found {
            by_key.entry(key(s)).or_default().push(*s);
        }
        // A capsule's samples come out when its successor arrives: check the capsules
        // whose successor must be found too.
        for c in 0..n.saturating_sub(1) {
            if must[c] && must[c + 1] {
                let want = capsules[c].samples(capsules[c + 1].start_angle_q6);
                for w in &want {
                    prop_assert!(
                        by_key.get(&key(w)).is_some_and(|v| v.contains(w)),
                        "capsule {} sample {:?} not found", c, w
                    );
                }
            }
        }
        if muts.is_empty() {
            prop_assert_eq!(found.len(), (n - 1) * 32);
        }
    }
}
