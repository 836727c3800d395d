//! Raw rig run directories ↔ agvtool logs (`agvtool import`,
//! `agvtool simulate --raw`). The format is docs/raw-format.md: CSV files
//! of what the controller's interrupt routines see (encoder counters at
//! each control tick, a time of flight or none per sonar transmit, the
//! stepper rates sent, external truth), the queue in the thesis' text
//! format (§6.2), the vehicle and boards in the TOML agvtool reads
//! everywhere, and `run.toml` with the `/agv/run` record's keys.
//!
//! * [`import`] / [`RawReader`]: streaming (line by line; memory bounded
//!   by a reordering window, [`ImportOptions`]), the header records made
//!   through the core's one set-up path (`agv_guidance::prepare`), the log
//!   written atomically by `agv_log::LogWriter`; everything done to the
//!   data goes in the [`ImportReport`], which is also stored in the log
//!   ([`METADATA_IMPORT`]).
//! * [`RawWriter`]: records to a raw directory, written atomically
//!   (`agv_fs::AtomicDir`), reading back as the records given.
//!
//! Invariants: no panic on any input (library code denies
//! `unwrap`/`expect`/`panic!`); every refusal is an [`ImportError`] naming
//! the file, the line and the column; an import either writes the complete
//! log or nothing; the round trip records → [`RawWriter`] → [`import`]
//! gives back the rig's records (header, encoders, sonar, wheels, truth)
//! unchanged (tested in `tests/suite.rs` and the CLI test).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod csv;
mod error;
pub mod mutation;
mod reader;
mod report;
mod run;
mod stream;
mod writer;

use std::collections::BTreeMap;

pub use agv_log::METADATA_IMPORT;
pub use error::{ImportError, IssueKind, RawWriteError};
pub use reader::{
    DEFAULT_GAP_FACTOR, DEFAULT_WHEEL_SPEED_FACTOR, ImportOptions, Imported, RawReader, import,
};
pub use report::{
    EXAMPLES, EncoderReport, Examples, FileReport, Gap, Gaps, ImportReport, Jitter, LineNote,
};
pub use run::{CalibrationSpec, Checks, Columns, RunToml, TimeSpec, TimeUnit};
pub use writer::{CALIBRATION_DIR, RawWriteSummary, RawWriter};

pub const ENCODERS_FILE: &str = "encoders.csv";
pub const SONAR_FILE: &str = "sonar.csv";
pub const QUEUE_FILE: &str = "queue.txt";
pub const VEHICLE_FILE: &str = "vehicle.toml";
pub const BOARDS_FILE: &str = "boards.toml";
pub const RUN_FILE: &str = "run.toml";
pub const WHEELS_FILE: &str = "wheels.csv";
pub const TRUTH_FILE: &str = "truth.csv";

/// Keys of the `agvtool.import` metadata record.
pub const KEY_RAW_DIR: &str = "raw_dir";
pub const KEY_SUMMARY: &str = "summary";
pub const KEY_REPORT: &str = "report";

/// The `agvtool.import` metadata entries of a report: the raw directory,
/// a one-line summary and the whole report as JSON.
pub fn metadata(report: &ImportReport) -> BTreeMap<String, String> {
    let json = serde_json::to_string(report)
        .unwrap_or_else(|e| format!("{{\"error\": \"report not serialisable: {e}\"}}"));
    BTreeMap::from([
        (KEY_RAW_DIR.to_string(), report.raw_dir.clone()),
        (KEY_SUMMARY.to_string(), report.one_line()),
        (KEY_REPORT.to_string(), json),
    ])
}

/// The report stored in a log's `agvtool.import` metadata, if it reads.
pub fn report_from_metadata(entries: &BTreeMap<String, String>) -> Option<ImportReport> {
    serde_json::from_str(entries.get(KEY_REPORT)?).ok()
}
