//! [`LogWriter`]: typed records into one MCAP file, atomically.
//!
//! Invariants: the file appears at its final path only after a successful
//! [`LogWriter::finish`] (written through [`agv_fs::AtomicFile`]: a
//! temporary `.<name>.<random>.tmp` in the same directory, synced, then
//! renamed; dropping the writer unfinished removes it), so the path holds
//! either its old content or the complete new log; the bytes are a pure
//! function of the records written (no wall-clock time, fixed channel ids
//! and order); within a channel, log times never decrease.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use agv_fs::{AtomicError, AtomicFile};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use crate::records::{LogRecord, Topic};
use crate::{FORMAT_VERSION, METADATA_FORMAT, METADATA_VEHICLE, PROFILE, schema};

/// Target size of an uncompressed chunk.
const CHUNK_SIZE_BYTES: u64 = 1 << 20;

/// Errors of [`LogWriter`].
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// Creating, syncing or renaming the file into place failed.
    #[error(transparent)]
    Atomic(#[from] AtomicError),
    /// The writer was used after an earlier failure of [`LogWriter::finish`]'s
    /// MCAP step (cannot happen through the public API).
    #[error("{path}: the log writer is already closed")]
    Closed { path: PathBuf },
    #[error("{path}: MCAP writer: {source}")]
    Mcap { path: PathBuf, source: mcap::McapError },
    /// The record cannot be encoded so that it decodes again (e.g. a NaN,
    /// which JSON has no number for).
    #[error("{path}: {topic} record at log time {log_time_ns} ns cannot be encoded: {source}")]
    Unencodable { path: PathBuf, topic: &'static str, log_time_ns: u64, source: serde_json::Error },
    /// A stamped record written at a log time other than its stamp.
    #[error("{path}: {topic} record stamped {stamp_ns} ns written at log time {log_time_ns} ns")]
    StampMismatch { path: PathBuf, topic: &'static str, log_time_ns: u64, stamp_ns: u64 },
    /// [`LogWriter::write_metadata`] was given a name the writer keeps.
    #[error("{path}: metadata name {name:?} is reserved for the writer")]
    ReservedMetadata { path: PathBuf, name: String },
    /// Log time went backwards within a channel.
    #[error("{path}: {topic}: log time {log_time_ns} ns is before the previous {previous_ns} ns")]
    OutOfOrder { path: PathBuf, topic: &'static str, log_time_ns: u64, previous_ns: u64 },
}

/// What a finished log holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteSummary {
    pub path: PathBuf,
    pub message_count: u64,
    pub chunk_count: u32,
}

/// Writes one run's log. Create it, [`write`](Self::write) records, then
/// [`finish`](Self::finish); dropping it unfinished removes the partial file.
pub struct LogWriter {
    path: PathBuf,
    partial_path: PathBuf,
    inner: Option<Writer<BufWriter<AtomicFile>>>,
    channel_ids: [u16; Topic::ALL.len()],
    next_sequence: [u32; Topic::ALL.len()],
    last_time_ns: [Option<u64>; Topic::ALL.len()],
}

impl std::fmt::Debug for LogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter").field("path", &self.path).finish_non_exhaustive()
    }
}

impl LogWriter {
    /// Start a log that will appear at `path` on [`finish`](Self::finish).
    /// Writes the header (profile `agvtool`), the format metadata record
    /// and the schema and channel records of every topic (fixed ids 1..=8
    /// in [`Topic::ALL`] order).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, WriteError> {
        Self::create_with_chunk_size(path, CHUNK_SIZE_BYTES)
    }

    /// As [`create`](Self::create), with a target uncompressed chunk size
    /// (default 1 MiB; small values give many chunks, e.g. for tests).
    pub fn create_with_chunk_size(
        path: impl AsRef<Path>,
        chunk_size_bytes: u64,
    ) -> Result<Self, WriteError> {
        let path = path.as_ref().to_path_buf();
        let file = AtomicFile::create(&path)?;
        let partial_path = file.temp_path().to_path_buf();
        let mut this = Self {
            path,
            partial_path,
            inner: None,
            channel_ids: [0; Topic::ALL.len()],
            next_sequence: [0; Topic::ALL.len()],
            last_time_ns: [None; Topic::ALL.len()],
        };
        let options = WriteOptions::new()
            .profile(PROFILE)
            .library(format!("agv_log {} (mcap-rs 0.26)", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(chunk_size_bytes));
        let mut writer = options.create(BufWriter::new(file)).map_err(|e| this.mcap_err(e))?;
        let format = Metadata {
            name: METADATA_FORMAT.to_string(),
            metadata: BTreeMap::from([
                ("format_version".to_string(), FORMAT_VERSION.to_string()),
                ("profile".to_string(), PROFILE.to_string()),
            ]),
        };
        writer.write_metadata(&format).map_err(|e| this.mcap_err(e))?;
        for topic in Topic::ALL {
            let schema_id = writer
                .add_schema(topic.schema_name(), "jsonschema", &schema::schema_bytes(topic))
                .map_err(|e| this.mcap_err(e))?;
            let id = writer
                .add_channel(schema_id, topic.name(), "json", &BTreeMap::new())
                .map_err(|e| this.mcap_err(e))?;
            this.channel_ids[topic.index()] = id;
        }
        this.inner = Some(writer);
        Ok(this)
    }

    fn mcap_err(&self, source: mcap::McapError) -> WriteError {
        WriteError::Mcap { path: self.partial_path.clone(), source }
    }

    /// Write a record at its own stamp; static descriptions (vehicle,
    /// commands, boards) without a stamp are written at log time 0.
    pub fn write(&mut self, record: &LogRecord) -> Result<(), WriteError> {
        self.write_at(record.stamp_ns().unwrap_or(0), record)
    }

    /// Write a record at an explicit log time (ns), which must equal the
    /// record's stamp if it has one. A vehicle record is also stored as the
    /// MCAP metadata record `agvtool.vehicle`.
    pub fn write_at(&mut self, log_time_ns: u64, record: &LogRecord) -> Result<(), WriteError> {
        let topic = record.topic();
        if let Some(stamp_ns) = record.stamp_ns()
            && stamp_ns != log_time_ns
        {
            return Err(WriteError::StampMismatch {
                path: self.path.clone(),
                topic: topic.name(),
                log_time_ns,
                stamp_ns,
            });
        }
        let unencodable = |source| WriteError::Unencodable {
            path: self.path.clone(),
            topic: topic.name(),
            log_time_ns,
            source,
        };
        if let Some(previous_ns) = self.last_time_ns[topic.index()]
            && log_time_ns < previous_ns
        {
            return Err(WriteError::OutOfOrder {
                path: self.path.clone(),
                topic: topic.name(),
                log_time_ns,
                previous_ns,
            });
        }
        let data = record.to_json().map_err(unencodable)?;
        // JSON has no NaN or infinity (serde_json writes null): refuse a
        // message that would not decode back rather than log garbage.
        LogRecord::from_json(topic, &data).map_err(unencodable)?;
        let header = MessageHeader {
            channel_id: self.channel_ids[topic.index()],
            sequence: self.next_sequence[topic.index()],
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let metadata = match record {
            LogRecord::Vehicle(_) => Some(Metadata {
                name: METADATA_VEHICLE.to_string(),
                metadata: BTreeMap::from([
                    ("format_version".to_string(), FORMAT_VERSION.to_string()),
                    ("vehicle_record".to_string(), String::from_utf8_lossy(&data).into_owned()),
                ]),
            }),
            _ => None,
        };
        let partial = self.partial_path.clone();
        let Some(writer) = self.inner.as_mut() else {
            return Err(WriteError::Closed { path: self.path.clone() });
        };
        let mcap_err = |source| WriteError::Mcap { path: partial.clone(), source };
        if let Some(m) = metadata {
            writer.write_metadata(&m).map_err(mcap_err)?;
        }
        writer.write_to_known_channel(&header, &data).map_err(mcap_err)?;
        self.next_sequence[topic.index()] = header.sequence.wrapping_add(1);
        self.last_time_ns[topic.index()] = Some(log_time_ns);
        Ok(())
    }

    /// Write a named MCAP metadata record (e.g. [`crate::METADATA_IMPORT`]).
    /// The names the writer keeps for itself (`agvtool.format`,
    /// `agvtool.vehicle`) are refused.
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), WriteError> {
        if name == METADATA_FORMAT || name == METADATA_VEHICLE {
            return Err(WriteError::ReservedMetadata {
                path: self.path.clone(),
                name: name.into(),
            });
        }
        let partial = self.partial_path.clone();
        let Some(writer) = self.inner.as_mut() else {
            return Err(WriteError::Closed { path: self.path.clone() });
        };
        writer
            .write_metadata(&Metadata { name: name.to_string(), metadata: entries })
            .map_err(|source| WriteError::Mcap { path: partial, source })
    }

    /// Write the summary and footer, sync, and rename the file into place.
    pub fn finish(mut self) -> Result<WriteSummary, WriteError> {
        let partial = self.partial_path.clone();
        let io_err = |source| WriteError::Io { path: partial.clone(), source };
        let Some(mut writer) = self.inner.take() else {
            return Err(WriteError::Closed { path: self.path.clone() });
        };
        let summary =
            writer.finish().map_err(|source| WriteError::Mcap { path: partial.clone(), source })?;
        let mut buffered = writer.into_inner();
        buffered.flush().map_err(io_err)?;
        let file = buffered.into_inner().map_err(|e| io_err(e.into_error()))?;
        file.commit()?;
        let stats = summary.stats.unwrap_or_default();
        Ok(WriteSummary {
            path: self.path.clone(),
            message_count: stats.message_count,
            chunk_count: stats.chunk_count,
        })
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        // Unfinished: dropping the writer drops its `AtomicFile`, which
        // removes the temporary file; the target is untouched.
        drop(self.inner.take());
    }
}
