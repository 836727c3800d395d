//! One module per subcommand.

pub mod calibrate;
pub mod config;
pub mod queue;
