//! Writing a calibration set, atomically, with its provenance.
//!
//! A set directory holds
//!
//! | file | content |
//! |---|---|
//! | `mean_range_cm.csv`, `std_range_cm.csv`, `manifest.toml` | the tables in the core's layout (`SonarCharacterisation`, `CharacterisationManifest`) |
//! | `model/…` | the same three files for the monotone model ([`crate::model`]) |
//! | `gradient_threshold.csv` | the notch threshold table (`GradientThresholdTable`), when board passes were given |
//! | `thresholds.csv` | every threshold row with its margins |
//! | `cells.csv`, `cells.parquet` | every cell fit, machine-readable |
//! | `provenance.toml` | inputs with SHA-256, date, tool version, counts, failed inputs |
//! | `compare.csv` | the cell-by-cell comparison, when asked for |
//!
//! `manifest.toml` is read by the core with unknown keys refused, so the
//! provenance lives in its own file and the manifest only points to it in
//! a comment.
//!
//! **Atomicity.** Everything is written into a fresh directory beside
//! the target (`agv_fs::AtomicDir`), each file synced, and every table is
//! loaded back through the core's loader before the swap: the old set is
//! renamed aside, the new one renamed into place, and the old one removed.
//! A failure before the swap removes the temporary directory and leaves
//! the target untouched; a failure of the final rename puts the old set
//! back. So a failed run never leaves a half-written table in the target.
//!
//! **Reproducibility.** No wall clock: the date is given, or comes from a
//! run manifest, or is the latest modification date (UTC) of the inputs.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use agv_fs::{AtomicDir, AtomicError};
use agv_table::{TableError, TableFormat};
use agv_types::calibration::{CharacterisationManifest, MANIFEST_FILE, MEAN_FILE, STD_FILE};
use agv_types::calibration::{GradientThresholdTable, ThresholdTableError};
use agv_types::config::ConfigError;
use polars::prelude::*;
use serde::Serialize;

use crate::fit::CellFit;
use crate::input::LogInput;
use crate::stats;
use crate::{Calibration, InputFailure, Tables, notch};

/// Name of the threshold table file (as in `calibration/notch_threshold/`).
pub const THRESHOLD_FILE: &str = "gradient_threshold.csv";

/// What describes a set beyond its data.
#[derive(Debug, Clone, PartialEq)]
pub struct SetMeta {
    pub name: String,
    pub date: String,
    /// Where the date came from (`option`, `manifest`, `input mtime`).
    pub date_source: String,
    /// The version of the tool that wrote the set.
    pub tool_version: String,
}

/// Why a set could not be written. The target is unchanged.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(
        "the fitted table would not load in the core: {0} (try the monotone model, or drop the offending logs)"
    )]
    Table(#[from] agv_types::calibration::CalibrationError),
    #[error("cannot write {file} as TOML: {source}")]
    Toml { file: &'static str, source: toml::ser::Error },
    #[error("the written manifest would not load: {0}")]
    Manifest(#[source] ConfigError),
    #[error("the threshold table would not load: {0}")]
    Thresholds(#[source] ThresholdTableError),
    #[error("cell table: {0}")]
    Frame(#[from] PolarsError),
    #[error(transparent)]
    CellTable(#[from] TableError),
    #[error(transparent)]
    Atomic(#[from] AtomicError),
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io { path: path.to_path_buf(), source }
}

/// Days since 1970-01-01 → (year, month, day) (proleptic Gregorian).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The latest modification date (UTC, `YYYY-MM-DD`) of `paths`.
pub fn date_from_inputs(paths: &[PathBuf]) -> Option<String> {
    let secs = paths
        .iter()
        .filter_map(|p| {
            fs::metadata(p).ok()?.modified().ok()?.duration_since(std::time::UNIX_EPOCH).ok()
        })
        .map(|d| d.as_secs())
        .max()?;
    let (y, m, d) = civil_from_days(i64::try_from(secs / 86_400).ok()?);
    Some(format!("{y:04}-{m:02}-{d:02}"))
}

#[derive(Serialize)]
struct InputRecord {
    path: String,
    sha256: String,
    bytes: u64,
    kind: &'static str,
    transmits: usize,
    setpoints: Vec<String>,
    read_issues: Vec<String>,
}

#[derive(Serialize)]
struct FailedRecord {
    path: String,
    error: String,
}

#[derive(Serialize)]
struct Provenance {
    tool: &'static str,
    tool_version: String,
    library_version: &'static str,
    name: String,
    date: String,
    date_source: String,
    table_source: &'static str,
    filter_alpha: f64,
    min_readings: usize,
    confidence: f64,
    cells_present: usize,
    cells_missing: usize,
    model_cells: usize,
    off_grid_transmits: usize,
    threshold_rows: usize,
    input: Vec<InputRecord>,
    failed: Vec<FailedRecord>,
}

fn manifest_text(
    tables_note: &str,
    meta: &SetMeta,
    cal: &Calibration,
    readings: u32,
) -> Result<String, OutputError> {
    let manifest = CharacterisationManifest {
        name: meta.name.clone(),
        source: format!(
            "agvtool calibrate {} ({}), {} cells of {} data, {}",
            meta.tool_version,
            tables_note,
            cal.tables.present(),
            cal.table_source.name(),
            meta.date
        ),
        mean_file: MEAN_FILE.into(),
        std_file: STD_FILE.into(),
        distance_unit: "cm".into(),
        angle_unit: "deg".into(),
        value_unit: "cm".into(),
        filter_alpha: cal.options.alpha,
        readings_per_cell: readings,
    };
    let body = toml::to_string(&manifest)
        .map_err(|source| OutputError::Toml { file: MANIFEST_FILE, source })?;
    CharacterisationManifest::from_toml_str(&body, MANIFEST_FILE).map_err(OutputError::Manifest)?;
    Ok(format!(
        "# Sonar characterisation fitted by agvtool calibrate; inputs, checksums and\n# counts are in provenance.toml. readings_per_cell is the median over present cells.\n{body}"
    ))
}

fn opt(v: Option<f64>, scale: f64) -> Option<f64> {
    v.map(|v| v * scale)
}

/// Every cell fit as a data frame (lengths in cm, angles in degrees).
pub fn cells_frame(cal: &Calibration) -> PolarsResult<DataFrame> {
    let cells = &cal.fits.cells;
    let model_offset: Vec<Option<f64>> = cells
        .iter()
        .map(|c| {
            let m = cal.model.mean_m.get(c.row)?.get(c.column).copied().flatten()?;
            (c.source == cal.table_source).then_some((m - c.distance_m) * 100.0)
        })
        .collect();
    let f = |get: &dyn Fn(&CellFit) -> Option<f64>| -> Vec<Option<f64>> {
        cells.iter().map(get).collect()
    };
    let u = |get: &dyn Fn(&CellFit) -> usize| -> Vec<u64> {
        cells.iter().map(|c| get(c) as u64).collect()
    };
    let alpha = cal.options.alpha;
    DataFrame::new(
        cells.len(),
        vec![
            Column::new("source".into(), cells.iter().map(|c| c.source.name()).collect::<Vec<_>>()),
            Column::new(
                "distance_cm".into(),
                cells.iter().map(|c| c.distance_m * 100.0).collect::<Vec<_>>(),
            ),
            Column::new(
                "angle_deg".into(),
                cells.iter().map(|c| c.angle_rad.to_degrees()).collect::<Vec<_>>(),
            ),
            Column::new("present".into(), cells.iter().map(|c| c.present).collect::<Vec<_>>()),
            Column::new("segments".into(), u(&|c| c.segments)),
            Column::new("transmits".into(), u(&|c| c.transmits)),
            Column::new("echoes".into(), u(&|c| c.echoes)),
            Column::new(
                "visibility".into(),
                cells.iter().map(|c| c.visibility).collect::<Vec<_>>(),
            ),
            Column::new("spikes".into(), u(&|c| c.spikes)),
            Column::new(
                "spike_fraction".into(),
                f(&|c| (c.echoes > 0).then(|| c.spikes as f64 / c.echoes as f64)),
            ),
            Column::new("readings".into(), u(&|c| c.readings)),
            Column::new(
                "mean_true_distance_cm".into(),
                f(&|c| Some(c.mean_true_distance_m * 100.0).filter(|v| v.is_finite())),
            ),
            Column::new("mean_range_cm".into(), f(&|c| opt(c.mean_range_m(), 100.0))),
            Column::new("offset_filtered_cm".into(), f(&|c| opt(c.offset_filtered_m, 100.0))),
            Column::new("offset_raw_cm".into(), f(&|c| opt(c.offset_raw_m, 100.0))),
            Column::new("ci_half_width_cm".into(), f(&|c| opt(c.ci_half_width_m, 100.0))),
            Column::new("std_raw_cm".into(), f(&|c| opt(c.std_raw_m, 100.0))),
            Column::new("std_filtered_cm".into(), f(&|c| opt(c.std_filtered_m, 100.0))),
            Column::new("filter_ratio".into(), f(&|c| c.filter_ratio())),
            Column::new(
                "ratio_white_noise".into(),
                vec![stats::white_noise_filter_ratio(alpha); cells.len()],
            ),
            Column::new(
                "ratio_thesis_8_2".into(),
                vec![stats::thesis_filter_ratio(alpha); cells.len()],
            ),
            Column::new("autocorrelation_time".into(), f(&|c| c.autocorrelation_time)),
            Column::new("effective_readings".into(), f(&|c| c.effective_readings)),
            Column::new("chi_square".into(), f(&|c| c.normality.chi_square.map(|t| t.statistic))),
            Column::new(
                "chi_square_dof".into(),
                f(&|c| c.normality.chi_square.map(|t| t.dof as f64)),
            ),
            Column::new("normality_p".into(), f(&|c| c.normality.p_value)),
            Column::new("skewness".into(), f(&|c| c.normality.skewness)),
            Column::new("excess_kurtosis".into(), f(&|c| c.normality.excess_kurtosis)),
            Column::new("model_offset_cm".into(), model_offset),
        ],
    )
}

fn thresholds_full_csv(rows: &[crate::ThresholdRow]) -> String {
    let mut out = String::from(
        "distance_m,passes,quiet_junctions,quiet_max,edges,edge_min,threshold,margin_below,margin_above,margin_ratio\n",
    );
    for r in rows {
        let (lo, hi) = r.margins().unzip();
        let g = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.4}"));
        out.push_str(&format!(
            "{:.3},{},{},{:.4},{},{:.4},{},{},{},{}\n",
            r.distance_m,
            r.passes,
            r.quiet_junctions,
            r.quiet_max,
            r.edges,
            r.edge_min,
            g(r.threshold),
            g(lo),
            g(hi),
            g(r.margin_ratio())
        ));
    }
    out
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let mut f = fs::File::create(path).map_err(io(path))?;
    f.write_all(bytes).map_err(io(path))?;
    f.sync_all().map_err(io(path))
}

fn write_tables(dir: &Path, tables: &Tables, set: &str, manifest: &str) -> Result<(), OutputError> {
    tables.characterisation(set)?;
    let (mean, std) = tables.csv_strings();
    fs::create_dir_all(dir).map_err(io(dir))?;
    write_file(&dir.join(MEAN_FILE), mean.as_bytes())?;
    write_file(&dir.join(STD_FILE), std.as_bytes())?;
    write_file(&dir.join(MANIFEST_FILE), manifest.as_bytes())
}

/// Write the set into `target` atomically (see the module doc). `extra`
/// files (name, contents) are added, e.g. `compare.csv`.
pub fn write_set(
    target: &Path,
    cal: &Calibration,
    inputs: &[LogInput],
    failures: &[InputFailure],
    meta: &SetMeta,
    extra: &[(String, Vec<u8>)],
) -> Result<(), OutputError> {
    let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    fs::create_dir_all(parent).map_err(io(parent))?;
    let set = AtomicDir::create(target)?;
    let tmp = set.path();

    let present: Vec<f64> = cal
        .fits
        .cells
        .iter()
        .filter(|c| c.source == cal.table_source && c.present)
        .map(|c| c.readings as f64)
        .collect();
    let readings = stats::median(&present).map_or(0, |m| m.round() as u32);
    write_tables(
        tmp,
        &cal.tables,
        &meta.name,
        &manifest_text("fitted cells", meta, cal, readings)?,
    )?;
    write_tables(
        &tmp.join("model"),
        &cal.model,
        &format!("{}/model", meta.name),
        &manifest_text("monotone model", meta, cal, readings)?,
    )?;
    if !cal.thresholds.is_empty() {
        let csv = notch::thresholds_csv(&cal.thresholds);
        if cal.thresholds.iter().any(|r| r.threshold.is_some()) {
            GradientThresholdTable::from_csv_str(&csv).map_err(OutputError::Thresholds)?;
            write_file(&tmp.join(THRESHOLD_FILE), csv.as_bytes())?;
        }
        write_file(&tmp.join("thresholds.csv"), thresholds_full_csv(&cal.thresholds).as_bytes())?;
    }
    let mut cells = cells_frame(cal)?;
    agv_table::write_dataframe_as(&mut cells, &tmp.join("cells.csv"), TableFormat::Csv)?;
    agv_table::write_dataframe_as(&mut cells, &tmp.join("cells.parquet"), TableFormat::Parquet)?;

    let missing =
        cal.fits.cells.iter().filter(|c| c.source == cal.table_source && !c.present).count();
    let provenance = Provenance {
        tool: "agvtool calibrate",
        tool_version: meta.tool_version.clone(),
        library_version: crate::VERSION,
        name: meta.name.clone(),
        date: meta.date.clone(),
        date_source: meta.date_source.clone(),
        table_source: cal.table_source.name(),
        filter_alpha: cal.options.alpha,
        min_readings: cal.options.min_readings,
        confidence: cal.options.confidence,
        cells_present: cal.tables.present(),
        cells_missing: missing,
        model_cells: cal.model.present(),
        off_grid_transmits: cal.fits.off_grid_transmits,
        threshold_rows: cal.thresholds.iter().filter(|r| r.threshold.is_some()).count(),
        input: inputs
            .iter()
            .map(|i| InputRecord {
                path: i.path.display().to_string(),
                sha256: i.sha256.clone(),
                bytes: i.bytes,
                kind: i.source.name(),
                transmits: i.samples.len(),
                setpoints: i
                    .setpoints
                    .iter()
                    .map(|s| {
                        format!(
                            "{} {:.2} cm {:.2} deg",
                            s.sensor.name(),
                            s.distance_m * 100.0,
                            s.incidence_rad.to_degrees()
                        )
                    })
                    .collect(),
                read_issues: i.issues.clone(),
            })
            .collect(),
        failed: failures
            .iter()
            .map(|f| FailedRecord { path: f.path.display().to_string(), error: f.error.clone() })
            .collect(),
    };
    let text = toml::to_string(&provenance)
        .map_err(|source| OutputError::Toml { file: "provenance.toml", source })?;
    write_file(&tmp.join("provenance.toml"), text.as_bytes())?;
    for (file, bytes) in extra {
        write_file(&tmp.join(file), bytes)?;
    }

    set.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(19_723), (2024, 1, 1));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }
}
