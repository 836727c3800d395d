//! [`LogReader`]: a reader for logs that may be damaged.
//!
//! Invariants:
//! * No panic or abort on file contents. Every record is framed with its
//!   length checked against the bytes present ([`crate::source`],
//!   [`crate::layout`]), string lengths are checked before
//!   `mcap::parse_record` sees a body, chunks are decompressed through a
//!   bounded stream (never pre-allocated from the header) and checked
//!   against their size and CRC, and every call into a dependency runs
//!   under `catch_unwind`, so a panic there becomes a reported issue.
//!   (This needs the default `panic = "unwind"`.)
//! * Streaming: a file is read in place, a chunk at a time
//!   ([`RecordStream`]); memory is bounded by the chunk size and the
//!   reordering window, not by the file. [`LogReader::read_path`] is the
//!   same stream collected.
//! * Two paths: *indexed* (footer → summary → chunk indexes → chunks) and
//!   *linear* (the data section's records in file order). `Auto` walks the
//!   data section's framing (cheap: no decompression) and uses the index
//!   when the summary is usable and indexes every chunk the walk finds;
//!   otherwise it reads linearly, through the index past damage that stops
//!   the walk (see [`crate::stream`]).
//! * Recoverable damage (a bad chunk, an undecodable message, an unknown
//!   channel, a missing required channel, time going backwards, a
//!   truncated tail) is skipped and listed in the [`ReadReport`];
//!   unrecoverable damage is a [`ReadError`] naming the file and offset.
//! * Records come back sorted by (log time, channel order, sequence, file
//!   position): deterministic whatever the chunk layout.

use std::collections::BTreeMap;
use std::path::Path;

use crate::records::TimedRecord;
use crate::report::{ReadError, ReadReport};
use crate::source::FileSource;
use crate::stream::RecordStream;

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
    /// Files larger than this are refused.
    pub max_file_bytes: u64,
    /// A chunk claiming a larger size (compressed or not) is skipped as
    /// bad; also the limit of the summary section.
    pub max_chunk_bytes: u64,
    /// Most decoded records held while merging chunks into time order;
    /// beyond it records are handed on and a later, earlier one is
    /// skipped and reported ([`crate::ReadIssue::BeyondWindow`]).
    pub reorder_window: usize,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            mode: ReadMode::Auto,
            max_file_bytes: 1 << 40,
            max_chunk_bytes: 256 << 20,
            reorder_window: 1 << 18,
        }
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

    /// Open the file at `path` for streaming.
    pub fn open_path(&self, path: impl AsRef<Path>) -> Result<RecordStream<'static>, ReadError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let io = |source| ReadError::Io { path: name.clone(), source };
        let file = std::fs::File::open(path).map_err(io)?;
        let size = file.metadata().map_err(io)?.len();
        if size > self.options.max_file_bytes {
            return Err(ReadError::TooLarge {
                path: name,
                size,
                limit: self.options.max_file_bytes,
            });
        }
        let source = Box::new(FileSource::new(file, size));
        match crate::scan::contained(|| RecordStream::open(&name, source, &self.options)) {
            Ok(result) => result,
            Err(p) => Err(ReadError::Panic { path: name, message: p.message }),
        }
    }

    /// Stream a log held in memory; `name` names it in the report and
    /// errors.
    pub fn open_bytes<'a>(&self, name: &str, buf: &'a [u8]) -> Result<RecordStream<'a>, ReadError> {
        let open = || RecordStream::open(name, Box::new(buf), &self.options);
        match crate::scan::contained(open) {
            Ok(result) => result,
            Err(p) => Err(ReadError::Panic { path: name.to_string(), message: p.message }),
        }
    }

    /// Read the file at `path` whole.
    pub fn read_path(&self, path: impl AsRef<Path>) -> Result<LogContents, ReadError> {
        collect(self.open_path(path)?)
    }

    /// Read a log held in memory whole.
    pub fn read_bytes(&self, name: &str, buf: &[u8]) -> Result<LogContents, ReadError> {
        collect(self.open_bytes(name, buf)?)
    }
}

fn collect(mut stream: RecordStream<'_>) -> Result<LogContents, ReadError> {
    let mut records = Vec::new();
    for r in stream.by_ref() {
        records.push(r?);
    }
    let end = stream.finish()?;
    Ok(LogContents { records, report: end.report, metadata: end.metadata })
}
