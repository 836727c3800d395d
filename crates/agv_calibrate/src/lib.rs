//! Fits the sonar characterisation of Pears (1989) from logs: the offset
//! table (mean filtered range, table 4.1), the noise table (σ of the
//! filtered range, table 4.2), their statistics (§4.6.3–§4.6.5, §8.2) and the
//! notch gradient-change threshold table (§8.6), and writes them in the
//! layout the core loads (`calibration/pears1989/`,
//! `calibration/notch_threshold/`). An analysis crate: polars is used only
//! here and in the table crate `agv_table`, which writes its tables.
//!
//! Pipeline: [`load_inputs`] (logs → [`input::EchoSample`]s with their
//! true distance and angle, per log errors collected, not fatal) →
//! [`calibrate`] (polars sample table → per-cell fits → tables, model,
//! thresholds) → [`output::write_set`] (atomic) and [`report::write_report`].
//!
//! Invariants: no wall clock and no randomness — the same inputs and
//! options give byte-identical outputs; library code does not panic on
//! input data (unwrap/expect/panic are denied outside tests).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod fit;
pub mod frame;
pub mod geometry;
pub mod grid;
pub mod input;
pub mod manifest;
pub mod model;
pub mod notch;
pub mod output;
pub mod report;
pub mod stats;
pub mod tables;

use std::path::{Path, PathBuf};

use rayon::prelude::*;

pub use fit::{CellFit, CellFits, FitOptions, Normality};
pub use grid::Grid;
pub use input::{EchoSample, InputError, LogInput, SampleSource};
pub use manifest::{DateError, LoadError, ManifestError, RunManifest, RunSpec};
pub use notch::{NotchOptions, ThresholdRow};
pub use tables::{CellDiff, Tables};

/// Version of this crate (written into the provenance).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A log that could not be used, with the reason (which names the file).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputFailure {
    pub path: PathBuf,
    pub error: String,
}

/// Read every log, on all cores; failures are collected, the other logs
/// still read; the results keep the order of `paths` (so a calibration is
/// the same however many threads ran). `progress` is called after each
/// log, from whichever thread read it.
pub fn load_inputs(
    paths: &[PathBuf],
    manifest: Option<&RunManifest>,
    progress: impl Fn(&Path) + Sync,
) -> (Vec<LogInput>, Vec<InputFailure>) {
    // On all cores (issue 13: many logs), in the given order.
    let loaded: Vec<Result<LogInput, InputFailure>> = paths
        .par_iter()
        .enumerate()
        .map(|(k, path)| {
            let specs = manifest.map(|m| m.runs_for(path)).unwrap_or_default();
            let r = input::load_log(path, u32::try_from(k).unwrap_or(u32::MAX), &specs)
                .map_err(|e| InputFailure { path: path.clone(), error: e.to_string() });
            progress(path);
            r
        })
        .collect();
    let mut inputs = Vec::new();
    let mut failures = Vec::new();
    for r in loaded {
        match r {
            Ok(i) => inputs.push(i),
            Err(f) => failures.push(f),
        }
    }
    (inputs, failures)
}

/// Settings of a calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrateOptions {
    pub grid: Grid,
    pub fit: FitOptions,
    pub notch: NotchOptions,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        let grid = agv_types::calibration::SonarCharacterisation::pears1989()
            .map(|t| Grid::of(&t))
            .unwrap_or_else(|_| Grid {
                distances_m: vec![0.2],
                angles_rad: vec![0.0],
                snap_distance_m: grid::DEFAULT_SNAP_DISTANCE_M,
                snap_angle_rad: grid::DEFAULT_SNAP_ANGLE_RAD,
            });
        Self { grid, fit: FitOptions::default(), notch: NotchOptions::default() }
    }
}

/// Why a calibration could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error("no usable log")]
    NoInput,
    #[error(transparent)]
    Fit(#[from] fit::FitError),
}

/// The result of a calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub grid: Grid,
    pub options: FitOptions,
    pub fits: CellFits,
    /// The source the written tables come from: static tests when there
    /// are any, else board passes.
    pub table_source: SampleSource,
    /// Fitted cells of `table_source` (tables 4.1/4.2).
    pub tables: Tables,
    /// The monotone model of the same cells.
    pub model: Tables,
    /// Present only when board passes were given.
    pub thresholds: Vec<ThresholdRow>,
    /// Static set-points that snapped to no node: (log, sensor, d, θ).
    pub off_grid_setpoints: Vec<(PathBuf, agv_types::SensorId, f64, f64)>,
}

/// Fit everything from the loaded inputs.
pub fn calibrate(
    inputs: &[LogInput],
    options: &CalibrateOptions,
) -> Result<Calibration, CalibrateError> {
    if inputs.is_empty() {
        return Err(CalibrateError::NoInput);
    }
    let samples: Vec<EchoSample> = inputs.iter().flat_map(|i| i.samples.iter().copied()).collect();
    let table = frame::build(&samples, &options.grid, options.fit.min_clearance_m)
        .map_err(fit::FitError::from)?;
    let fits = fit::fit_cells(&table, &options.grid, &options.fit)?;
    let table_source = if inputs.iter().any(|i| i.source == SampleSource::Static) {
        SampleSource::Static
    } else {
        SampleSource::Pass
    };
    let tables = Tables::from_cells(&fits.cells, table_source, &options.grid);
    let model = Tables::model(&fits.cells, table_source, &options.grid);
    let thresholds = notch::fit_thresholds(inputs, &options.notch);
    let off_grid_setpoints = inputs
        .iter()
        .flat_map(|i| {
            i.setpoints
                .iter()
                .filter(|s| options.grid.snap(s.distance_m, s.incidence_rad).is_none())
                .map(|s| (i.path.clone(), s.sensor, s.distance_m, s.incidence_rad))
        })
        .collect();
    Ok(Calibration {
        grid: options.grid.clone(),
        options: options.fit.clone(),
        fits,
        table_source,
        tables,
        model,
        thresholds,
        off_grid_setpoints,
    })
}
