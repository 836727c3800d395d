//! `agvtool import`: a raw run directory from a rig (docs/raw-format.md)
//! into an agvtool log, with the loss report on stdout, in `--json` and in
//! the log's `agvtool.import` metadata. The log is written atomically: on
//! any error there is no output file.

use std::path::PathBuf;

use agv_import::{ImportOptions, import};
use anyhow::{Context, Result};
use clap::Args;

use crate::exit::{ArgError, Outcome};
use crate::io::write_json;

#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The run directory: encoders.csv, queue.txt and optionally
    /// sonar.csv, wheels.csv, truth.csv, vehicle.toml, boards.toml, run.toml.
    pub run_dir: PathBuf,
    /// Output log (MCAP), written atomically.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Skip and count malformed and invalid lines instead of refusing them.
    #[arg(long)]
    pub lenient: bool,
    /// Write the import report as JSON to FILE (`-` for stdout).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// How late (seconds of log time) a line may come and still be put in
    /// order; later ones are refused (or, with --lenient, skipped).
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
    pub reorder_window: f64,
}

pub fn run(args: ImportArgs) -> Result<Outcome> {
    if !(args.reorder_window.is_finite() && args.reorder_window >= 0.0) {
        return Err(
            ArgError::NotSeconds { flag: "--reorder-window", value: args.reorder_window }.into()
        );
    }
    let options = ImportOptions {
        lenient: args.lenient,
        reorder_window_ns: (args.reorder_window * 1e9).round() as u64,
        ..ImportOptions::default()
    };
    let imported = import(&args.run_dir, &args.output, &options)
        .with_context(|| format!("importing {}", args.run_dir.display()))?;
    print!("{}", imported.report);
    println!(
        "wrote {} messages to {}",
        imported.written.message_count,
        imported.written.path.display()
    );
    if let Some(path) = &args.json {
        write_json(path, &imported.report)?;
    }
    Ok(Outcome::Ok)
}
