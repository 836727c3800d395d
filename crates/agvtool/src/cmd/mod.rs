//! One module per subcommand.

pub mod bench;
pub mod calibrate;
pub mod config;
pub mod import;
pub mod info;
pub mod queue;
pub mod replay;
pub mod simulate;
pub mod validate;
pub mod validate_report;
