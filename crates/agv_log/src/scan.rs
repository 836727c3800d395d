//! The records of a file, found without holding it: the header, the
//! summary section (footer, channels, chunk and metadata indexes,
//! statistics), the walk over the data section's top-level records, and
//! the decoding of one chunk. Every record is framed with its length
//! checked against the bytes present ([`crate::source`]), pre-validated
//! ([`crate::layout`]) and parsed by `mcap::parse_record` under
//! `catch_unwind`; damage becomes a [`ReadIssue`] and the walk goes on
//! where it can.

use std::collections::BTreeMap;
use std::io::Read;
use std::panic::{AssertUnwindSafe, catch_unwind};

use mcap::records::{ChunkIndex, MetadataIndex, Record, op};

use crate::PROFILE;
use crate::layout::{FRAME_LEN, FrameError, LayoutError, frame_at, prevalidate};
use crate::report::{ReadError, ReadIssue};
use crate::source::{FrameHead, Source, SourceError, frame_head, read_body, read_prefix};

pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_string()
    }
}

/// A panic of a dependency, caught; its payload's message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct Panicked {
    pub message: String,
}

/// Run a dependency call, turning a panic into an error.
pub(crate) fn contained<T>(f: impl FnOnce() -> T) -> Result<T, Panicked> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| Panicked { message: panic_message(&*p) })
}

/// Why a record body could not be parsed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(transparent)]
    Layout(#[from] LayoutError),
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    #[error(transparent)]
    Panicked(#[from] Panicked),
}

/// Why the summary section (footer, summary records, indexes) cannot be
/// used.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    #[error("file too short for a footer")]
    TooShort,
    #[error("no end magic (truncated file?)")]
    NoEndMagic,
    #[error("footer: {0}")]
    FooterFrame(#[source] FrameError),
    #[error("no footer record at offset {offset}")]
    NoFooter { offset: u64 },
    #[error("file has no summary section")]
    NoSummarySection,
    #[error("summary offset {offset} outside the file")]
    OffsetOutside { offset: u64 },
    #[error("summary section of {len} bytes over the {cap}-byte limit")]
    TooLarge { len: u64, cap: u64 },
    #[error("summary CRC {computed:#010x} != stored {stored:#010x}")]
    Crc { computed: u32, stored: u32 },
    #[error("summary record at {at}: {source}")]
    RecordFrame { at: u64, source: FrameError },
    #[error("summary record at {at}: {source}")]
    BadRecord { at: u64, source: RecordError },
    #[error("summary has no chunk indexes (unchunked file?)")]
    NoChunkIndexes,
    #[error("reading the summary: {0}")]
    Io(#[source] std::io::Error),
}

#[derive(Debug, Clone)]
pub(crate) struct ChannelInfo {
    pub(crate) topic: String,
    pub(crate) encoding: String,
}

/// Outcome of parsing one record body.
pub(crate) enum Parsed<'a> {
    Ok(Record<'a>),
    Bad(RecordError),
    Panicked(Panicked),
}

pub(crate) fn parse(opcode: u8, body: &[u8]) -> Parsed<'_> {
    if let Err(e) = prevalidate(opcode, body) {
        return Parsed::Bad(e.into());
    }
    match contained(|| mcap::parse_record(opcode, body)) {
        Ok(Ok(record)) => Parsed::Ok(record),
        Ok(Err(e)) => Parsed::Bad(e.into()),
        Err(panic) => Parsed::Panicked(panic),
    }
}

/// What a channel, message or metadata record holds.
pub(crate) enum Found<'a> {
    Channel { id: u16, info: ChannelInfo },
    Message { channel_id: u16, sequence: u32, log_time_ns: u64, data: std::borrow::Cow<'a, [u8]> },
    Metadata { name: String, entries: BTreeMap<String, String> },
    Other,
    Issue(ReadIssue),
}

/// Parse a channel, message or metadata record (top level or in a chunk);
/// `offset` names the top-level record in an issue.
pub(crate) fn top_level(offset: u64, opcode: u8, body: &[u8]) -> Found<'_> {
    match parse(opcode, body) {
        Parsed::Ok(Record::Channel(c)) => Found::Channel {
            id: c.id,
            info: ChannelInfo { topic: c.topic, encoding: c.message_encoding },
        },
        Parsed::Ok(Record::Message { header, data }) => Found::Message {
            channel_id: header.channel_id,
            sequence: header.sequence,
            log_time_ns: header.log_time,
            data,
        },
        Parsed::Ok(Record::Metadata(m)) => Found::Metadata { name: m.name, entries: m.metadata },
        Parsed::Ok(_) => Found::Other,
        Parsed::Bad(e) => Found::Issue(ReadIssue::BadRecord { offset, reason: e.to_string() }),
        Parsed::Panicked(p) => {
            Found::Issue(ReadIssue::ContainedPanic { offset, message: p.message })
        }
    }
}

/// Check the header record right after the magic. A missing magic or an
/// unframeable header means "not MCAP"; a header whose body does not parse
/// is reported and the file read on.
pub(crate) fn header(src: &mut dyn Source, name: &str) -> Result<Option<ReadIssue>, ReadError> {
    let magic = mcap::MAGIC.len() as u64;
    let not_mcap =
        |offset: u64, reason: String| ReadError::NotMcap { path: name.to_string(), offset, reason };
    let io = |source| ReadError::Io { path: name.to_string(), source };
    if src.len() < magic {
        return Err(not_mcap(0, "missing MCAP magic".into()));
    }
    let mut start = [0u8; 8];
    src.read_at(0, &mut start).map_err(io)?;
    if start[..] != *mcap::MAGIC {
        return Err(not_mcap(0, "missing MCAP magic".into()));
    }
    let head = match frame_head(src, magic, u64::MAX) {
        Ok(h) => h,
        Err(SourceError::Io(e)) => return Err(io(e)),
        Err(e) => return Err(not_mcap(magic, format!("header record: {e}"))),
    };
    if head.opcode != op::HEADER {
        return Err(not_mcap(
            magic,
            format!("first record has opcode {:#04x}, not a header", head.opcode),
        ));
    }
    let body = match read_body(src, &head, HEADER_CAP) {
        Ok(b) => b,
        Err(SourceError::Io(e)) => return Err(io(e)),
        Err(e) => {
            return Ok(Some(ReadIssue::BadRecord {
                offset: magic,
                reason: format!("header: {e}"),
            }));
        }
    };
    match parse(op::HEADER, &body) {
        Parsed::Ok(Record::Header(h)) if h.profile == PROFILE => Ok(None),
        Parsed::Ok(Record::Header(h)) => Ok(Some(ReadIssue::ForeignProfile { profile: h.profile })),
        Parsed::Ok(_) => Err(not_mcap(magic, "header record did not parse as a header".into())),
        Parsed::Bad(reason) => {
            Ok(Some(ReadIssue::BadRecord { offset: magic, reason: format!("header: {reason}") }))
        }
        Parsed::Panicked(reason) => {
            Ok(Some(ReadIssue::BadRecord { offset: magic, reason: format!("header: {reason}") }))
        }
    }
}

/// Largest header, channel or metadata record read (they are a few bytes
/// to a few kilobytes in an agvtool log).
pub(crate) const HEADER_CAP: u64 = 16 << 20;

/// The usable parts of a summary section.
#[derive(Debug, Default)]
pub(crate) struct SummaryIndex {
    pub(crate) channels: BTreeMap<u16, ChannelInfo>,
    /// Sorted by chunk start offset.
    pub(crate) chunk_indexes: Vec<ChunkIndex>,
    pub(crate) metadata_indexes: Vec<MetadataIndex>,
    pub(crate) expected_messages: Option<u64>,
    /// Message counts by channel id, from the statistics record.
    pub(crate) channel_message_counts: BTreeMap<u16, u64>,
    /// Offset where the summary starts (end of the data section).
    pub(crate) data_end: u64,
}

/// Parse the footer and summary section. `Err` means it is unusable. The
/// section is read whole, up to `cap` bytes (an index entry per chunk).
pub(crate) fn summary(src: &mut dyn Source, cap: u64) -> Result<SummaryIndex, SummaryError> {
    let len = src.len();
    let magic = mcap::MAGIC.len() as u64;
    let footer_len = FRAME_LEN as u64 + 20;
    let footer_at = len
        .checked_sub(magic + footer_len)
        .filter(|&f| f >= magic)
        .ok_or(SummaryError::TooShort)?;
    let mut tail = vec![0u8; (footer_len + magic) as usize];
    src.read_at(footer_at, &mut tail).map_err(SummaryError::Io)?;
    if tail[footer_len as usize..] != *mcap::MAGIC {
        return Err(SummaryError::NoEndMagic);
    }
    let (rec, _) = frame_at(&tail, 0).map_err(SummaryError::FooterFrame)?;
    let footer = match (rec.opcode, parse(rec.opcode, rec.body)) {
        (op::FOOTER, Parsed::Ok(Record::Footer(f))) => f,
        _ => return Err(SummaryError::NoFooter { offset: footer_at }),
    };
    let summary_start = footer.summary_start;
    if summary_start == 0 {
        return Err(SummaryError::NoSummarySection);
    }
    if summary_start < magic || summary_start > footer_at {
        return Err(SummaryError::OffsetOutside { offset: summary_start });
    }
    let section_len = footer_at - summary_start;
    if section_len > cap {
        return Err(SummaryError::TooLarge { len: section_len, cap });
    }
    let mut section = vec![0u8; section_len as usize];
    src.read_at(summary_start, &mut section).map_err(SummaryError::Io)?;
    if footer.summary_crc != 0 {
        // Spec: CRC of the summary section through the footer's
        // summary_offset_start field.
        let mut hasher = crc32fast::Hasher::new();
        hasher.update(&section);
        hasher.update(&tail[..FRAME_LEN + 16]);
        let crc = hasher.finalize();
        if crc != footer.summary_crc {
            return Err(SummaryError::Crc { computed: crc, stored: footer.summary_crc });
        }
    }
    let mut index = SummaryIndex { data_end: summary_start, ..SummaryIndex::default() };
    let mut statistics = None;
    let mut at = 0usize;
    while at < section.len() {
        let abs = summary_start + at as u64;
        let (rec, next) = frame_at(&section, at)
            .map_err(|source| SummaryError::RecordFrame { at: abs, source })?;
        if matches!(rec.opcode, op::CHANNEL | op::CHUNK_INDEX | op::METADATA_INDEX | op::STATISTICS)
        {
            match parse(rec.opcode, rec.body) {
                Parsed::Ok(Record::Channel(c)) => {
                    index
                        .channels
                        .insert(c.id, ChannelInfo { topic: c.topic, encoding: c.message_encoding });
                }
                Parsed::Ok(Record::ChunkIndex(ci)) => index.chunk_indexes.push(ci),
                Parsed::Ok(Record::MetadataIndex(mi)) => index.metadata_indexes.push(mi),
                Parsed::Ok(Record::Statistics(st)) => statistics = Some(st),
                Parsed::Ok(_) => {}
                Parsed::Bad(source) => return Err(SummaryError::BadRecord { at: abs, source }),
                Parsed::Panicked(p) => {
                    return Err(SummaryError::BadRecord {
                        at: abs,
                        source: RecordError::Panicked(p),
                    });
                }
            }
        }
        at = next;
    }
    if let Some(st) = statistics {
        index.expected_messages = Some(st.message_count);
        index.channel_message_counts = st.channel_message_counts;
    }
    if index.chunk_indexes.is_empty() && index.expected_messages.is_some_and(|n| n > 0) {
        return Err(SummaryError::NoChunkIndexes);
    }
    index.chunk_indexes.sort_by_key(|ci| ci.chunk_start_offset);
    Ok(index)
}

/// A top-level record found by the walk: a chunk or a lone message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Walked {
    pub(crate) offset: u64,
    /// Whole record (framing included).
    pub(crate) length: u64,
    pub(crate) opcode: u8,
    /// Message start time (a chunk's header; a message's log time).
    pub(crate) start_ns: u64,
}

/// What the walk over the data section found.
#[derive(Debug, Default)]
pub(crate) struct Walk {
    pub(crate) units: Vec<Walked>,
    pub(crate) channels: BTreeMap<u16, ChannelInfo>,
    /// (offset, name, entries), file order.
    pub(crate) metadata: Vec<(u64, String, BTreeMap<String, String>)>,
    pub(crate) issues: Vec<ReadIssue>,
}

/// Walk the data section's top-level records in file order, reading only
/// their framing and a chunk's fixed header (and metadata and channel
/// records whole), up to the data end record or the first framing error.
pub(crate) fn walk(src: &mut dyn Source) -> Result<Walk, std::io::Error> {
    let mut w = Walk::default();
    let mut at = mcap::MAGIC.len() as u64;
    let len = src.len();
    loop {
        if at >= len {
            w.issues.push(ReadIssue::Truncated {
                offset: at,
                reason: "file ends before the data end record".into(),
            });
            break;
        }
        let head = match frame_head(src, at, len) {
            Ok(h) => h,
            Err(SourceError::Io(e)) => return Err(e),
            Err(e) => {
                w.issues.push(ReadIssue::Truncated { offset: at, reason: e.to_string() });
                break;
            }
        };
        let length = head.next() - at;
        match head.opcode {
            op::DATA_END | op::FOOTER => break,
            op::CHUNK | op::MESSAGE => {
                // Chunk: message_start_time first; message: channel id (2),
                // sequence (4), then log_time.
                let skip = if head.opcode == op::CHUNK { 0 } else { 6 };
                let prefix = read_prefix(src, &head, skip + 8).map_err(into_io)?;
                match prefix.get(skip as usize..).and_then(|b| <[u8; 8]>::try_from(b).ok()) {
                    Some(t) => w.units.push(Walked {
                        offset: at,
                        length,
                        opcode: head.opcode,
                        start_ns: u64::from_le_bytes(t),
                    }),
                    None => w.issues.push(short(at, head.opcode, head.body_len)),
                }
            }
            op::CHANNEL | op::METADATA => match read_body(src, &head, HEADER_CAP) {
                Ok(body) => match top_level(at, head.opcode, &body) {
                    Found::Channel { id, info } => {
                        w.channels.entry(id).or_insert(info);
                    }
                    Found::Metadata { name, entries } => w.metadata.push((at, name, entries)),
                    Found::Issue(issue) => w.issues.push(issue),
                    Found::Message { .. } | Found::Other => {}
                },
                Err(SourceError::Io(e)) => return Err(e),
                Err(e) => w.issues.push(ReadIssue::BadRecord { offset: at, reason: e.to_string() }),
            },
            _ => {}
        }
        at = head.next();
    }
    Ok(w)
}

fn into_io(e: SourceError) -> std::io::Error {
    match e {
        SourceError::Io(e) => e,
        other => std::io::Error::other(other.to_string()),
    }
}

fn short(offset: u64, opcode: u8, body_len: u64) -> ReadIssue {
    let reason = format!("{body_len}-byte body too short for its header");
    if opcode == op::CHUNK {
        ReadIssue::BadChunk { offset, reason }
    } else {
        ReadIssue::BadRecord { offset, reason }
    }
}

/// Why the record an index points at is not the one it should be.
#[derive(Debug, thiserror::Error)]
pub(crate) enum IndexedRecordError {
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error("index points at opcode {found:#04x}, expected {expected:#04x}")]
    Opcode { found: u8, expected: u8 },
    #[error("record is {actual} bytes, index says {indexed}")]
    Length { actual: u64, indexed: u64 },
    #[error(transparent)]
    Read(SourceError),
}

/// Frame the record an index points at, checked against the index's
/// length, the opcode and the end of the data section.
pub(crate) fn indexed_record(
    src: &mut dyn Source,
    offset: u64,
    length: u64,
    data_end: u64,
    opcode: u8,
) -> Result<FrameHead, IndexedRecordError> {
    let head = frame_head(src, offset, data_end).map_err(|e| match e {
        SourceError::Frame(f) => IndexedRecordError::Frame(f),
        other => IndexedRecordError::Read(other),
    })?;
    if head.opcode != opcode {
        return Err(IndexedRecordError::Opcode { found: head.opcode, expected: opcode });
    }
    let actual = head.next() - offset;
    if actual != length {
        return Err(IndexedRecordError::Length { actual, indexed: length });
    }
    Ok(head)
}

/// Decompress and check one chunk body, then hand its channel and message
/// records to `each` in order; damage skips the rest of the chunk and is
/// returned as the chunk's issue (records before it were handed on).
pub(crate) fn chunk_records(
    offset: u64,
    body: &[u8],
    max_chunk_bytes: u64,
    mut each: impl FnMut(Found<'_>),
) -> Option<ReadIssue> {
    let bad = |reason: String| Some(ReadIssue::BadChunk { offset, reason });
    let (header, data) = match parse(op::CHUNK, body) {
        Parsed::Ok(Record::Chunk { header, data }) => (header, data),
        Parsed::Ok(_) => return bad("not a chunk".into()),
        Parsed::Bad(e) => return bad(e.to_string()),
        Parsed::Panicked(p) => {
            return Some(ReadIssue::ContainedPanic { offset, message: p.message });
        }
    };
    let size = header.uncompressed_size;
    if size > max_chunk_bytes {
        return bad(format!("uncompressed size {size} over the {max_chunk_bytes}-byte limit"));
    }
    let decompressed = match header.compression.as_str() {
        "" => Ok(data.to_vec()),
        "zstd" => contained(|| -> std::io::Result<Vec<u8>> {
            let mut out = Vec::new();
            zstd::stream::read::Decoder::new(&data[..])?
                .take(size.saturating_add(1))
                .read_to_end(&mut out)?;
            Ok(out)
        })
        .unwrap_or_else(|p| Err(std::io::Error::other(format!("zstd panicked: {p}"))))
        .map_err(|e| format!("zstd: {e}")),
        other => Err(format!("unsupported compression {other:?}")),
    };
    let records = match decompressed {
        Ok(r) => r,
        Err(reason) => return bad(reason),
    };
    if records.len() as u64 != size {
        return bad(format!("decompressed to {} bytes, header says {size}", records.len()));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&records);
        if crc != header.uncompressed_crc {
            return bad(format!("CRC {crc:#010x} != stored {:#010x}", header.uncompressed_crc));
        }
    }
    let mut at = 0usize;
    while at < records.len() {
        let (rec, next) = match frame_at(&records, at) {
            Ok(r) => r,
            Err(e) => return bad(format!("record at +{at}: {e}")),
        };
        if matches!(rec.opcode, op::CHANNEL | op::MESSAGE) {
            match top_level(offset, rec.opcode, rec.body) {
                // Re-label the damage as this chunk's.
                Found::Issue(issue) => return bad(format!("record at +{at}: {issue}")),
                found => each(found),
            }
        }
        at = next;
    }
    None
}
