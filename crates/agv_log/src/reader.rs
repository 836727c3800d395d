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

use crate::FORMAT_VERSION;
use crate::records::{LogRecord, TimedRecord, Topic};
use crate::report::{ReadError, ReadIssue, ReadPath, ReadReport};
use crate::scan::{Scan, Scanner, contained, panic_message};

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

/// The decoded records of a log and the report.
#[derive(Debug, Clone, PartialEq)]
pub struct LogContents {
    /// Sorted by (log time, channel order, sequence).
    pub records: Vec<TimedRecord>,
    pub report: ReadReport,
    /// The file's MCAP metadata records by name (the first of a name wins),
    /// e.g. [`crate::METADATA_IMPORT`]; empty for a file that has none.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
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
                Err(source) => return Err(ReadError::NoSummary { path: name.to_string(), source }),
            },
            ReadMode::Auto => match scanner.indexed() {
                Err(e) => {
                    let mut scan = scanner.linear();
                    scan.issues.insert(0, ReadIssue::SummaryUnusable { reason: e.to_string() });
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
        let mut metadata = BTreeMap::new();
        for (name, entries) in &scan.metadata {
            metadata.entry(name.clone()).or_insert_with(|| entries.clone());
        }
        Ok(LogContents {
            metadata,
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
                let record = match record {
                    LogRecord::Vehicle(v) => LogRecord::Vehicle(Box::new((*v).upgraded())),
                    other => other,
                };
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
            Err(panic) => {
                issues.push(ReadIssue::ContainedPanic { offset: m.offset, message: panic.message })
            }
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
