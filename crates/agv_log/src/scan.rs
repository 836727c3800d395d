//! The two ways through a file: the indexed path (footer, summary, chunk
//! indexes) and the linear scan of the data section. Both frame records
//! with [`crate::layout`], parse them with `mcap::parse_record` under
//! `catch_unwind`, and collect raw messages and channels into a [`Scan`];
//! damage becomes a [`ReadIssue`] and the walk goes on where it can.

use std::collections::BTreeMap;
use std::io::Read;
use std::panic::{AssertUnwindSafe, catch_unwind};

use mcap::records::{ChunkIndex, MetadataIndex, Record, op};

use crate::METADATA_FORMAT;
use crate::PROFILE;
use crate::layout::{FRAME_LEN, FrameError, LayoutError, frame_at, prevalidate};
use crate::report::{ReadError, ReadIssue};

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
    NoFooter { offset: usize },
    #[error("summary offset overflows")]
    OffsetOverflow,
    #[error("file has no summary section")]
    NoSummarySection,
    #[error("summary offset {offset} outside the file")]
    OffsetOutside { offset: usize },
    #[error("summary CRC range")]
    CrcRange,
    #[error("summary CRC {computed:#010x} != stored {stored:#010x}")]
    Crc { computed: u32, stored: u32 },
    #[error("summary record at {at}: {source}")]
    RecordFrame { at: usize, source: FrameError },
    #[error("summary record at {at} overruns the footer")]
    RecordOverrun { at: usize },
    #[error("summary record at {at}: {source}")]
    BadRecord { at: usize, source: RecordError },
    #[error("summary has no chunk indexes (unchunked file?)")]
    NoChunkIndexes,
}

/// Why the record an index points at is not the one it should be.
#[derive(Debug, thiserror::Error)]
pub(crate) enum IndexedRecordError {
    #[error("offset overflows")]
    OffsetOverflow,
    #[error("data section")]
    DataSection,
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error("index points at opcode {found:#04x}, expected {expected:#04x}")]
    Opcode { found: u8, expected: u8 },
    #[error("record is {actual} bytes, index says {indexed}")]
    Length { actual: usize, indexed: u64 },
}

/// A message as found in the file, before decoding.
#[derive(Debug, Clone)]
pub(crate) struct RawMessage {
    pub(crate) channel_id: u16,
    pub(crate) sequence: u32,
    pub(crate) log_time_ns: u64,
    /// Offset of the top-level record (message or its chunk).
    pub(crate) offset: u64,
    pub(crate) data: Vec<u8>,
}

#[derive(Debug, Clone)]
pub(crate) struct ChannelInfo {
    pub(crate) topic: String,
    pub(crate) encoding: String,
}

/// What one path found.
#[derive(Debug, Default)]
pub(crate) struct Scan {
    pub(crate) messages: Vec<RawMessage>,
    pub(crate) channels: BTreeMap<u16, ChannelInfo>,
    /// (offset, value) of `format_version` metadata entries.
    pub(crate) versions: Vec<(u64, String)>,
    /// Every metadata record, in file order: (name, entries).
    pub(crate) metadata: Vec<(String, BTreeMap<String, String>)>,
    pub(crate) issues: Vec<ReadIssue>,
    /// Message count from the summary statistics (indexed path only).
    pub(crate) expected_messages: Option<u64>,
}

impl Scan {
    pub(crate) fn is_complete(&self) -> bool {
        self.issues.is_empty()
            && self.expected_messages.is_none_or(|n| n == self.messages.len() as u64)
    }
}

/// Outcome of parsing one record body.
enum Parsed<'a> {
    Ok(Record<'a>),
    Bad(RecordError),
    Panicked(Panicked),
}

fn parse(opcode: u8, body: &[u8]) -> Parsed<'_> {
    if let Err(e) = prevalidate(opcode, body) {
        return Parsed::Bad(e.into());
    }
    match contained(|| mcap::parse_record(opcode, body)) {
        Ok(Ok(record)) => Parsed::Ok(record),
        Ok(Err(e)) => Parsed::Bad(e.into()),
        Err(panic) => Parsed::Panicked(panic),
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

pub(crate) struct Scanner<'a> {
    pub(crate) buf: &'a [u8],
    pub(crate) max_chunk_bytes: u64,
}

impl Scanner<'_> {
    /// Check the header record right after the magic. A missing or
    /// unframeable header means "not MCAP"; a header whose body does not
    /// parse is reported and the file read on.
    pub(crate) fn header(&self, name: &str) -> Result<Option<ReadIssue>, ReadError> {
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
            Parsed::Bad(reason) => Ok(Some(ReadIssue::BadRecord {
                offset: at as u64,
                reason: format!("header: {reason}"),
            })),
            Parsed::Panicked(reason) => Ok(Some(ReadIssue::BadRecord {
                offset: at as u64,
                reason: format!("header: {reason}"),
            })),
        }
    }

    /// Every record of the data section in file order, up to the data end
    /// record (or the first framing error).
    pub(crate) fn linear(&self) -> Scan {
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
    fn summary(&self) -> Result<SummaryIndex, SummaryError> {
        let buf = self.buf;
        let magic = mcap::MAGIC.len();
        let footer_len = FRAME_LEN + 20;
        let footer_at = buf
            .len()
            .checked_sub(magic + footer_len)
            .filter(|&f| f >= magic)
            .ok_or(SummaryError::TooShort)?;
        if buf.get(buf.len() - magic..) != Some(mcap::MAGIC) {
            return Err(SummaryError::NoEndMagic);
        }
        let (rec, _) = frame_at(buf, footer_at).map_err(SummaryError::FooterFrame)?;
        let footer = match (rec.opcode, parse(rec.opcode, rec.body)) {
            (op::FOOTER, Parsed::Ok(Record::Footer(f))) => f,
            _ => return Err(SummaryError::NoFooter { offset: footer_at }),
        };
        let summary_start =
            usize::try_from(footer.summary_start).map_err(|_| SummaryError::OffsetOverflow)?;
        if summary_start == 0 {
            return Err(SummaryError::NoSummarySection);
        }
        if summary_start < magic || summary_start > footer_at {
            return Err(SummaryError::OffsetOutside { offset: summary_start });
        }
        if footer.summary_crc != 0 {
            // Spec: CRC of the summary section through the footer's
            // summary_offset_start field.
            let covered =
                buf.get(summary_start..footer_at + FRAME_LEN + 16).ok_or(SummaryError::CrcRange)?;
            let crc = crc32fast::hash(covered);
            if crc != footer.summary_crc {
                return Err(SummaryError::Crc { computed: crc, stored: footer.summary_crc });
            }
        }
        let mut index = SummaryIndex { data_end: summary_start, ..SummaryIndex::default() };
        let mut at = summary_start;
        while at < footer_at {
            let (rec, next) =
                frame_at(buf, at).map_err(|source| SummaryError::RecordFrame { at, source })?;
            if next > footer_at {
                return Err(SummaryError::RecordOverrun { at });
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
                    Parsed::Bad(source) => return Err(SummaryError::BadRecord { at, source }),
                    Parsed::Panicked(p) => {
                        return Err(SummaryError::BadRecord {
                            at,
                            source: RecordError::Panicked(p),
                        });
                    }
                }
            }
            at = next;
        }
        if index.chunk_indexes.is_empty() && index.expected_messages.is_some_and(|n| n > 0) {
            return Err(SummaryError::NoChunkIndexes);
        }
        index.chunk_indexes.sort_by_key(|ci| ci.chunk_start_offset);
        Ok(index)
    }

    /// Through the footer, summary and chunk indexes.
    pub(crate) fn indexed(&self) -> Result<Scan, SummaryError> {
        let index = self.summary()?;
        let mut scan = Scan {
            channels: index.channels,
            expected_messages: index.expected_messages,
            ..Scan::default()
        };
        for mi in &index.metadata_indexes {
            match self.record_at(mi.offset, mi.length, index.data_end, op::METADATA) {
                Ok(body) => top_level(mi.offset, op::METADATA, body, &mut scan),
                Err(e) => scan
                    .issues
                    .push(ReadIssue::BadRecord { offset: mi.offset, reason: e.to_string() }),
            }
        }
        for ci in &index.chunk_indexes {
            match self.record_at(ci.chunk_start_offset, ci.chunk_length, index.data_end, op::CHUNK)
            {
                Ok(body) => self.chunk(ci.chunk_start_offset, body, &mut scan),
                Err(e) => scan.issues.push(ReadIssue::BadChunk {
                    offset: ci.chunk_start_offset,
                    reason: e.to_string(),
                }),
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
    ) -> Result<&[u8], IndexedRecordError> {
        let at = usize::try_from(offset).map_err(|_| IndexedRecordError::OffsetOverflow)?;
        let region = self.buf.get(..data_end).ok_or(IndexedRecordError::DataSection)?;
        let (rec, next) = frame_at(region, at)?;
        if rec.opcode != opcode {
            return Err(IndexedRecordError::Opcode { found: rec.opcode, expected: opcode });
        }
        if (next - at) as u64 != length {
            return Err(IndexedRecordError::Length { actual: next - at, indexed: length });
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
            Parsed::Bad(e) => return scan.issues.push(bad(e.to_string())),
            Parsed::Panicked(p) => {
                return scan.issues.push(ReadIssue::ContainedPanic { offset, message: p.message });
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
            scan.metadata.push((m.name, m.metadata));
        }
        Parsed::Ok(_) => {}
        Parsed::Bad(e) => scan.issues.push(ReadIssue::BadRecord { offset, reason: e.to_string() }),
        Parsed::Panicked(p) => {
            scan.issues.push(ReadIssue::ContainedPanic { offset, message: p.message })
        }
    }
}
