//! MCAP run logs of agvtool — the only crate that knows MCAP.
//!
//! One MCAP file per run (format in `docs/log-format.md`): `json` message
//! encoding with `jsonschema` schemas so any MCAP tool decodes the messages
//! without this crate, zstd-compressed chunks, summary with chunk and
//! message indexes, `log_time` in nanoseconds from the start of the run.
//!
//! * [`LogWriter`] writes typed [`LogRecord`]s to a temporary file next to
//!   the target and renames it into place on [`LogWriter::finish`], so a good
//!   file is never half-overwritten. Output is a pure function of the
//!   records written: no wall-clock time goes into the file.
//! * [`LogReader`] streams a file that may be damaged ([`RecordStream`]:
//!   a chunk at a time, memory bounded by the chunk size and a reordering
//!   window, not by the file). Invariants: it never
//!   panics or aborts on file contents (every length is bounded by the bytes
//!   actually present before anything is allocated or parsed, chunk CRCs are
//!   checked, dependency panics are contained); recoverable damage is skipped
//!   and listed in a [`ReadReport`]; unrecoverable damage is a [`ReadError`]
//!   naming the file and byte offset. Records come back in log-time order
//!   (ties broken by channel order, then sequence), with the file's named
//!   metadata records ([`LogContents::metadata`]).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod baseline;
mod frames;
mod layout;
pub mod mutation;
mod reader;
mod records;
mod report;
mod scan;
mod schema;
mod source;
pub mod stream;
mod writer;

pub use frames::{FrameAssembler, FrameAssembly, assemble_frames};
pub use layout::{FrameError, LayoutError};
pub use reader::{LogContents, LogReader, ReadMode, ReadOptions};
pub use records::{
    CalibrationRecord, CommandQueue, EchoTruth, LogRecord, NotchPassage, RigRecord, RunRecord,
    StampedWheels, TimedRecord, Topic, TruthSample, VehicleRecord,
};
pub use report::{ReadError, ReadIssue, ReadPath, ReadReport};
pub use scan::{Panicked, RecordError, SummaryError};
pub use stream::{RecordStream, StreamEnd};
pub use writer::{LogWriter, WriteError, WriteSummary};

/// Version of the log format (channels, schemas, metadata). Readers accept
/// files up to this version; see `docs/log-format.md` for the policy.
pub const FORMAT_VERSION: u32 = 6;

/// MCAP header profile of agvtool logs.
pub const PROFILE: &str = "agvtool";

/// Name of the MCAP metadata record holding the format version.
pub const METADATA_FORMAT: &str = "agvtool.format";

/// Name of the MCAP metadata record holding the vehicle configuration.
pub const METADATA_VEHICLE: &str = "agvtool.vehicle";

/// Name of the MCAP metadata record holding the provenance of an imported
/// log (`agvtool import`: the raw directory and the import report).
pub const METADATA_IMPORT: &str = "agvtool.import";
