//! Exit codes, in one place. Commands return `anyhow::Result<Outcome>`;
//! the code of an error comes from its *type*: [`code_of`] walks the
//! error chain from the outermost error in (context layers added with
//! anyhow are skipped) and the first error of a type listed in
//! [`class_of`] decides. Commands never mark errors by hand.
//!
//! | code | meaning | error types |
//! |---|---|---|
//! | 0 | success | — |
//! | 1 | error: unreadable or corrupt input, I/O failure | `ReadError`, `WriteError`, `AtomicError`, `TableError`, `io::Error`, `VizError`, `SinkError`, calibrate's `OutputError`, `ReportError`, `CalibrateError`, a manifest that cannot be read, `RawWriteError`, `ImportError` of I/O (`Io`, `Missing`, `Write`); any type not listed |
//! | 2 | usage error | `clap::Error` (clap itself exits with 2 on bad arguments) |
//! | 3 | invalid input: a queue, configuration, scenario, table or argument broke a rule | `ConfigError`, `QueueError`, `BoardMapError`, `CalibrationError`, `CalibrationSetError`, `ValidationError`, `BoardSearchError`, `ThresholdTableError`, `SetupError`, `OverrideError`, `VariantError`, `GateError`, `ReplayError` (but a sink failure), `PrepareError` (core and simulator), `RouteError`, `BandTuningError`, `ManifestError`, `DateError`, `TuneError`, `ImportError` (but I/O: a raw file's content, its header, run.toml), [`ArgError`] |
//! | 4 | replay differs from the on-board state recorded in the log | [`Outcome::Differs`] |
//! | 5 | a validation gate failed | [`Outcome::GateFailed`] |
//!
//! A new library error type that means "invalid input" gets a line in
//! [`class_of`]; unlisted types exit with 1.

use std::error::Error;
use std::path::PathBuf;
use std::process::ExitCode;

/// What a successful command run concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything fine.
    Ok,
    /// A replay differed from the log's on-board state (already reported).
    Differs,
    /// A validation gate failed (already reported).
    GateFailed,
}

/// Rules the CLI itself checks in its arguments and inputs (exit code 3).
#[derive(Debug, thiserror::Error)]
pub enum ArgError {
    #[error("{pattern}: no logs there (no such file, or no *.mcap in the directory or pattern)")]
    NoLogs { pattern: String },
    #[error("{pattern}: not a glob pattern: {detail}")]
    BadPattern { pattern: String, detail: String },
    #[error("{path}: not a validate --json report: {detail}")]
    BadBaseline { path: PathBuf, detail: String },
    #[error("--tolerance must be a positive number of metres, got {0}")]
    Tolerance(f64),
    #[error("--realtime needs --spawn, --connect or --save")]
    RealtimeWithoutViewer,
    #[error("{flag} {value}: must be a non-negative number of seconds")]
    NotSeconds { flag: &'static str, value: f64 },
    #[error("--speed must be a positive number of m/s, got {0}")]
    Speed(f64),
    #[error("--alpha must lie in (0, 1), got {0}")]
    Alpha(f64),
    #[error("--snap-cm and --snap-deg must be positive")]
    Snap,
    #[error("{queue}: the queue has no commands")]
    EmptyQueue { queue: String },
    #[error("{queue} with {boards}: {obstruction}")]
    Obstructed { queue: String, boards: PathBuf, obstruction: agv_guidance::clearance::Obstruction },
}

pub const OK: u8 = 0;
pub const ERROR: u8 = 1;
pub const USAGE: u8 = 2;
pub const INVALID: u8 = 3;
pub const DIFFERS: u8 = 4;
pub const GATE_FAILED: u8 = 5;

/// The exit code an error of this type decides, if its type is listed.
fn class_of(e: &(dyn Error + 'static)) -> Option<u8> {
    use agv_calibrate::manifest::LoadError;
    use agv_replay::ReplayError;

    macro_rules! any_of {
        ($($t:ty),+ $(,)?) => { $(e.is::<$t>())||+ };
    }
    if let Some(r) = e.downcast_ref::<ReplayError>() {
        return Some(match r {
            ReplayError::Sink(_) => ERROR,
            _ => INVALID,
        });
    }
    if let Some(i) = e.downcast_ref::<agv_import::ImportError>() {
        return Some(if i.is_io() { ERROR } else { INVALID });
    }
    if let Some(l) = e.downcast_ref::<LoadError>() {
        return Some(match l {
            LoadError::Io { .. } => ERROR,
            LoadError::Invalid(_) => INVALID,
        });
    }
    if any_of!(
        agv_types::config::ConfigError,
        agv_types::command::QueueError,
        agv_types::board::BoardMapError,
        agv_types::calibration::CalibrationError,
        agv_guidance::queue::ValidationError,
        agv_guidance::board_search::BoardSearchError,
        agv_types::calibration::CalibrationSetError,
        agv_types::calibration::ThresholdTableError,
        agv_guidance::prepare::PrepareError,
        agv_guidance::route::RouteError,
        crate::cmd::tune_bands::BandTuningError,
        agv_guidance::guidance::SetupError,
        agv_replay::OverrideError,
        agv_validate::VariantError,
        agv_validate::gate::GateError,
        agv_sim::closed_loop::PrepareError,
        agv_calibrate::ManifestError,
        agv_calibrate::DateError,
        agv_tune::TuneError,
        ArgError,
    ) {
        return Some(INVALID);
    }
    if e.is::<clap::Error>() {
        return Some(USAGE);
    }
    if any_of!(
        agv_log::ReadError,
        agv_log::WriteError,
        agv_fs::AtomicError,
        agv_table::TableError,
        std::io::Error,
        agv_viz::VizError,
        agv_replay::SinkError,
        agv_calibrate::CalibrateError,
        agv_calibrate::output::OutputError,
        agv_calibrate::report::ReportError,
        agv_import::RawWriteError,
    ) {
        return Some(ERROR);
    }
    None
}

/// The exit code of a failed command: that of the outermost error in the
/// chain whose type is listed, else [`ERROR`].
pub fn code_of(err: &anyhow::Error) -> u8 {
    err.chain().find_map(class_of).unwrap_or(ERROR)
}

/// Print an error chain to stderr and map the result to an exit code.
pub fn report(result: anyhow::Result<Outcome>) -> ExitCode {
    match result {
        Ok(Outcome::Ok) => ExitCode::from(OK),
        Ok(Outcome::Differs) => ExitCode::from(DIFFERS),
        Ok(Outcome::GateFailed) => ExitCode::from(GATE_FAILED),
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(code_of(&err))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn the_outermost_listed_type_decides_through_context() {
        let invalid = agv_types::VehicleConfig::from_toml_str("[geometry]\nx = 1\n", "v.toml")
            .map_err(anyhow::Error::new)
            .context("loading the vehicle")
            .unwrap_err();
        assert_eq!(code_of(&invalid), INVALID);
        let io = std::fs::read("/no/such/file").context("reading").unwrap_err();
        assert_eq!(code_of(&io), ERROR);
        assert_eq!(code_of(&anyhow::anyhow!("plain message")), ERROR);
        assert_eq!(code_of(&anyhow::Error::new(ArgError::Snap)), INVALID);
        let sink = agv_replay::ReplayError::Sink(agv_replay::SinkError::new("rerun", "gone"));
        assert_eq!(code_of(&anyhow::Error::new(sink)), ERROR);
    }
}
