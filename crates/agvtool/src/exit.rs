//! Exit codes, in one place. Commands return `anyhow::Result<Outcome>`;
//! errors that carry an [`Invalid`] marker exit with code 3, others with 1;
//! a replay that differs from its log exits with 4.

use std::process::ExitCode;

/// What a successful command run concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything fine.
    Ok,
    /// A replay differed from the log's on-board state (already reported).
    Differs,
}

/// Marker error: the input broke a rule (queue, config, table). The
/// message is the rule; context says where.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Invalid(pub String);

pub const OK: u8 = 0;
pub const ERROR: u8 = 1;
pub const INVALID: u8 = 3;
pub const DIFFERS: u8 = 4;

/// Print an error chain to stderr and map it to an exit code.
pub fn report(result: anyhow::Result<Outcome>) -> ExitCode {
    match result {
        Ok(Outcome::Ok) => ExitCode::from(OK),
        Ok(Outcome::Differs) => ExitCode::from(DIFFERS),
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            if err.chain().any(|c| c.is::<Invalid>()) {
                ExitCode::from(INVALID)
            } else {
                ExitCode::from(ERROR)
            }
        }
    }
}
