//! The sonar tables, all in one place: the characterisation of this
//! module, the notch gradient-threshold table (`thresholds`, §8.6) and
//! the [`Calibration`] bundle a run uses (`bundle`, with the one loader).
//!
//! Sonar characterisation (thesis §4.6.3–§4.6.5, Tables 4.1 and 4.2): the
//! mean and standard deviation of the filtered range a transducer pair
//! measures at a true perpendicular distance and incidence angle to a
//! correction board, and the offset `mean − true` that offset
//! compensation (§8.8) removes.
//!
//! # Invariants of [`SonarCharacterisation`]
//!
//! * the distance axis (m) and the angle axis (rad, in `[0, π/2]`) are
//!   finite and strictly increasing, with at least one entry each;
//! * every grid cell is `None` (printed `-`) or a finite, non-negative
//!   value; the mean and σ grids have the same shape and the same missing
//!   cells; every mean lies within a factor two of its true distance;
//! * at every angle of the axis the mean range, interpolated along the
//!   rows as below, increases strictly with distance over the rows that
//!   have data there, so measured range → true distance is single-valued.
//!
//! # Interpolation (§8.8: "a two dimensional interpolation")
//!
//! A query at `(d, θ)` is answered from the two rows bracketing `d` (one
//! row when `d` is on a row). In each row the value at `θ` is linear
//! between the nearest *measured* angles on either side; then the two row
//! values are interpolated linearly in `d`. On a complete grid this is
//! exactly bilinear interpolation. A `-` between two measured angles of a
//! row (e.g. 15° at 20–90 cm in table 4.1, which was not measured there)
//! is bridged, never given a value; a query beyond a row's last measured
//! angle (the edge of the effective beam, §4.5.2), outside the distance
//! axis, or NaN gets `None`: nothing is extrapolated.
//!
//! The incidence angle's sign is ignored (`|θ|`): the thesis measured
//! positive angles only and the reflection is specular (§4.5.2, §4.6.4).

mod bundle;
mod csv;
mod error;
mod thresholds;

pub use bundle::{Calibration, CalibrationRecord, CalibrationSetError, THRESHOLD_FILE};
pub use csv::CORNER_CELL;
pub use error::{CalibrationError, CalibrationProblem, TableFile};
pub use thresholds::{GradientThresholdTable, SHIPPED_THRESHOLD_CSV, ThresholdTableError};

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, Issues, Validate};

/// Conventional file name of the mean table (§4.1).
pub const MEAN_FILE: &str = "mean_range_cm.csv";
/// Conventional file name of the standard-deviation table (§4.2).
pub const STD_FILE: &str = "std_range_cm.csv";
/// Conventional file name of the manifest.
pub const MANIFEST_FILE: &str = "manifest.toml";

const CM: f64 = 0.01;

/// Tables 4.1 and 4.2 of the thesis and their manifest, as shipped in
/// `calibration/pears1989/`.
pub mod pears1989 {
    pub const MEAN_CSV: &str = include_str!("../../../../calibration/pears1989/mean_range_cm.csv");
    pub const STD_CSV: &str = include_str!("../../../../calibration/pears1989/std_range_cm.csv");
    pub const MANIFEST_TOML: &str = include_str!("../../../../calibration/pears1989/manifest.toml");
}

/// The description of a characterisation set (`manifest.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CharacterisationManifest {
    pub name: String,
    /// Citation of where the data come from.
    pub source: String,
    pub mean_file: String,
    pub std_file: String,
    /// Units of the files: must be `cm`, `deg`, `cm`.
    pub distance_unit: String,
    pub angle_unit: String,
    pub value_unit: String,
    /// Filter constant α of eq. 4.5 / 8.1 the statistics were taken with.
    pub filter_alpha: f64,
    /// Readings behind each cell.
    pub readings_per_cell: u32,
}

impl Validate for CharacterisationManifest {
    fn validate(&self, i: &mut Issues) {
        for (key, unit, want) in [
            ("distance_unit", &self.distance_unit, "cm"),
            ("angle_unit", &self.angle_unit, "deg"),
            ("value_unit", &self.value_unit, "cm"),
        ] {
            if unit != want {
                i.push(key, format!("must be \"{want}\" (the CSV layout), got \"{unit}\""));
            }
        }
        i.in_range("filter_alpha", self.filter_alpha, 1e-6, 1.0);
    }
}

impl CharacterisationManifest {
    /// Parse and validate `manifest.toml`; `source` names it in errors.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, ConfigError> {
        let m: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: source.to_string(),
            place: "document".to_string(),
            message: e.to_string().trim().to_string(),
        })?;
        let mut issues = Issues::default();
        m.validate(&mut issues);
        issues.into_result(source)?;
        Ok(m)
    }
}

/// Mean and standard deviation of the filtered range over true
/// perpendicular distance × incidence angle (tables 4.1, 4.2). SI inside.
#[derive(Debug, Clone, PartialEq)]
pub struct SonarCharacterisation {
    set: String,
    distances_m: Vec<f64>,
    angles_rad: Vec<f64>,
    /// `[distance][angle]`, metres.
    mean_m: Vec<Vec<Option<f64>>>,
    std_m: Vec<Vec<Option<f64>>>,
}

impl SonarCharacterisation {
    /// Load from the text of the two CSV files. `set` names the
    /// characterisation in errors (e.g. `calibration/pears1989`).
    pub fn from_csv_str(
        mean_text: &str,
        std_text: &str,
        set: &str,
    ) -> Result<Self, CalibrationError> {
        let err = |file: TableFile, (line, column, problem): csv::Located| CalibrationError {
            set: set.to_string(),
            file,
            line,
            column,
            problem,
        };
        let mean = csv::parse(mean_text).map_err(|e| err(TableFile::Mean, e))?;
        let std = csv::parse(std_text).map_err(|e| err(TableFile::Std, e))?;
        check_units(&mean, TableFile::Mean).map_err(|e| err(TableFile::Mean, e))?;
        check_units(&std, TableFile::Std).map_err(|e| err(TableFile::Std, e))?;
        if std.angles_deg != mean.angles_deg || std.distances_cm != mean.distances_cm {
            return Err(err(TableFile::Std, (None, None, CalibrationProblem::AxisMismatch)));
        }
        for (r, (mrow, srow)) in mean.cells.iter().zip(&std.cells).enumerate() {
            for (c, (m, s)) in mrow.iter().zip(srow).enumerate() {
                if m.is_some() != s.is_some() {
                    let line = std.row_lines.get(r).copied();
                    let problem = CalibrationProblem::MissingMismatch {
                        mean_present: m.is_some(),
                        std_present: s.is_some(),
                    };
                    return Err(err(TableFile::Std, (line, Some(c + 2), problem)));
                }
            }
        }
        let to_m = |cells: Vec<Vec<Option<f64>>>| {
            cells
                .into_iter()
                .map(|row| row.into_iter().map(|c| c.map(|v| v * CM)).collect())
                .collect()
        };
        let table = Self {
            set: set.to_string(),
            distances_m: mean.distances_cm.iter().map(|d| d * CM).collect(),
            angles_rad: mean.angles_deg.iter().map(|a| a.to_radians()).collect(),
            mean_m: to_m(mean.cells),
            std_m: to_m(std.cells),
        };
        table.check_monotone_in_distance(&mean.row_lines).map_err(|e| err(TableFile::Mean, e))?;
        Ok(table)
    }

    /// The thesis' characterisation (tables 4.1 and 4.2).
    pub fn pears1989() -> Result<Self, CalibrationError> {
        Self::from_csv_str(pears1989::MEAN_CSV, pears1989::STD_CSV, "calibration/pears1989")
    }

    /// The name given when loading.
    pub fn set_name(&self) -> &str {
        &self.set
    }

    /// True perpendicular distances of the rows (m).
    pub fn distances_m(&self) -> &[f64] {
        &self.distances_m
    }

    /// Incidence angles of the columns (rad).
    pub fn angles_rad(&self) -> &[f64] {
        &self.angles_rad
    }

    /// The printed mean range at grid cell `(row, column)` (m).
    pub fn mean_cell_m(&self, row: usize, column: usize) -> Option<f64> {
        self.mean_m.get(row)?.get(column).copied().flatten()
    }

    /// The printed standard deviation at grid cell `(row, column)` (m).
    pub fn std_cell_m(&self, row: usize, column: usize) -> Option<f64> {
        self.std_m.get(row)?.get(column).copied().flatten()
    }

    /// Interpolated mean measured range at a true distance and incidence
    /// angle (table 4.1).
    pub fn mean_range_m(&self, true_distance_m: f64, angle_rad: f64) -> Option<f64> {
        interpolate(&self.distances_m, &self.angles_rad, &self.mean_m, true_distance_m, angle_rad)
    }

    /// Interpolated standard deviation of the filtered range (table 4.2).
    pub fn std_range_m(&self, true_distance_m: f64, angle_rad: f64) -> Option<f64> {
        interpolate(&self.distances_m, &self.angles_rad, &self.std_m, true_distance_m, angle_rad)
    }

    /// The systematic offset `measured − true` at a true distance and
    /// incidence angle (eqs. 8.17, 8.18). `None` outside the measured region.
    pub fn offset_m(&self, true_distance_m: f64, angle_rad: f64) -> Option<f64> {
        Some(self.mean_range_m(true_distance_m, angle_rad)? - true_distance_m)
    }

    /// The inverse needed by §8.8: the true distance whose interpolated mean
    /// range at `angle_rad` equals `measured_range_m`. Unique because the
    /// mean increases strictly with distance (checked on load). `None`
    /// when the measured range lies outside what the table covers at that
    /// angle.
    pub fn true_distance_m(&self, measured_range_m: f64, angle_rad: f64) -> Option<f64> {
        if !measured_range_m.is_finite() {
            return None;
        }
        let theta = incidence(angle_rad)?;
        let values: Vec<Option<f64>> =
            self.mean_m.iter().map(|row| row_value(&self.angles_rad, row, theta)).collect();
        for (j, v) in values.iter().enumerate() {
            let (Some(v), Some(d)) = (*v, self.distances_m.get(j).copied()) else { continue };
            if v == measured_range_m {
                return Some(d);
            }
            let next = values.get(j + 1).copied().flatten();
            let next_d = self.distances_m.get(j + 1).copied();
            if let (Some(v1), Some(d1)) = (next, next_d)
                && v < measured_range_m
                && measured_range_m < v1
            {
                return Some(d + (measured_range_m - v) / (v1 - v) * (d1 - d));
            }
        }
        None
    }

    /// The two tables as CSV text (mean, σ), in the layout they load from.
    pub fn to_csv_strings(&self) -> (String, String) {
        let write = |grid: &[Vec<Option<f64>>]| {
            csv::write(
                self.angles_rad.iter().map(|a| a.to_degrees()),
                self.distances_m
                    .iter()
                    .zip(grid)
                    .map(|(d, row)| (d / CM, row.iter().map(|c| c.map(|v| v / CM)).collect())),
            )
        };
        (write(&self.mean_m), write(&self.std_m))
    }

    /// At each axis angle, the interpolated mean must increase strictly
    /// over the rows that have data there. Between two axis angles every
    /// row is linear in θ, so checking at the axis angles covers all θ.
    /// `row_lines` locates the offending row in the file.
    fn check_monotone_in_distance(&self, row_lines: &[usize]) -> Result<(), csv::Located> {
        for (c, &theta) in self.angles_rad.iter().enumerate() {
            let mut previous: Option<(f64, f64)> = None;
            for (r, (row, &d)) in self.mean_m.iter().zip(&self.distances_m).enumerate() {
                let Some(v) = row_value(&self.angles_rad, row, theta) else { continue };
                if let Some((pd, pv)) = previous
                    && v <= pv
                {
                    return Err((
                        row_lines.get(r).copied(),
                        Some(c + 2),
                        CalibrationProblem::NotMonotoneInDistance {
                            angle_deg: round9(theta.to_degrees()),
                            lower_cm: round9(pd / CM),
                            upper_cm: round9(d / CM),
                        },
                    ));
                }
                previous = Some((d, v));
            }
        }
        Ok(())
    }
}

fn round9(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

/// Units and plausibility of one parsed table (file units: cm, degrees).
fn check_units(t: &csv::RawTable, file: TableFile) -> Result<(), csv::Located> {
    let header_line = Some(t.header_line);
    for (c, &a) in t.angles_deg.iter().enumerate() {
        if !(0.0..=90.0).contains(&a) {
            let problem = CalibrationProblem::AngleOutOfRange { value_deg: a };
            return Err((header_line, Some(c + 2), problem));
        }
    }
    let max_deg = t.angles_deg.last().copied().unwrap_or(0.0);
    if t.angles_deg.len() > 1 && max_deg < 2.0 {
        return Err((header_line, None, CalibrationProblem::AnglesLookLikeRadians { max_deg }));
    }
    for ((&d, row), &line) in t.distances_cm.iter().zip(&t.cells).zip(&t.row_lines) {
        if !(5.0..=500.0).contains(&d) {
            return Err((Some(line), Some(1), CalibrationProblem::DistanceUnit { value_cm: d }));
        }
        for (c, v) in row.iter().enumerate() {
            let Some(v) = *v else { continue };
            let problem = match file {
                TableFile::Mean if !(0.5..=2.0).contains(&(v / d)) => {
                    CalibrationProblem::MeanFarFromTrue { mean_cm: v, true_cm: d }
                }
                TableFile::Std if v > 0.25 * d => {
                    CalibrationProblem::StdImplausible { std_cm: v, true_cm: d }
                }
                _ => continue,
            };
            return Err((Some(line), Some(c + 2), problem));
        }
    }
    Ok(())
}

/// `|θ|` when finite.
fn incidence(angle_rad: f64) -> Option<f64> {
    angle_rad.is_finite().then_some(angle_rad.abs())
}

/// Value of one row at `theta`: linear between the nearest measured
/// angles at or below and at or above `theta`.
fn row_value(angles: &[f64], row: &[Option<f64>], theta: f64) -> Option<f64> {
    let measured = || angles.iter().zip(row).filter_map(|(&a, v)| v.map(|v| (a, v)));
    let (a0, v0) = measured().rfind(|&(a, _)| a <= theta)?;
    if a0 == theta {
        return Some(v0);
    }
    let (a1, v1) = measured().find(|&(a, _)| a > theta)?;
    Some(v0 + (theta - a0) / (a1 - a0) * (v1 - v0))
}

/// Two-dimensional interpolation of a grid (see the module doc).
fn interpolate(
    distances: &[f64],
    angles: &[f64],
    grid: &[Vec<Option<f64>>],
    d: f64,
    angle_rad: f64,
) -> Option<f64> {
    let theta = incidence(angle_rad)?;
    if !d.is_finite() {
        return None;
    }
    let j = distances.iter().rposition(|&dj| dj <= d)?;
    let (dj, row) = (distances.get(j).copied()?, grid.get(j)?);
    let vj = row_value(angles, row, theta)?;
    if dj == d {
        return Some(vj);
    }
    let (dk, next) = (distances.get(j + 1).copied()?, grid.get(j + 1)?);
    let vk = row_value(angles, next, theta)?;
    Some(vj + (d - dj) / (dk - dj) * (vk - vj))
}
