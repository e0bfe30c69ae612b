//! Reading a recording back: every replayable message of an MCAP file, read without trusting
//! a single length or count in it.
//!
//! A recording may be damaged (flipped bits on a disk, a file edited by hand, a hostile file)
//! or cut short (a recorder that was killed). Before anything is allocated, every size the
//! file claims is bounded:
//!
//! 1. The top-level records are framed here first (opcode `u8`, length `u64`): a length must
//!    fit in what is left of the file and, for the records that are read (header, schema,
//!    channel, message, chunk), stay within [`MAX_RECORD_BYTES`]; a chunk's header (times,
//!    `uncompressed_size`, CRC, compression, the length of its records) must be consistent,
//!    its compression one this build reads (none, lz4, zstd), its `uncompressed_size` within
//!    [`MAX_RECORD_BYTES`]. Records floe does not replay (indexes, attachments, metadata) are
//!    stepped over without being read; reading ends at the data-end record.
//! 2. Only records that passed go to the `mcap` crate's streaming [`LinearReader`], with the
//!    same length limit: it decompresses each chunk into at most that many bytes and checks
//!    the chunk's CRC before any message of it is taken.
//! 3. A channel record's length prefixes (topic, message encoding, metadata) must fit the
//!    record before `mcap` parses it: its parser reserves whatever a prefix claims (a damaged
//!    one inside an uncompressed chunk asked for 2.9 GB).
//!
//! Reading stops at the first record that fails, keeping every message before it; the
//! [`Recording`] says where ([`Stopped`]: byte offset of the record, messages read before it,
//! what was wrong) and whether the file was merely cut short ([`ReadProblem::is_cut_short`]).
//!
//! ```
//! use floe_bag::{ReadProblem, RecordingWriter, read_recording};
//! use shared_types::{Namespace, Topic};
//!
//! let ns = Namespace::new("doc").unwrap();
//! let mut file = std::io::Cursor::new(Vec::new());
//! let mut w = RecordingWriter::create(&mut file, &ns, &[Topic::EStop], 0).unwrap();
//! let estop = br#"{"header":{"seq":1,"stamp_ns":5,"origin_stamp_ns":5},"engaged":1}"#;
//! w.write(Topic::EStop, 1, 5, 6, estop).unwrap();
//! w.finish().unwrap();
//! let mut bytes = file.into_inner();
//!
//! // the first chunk claims an absurd uncompressed size: nothing is allocated for it
//! let mut at = 8; // after the magic: records of opcode (1 byte), length (8), body
//! while bytes[at] != 0x06 {
//!     at += 9 + u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
//! }
//! let uncompressed_size = at + 9 + 16;
//! bytes[uncompressed_size..uncompressed_size + 8].copy_from_slice(&u64::MAX.to_le_bytes());
//! let read = read_recording(&bytes, &[]).unwrap();
//! let stopped = read.stopped.unwrap();
//! assert!(matches!(stopped.problem, ReadProblem::ChunkTooLarge { .. }), "{stopped}");
//! assert!(!stopped.problem.is_cut_short());
//! ```

use std::collections::BTreeMap;

use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use shared_types::Topic;

use crate::{MESSAGE_ENCODING, channel_topic};

/// The largest record (and the largest chunk, compressed or not) a recording may hold.
/// floe's recorder closes a chunk at 4 MiB; its largest message (a grid) is about 90 KiB.
pub const MAX_RECORD_BYTES: u64 = 16 << 20;

/// Opcode and length in front of every record.
const RECORD_PREFIX: usize = 1 + 8;
/// A chunk's fields before its compression string: start and end time, uncompressed size,
/// uncompressed CRC, the string's length.
const CHUNK_FIXED: usize = 8 + 8 + 8 + 4 + 4;

/// A recording could not be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The bytes do not start with the MCAP magic.
    #[error("it is not an MCAP file (it does not start with the MCAP magic)")]
    NotMcap,
}

/// Why reading stopped before the end of a recording's data.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadProblem {
    /// The file ends inside a record: its last record claims more bytes than are left (a
    /// recorder killed while writing it).
    #[error(
        "the file ends inside a record (opcode {opcode:#04x} claims {claimed} bytes, {left} are left)"
    )]
    EndsInsideRecord {
        /// The record's opcode.
        opcode: u8,
        /// The length it claims.
        claimed: u64,
        /// The bytes left in the file after its opcode and length.
        left: u64,
    },
    /// The file ends before its data-end record (a recorder killed between two chunks).
    #[error("the file ends before its data-end record")]
    EndsBeforeDataEnd,
    /// A record claims more bytes than the file has left, far more than a record can hold.
    #[error(
        "a record (opcode {opcode:#04x}) claims {claimed} bytes, but {left} are left in the file"
    )]
    RecordPastEnd {
        /// The record's opcode.
        opcode: u8,
        /// The length it claims.
        claimed: u64,
        /// The bytes left in the file after its opcode and length.
        left: u64,
    },
    /// A record floe reads is larger than [`MAX_RECORD_BYTES`].
    #[error(
        "a record (opcode {opcode:#04x}) of {claimed} bytes is larger than the {limit} bytes accepted"
    )]
    RecordTooLarge {
        /// The record's opcode.
        opcode: u8,
        /// The length it claims.
        claimed: u64,
        /// [`MAX_RECORD_BYTES`].
        limit: u64,
    },
    /// An opcode that MCAP reserves and does not define.
    #[error("unknown record opcode {0:#04x}")]
    UnknownOpcode(u8),
    /// A chunk's header does not fit its record.
    #[error("a chunk's header is inconsistent: {0}")]
    BadChunkHeader(&'static str),
    /// A channel record's length prefixes do not fit it.
    #[error("a channel record is inconsistent: {0}")]
    BadChannel(&'static str),
    /// A chunk claims to decompress to more than [`MAX_RECORD_BYTES`].
    #[error("a chunk claims {claimed} uncompressed bytes, more than the {limit} accepted")]
    ChunkTooLarge {
        /// The chunk's `uncompressed_size`.
        claimed: u64,
        /// [`MAX_RECORD_BYTES`].
        limit: u64,
    },
    /// A chunk compressed with something this build does not read.
    #[error(
        "a chunk is compressed with {0:?} (this build reads lz4, zstd and uncompressed chunks)"
    )]
    UnsupportedCompression(String),
    /// The `mcap` reader refused a record (a bad CRC, a chunk that does not decompress, a
    /// record inside a chunk that does not fit it, ...).
    #[error("{}", crate::mcap_error_text(.0))]
    Mcap(#[source] mcap::McapError),
}

impl ReadProblem {
    /// Whether the file is only cut short (what a recorder killed outright leaves), not
    /// damaged: everything before the cut was read.
    pub fn is_cut_short(&self) -> bool {
        matches!(
            self,
            Self::EndsInsideRecord { .. } | Self::EndsBeforeDataEnd
        )
    }
}

/// Where and why reading stopped early.
#[derive(Debug, thiserror::Error)]
#[error("{} at byte {offset} (after {messages_before} messages): {problem}", if problem.is_cut_short() { "cut short" } else { "damaged" })]
pub struct Stopped {
    /// Byte offset in the file of the record that could not be read (the file's length if it
    /// ends before its data-end record).
    pub offset: u64,
    /// Messages (of every channel) read before it.
    pub messages_before: u64,
    /// What was wrong.
    pub problem: ReadProblem,
}

/// One replayable message.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// Its log time (the sample's `header.stamp_ns`).
    pub log_time: u64,
    /// Its topic.
    pub topic: Topic,
    /// The JSON message (decode it with [`Codec::from_json_slice`](floe_topic::codec::Codec::from_json_slice)).
    pub data: Vec<u8>,
}

/// What [`read_recording`] found.
#[derive(Debug, Default)]
pub struct Recording {
    /// Every replayable message before [`Recording::stopped`], sorted by log time (equal times
    /// keep the file's order).
    pub messages: Vec<RecordedMessage>,
    /// Channels not replayed and why, messages on channels the file never declared.
    pub warnings: Vec<String>,
    /// Where reading stopped before the end of the data, if it did.
    pub stopped: Option<Stopped>,
}

/// A top-level record that passed the framing checks: where it starts and ends in the file.
struct Framed {
    offset: usize,
    end: usize,
}

/// Frames the top-level records of `bytes` (which start with the magic): the records to
/// read, and why framing stopped early, if it did.
fn frame(bytes: &[u8]) -> (Vec<Framed>, Option<(u64, ReadProblem)>) {
    let mut framed = Vec::new();
    let mut pos = mcap::MAGIC.len();
    loop {
        let left = bytes.len() - pos;
        if left == 0 {
            return (framed, Some((pos as u64, ReadProblem::EndsBeforeDataEnd)));
        }
        let at = pos as u64;
        if left < RECORD_PREFIX {
            let problem = ReadProblem::EndsInsideRecord {
                opcode: bytes[pos],
                claimed: 0,
                left: 0,
            };
            return (framed, Some((at, problem)));
        }
        let opcode = bytes[pos];
        let claimed = u64_at(bytes, pos + 1);
        let left = (left - RECORD_PREFIX) as u64;
        if claimed > left {
            // a recorder killed inside a chunk leaves the chunk's placeholder length (all ones)
            let cut = claimed <= MAX_RECORD_BYTES || (opcode == op::CHUNK && claimed == u64::MAX);
            let problem = if cut {
                ReadProblem::EndsInsideRecord {
                    opcode,
                    claimed,
                    left,
                }
            } else {
                ReadProblem::RecordPastEnd {
                    opcode,
                    claimed,
                    left,
                }
            };
            return (framed, Some((at, problem)));
        }
        // fits in the file, so fits in usize
        let end = pos + RECORD_PREFIX + claimed as usize;
        let body = &bytes[pos + RECORD_PREFIX..end];
        let read = match opcode {
            op::DATA_END | op::FOOTER => return (framed, None),
            op::HEADER | op::SCHEMA | op::CHANNEL | op::MESSAGE => true,
            op::CHUNK => {
                if let Err(problem) = check_chunk(body) {
                    return (framed, Some((at, problem)));
                }
                true
            }
            op::MESSAGE_INDEX..=op::SUMMARY_OFFSET => false,
            // reserved for records of other writers: stepped over, as MCAP asks
            0x80..=0xff => false,
            _ => return (framed, Some((at, ReadProblem::UnknownOpcode(opcode)))),
        };
        if read {
            if claimed > MAX_RECORD_BYTES {
                let problem = ReadProblem::RecordTooLarge {
                    opcode,
                    claimed,
                    limit: MAX_RECORD_BYTES,
                };
                return (framed, Some((at, problem)));
            }
            framed.push(Framed { offset: pos, end });
        }
        pos = end;
    }
}

/// Walks a channel record's length-prefixed fields (after the id and schema id: the topic,
/// the message encoding, and the metadata map's byte length with its keys and values) before
/// `mcap` parses it: its parser reserves whatever a prefix claims, so a damaged prefix would
/// ask for gigabytes.
fn check_channel(data: &[u8]) -> Result<(), ReadProblem> {
    const PAST: ReadProblem = ReadProblem::BadChannel("a length runs past the record");
    // the length at `*pos`, which must end by `end`, with `*pos` moved past the prefix
    let length = |pos: &mut usize, end: usize| -> Result<usize, ReadProblem> {
        if *pos + 4 > end {
            return Err(PAST);
        }
        let len = u32_at(data, *pos) as usize;
        *pos += 4;
        if len > end - *pos {
            return Err(PAST);
        }
        Ok(len)
    };
    let end = data.len();
    let mut pos = 4;
    for _ in 0..2 {
        let len = length(&mut pos, end)?;
        pos += len;
    }
    let map_len = length(&mut pos, end)?;
    let map_end = pos + map_len;
    while pos < map_end {
        for _ in 0..2 {
            let len = length(&mut pos, map_end)?;
            pos += len;
        }
    }
    Ok(())
}

/// `mcap::parse_record` on a record of the data section, after [`check_channel`] on a channel.
fn parse_checked(opcode: u8, data: &[u8]) -> Result<Record<'_>, ReadProblem> {
    if opcode == op::CHANNEL {
        check_channel(data)?;
    }
    mcap::parse_record(opcode, data).map_err(ReadProblem::Mcap)
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    let mut a = [0; 4];
    a.copy_from_slice(&b[at..at + 4]);
    u32::from_le_bytes(a)
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// Checks a chunk record's header against its body.
fn check_chunk(body: &[u8]) -> Result<(), ReadProblem> {
    if body.len() < CHUNK_FIXED {
        return Err(ReadProblem::BadChunkHeader(
            "the record is shorter than a chunk's header",
        ));
    }
    let uncompressed = u64_at(body, 16);
    let compression_len = u32_at(body, 28) as usize;
    let rest = body.len() - CHUNK_FIXED;
    if compression_len > rest || rest - compression_len < 8 {
        return Err(ReadProblem::BadChunkHeader(
            "its compression name runs past the record",
        ));
    }
    let compression = &body[CHUNK_FIXED..CHUNK_FIXED + compression_len];
    let records_at = CHUNK_FIXED + compression_len;
    let records_len = u64_at(body, records_at);
    if records_len > (body.len() - records_at - 8) as u64 {
        return Err(ReadProblem::BadChunkHeader(
            "its records run past the record",
        ));
    }
    match compression {
        b"" => {
            if uncompressed != records_len {
                return Err(ReadProblem::BadChunkHeader(
                    "an uncompressed chunk's size differs from its records' length",
                ));
            }
        }
        b"lz4" | b"zstd" => {}
        other => {
            return Err(ReadProblem::UnsupportedCompression(
                String::from_utf8_lossy(other).into_owned(),
            ));
        }
    }
    if uncompressed > MAX_RECORD_BYTES {
        return Err(ReadProblem::ChunkTooLarge {
            claimed: uncompressed,
            limit: MAX_RECORD_BYTES,
        });
    }
    Ok(())
}

/// A channel as replay needs it.
struct ChannelInfo {
    /// Its MCAP topic (`/scan`).
    name: String,
    /// Its floe topic, or why it is not replayed (`Ok(None)`: not a floe topic, e.g. `/tf`).
    topic: Result<Option<Topic>, String>,
}

/// Reads every replayable message of an MCAP file (of the `wanted` topics; all if empty),
/// up to the first record that cannot be read ([`Recording::stopped`]). `Err` only if the
/// bytes are not MCAP at all.
pub fn read_recording(bytes: &[u8], wanted: &[Topic]) -> Result<Recording, ReadError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(ReadError::NotMcap);
    }
    let (framed, framing_stop) = frame(bytes);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES as usize),
    );
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut messages = Vec::new();
    let mut seen = 0u64;
    let mut unknown_channels: BTreeMap<u16, u64> = BTreeMap::new();
    let mut stopped = None;
    // the record being fed, and how much of it the reader has
    let (mut record, mut fed) = (0usize, 0usize);
    while let Some(event) = reader.next_event() {
        let problem = match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                // never past the current record: the reader asks for what it needs next
                while record < framed.len() && framed[record].offset + fed == framed[record].end {
                    record += 1;
                    fed = 0;
                }
                let Some(r) = framed.get(record) else {
                    reader.notify_read(0);
                    continue;
                };
                let from = r.offset + fed;
                let n = need.min(r.end - from);
                reader.insert(n).copy_from_slice(&bytes[from..from + n]);
                reader.notify_read(n);
                fed += n;
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if opcode != op::CHANNEL && opcode != op::MESSAGE {
                    continue;
                }
                match parse_checked(opcode, data) {
                    Ok(Record::Channel(c)) => {
                        channels.insert(
                            c.id,
                            ChannelInfo {
                                topic: if c.message_encoding == MESSAGE_ENCODING {
                                    channel_topic(&c.metadata)
                                } else {
                                    Err(format!(
                                        "message encoding {:?}, not json",
                                        c.message_encoding
                                    ))
                                },
                                name: c.topic,
                            },
                        );
                        continue;
                    }
                    Ok(Record::Message { header, data }) => {
                        seen += 1;
                        match channels.get(&header.channel_id).map(|c| &c.topic) {
                            None => *unknown_channels.entry(header.channel_id).or_default() += 1,
                            Some(Ok(Some(topic)))
                                if wanted.is_empty() || wanted.contains(topic) =>
                            {
                                messages.push(RecordedMessage {
                                    log_time: header.log_time,
                                    topic: *topic,
                                    data: data.into_owned(),
                                });
                            }
                            Some(_) => {}
                        }
                        continue;
                    }
                    Ok(_) => continue,
                    Err(problem) => problem,
                }
            }
            Err(e) => ReadProblem::Mcap(e),
        };
        // the record being read (the last one once all were handed over)
        let offset = framed
            .get(record)
            .or(framed.last())
            .map_or(bytes.len(), |r| r.offset) as u64;
        stopped = Some(Stopped {
            offset,
            messages_before: seen,
            problem,
        });
        break;
    }
    if stopped.is_none()
        && let Some((offset, problem)) = framing_stop
    {
        stopped = Some(Stopped {
            offset,
            messages_before: seen,
            problem,
        });
    }
    let mut warnings = Vec::new();
    for c in channels.values() {
        if let Err(why) = &c.topic {
            warnings.push(format!("not replaying channel {}: {why}", c.name));
        }
    }
    for (id, n) in unknown_channels {
        warnings.push(format!(
            "skipped {n} messages on channel {id}, which the file never declares"
        ));
    }
    // stable: equal log times keep the file's order
    messages.sort_by_key(|m| m.log_time);
    Ok(Recording {
        messages,
        warnings,
        stopped,
    })
}
