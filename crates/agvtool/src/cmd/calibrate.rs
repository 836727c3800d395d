//! `agvtool calibrate`: fit the sonar characterisation (thesis §4.6.3,
//! tables 4.1/4.2), its noise statistics (§4.6.5, §8.2) and the notch
//! gradient-threshold table (§8.6) from static tests and board passes,
//! and write them as a calibration set the core loads (see
//! `agv_calibrate::output`).
//!
//! Bad inputs are reported by file and the other logs still processed;
//! unless `--keep-going`, nothing is written when any input failed, so a
//! good set is never replaced by one missing logs by accident.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use agv_calibrate::grid::{DEFAULT_SNAP_ANGLE_RAD, DEFAULT_SNAP_DISTANCE_M, Grid};
use agv_calibrate::output::{SetMeta, date_from_inputs, write_set};
use agv_calibrate::tables::{compare, compare_csv};
use agv_calibrate::{CalibrateOptions, RunManifest, calibrate, load_inputs, manifest, report};
use agv_types::calibration::{MEAN_FILE, STD_FILE, SonarCharacterisation};
use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::exit::{ArgError, Outcome};
use crate::io::read_text;

const AFTER: &str = "\
Examples:
  agvtool calibrate sim/static_*.mcap -o calibration/sim2026 --compare calibration/pears1989
  agvtool calibrate rig/*.mcap --manifest rig/runs.toml -o calibration/rig --report report/
  agvtool calibrate static/*.mcap passes/*.mcap -o calibration/lab --date 2026-12-12

Static logs (the vehicle standing still) give one cell per sensor; simulator
logs take the set-point from /sim/truth and the board map, rig logs from the
--manifest (TOML: [[run]] log, distance_cm, angle_deg, optional sensors).
Moving logs with truth are board passes: per-echo cells and, with notches,
the gradient threshold table (gradient_threshold.csv).";

/// Fit sonar calibration tables from characterisation logs.
#[derive(Debug, Args)]
#[command(after_help = AFTER)]
pub struct CalibrateArgs {
    /// Static tests and board passes (MCAP).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The calibration set directory to write (atomically replaced).
    #[arg(short, long)]
    output: PathBuf,
    /// Run manifest giving the set-points of logs without truth.
    #[arg(long)]
    manifest: Option<PathBuf>,
    /// Name of the set (default: the output directory's name).
    #[arg(long)]
    name: Option<String>,
    /// Date of the tests, YYYY-MM-DD (default: the manifest's, else the
    /// latest modification date of the inputs; never the clock).
    #[arg(long)]
    date: Option<String>,
    /// Take the grid (distance × angle axes) from this set.
    #[arg(long, default_value = "calibration/pears1989")]
    grid: PathBuf,
    /// Snap tolerance in distance (cm).
    #[arg(long, default_value_t = DEFAULT_SNAP_DISTANCE_M * 100.0)]
    snap_cm: f64,
    /// Snap tolerance in angle (degrees).
    #[arg(long, default_value_t = DEFAULT_SNAP_ANGLE_RAD.to_degrees())]
    snap_deg: f64,
    /// Usable readings a cell needs (fewer: the cell is missing).
    #[arg(long, default_value_t = 100)]
    min_readings: usize,
    /// Filter constant α of eq. 4.5.
    #[arg(long, default_value_t = 0.2)]
    alpha: f64,
    /// Compare cell by cell with this set; also writes compare.csv.
    #[arg(long)]
    compare: Option<PathBuf>,
    /// Write report.md and PNG plots into this directory.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write the set even if some inputs failed.
    #[arg(long)]
    keep_going: bool,
}

fn load_set(dir: &Path) -> Result<SonarCharacterisation> {
    let mean = read_text(&dir.join(MEAN_FILE))?;
    let std = read_text(&dir.join(STD_FILE))?;
    Ok(SonarCharacterisation::from_csv_str(&mean, &std, &dir.display().to_string())?)
}

pub fn run(args: CalibrateArgs) -> Result<Outcome> {
    if let Some(d) = &args.date {
        manifest::check_date(d)?;
    }
    if !(args.alpha > 0.0 && args.alpha < 1.0) {
        return Err(ArgError::Alpha(args.alpha).into());
    }
    let grid_set = load_set(&args.grid).context("cannot load the --grid set")?;
    let grid = Grid::new(
        grid_set.distances_m().to_vec(),
        grid_set.angles_rad().to_vec(),
        args.snap_cm / 100.0,
        args.snap_deg.to_radians(),
    )
    .ok_or(ArgError::Snap)?;
    let run_manifest = match &args.manifest {
        Some(p) => Some(RunManifest::load(p)?),
        None => None,
    };
    let reference = match &args.compare {
        Some(dir) => Some(load_set(dir).context("cannot load the --compare set")?),
        None => None,
    };

    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(Some(args.logs.len() as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} logs {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let (inputs, failures) = load_inputs(&args.logs, run_manifest.as_ref(), |p| {
        bar.set_message(p.display().to_string());
        bar.inc(1);
    });
    bar.finish_and_clear();
    for f in &failures {
        eprintln!("error: {}", f.error);
    }
    if inputs.is_empty() {
        bail!("no usable log among {} input(s)", args.logs.len());
    }
    let options = CalibrateOptions {
        grid,
        fit: agv_calibrate::FitOptions {
            alpha: args.alpha,
            min_readings: args.min_readings,
            ..Default::default()
        },
        ..Default::default()
    };
    let cal = calibrate(&inputs, &options)?;

    let (date, date_source) = match (&args.date, run_manifest.as_ref().and_then(|m| m.date.clone()))
    {
        (Some(d), _) => (d.clone(), "option"),
        (None, Some(d)) => (d, "manifest"),
        (None, None) => {
            (date_from_inputs(&args.logs).unwrap_or_else(|| "unknown".into()), "input mtime")
        }
    };
    let name = args
        .name
        .clone()
        .or_else(|| args.output.file_name().map(|n| n.to_string_lossy().to_string()))
        .unwrap_or_else(|| "calibration".into());
    let meta = SetMeta {
        name,
        date,
        date_source: date_source.into(),
        tool_version: format!("agvtool {}", env!("CARGO_PKG_VERSION")),
    };
    let diffs = reference.as_ref().map(|r| compare(&cal.tables, r));
    if let (Some(diffs), Some(dir)) = (&diffs, &args.compare) {
        println!("cell-by-cell against {} (cm):", dir.display());
        println!(
            "{:>6} {:>6}  {:<15} {:>9} {:>9} {:>8} {:>8} {:>8} {:>6}",
            "d", "angle", "status", "fitted", "ref", "Δmean", "σ fit", "σ ref", "σ/σ"
        );
        let f = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{:.3}", v * 100.0));
        for d in diffs {
            println!(
                "{:>6.1} {:>6.1}  {:<15} {:>9} {:>9} {:>8} {:>8} {:>8} {:>6}",
                d.distance_m * 100.0,
                d.angle_rad.to_degrees(),
                d.status(),
                f(d.fitted_mean_m),
                f(d.reference_mean_m),
                f(d.mean_diff_m()),
                f(d.fitted_std_m),
                f(d.reference_std_m),
                d.std_ratio().map_or_else(|| "-".into(), |r| format!("{r:.2}"))
            );
        }
    }
    if !failures.is_empty() && !args.keep_going {
        bail!(
            "{} of {} input(s) failed; nothing written (use --keep-going to write from the rest)",
            failures.len(),
            args.logs.len()
        );
    }
    let extra: Vec<(String, Vec<u8>)> =
        diffs.iter().map(|d| ("compare.csv".to_string(), compare_csv(d).into_bytes())).collect();
    write_set(&args.output, &cal, &inputs, &failures, &meta, &extra)
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    eprintln!(
        "{}: {} cells ({} data), {} in the monotone model, {} threshold rows, from {} log(s)",
        args.output.display(),
        cal.tables.present(),
        cal.table_source.name(),
        cal.model.present(),
        cal.thresholds.iter().filter(|r| r.threshold.is_some()).count(),
        inputs.len()
    );
    if let Some(dir) = &args.report {
        report::write_report(dir, &cal, &failures, diffs.as_deref())
            .with_context(|| format!("cannot write the report into {}", dir.display()))?;
    }
    if failures.is_empty() {
        Ok(Outcome::Ok)
    } else {
        bail!("{} input(s) failed (written from the rest)", failures.len())
    }
}
