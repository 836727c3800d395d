//! `agvtool`: the command-line front end. It wires the library crates
//! together, adds context to their typed errors (anyhow) and maps outcomes
//! to exit codes in one place ([`exit`]).

mod cmd;
mod exit;
mod io;
mod load;
mod plots;
mod progress;

use clap::{Parser, Subcommand};

const EXAMPLES: &str = "\
Examples:
  agvtool replay data/sample-8.10.3.mcap
  agvtool replay data/sample-8.10.3.mcap --save run.rrd --out frames.parquet
  agvtool replay data/sample-8.10.3.mcap --spawn --realtime 2
  agvtool replay data/sample-8.10.3.mcap --set sonar.filter_alpha=0.3 --json summary.json
  agvtool simulate data/scenarios/section-8.10.3-complex.toml -o run.mcap --seed 7
  agvtool simulate data/scenarios/section-8.10.1-corrected.toml --seeds 1..100 -o runs/
  agvtool validate runs/ --gate data/validation/gate.toml --json report.json
  agvtool info run.mcap
  agvtool import data/raw/section-8.10.1 -o rig.mcap --json report.json
  agvtool queue check data/queues/section-8.10.3-complex.txt --boards data/boards/section-8.10.3.toml
  agvtool config show > vehicle.toml
  agvtool analyze --k-l 0.2 --k-pd 0.823 --tables
  agvtool plan data/routes/two-corners.toml -o route.txt
  agvtool tune runs/ -o tuned.toml --bands
  agvtool tune runs/ -o tuned.toml --umbmark

Exit codes:
  0  success
  1  error (unreadable or corrupt input, I/O failure)
  2  usage error
  3  input is invalid (a queue, configuration, scenario or table broke a rule)
  4  replay differs from the on-board state recorded in the log
  5  validate: a gate failed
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
    /// Replay a log frame by frame through the guidance core.
    Replay(cmd::replay::ReplayArgs),
    /// Run a scenario in closed loop on the simulated rig; write its log.
    Simulate(cmd::simulate::SimulateArgs),
    /// Show what a log holds.
    Info(cmd::info::InfoArgs),
    /// Import a raw run directory from a rig (docs/raw-format.md) into a log.
    Import(cmd::import::ImportArgs),
    /// Throughput figures measured on this machine.
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Command queues in the thesis' text format (§5.2, §6.7).
    #[command(subcommand)]
    Queue(cmd::queue::QueueCommand),
    /// Vehicle configuration files (TOML).
    #[command(subcommand)]
    Config(cmd::config::ConfigCommand),
    /// Fit sonar calibration tables from characterisation logs (§4.6.3, §8.6).
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Score the core's claims (notch fixes, §8.9 intervals, error bands)
    /// against ground truth, variant against variant.
    Validate(cmd::validate::ValidateArgs),
    /// The chapter-7 design figures of control constants (poles, rise
    /// time, curve offset) and Tables 7.1 and 7.2, printed beside ours.
    Analyze(cmd::analyze::AnalyzeArgs),
    /// Plan a route of right-angled corners into a command queue (§6.8,
    /// appendix 3), checked like `queue check`.
    Plan(cmd::plan::PlanArgs),
    /// Calibrate the odometry (E_d, E_b, k) from logs with ground truth or
    /// UMBmark squares, and with --bands the band constants α/β; write a
    /// vehicle-configuration patch.
    Tune(cmd::tune::TuneArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Replay(a) => cmd::replay::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Info(a) => cmd::info::run(a),
        Command::Import(a) => cmd::import::run(a),
        Command::Bench(c) => cmd::bench::run(c),
        Command::Queue(c) => cmd::queue::run(c),
        Command::Config(c) => cmd::config::run(c),
        Command::Calibrate(c) => cmd::calibrate::run(c),
        Command::Validate(a) => cmd::validate::run(a),
        Command::Analyze(a) => cmd::analyze::run(a),
        Command::Plan(a) => cmd::plan::run(a),
        Command::Tune(a) => cmd::tune::run(a),
    };
    exit::report(result)
}
