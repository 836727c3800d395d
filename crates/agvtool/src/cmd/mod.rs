//! One module per subcommand.

pub mod analyze;
pub mod bench;
pub mod calibrate;
pub mod config;
pub mod import;
pub mod info;
pub mod plan;
pub mod queue;
pub mod replay;
pub mod replay_many;
pub mod simulate;
pub mod tune;
pub mod tune_bands;
pub mod tune_report;
pub mod validate;
pub mod validate_report;
