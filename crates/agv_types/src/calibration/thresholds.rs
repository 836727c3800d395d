//! The notch gradient-threshold table (§8.6: "an empirically defined
//! table" of the gradient change that marks a notch edge, against the
//! perpendicular distance to the board), its CSV format and the table
//! shipped in `calibration/notch_threshold/`.
//!
//! Invariants of [`GradientThresholdTable`]: at least one row; distances
//! finite, non-negative and strictly increasing; thresholds finite and
//! positive (checked by every constructor).

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The gradient-change threshold vs perpendicular distance (§8.6: "an
/// empirically defined table"). Linear interpolation between rows,
/// clamped to the end rows outside the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GradientThresholdTable {
    /// `(distance_m, threshold)`, distance strictly increasing.
    rows: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum ThresholdTableError {
    #[error("line {line}: expected the header `distance_m,threshold`, got `{got}`")]
    BadHeader { line: usize, got: String },
    #[error("line {line}: expected two comma-separated numbers, got `{got}`")]
    BadRow { line: usize, got: String },
    #[error("line {line}: {what} must be finite and {rule}, got {value}")]
    BadValue { line: usize, what: &'static str, rule: &'static str, value: f64 },
    #[error(
        "line {line}: distance {distance_m} m does not exceed the previous row's {previous_m} m"
    )]
    NotIncreasing { line: usize, distance_m: f64, previous_m: f64 },
    #[error("the table has no rows")]
    Empty,
}

impl GradientThresholdTable {
    /// Build from rows; the same checks as [`Self::from_csv_str`] (line
    /// numbers are row indices + 1).
    pub fn from_rows(rows: &[(f64, f64)]) -> Result<Self, ThresholdTableError> {
        let mut out: Vec<(f64, f64)> = Vec::with_capacity(rows.len());
        for (i, &(d, t)) in rows.iter().enumerate() {
            Self::check_row(&out, i + 1, d, t)?;
            out.push((d, t));
        }
        if out.is_empty() {
            return Err(ThresholdTableError::Empty);
        }
        Ok(Self { rows: out })
    }

    fn check_row(
        done: &[(f64, f64)],
        line: usize,
        d: f64,
        t: f64,
    ) -> Result<(), ThresholdTableError> {
        if !(d.is_finite() && d >= 0.0) {
            return Err(ThresholdTableError::BadValue {
                line,
                what: "distance_m",
                rule: "≥ 0",
                value: d,
            });
        }
        if !(t.is_finite() && t > 0.0) {
            return Err(ThresholdTableError::BadValue {
                line,
                what: "threshold",
                rule: "> 0",
                value: t,
            });
        }
        if let Some(&(prev, _)) = done.last()
            && d <= prev
        {
            return Err(ThresholdTableError::NotIncreasing {
                line,
                distance_m: d,
                previous_m: prev,
            });
        }
        Ok(())
    }

    /// Parse CSV text: the header `distance_m,threshold`, then one row per
    /// line. Blank lines and lines starting with `#` are skipped.
    pub fn from_csv_str(text: &str) -> Result<Self, ThresholdTableError> {
        let mut rows: Vec<(f64, f64)> = Vec::new();
        let mut header_seen = false;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let s = raw.trim();
            if s.is_empty() || s.starts_with('#') {
                continue;
            }
            let cells: Vec<&str> = s.split(',').map(str::trim).collect();
            if !header_seen {
                if cells != ["distance_m", "threshold"] {
                    return Err(ThresholdTableError::BadHeader { line, got: s.to_string() });
                }
                header_seen = true;
                continue;
            }
            let bad = || ThresholdTableError::BadRow { line, got: s.to_string() };
            let [d, t] = cells.as_slice() else { return Err(bad()) };
            let d: f64 = d.parse().map_err(|_| bad())?;
            let t: f64 = t.parse().map_err(|_| bad())?;
            Self::check_row(&rows, line, d, t)?;
            rows.push((d, t));
        }
        if rows.is_empty() {
            return Err(ThresholdTableError::Empty);
        }
        Ok(Self { rows })
    }

    pub fn rows(&self) -> &[(f64, f64)] {
        &self.rows
    }

    /// Threshold at `distance_m` (linear interpolation, clamped); a
    /// non-finite distance yields the largest threshold (most cautious).
    pub fn threshold_at(&self, distance_m: f64) -> f64 {
        let max_t = self.rows.iter().map(|r| r.1).fold(0.0, f64::max);
        if !distance_m.is_finite() {
            return max_t;
        }
        let mut below = None;
        for &(d, t) in &self.rows {
            if distance_m <= d {
                return match below {
                    None => t,
                    Some((d0, t0)) => t0 + (t - t0) * (distance_m - d0) / (d - d0),
                };
            }
            below = Some((d, t));
        }
        below.map_or(max_t, |(_, t)| t)
    }
}

/// The gradient-threshold table shipped in `calibration/notch_threshold/`
/// (see its README for how the values were chosen).
pub const SHIPPED_THRESHOLD_CSV: &str =
    include_str!("../../../../calibration/notch_threshold/gradient_threshold.csv");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_parses_interpolates_and_clamps() {
        let t = GradientThresholdTable::from_csv_str(
            "# comment\ndistance_m,threshold\n0.2,0.4\n\n0.6,0.8\n1.0, 1.6\n",
        )
        .unwrap();
        assert_eq!(t.rows().len(), 3);
        assert!((t.threshold_at(0.4) - 0.6).abs() < 1e-12);
        assert!((t.threshold_at(0.8) - 1.2).abs() < 1e-12);
        assert_eq!(t.threshold_at(0.1), 0.4);
        assert_eq!(t.threshold_at(2.0), 1.6);
        assert_eq!(t.threshold_at(f64::NAN), 1.6);
        assert_eq!(t.threshold_at(0.6), 0.8);
    }

    #[test]
    fn table_errors_name_the_line() {
        let e = GradientThresholdTable::from_csv_str("distance,thr\n").unwrap_err();
        assert!(matches!(e, ThresholdTableError::BadHeader { line: 1, .. }));
        let e = GradientThresholdTable::from_csv_str("distance_m,threshold\n0.5,0.4\n0.5,0.6\n")
            .unwrap_err();
        assert!(matches!(e, ThresholdTableError::NotIncreasing { line: 3, .. }), "{e}");
        let e =
            GradientThresholdTable::from_csv_str("distance_m,threshold\n0.5,abc\n").unwrap_err();
        assert!(matches!(e, ThresholdTableError::BadRow { line: 2, .. }));
        let e = GradientThresholdTable::from_csv_str("distance_m,threshold\n0.5,-1\n").unwrap_err();
        assert!(matches!(e, ThresholdTableError::BadValue { line: 2, .. }));
        let e =
            GradientThresholdTable::from_csv_str("distance_m,threshold\n0.5,nan\n").unwrap_err();
        assert!(matches!(e, ThresholdTableError::BadValue { line: 2, .. }));
        let e =
            GradientThresholdTable::from_csv_str("distance_m,threshold\n0.5,0.4,1\n").unwrap_err();
        assert!(matches!(e, ThresholdTableError::BadRow { line: 2, .. }));
        assert_eq!(
            GradientThresholdTable::from_csv_str("distance_m,threshold\n"),
            Err(ThresholdTableError::Empty)
        );
        assert_eq!(GradientThresholdTable::from_rows(&[]), Err(ThresholdTableError::Empty));
    }
}
