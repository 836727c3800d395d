//! Why an import or a raw write fails. Every error about a file's content
//! names the file, the line (1-based) and, where there is one, the column
//! by its canonical name, and says what is wrong.

use std::path::PathBuf;

/// What is wrong with one line of a CSV file (also the kind of a skipped
/// line in the report).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum IssueKind {
    /// Not parseable: wrong number of fields, not a number, unknown sensor.
    Malformed,
    /// NaN or infinity.
    NotFinite,
    /// A negative time, counter or time of flight.
    Negative,
    /// Beyond what the hardware can hold (a counter over its width, a time
    /// of flight beyond a transmit interval).
    OutOfRange,
    /// A counter change no wheel could make in the time since the
    /// previous tick.
    ImpossibleJump,
    /// Two different lines at one time (for the same sensor).
    Conflict,
    /// A time before `[time] origin` (or moved there by the truth offset).
    BeforeOrigin,
    /// Earlier than the reordering window allows.
    OutOfWindow,
}

impl IssueKind {
    /// True for syntax problems (counted as malformed), false for values.
    pub fn is_malformed(self) -> bool {
        self == IssueKind::Malformed
    }

    pub fn name(self) -> &'static str {
        match self {
            IssueKind::Malformed => "malformed",
            IssueKind::NotFinite => "not finite",
            IssueKind::Negative => "negative",
            IssueKind::OutOfRange => "out of range",
            IssueKind::ImpossibleJump => "impossible counter jump",
            IssueKind::Conflict => "conflicting lines",
            IssueKind::BeforeOrigin => "before the time origin",
            IssueKind::OutOfWindow => "out of the reordering window",
        }
    }
}

impl std::fmt::Display for IssueKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Errors of [`crate::import`] and [`crate::RawReader`].
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A required file of the run directory is absent.
    #[error("{path}: missing (a run directory needs encoders.csv and queue.txt)")]
    Missing { path: PathBuf },
    /// A line of a CSV file is refused (without `--lenient`, or a problem
    /// leniency does not cover).
    #[error("{path}:{line}{}: {kind}: {problem}", column.as_ref().map(|c| format!(" column {c}")).unwrap_or_default())]
    Line { path: PathBuf, line: u64, column: Option<String>, kind: IssueKind, problem: String },
    /// The header line lacks a column, or there is none.
    #[error("{path}:{line}: header: {problem}")]
    Header { path: PathBuf, line: u64, problem: String },
    /// `run.toml` is malformed or has a bad value.
    #[error("{path}:{line}: {key}: {problem}")]
    RunToml { path: PathBuf, line: usize, key: String, problem: String },
    #[error(transparent)]
    Vehicle(#[from] agv_types::config::ConfigError),
    #[error(transparent)]
    Boards(#[from] agv_types::board::BoardMapError),
    #[error(transparent)]
    Calibration(#[from] agv_types::calibration::CalibrationSetError),
    /// The queue does not parse, breaks a rule of §6.7, or a board is in
    /// the way (the core's one set-up path refused it).
    #[error(transparent)]
    Prepare(#[from] agv_guidance::prepare::PrepareError),
    /// The encoder file holds no tick: there is no frame to replay.
    #[error("{path}: no encoder tick (a log needs at least one)")]
    NoTicks { path: PathBuf },
    #[error(transparent)]
    Write(#[from] agv_log::WriteError),
}

impl ImportError {
    /// True for failures to read or write files (a missing file included,
    /// as for a missing log) rather than of the input's content.
    pub fn is_io(&self) -> bool {
        matches!(self, ImportError::Io { .. } | ImportError::Missing { .. } | ImportError::Write(_))
    }
}

/// Errors of [`crate::RawWriter`].
#[derive(Debug, thiserror::Error)]
pub enum RawWriteError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Atomic(#[from] agv_fs::AtomicError),
    /// A description would not read back as it is (the raw format could
    /// not hold it exactly).
    #[error("{path}: {what} would not read back exactly")]
    NotExact { path: PathBuf, what: String },
    /// A value the CSV format cannot carry (NaN, infinity).
    #[error("{path}: {what} at {stamp_ns} ns is not finite")]
    NotFinite { path: PathBuf, what: &'static str, stamp_ns: u64 },
    /// A description record came twice, or a required one never came.
    #[error("{path}: {problem}")]
    Records { path: PathBuf, problem: String },
}
