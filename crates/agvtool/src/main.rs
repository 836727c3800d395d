//! `agvtool`: the command-line front end. It wires the library crates
//! together, adds context to their typed errors (anyhow) and maps outcomes
//! to exit codes in one place ([`exit`]).

mod cmd;
mod exit;
mod io;

use clap::{Parser, Subcommand};

const EXAMPLES: &str = "\
Examples:
  agvtool queue check data/queues/fig7_3_step.txt
  agvtool queue check data/queues/path_8_10_3.txt --boards data/boards/lab_8_10.toml
  agvtool config show > vehicle.toml
  agvtool config check vehicle.toml

Exit codes:
  0  success
  1  error (unreadable or corrupt input, I/O failure)
  2  usage error
  3  input is invalid (a queue, configuration or table broke a rule)
";

/// Low-level guidance toolkit for Pears' (1989) differential-drive AGV.
#[derive(Debug, Parser)]
#[command(name = "agvtool", version, about, long_about = None, after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Command queues in the thesis' text format (5.2, 6.7).
    #[command(subcommand)]
    Queue(cmd::queue::QueueCommand),
    /// Vehicle configuration files (TOML).
    #[command(subcommand)]
    Config(cmd::config::ConfigCommand),
    /// Fit sonar calibration tables from characterisation logs (4.6.3, 8.6).
    Calibrate(cmd::calibrate::CalibrateArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Queue(c) => cmd::queue::run(c),
        Command::Config(c) => cmd::config::run(c),
        Command::Calibrate(c) => cmd::calibrate::run(c),
    };
    exit::report(result)
}
