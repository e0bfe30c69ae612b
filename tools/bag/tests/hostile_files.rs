//! Damaged recordings fed to the reader `floe replay` uses: byte flips, 8-byte overwrites
//! with huge values (lengths and sizes the file claims), truncations and inserted garbage,
//! in lz4, zstd and uncompressed recordings. The reader never panics, never makes an
//! allocation sized by what the file claims (a counting global allocator holds the largest
//! single allocation below 64 MiB), and either reads the file or says where it stopped.

mod common;

use std::sync::OnceLock;

use floe_bag::{MAX_RECORD_BYTES, RecordedMessage, read_recording};
use mcap::Compression;
use proptest::prelude::*;

#[global_allocator]
static ALLOCATOR: floe_tests::LargestAlloc = floe_tests::LargestAlloc;

const ALLOCATION_LIMIT: usize = 64 << 20;

/// The three recordings: lz4, zstd and uncompressed chunks, 300 messages each.
fn originals() -> &'static [Vec<u8>; 3] {
    static FILES: OnceLock<[Vec<u8>; 3]> = OnceLock::new();
    FILES.get_or_init(|| {
        [
            common::recording(Some(Compression::Lz4), 32 * 1024, 300),
            common::recording(Some(Compression::Zstd), 32 * 1024, 300),
            common::recording(None, 32 * 1024, 300),
        ]
    })
}

#[derive(Debug, Clone)]
enum Mutation {
    /// Flips the bits of `mask` in the byte at (a fraction of the length) `at`.
    Flip { at: f64, mask: u8 },
    /// Overwrites 8 bytes with a huge little-endian value.
    Huge { at: f64, value: u64 },
    /// Cuts the file.
    Truncate { at: f64 },
    /// Inserts bytes.
    Insert { at: f64, bytes: Vec<u8> },
}

fn index(at: f64, len: usize) -> usize {
    ((at * len as f64) as usize).min(len.saturating_sub(1))
}

impl Mutation {
    fn apply(&self, b: &mut Vec<u8>) {
        match self {
            Mutation::Flip { at, mask } => {
                let i = index(*at, b.len());
                b[i] ^= mask;
            }
            Mutation::Huge { at, value } => {
                let i = index(*at, b.len()).min(b.len().saturating_sub(8));
                b[i..i + 8].copy_from_slice(&value.to_le_bytes());
            }
            Mutation::Truncate { at } => b.truncate(index(*at, b.len())),
            Mutation::Insert { at, bytes } => {
                let i = index(*at, b.len());
                b.splice(i..i, bytes.iter().copied());
            }
        }
    }
}

fn huge() -> impl Strategy<Value = u64> {
    prop_oneof![
        Just(u64::MAX),
        Just(u64::MAX - 1),
        Just(1u64 << 63),
        Just(103_880_775_479_283_259),
        Just(u64::from(u32::MAX)),
        Just(MAX_RECORD_BYTES + 1),
        (1u64 << 24)..u64::MAX,
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0.0..1.0, 1u8..=255).prop_map(|(at, mask)| Mutation::Flip { at, mask }),
        (0.0..1.0, huge()).prop_map(|(at, value)| Mutation::Huge { at, value }),
        (0.0..1.0).prop_map(|at| Mutation::Truncate { at }),
        (0.0..1.0, proptest::collection::vec(any::<u8>(), 1..64))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
    ]
}

/// Reads `bytes` as replay does: no panic, no huge allocation, and a place where it stopped
/// if it did not read to the end.
fn read_checked(bytes: &[u8], original: &[RecordedMessage]) {
    floe_tests::reset_largest_allocation();
    let read = read_recording(bytes, &[]);
    let largest = floe_tests::largest_allocation();
    assert!(
        largest < ALLOCATION_LIMIT,
        "the reader allocated {largest} bytes at once"
    );
    let Ok(read) = read else {
        // only a file that lost its magic is not read at all
        assert!(!bytes.starts_with(mcap::MAGIC));
        return;
    };
    if let Some(s) = &read.stopped {
        let line = s.to_string();
        assert!(
            line.contains(&format!("at byte {}", s.offset)) && line.contains("messages"),
            "{line}"
        );
        assert!(s.offset <= bytes.len() as u64, "{line}");
    }
    assert!(read.messages.len() <= original.len() + 64);
}

#[test]
fn the_undamaged_recordings_read_completely() {
    for (file, name) in originals().iter().zip(["lz4", "zstd", "none"]) {
        let read = read_recording(file, &[]).unwrap();
        assert!(read.stopped.is_none(), "{name}: {:?}", read.stopped);
        assert_eq!(read.messages.len(), 300, "{name}");
        let summary = mcap::Summary::read(file).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 3, "{name}: several chunks");
        let compression = if name == "none" { "" } else { name };
        assert!(
            summary
                .chunk_indexes
                .iter()
                .all(|c| c.compression == compression)
        );
    }
}

#[test]
fn damaged_recordings_never_crash_the_reader() {
    let originals = originals();
    let messages: Vec<Vec<RecordedMessage>> = originals
        .iter()
        .map(|f| read_recording(f, &[]).unwrap().messages)
        .collect();
    let config = ProptestConfig {
        cases: 300,
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    proptest!(config, |(which in 0usize..3, mutations in proptest::collection::vec(mutation(), 1..4))| {
        let mut bytes = originals[which].clone();
        for m in &mutations {
            m.apply(&mut bytes);
        }
        read_checked(&bytes, &messages[which]);
    });
}

#[test]
fn a_chunk_claiming_a_huge_size_stops_the_reader_there() {
    let file = &originals()[0];
    let summary = mcap::Summary::read(file).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[2];
    for (field, value) in [(16, u64::MAX), (16, 103_880_775_479_283_259), (0, u64::MAX)] {
        let mut bytes = file.clone();
        // the uncompressed size (16 bytes into the chunk), or the record's length
        let at = if field == 0 {
            chunk.chunk_start_offset as usize + 1
        } else {
            chunk.chunk_start_offset as usize + 9 + field
        };
        bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
        floe_tests::reset_largest_allocation();
        let read = read_recording(&bytes, &[]).unwrap();
        assert!(floe_tests::largest_allocation() < ALLOCATION_LIMIT);
        let stopped = read.stopped.expect("stopped at the chunk");
        assert_eq!(stopped.offset, chunk.chunk_start_offset, "{stopped}");
        // everything in the chunks before it was read
        let before = summary.chunk_indexes[..2]
            .iter()
            .map(|c| c.message_end_time)
            .max()
            .unwrap();
        assert!(read.messages.iter().all(|m| m.log_time <= before));
        assert!(!read.messages.is_empty());
        if field == 16 {
            assert!(!stopped.problem.is_cut_short(), "{stopped}");
        }
    }
}

#[test]
fn a_recording_cut_short_is_read_up_to_the_cut() {
    let file = &originals()[1];
    let summary = mcap::Summary::read(file).unwrap().unwrap();
    let third = &summary.chunk_indexes[3];
    let bytes = &file[..third.chunk_start_offset as usize + 100];
    let read = read_recording(bytes, &[]).unwrap();
    let stopped = read.stopped.unwrap();
    assert!(stopped.problem.is_cut_short(), "{stopped}");
    assert_eq!(stopped.offset, third.chunk_start_offset);
    let end = summary.chunk_indexes[..3]
        .iter()
        .map(|c| c.message_end_time)
        .max()
        .unwrap();
    let all = read_recording(file, &[]).unwrap().messages;
    let expected = all.iter().filter(|m| m.log_time <= end).count() as u64;
    assert!(expected > 0);
    assert_eq!(read.messages.len() as u64, expected);
}

/// A case the property above once found: 24 zero bytes inserted into the uncompressed file.
#[test]
fn zeros_inserted_into_an_uncompressed_chunk_allocate_little() {
    let originals = originals();
    let original = read_recording(&originals[2], &[]).unwrap().messages;
    let mut bytes = originals[2].clone();
    Mutation::Insert {
        at: 0.6058583606409231,
        bytes: vec![0; 24],
    }
    .apply(&mut bytes);
    read_checked(&bytes, &original);
}
