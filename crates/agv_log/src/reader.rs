//! [`LogReader`]: a reader for logs that may be damaged.
//!
//! Invariants:
//! * No panic or abort on file contents. Every record is framed with its
//!   length checked against the bytes present ([`crate::layout`]), string
//!   lengths are checked before `mcap::parse_record` sees a body, chunks are
//!   decompressed through a bounded stream (never pre-allocated from the
//!   header) and checked against their size and CRC, and every call into a
//!   dependency runs under `catch_unwind`, so a panic there becomes a
//!   reported issue. (This needs the default `panic = "unwind"`.)
//! * Two paths: *indexed* (footer → summary → chunk indexes → chunks) and
//!   *linear* (every record of the data section in file order). `Auto`
//!   uses the index when the summary is usable and falls back to, or also
//!   runs, the linear scan when the summary is missing, fails its CRC,
//!   or the indexed read came up short; the result with more messages wins
//!   (the indexed one on a tie).
//! * Recoverable damage (a bad chunk, an undecodable message, an unknown
//!   channel, a missing required channel, time going backwards, a
//!   truncated tail) is skipped and listed in the [`ReadReport`];
//!   unrecoverable damage is a [`ReadError`] naming the file and offset.
//! * Records come back sorted by (log time, channel order, sequence, file
//!   order): deterministic whatever the chunk layout.

use std::collections::BTreeMap;
use std::io::Read;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use mcap::records::{ChunkIndex, MetadataIndex, Record, op};

use crate::layout::{FRAME_LEN, frame_at, prevalidate};
use crate::records::{LogRecord, TimedRecord, Topic};
use crate::{FORMAT_VERSION, METADATA_FORMAT, PROFILE};

/// Which way to read a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReadMode {
    /// Indexed when possible, linear as fallback (see module docs).
    #[default]
    Auto,
    /// Only through the summary; an unusable summary is an error.
    IndexedOnly,
    /// Only the linear scan of the data section.
    LinearOnly,
}

/// Limits and mode of a read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    pub mode: ReadMode,
    /// Files larger than this are refused (the file is read into memory).
    pub max_file_bytes: u64,
    /// A chunk claiming a larger uncompressed size is skipped as bad.
    pub max_chunk_bytes: u64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self { mode: ReadMode::Auto, max_file_bytes: 8 << 30, max_chunk_bytes: 256 << 20 }
    }
}

/// The path the returned records came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadPath {
    Indexed,
    Linear,
}

/// Recoverable damage or oddities met while reading.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadIssue {
    /// The summary could not be used; the linear scan was used (or also
    /// run) instead.
    SummaryUnusable { reason: String },
    /// A chunk was skipped (bad length, CRC, compression, or contents);
    /// `offset` is the chunk record's byte offset in the file.
    BadChunk { offset: u64, reason: String },
    /// A top-level record other than a chunk was skipped.
    BadRecord { offset: u64, reason: String },
    /// The data section ends early at `offset` (truncated file or a record
    /// length that runs past the end); nothing after it was read linearly.
    Truncated { offset: u64, reason: String },
    /// A message whose JSON does not decode as its channel's record type.
    UndecodableMessage { topic: String, log_time_ns: u64, offset: u64, reason: String },
    /// Messages on a channel that is not an agvtool channel (unknown topic,
    /// not `json`, or no channel record); they are skipped.
    UnknownChannel { channel_id: u16, topic: Option<String>, messages: usize, reason: String },
    /// A required channel ([`Topic::REQUIRED`]) has no readable message.
    MissingChannel { topic: &'static str },
    /// Log time decreased within a channel, in file order. The records are
    /// still returned, sorted.
    OutOfOrder { topic: &'static str, log_time_ns: u64, previous_ns: u64 },
    /// A stamped record whose `stamp_ns` differs from its MCAP log time;
    /// it is returned at its log time.
    StampMismatch { topic: &'static str, log_time_ns: u64, stamp_ns: u64 },
    /// The header profile is not `agvtool`; the file was read anyway.
    ForeignProfile { profile: String },
    /// A dependency panicked on the record at `offset`; it was skipped.
    ContainedPanic { offset: u64, message: String },
}

impl ReadIssue {
    /// True for damage to the file's bytes (as opposed to content issues).
    fn is_damage(&self) -> bool {
        matches!(
            self,
            ReadIssue::BadChunk { .. }
                | ReadIssue::BadRecord { .. }
                | ReadIssue::Truncated { .. }
                | ReadIssue::ContainedPanic { .. }
        )
    }

    fn offset(&self) -> Option<u64> {
        match self {
            ReadIssue::BadChunk { offset, .. }
            | ReadIssue::BadRecord { offset, .. }
            | ReadIssue::Truncated { offset, .. }
            | ReadIssue::ContainedPanic { offset, .. }
            | ReadIssue::UndecodableMessage { offset, .. } => Some(*offset),
            _ => None,
        }
    }
}

impl std::fmt::Display for ReadIssue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadIssue::SummaryUnusable { reason } => write!(f, "summary unusable: {reason}"),
            ReadIssue::BadChunk { offset, reason } => {
                write!(f, "bad chunk at offset {offset} skipped: {reason}")
            }
            ReadIssue::BadRecord { offset, reason } => {
                write!(f, "bad record at offset {offset} skipped: {reason}")
            }
            ReadIssue::Truncated { offset, reason } => {
                write!(f, "data ends at offset {offset}: {reason}")
            }
            ReadIssue::UndecodableMessage { topic, log_time_ns, offset, reason } => write!(
                f,
                "undecodable message on {topic} at log time {log_time_ns} ns (record at {offset}): {reason}"
            ),
            ReadIssue::UnknownChannel { channel_id, topic, messages, reason } => write!(
                f,
                "{messages} message(s) on unknown channel {channel_id} ({}) skipped: {reason}",
                topic.as_deref().unwrap_or("no channel record")
            ),
            ReadIssue::MissingChannel { topic } => write!(f, "required channel {topic} missing"),
            ReadIssue::OutOfOrder { topic, log_time_ns, previous_ns } => {
                write!(f, "{topic}: log time {log_time_ns} ns after {previous_ns} ns")
            }
            ReadIssue::StampMismatch { topic, log_time_ns, stamp_ns } => {
                write!(f, "{topic}: record stamped {stamp_ns} ns logged at {log_time_ns} ns")
            }
            ReadIssue::ForeignProfile { profile } => write!(f, "header profile is {profile:?}"),
            ReadIssue::ContainedPanic { offset, message } => {
                write!(f, "parser panic on record at offset {offset} contained: {message}")
            }
        }
    }
}

/// What a read could and could not do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadReport {
    /// The file (or name) read.
    pub source: String,
    pub read_path: ReadPath,
    /// Format version from the `agvtool.format` metadata, if found.
    pub format_version: Option<u32>,
    /// Records decoded and returned.
    pub record_count: usize,
    pub issues: Vec<ReadIssue>,
}

impl ReadReport {
    /// No issue at all.
    pub fn is_clean(&self) -> bool {
        self.issues.is_empty()
    }
}

/// Unrecoverable read failures.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: file is {size} bytes, over the {limit}-byte limit")]
    TooLarge { path: String, size: u64, limit: u64 },
    #[error("{path}: not an MCAP file at offset {offset}: {reason}")]
    NotMcap { path: String, offset: u64, reason: String },
    /// Nothing could be read; `offset` is the first damage.
    #[error("{path}: unreadable at offset {offset}: {reason}")]
    Damaged { path: String, offset: u64, reason: String },
    #[error(
        "{path}: format version {found} (at offset {offset}) is newer than this reader's {supported}"
    )]
    UnsupportedVersion { path: String, offset: u64, found: u32, supported: u32 },
    /// `ReadMode::IndexedOnly` and the summary cannot be used.
    #[error("{path}: no usable summary: {reason}")]
    NoSummary { path: String, reason: String },
    /// A panic escaped every inner guard (a bug); contained here.
    #[error("{path}: reader panicked: {message}")]
    Panic { path: String, message: String },
}

/// The decoded records of a log and the report.
#[derive(Debug, Clone, PartialEq)]
pub struct LogContents {
    /// Sorted by (log time, channel order, sequence).
    pub records: Vec<TimedRecord>,
    pub report: ReadReport,
}

/// Reads agvtool logs; see the module docs.
#[derive(Debug, Clone, Default)]
pub struct LogReader {
    options: ReadOptions,
}

impl LogReader {
    pub fn new(options: ReadOptions) -> Self {
        Self { options }
    }

    /// Read the file at `path`.
    pub fn read_path(&self, path: impl AsRef<Path>) -> Result<LogContents, ReadError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let io = |source| ReadError::Io { path: name.clone(), source };
        let mut file = std::fs::File::open(path).map_err(io)?;
        let size = file.metadata().map_err(io)?.len();
        if size > self.options.max_file_bytes {
            return Err(ReadError::TooLarge {
                path: name,
                size,
                limit: self.options.max_file_bytes,
            });
        }
        let mut buf = Vec::new();
        // Bounded by the size checked above, plus one byte to notice growth.
        file.by_ref()
            .take(self.options.max_file_bytes.saturating_add(1))
            .read_to_end(&mut buf)
            .map_err(io)?;
        self.read_bytes(&name, &buf)
    }

    /// Read a log held in memory; `name` names it in the report and errors.
    pub fn read_bytes(&self, name: &str, buf: &[u8]) -> Result<LogContents, ReadError> {
        match catch_unwind(AssertUnwindSafe(|| self.read_inner(name, buf))) {
            Ok(result) => result,
            Err(payload) => {
                Err(ReadError::Panic { path: name.to_string(), message: panic_message(&payload) })
            }
        }
    }

    fn read_inner(&self, name: &str, buf: &[u8]) -> Result<LogContents, ReadError> {
        if buf.len() < mcap::MAGIC.len() || buf.get(..mcap::MAGIC.len()) != Some(mcap::MAGIC) {
            return Err(ReadError::NotMcap {
                path: name.to_string(),
                offset: 0,
                reason: "missing MCAP magic".to_string(),
            });
        }
        let scanner = Scanner { buf, max_chunk_bytes: self.options.max_chunk_bytes };
        let header_issue = scanner.header(name)?;
        let (scan, path) = match self.options.mode {
            ReadMode::LinearOnly => (scanner.linear(), ReadPath::Linear),
            ReadMode::IndexedOnly => match scanner.indexed() {
                Ok(scan) => (scan, ReadPath::Indexed),
                Err(reason) => return Err(ReadError::NoSummary { path: name.to_string(), reason }),
            },
            ReadMode::Auto => match scanner.indexed() {
                Err(reason) => {
                    let mut scan = scanner.linear();
                    scan.issues.insert(0, ReadIssue::SummaryUnusable { reason });
                    (scan, ReadPath::Linear)
                }
                Ok(indexed) if indexed.is_complete() => (indexed, ReadPath::Indexed),
                Ok(indexed) => {
                    let mut linear = scanner.linear();
                    if linear.messages.len() > indexed.messages.len() {
                        linear.issues.insert(
                            0,
                            ReadIssue::SummaryUnusable {
                                reason: format!(
                                    "indexed read found {} of {} messages; linear scan found {}",
                                    indexed.messages.len(),
                                    indexed.expected_messages.map_or("?".into(), |n| n.to_string()),
                                    linear.messages.len()
                                ),
                            },
                        );
                        (linear, ReadPath::Linear)
                    } else {
                        (indexed, ReadPath::Indexed)
                    }
                }
            },
        };
        let mut issues: Vec<ReadIssue> = header_issue.into_iter().collect();
        let format_version = check_versions(name, &scan)?;
        issues.extend(scan.issues.iter().cloned());
        let records = decode(name, &scan, &mut issues)?;
        if records.is_empty()
            && let Some(first) = issues.iter().find(|i| i.is_damage())
        {
            return Err(ReadError::Damaged {
                path: name.to_string(),
                offset: first.offset().unwrap_or(0),
                reason: format!("no message readable; first damage: {first}"),
            });
        }
        Ok(LogContents {
            report: ReadReport {
                source: name.to_string(),
                read_path: path,
                format_version,
                record_count: records.len(),
                issues,
            },
            records,
        })
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_string()
    }
}

/// Run a dependency call, turning a panic into an error message.
fn contained<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| panic_message(&*p))
}

/// A message as found in the file, before decoding.
#[derive(Debug, Clone)]
struct RawMessage {
    channel_id: u16,
    sequence: u32,
    log_time_ns: u64,
    /// Offset of the top-level record (message or its chunk).
    offset: u64,
    data: Vec<u8>,
}

#[derive(Debug, Clone)]
struct ChannelInfo {
    topic: String,
    encoding: String,
}

/// What one path found.
#[derive(Debug, Default)]
struct Scan {
    messages: Vec<RawMessage>,
    channels: BTreeMap<u16, ChannelInfo>,
    /// (offset, value) of `format_version` metadata entries.
    versions: Vec<(u64, String)>,
    issues: Vec<ReadIssue>,
    /// Message count from the summary statistics (indexed path only).
    expected_messages: Option<u64>,
}

impl Scan {
    fn is_complete(&self) -> bool {
        self.issues.is_empty()
            && self.expected_messages.is_none_or(|n| n == self.messages.len() as u64)
    }
}

/// Outcome of parsing one record body.
enum Parsed<'a> {
    Ok(Record<'a>),
    Bad(String),
    Panicked(String),
}

fn parse(opcode: u8, body: &[u8]) -> Parsed<'_> {
    if let Err(reason) = prevalidate(opcode, body) {
        return Parsed::Bad(reason);
    }
    match contained(|| mcap::parse_record(opcode, body)) {
        Ok(Ok(record)) => Parsed::Ok(record),
        Ok(Err(e)) => Parsed::Bad(e.to_string()),
        Err(message) => Parsed::Panicked(message),
    }
}

/// The usable parts of a summary section.
#[derive(Debug, Default)]
struct SummaryIndex {
    channels: BTreeMap<u16, ChannelInfo>,
    chunk_indexes: Vec<ChunkIndex>,
    metadata_indexes: Vec<MetadataIndex>,
    expected_messages: Option<u64>,
    /// Offset where the summary starts (end of the data section).
    data_end: usize,
}

struct Scanner<'a> {
    buf: &'a [u8],
    max_chunk_bytes: u64,
}

impl Scanner<'_> {
    /// Check the header record right after the magic. A missing or
    /// unframeable header means "not MCAP"; a header whose body does not
    /// parse is reported and the file read on.
    fn header(&self, name: &str) -> Result<Option<ReadIssue>, ReadError> {
        let at = mcap::MAGIC.len();
        let bad = |reason: String| ReadError::NotMcap {
            path: name.to_string(),
            offset: at as u64,
            reason,
        };
        let (rec, _) = frame_at(self.buf, at).map_err(|e| bad(format!("header record: {e}")))?;
        if rec.opcode != op::HEADER {
            return Err(bad(format!("first record has opcode {:#04x}, not a header", rec.opcode)));
        }
        match parse(rec.opcode, rec.body) {
            Parsed::Ok(Record::Header(h)) if h.profile == PROFILE => Ok(None),
            Parsed::Ok(Record::Header(h)) => {
                Ok(Some(ReadIssue::ForeignProfile { profile: h.profile }))
            }
            Parsed::Ok(_) => Err(bad("header record did not parse as a header".into())),
            Parsed::Bad(reason) | Parsed::Panicked(reason) => Ok(Some(ReadIssue::BadRecord {
                offset: at as u64,
                reason: format!("header: {reason}"),
            })),
        }
    }

    /// Every record of the data section in file order, up to the data end
    /// record (or the first framing error).
    fn linear(&self) -> Scan {
        let mut scan = Scan::default();
        let mut at = mcap::MAGIC.len();
        loop {
            if at >= self.buf.len() {
                scan.issues.push(ReadIssue::Truncated {
                    offset: at as u64,
                    reason: "file ends before the data end record".into(),
                });
                break;
            }
            let (rec, next) = match frame_at(self.buf, at) {
                Ok(r) => r,
                Err(e) => {
                    scan.issues
                        .push(ReadIssue::Truncated { offset: at as u64, reason: e.to_string() });
                    break;
                }
            };
            match rec.opcode {
                op::DATA_END | op::FOOTER => break,
                op::CHUNK => self.chunk(at as u64, rec.body, &mut scan),
                op::CHANNEL | op::MESSAGE | op::METADATA => {
                    top_level(at as u64, rec.opcode, rec.body, &mut scan)
                }
                _ => {}
            }
            at = next;
        }
        // Channel records live in the chunks; if the one holding them is
        // lost, the summary's copies still name the channels.
        if let Ok(index) = self.summary() {
            for (id, info) in index.channels {
                scan.channels.entry(id).or_insert(info);
            }
        }
        scan
    }

    /// Parse the footer and summary section. `Err` means it is unusable.
    fn summary(&self) -> Result<SummaryIndex, String> {
        let buf = self.buf;
        let magic = mcap::MAGIC.len();
        let footer_len = FRAME_LEN + 20;
        let footer_at = buf
            .len()
            .checked_sub(magic + footer_len)
            .filter(|&f| f >= magic)
            .ok_or("file too short for a footer")?;
        if buf.get(buf.len() - magic..) != Some(mcap::MAGIC) {
            return Err("no end magic (truncated file?)".into());
        }
        let (rec, _) = frame_at(buf, footer_at).map_err(|e| format!("footer: {e}"))?;
        let footer = match (rec.opcode, parse(rec.opcode, rec.body)) {
            (op::FOOTER, Parsed::Ok(Record::Footer(f))) => f,
            _ => return Err(format!("no footer record at offset {footer_at}")),
        };
        let summary_start =
            usize::try_from(footer.summary_start).map_err(|_| "summary offset overflows")?;
        if summary_start == 0 {
            return Err("file has no summary section".into());
        }
        if summary_start < magic || summary_start > footer_at {
            return Err(format!("summary offset {summary_start} outside the file"));
        }
        if footer.summary_crc != 0 {
            // Spec: CRC of the summary section through the footer's
            // summary_offset_start field.
            let covered =
                buf.get(summary_start..footer_at + FRAME_LEN + 16).ok_or("summary CRC range")?;
            let crc = crc32fast::hash(covered);
            if crc != footer.summary_crc {
                return Err(format!(
                    "summary CRC {crc:#010x} != stored {:#010x}",
                    footer.summary_crc
                ));
            }
        }
        let mut index = SummaryIndex { data_end: summary_start, ..SummaryIndex::default() };
        let mut at = summary_start;
        while at < footer_at {
            let (rec, next) =
                frame_at(buf, at).map_err(|e| format!("summary record at {at}: {e}"))?;
            if next > footer_at {
                return Err(format!("summary record at {at} overruns the footer"));
            }
            if matches!(
                rec.opcode,
                op::CHANNEL | op::CHUNK_INDEX | op::METADATA_INDEX | op::STATISTICS
            ) {
                match parse(rec.opcode, rec.body) {
                    Parsed::Ok(Record::Channel(c)) => {
                        index.channels.insert(
                            c.id,
                            ChannelInfo { topic: c.topic, encoding: c.message_encoding },
                        );
                    }
                    Parsed::Ok(Record::ChunkIndex(ci)) => index.chunk_indexes.push(ci),
                    Parsed::Ok(Record::MetadataIndex(mi)) => index.metadata_indexes.push(mi),
                    Parsed::Ok(Record::Statistics(st)) => {
                        index.expected_messages = Some(st.message_count)
                    }
                    Parsed::Ok(_) => {}
                    Parsed::Bad(reason) | Parsed::Panicked(reason) => {
                        return Err(format!("summary record at {at}: {reason}"));
                    }
                }
            }
            at = next;
        }
        if index.chunk_indexes.is_empty() && index.expected_messages.is_some_and(|n| n > 0) {
            return Err("summary has no chunk indexes (unchunked file?)".into());
        }
        index.chunk_indexes.sort_by_key(|ci| ci.chunk_start_offset);
        Ok(index)
    }

    /// Through the footer, summary and chunk indexes.
    fn indexed(&self) -> Result<Scan, String> {
        let index = self.summary()?;
        let mut scan = Scan {
            channels: index.channels,
            expected_messages: index.expected_messages,
            ..Scan::default()
        };
        for mi in &index.metadata_indexes {
            match self.record_at(mi.offset, mi.length, index.data_end, op::METADATA) {
                Ok(body) => top_level(mi.offset, op::METADATA, body, &mut scan),
                Err(reason) => scan.issues.push(ReadIssue::BadRecord { offset: mi.offset, reason }),
            }
        }
        for ci in &index.chunk_indexes {
            match self.record_at(ci.chunk_start_offset, ci.chunk_length, index.data_end, op::CHUNK)
            {
                Ok(body) => self.chunk(ci.chunk_start_offset, body, &mut scan),
                Err(reason) => {
                    scan.issues.push(ReadIssue::BadChunk { offset: ci.chunk_start_offset, reason })
                }
            }
        }
        Ok(scan)
    }

    /// The body of the record an index points at, checked against the
    /// index's length, the opcode and the end of the data section.
    fn record_at(
        &self,
        offset: u64,
        length: u64,
        data_end: usize,
        opcode: u8,
    ) -> Result<&[u8], String> {
        let at = usize::try_from(offset).map_err(|_| "offset overflows".to_string())?;
        let region = self.buf.get(..data_end).ok_or("data section")?;
        let (rec, next) = frame_at(region, at).map_err(|e| e.to_string())?;
        if rec.opcode != opcode {
            return Err(format!(
                "index points at opcode {:#04x}, expected {opcode:#04x}",
                rec.opcode
            ));
        }
        if (next - at) as u64 != length {
            return Err(format!("record is {} bytes, index says {length}", next - at));
        }
        Ok(rec.body)
    }

    /// Decompress, check and walk one chunk, adding its channels and
    /// messages; any damage skips the rest of the chunk with a report.
    fn chunk(&self, offset: u64, body: &[u8], scan: &mut Scan) {
        let bad = |reason: String| ReadIssue::BadChunk { offset, reason };
        let (header, data) = match parse(op::CHUNK, body) {
            Parsed::Ok(Record::Chunk { header, data }) => (header, data),
            Parsed::Ok(_) => return scan.issues.push(bad("not a chunk".into())),
            Parsed::Bad(reason) => return scan.issues.push(bad(reason)),
            Parsed::Panicked(message) => {
                return scan.issues.push(ReadIssue::ContainedPanic { offset, message });
            }
        };
        let size = header.uncompressed_size;
        if size > self.max_chunk_bytes {
            return scan.issues.push(bad(format!(
                "uncompressed size {size} over the {}-byte limit",
                self.max_chunk_bytes
            )));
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
            Err(reason) => return scan.issues.push(bad(reason)),
        };
        if records.len() as u64 != size {
            return scan
                .issues
                .push(bad(format!("decompressed to {} bytes, header says {size}", records.len())));
        }
        if header.uncompressed_crc != 0 {
            let crc = crc32fast::hash(&records);
            if crc != header.uncompressed_crc {
                return scan.issues.push(bad(format!(
                    "CRC {crc:#010x} != stored {:#010x}",
                    header.uncompressed_crc
                )));
            }
        }
        let mut at = 0usize;
        while at < records.len() {
            let (rec, next) = match frame_at(&records, at) {
                Ok(r) => r,
                Err(e) => return scan.issues.push(bad(format!("record at +{at}: {e}"))),
            };
            if matches!(rec.opcode, op::CHANNEL | op::MESSAGE) {
                let before = scan.issues.len();
                top_level(offset, rec.opcode, rec.body, scan);
                if scan.issues.len() > before {
                    // Re-label the damage as this chunk's.
                    let detail = scan.issues.pop().map(|i| i.to_string()).unwrap_or_default();
                    return scan.issues.push(bad(format!("record at +{at}: {detail}")));
                }
            }
            at = next;
        }
    }
}

/// Handle a channel, message or metadata record (top level or in a chunk).
fn top_level(offset: u64, opcode: u8, body: &[u8], scan: &mut Scan) {
    match parse(opcode, body) {
        Parsed::Ok(Record::Channel(c)) => {
            scan.channels
                .entry(c.id)
                .or_insert(ChannelInfo { topic: c.topic, encoding: c.message_encoding });
        }
        Parsed::Ok(Record::Message { header, data }) => scan.messages.push(RawMessage {
            channel_id: header.channel_id,
            sequence: header.sequence,
            log_time_ns: header.log_time,
            offset,
            data: data.into_owned(),
        }),
        Parsed::Ok(Record::Metadata(m)) => {
            if m.name == METADATA_FORMAT
                && let Some(v) = m.metadata.get("format_version")
            {
                scan.versions.push((offset, v.clone()));
            }
        }
        Parsed::Ok(_) => {}
        Parsed::Bad(reason) => scan.issues.push(ReadIssue::BadRecord { offset, reason }),
        Parsed::Panicked(message) => {
            scan.issues.push(ReadIssue::ContainedPanic { offset, message })
        }
    }
}

/// The format version of the file; newer than ours is an error.
fn check_versions(name: &str, scan: &Scan) -> Result<Option<u32>, ReadError> {
    let mut found = None;
    for (offset, text) in &scan.versions {
        let version: u32 = text.trim().parse().map_err(|_| ReadError::Damaged {
            path: name.to_string(),
            offset: *offset,
            reason: format!("format_version {text:?} is not a number"),
        })?;
        if version > FORMAT_VERSION {
            return Err(ReadError::UnsupportedVersion {
                path: name.to_string(),
                offset: *offset,
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        found = Some(version);
    }
    Ok(found)
}

/// Resolve channels, decode JSON, check order, sort.
fn decode(
    name: &str,
    scan: &Scan,
    issues: &mut Vec<ReadIssue>,
) -> Result<Vec<TimedRecord>, ReadError> {
    let mut unknown: BTreeMap<u16, (Option<String>, usize, String)> = BTreeMap::new();
    let mut previous: [Option<u64>; Topic::ALL.len()] = [None; Topic::ALL.len()];
    let mut decoded: Vec<(u64, Topic, u32, usize, LogRecord)> = Vec::new();
    for (file_order, m) in scan.messages.iter().enumerate() {
        let channel = scan.channels.get(&m.channel_id);
        let topic = match channel {
            None => Err((None, "no channel record".to_string())),
            Some(c) => match Topic::from_name(&c.topic) {
                None => Err((Some(c.topic.clone()), "not an agvtool topic".to_string())),
                Some(_) if c.encoding != "json" => Err((
                    Some(c.topic.clone()),
                    format!("message encoding {:?}, not json", c.encoding),
                )),
                Some(t) => Ok(t),
            },
        };
        let topic = match topic {
            Ok(t) => t,
            Err((topic, reason)) => {
                unknown.entry(m.channel_id).or_insert((topic, 0, reason)).1 += 1;
                continue;
            }
        };
        if let Some(previous_ns) = previous[topic.index()]
            && m.log_time_ns < previous_ns
        {
            issues.push(ReadIssue::OutOfOrder {
                topic: topic.name(),
                log_time_ns: m.log_time_ns,
                previous_ns,
            });
        }
        previous[topic.index()] = Some(m.log_time_ns);
        match contained(|| LogRecord::from_json(topic, &m.data)) {
            Ok(Ok(record)) => {
                if let LogRecord::Vehicle(v) = &record
                    && v.format_version > FORMAT_VERSION
                {
                    return Err(ReadError::UnsupportedVersion {
                        path: name.to_string(),
                        offset: m.offset,
                        found: v.format_version,
                        supported: FORMAT_VERSION,
                    });
                }
                if let Some(stamp_ns) = record.stamp_ns()
                    && stamp_ns != m.log_time_ns
                {
                    issues.push(ReadIssue::StampMismatch {
                        topic: topic.name(),
                        log_time_ns: m.log_time_ns,
                        stamp_ns,
                    });
                }
                decoded.push((m.log_time_ns, topic, m.sequence, file_order, record));
            }
            Ok(Err(e)) => issues.push(ReadIssue::UndecodableMessage {
                topic: topic.name().to_string(),
                log_time_ns: m.log_time_ns,
                offset: m.offset,
                reason: e.to_string(),
            }),
            Err(message) => issues.push(ReadIssue::ContainedPanic { offset: m.offset, message }),
        }
    }
    for (channel_id, (topic, messages, reason)) in unknown {
        issues.push(ReadIssue::UnknownChannel { channel_id, topic, messages, reason });
    }
    for required in Topic::REQUIRED {
        if !decoded.iter().any(|d| d.1 == required) {
            issues.push(ReadIssue::MissingChannel { topic: required.name() });
        }
    }
    decoded.sort_by_key(|d| (d.0, d.1, d.2, d.3));
    Ok(decoded
        .into_iter()
        .map(|(log_time_ns, _, _, _, record)| TimedRecord { log_time_ns, record })
        .collect())
}
