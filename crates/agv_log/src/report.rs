//! What a read reports: recoverable issues ([`ReadIssue`], collected in a
//! [`ReadReport`]) and unrecoverable failures ([`ReadError`]). Every issue
//! about file bytes carries the byte offset of the record concerned.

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
    /// A required channel ([`crate::Topic::REQUIRED`]) has no readable message.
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
    /// Messages that arrived after records up to `passed_ns` had been
    /// handed on (a chunk whose header misstates its times, or chunks
    /// overlapping by more than the reordering window): skipped.
    BeyondWindow { messages: usize, log_time_ns: u64, passed_ns: u64, window: usize },
}

impl ReadIssue {
    /// True for damage to the file's bytes (as opposed to content issues).
    pub(crate) fn is_damage(&self) -> bool {
        matches!(
            self,
            ReadIssue::BadChunk { .. }
                | ReadIssue::BadRecord { .. }
                | ReadIssue::Truncated { .. }
                | ReadIssue::ContainedPanic { .. }
        )
    }

    pub(crate) fn offset(&self) -> Option<u64> {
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
            ReadIssue::BeyondWindow { messages, log_time_ns, passed_ns, window } => write!(
                f,
                "{messages} message(s) skipped: they arrived after records up to {passed_ns} ns \
                 had been handed on (the first at {log_time_ns} ns); their order cannot be \
                 restored within the {window}-record reordering window"
            ),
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
    #[error("{path}: no usable summary: {source}")]
    NoSummary { path: String, source: crate::scan::SummaryError },
    /// A panic escaped every inner guard (a bug); contained here.
    #[error("{path}: reader panicked: {message}")]
    Panic { path: String, message: String },
}
