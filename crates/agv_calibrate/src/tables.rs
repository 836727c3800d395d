//! The fitted cells as characterisation tables in the layout the core
//! loads (`calibration/pears1989/README.md`: mean and σ of the filtered
//! range in cm over true distance (cm) × incidence angle (degrees), `-`
//! for a missing cell), the monotone model beside them, and the
//! cell-by-cell comparison with a reference set.
//!
//! Invariant: [`Tables::characterisation`] only returns tables that
//! `SonarCharacterisation::from_csv_str` accepts (it is how they are
//! checked), so whatever is written loads in the core.

use agv_types::calibration::{CORNER_CELL, CalibrationError, SonarCharacterisation};

use crate::fit::CellFit;
use crate::grid::Grid;
use crate::input::SampleSource;
use crate::model::{self, Grid2};

/// Mean range and σ grids (m) with their axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Tables {
    pub distances_m: Vec<f64>,
    pub angles_rad: Vec<f64>,
    /// Mean filtered range (table 4.1), m.
    pub mean_m: Grid2,
    /// σ of the filtered range (table 4.2), m.
    pub std_m: Grid2,
}

fn empty(grid: &Grid) -> Grid2 {
    vec![vec![None; grid.columns()]; grid.rows()]
}

fn set(g: &mut Grid2, r: usize, k: usize, v: Option<f64>) {
    if let Some(c) = g.get_mut(r).and_then(|row| row.get_mut(k)) {
        *c = v;
    }
}

fn cm(v: f64, decimals: usize) -> String {
    let s = format!("{:.*}", decimals, v * 100.0);
    let s =
        if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" { "0".into() } else { s }
}

fn axis(v: f64, scale: f64) -> String {
    let r = (v * scale * 1e6).round() / 1e6;
    format!("{r}")
}

impl Tables {
    /// The present cells of one source.
    pub fn from_cells(cells: &[CellFit], source: SampleSource, grid: &Grid) -> Self {
        let (mut mean_m, mut std_m) = (empty(grid), empty(grid));
        for c in cells.iter().filter(|c| c.source == source) {
            if let (Some(m), Some(s)) = (c.mean_range_m(), c.table_std_m()) {
                set(&mut mean_m, c.row, c.column, Some(m));
                set(&mut std_m, c.row, c.column, Some(s));
            }
        }
        Self {
            distances_m: grid.distances_m.clone(),
            angles_rad: grid.angles_rad.clone(),
            mean_m,
            std_m,
        }
    }

    /// The monotone model ([`crate::model`]): offsets isotonic in distance
    /// and angle (weights `1/SE²`), interior holes filled; σ filled
    /// likewise (not constrained).
    pub fn model(cells: &[CellFit], source: SampleSource, grid: &Grid) -> Self {
        let raw = Self::from_cells(cells, source, grid);
        let (mut offset, mut weight) = (empty(grid), empty(grid));
        for c in cells.iter().filter(|c| c.source == source && c.present) {
            let (Some(o), Some(h)) = (c.offset_filtered_m, c.ci_half_width_m) else { continue };
            set(&mut offset, c.row, c.column, Some(o));
            // Floor the standard error at 1 µm so a perfect cell cannot
            // dominate with an infinite weight.
            let se = (h / 1.96).max(1e-6);
            set(&mut weight, c.row, c.column, Some(1.0 / (se * se)));
        }
        let iso = model::isotonic_2d(&offset, &weight);
        let filled = model::fill_interior(&iso, &grid.distances_m, &grid.angles_rad);
        let mean_m = filled
            .iter()
            .zip(&grid.distances_m)
            .map(|(row, d)| row.iter().map(|o| o.map(|o| d + o)).collect())
            .collect();
        let std_m = model::fill_interior(&raw.std_m, &grid.distances_m, &grid.angles_rad);
        // Same missing pattern as the mean.
        let std_m = std_m
            .iter()
            .zip(&filled)
            .map(|(s, m): (&Vec<Option<f64>>, &Vec<Option<f64>>)| {
                s.iter().zip(m).map(|(s, m)| m.and(*s)).collect()
            })
            .collect();
        Self { distances_m: raw.distances_m, angles_rad: raw.angles_rad, mean_m, std_m }
    }

    /// Number of present cells.
    pub fn present(&self) -> usize {
        self.mean_m.iter().flatten().filter(|c| c.is_some()).count()
    }

    /// The two CSV files (mean, σ), cm and degrees; means to 0.001 cm,
    /// σ to 0.0001 cm.
    pub fn csv_strings(&self) -> (String, String) {
        let write = |grid: &Grid2, decimals: usize| {
            let mut out = String::from(CORNER_CELL);
            for a in &self.angles_rad {
                out.push(',');
                out.push_str(&axis(a.to_degrees(), 1.0));
            }
            out.push('\n');
            for (d, row) in self.distances_m.iter().zip(grid) {
                out.push_str(&axis(*d, 100.0));
                for v in row {
                    out.push(',');
                    out.push_str(&v.map_or_else(|| "-".to_string(), |v| cm(v, decimals)));
                }
                out.push('\n');
            }
            out
        };
        (write(&self.mean_m, 3), write(&self.std_m, 4))
    }

    /// Load the CSV text back through the core's loader (the check).
    pub fn characterisation(&self, set: &str) -> Result<SonarCharacterisation, CalibrationError> {
        let (m, s) = self.csv_strings();
        SonarCharacterisation::from_csv_str(&m, &s, set)
    }
}

/// One cell of a comparison with a reference characterisation.
#[derive(Debug, Clone, PartialEq)]
pub struct CellDiff {
    pub distance_m: f64,
    pub angle_rad: f64,
    pub fitted_mean_m: Option<f64>,
    pub reference_mean_m: Option<f64>,
    pub fitted_std_m: Option<f64>,
    pub reference_std_m: Option<f64>,
}

impl CellDiff {
    pub fn mean_diff_m(&self) -> Option<f64> {
        Some(self.fitted_mean_m? - self.reference_mean_m?)
    }

    pub fn std_ratio(&self) -> Option<f64> {
        Some(self.fitted_std_m? / self.reference_std_m?).filter(|r| r.is_finite())
    }

    /// `both`, `fitted only`, `reference only` or `neither`.
    pub fn status(&self) -> &'static str {
        match (self.fitted_mean_m.is_some(), self.reference_mean_m.is_some()) {
            (true, true) => "both",
            (true, false) => "fitted only",
            (false, true) => "reference only",
            (false, false) => "neither",
        }
    }
}

/// Compare `fitted` with `reference` at every node of `fitted`'s grid
/// (the reference interpolated there, as the core would, §8.8).
pub fn compare(fitted: &Tables, reference: &SonarCharacterisation) -> Vec<CellDiff> {
    let mut out = Vec::new();
    for (r, &d) in fitted.distances_m.iter().enumerate() {
        for (k, &a) in fitted.angles_rad.iter().enumerate() {
            let at = |g: &Grid2| g.get(r).and_then(|row| row.get(k)).copied().flatten();
            let diff = CellDiff {
                distance_m: d,
                angle_rad: a,
                fitted_mean_m: at(&fitted.mean_m),
                reference_mean_m: reference.mean_range_m(d, a),
                fitted_std_m: at(&fitted.std_m),
                reference_std_m: reference.std_range_m(d, a),
            };
            if diff.status() != "neither" {
                out.push(diff);
            }
        }
    }
    out
}

/// The comparison as CSV (cm, degrees).
pub fn compare_csv(diffs: &[CellDiff]) -> String {
    let f =
        |v: Option<f64>, scale: f64| v.map_or_else(String::new, |v| format!("{:.4}", v * scale));
    let mut out = String::from(
        "distance_cm,angle_deg,status,fitted_mean_cm,reference_mean_cm,mean_diff_cm,fitted_std_cm,reference_std_cm,std_ratio\n",
    );
    for d in diffs {
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            axis(d.distance_m, 100.0),
            axis(d.angle_rad.to_degrees(), 1.0),
            d.status(),
            f(d.fitted_mean_m, 100.0),
            f(d.reference_mean_m, 100.0),
            f(d.mean_diff_m(), 100.0),
            f(d.fitted_std_m, 100.0),
            f(d.reference_std_m, 100.0),
            f(d.std_ratio(), 1.0),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pears1989_round_trips_through_the_writer() {
        let t = SonarCharacterisation::pears1989().unwrap();
        let mut tables = Tables {
            distances_m: t.distances_m().to_vec(),
            angles_rad: t.angles_rad().to_vec(),
            mean_m: vec![],
            std_m: vec![],
        };
        for r in 0..t.distances_m().len() {
            tables.mean_m.push((0..t.angles_rad().len()).map(|k| t.mean_cell_m(r, k)).collect());
            tables.std_m.push((0..t.angles_rad().len()).map(|k| t.std_cell_m(r, k)).collect());
        }
        let (m, _) = tables.csv_strings();
        assert!(m.starts_with("true_distance_cm/incidence_deg,0,10,15,20,22.5,25,"), "{m}");
        assert!(m.contains("\n60,65.3,65.7,-,67.5,-,69.7,74,-,"), "{m}");
        let back = tables.characterisation("x").unwrap();
        for r in 0..t.distances_m().len() {
            for k in 0..t.angles_rad().len() {
                let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
                    (Some(a), Some(b)) => (a - b).abs() < 1e-12,
                    (a, b) => a.is_none() && b.is_none(),
                };
                assert!(close(back.mean_cell_m(r, k), t.mean_cell_m(r, k)));
                assert!(close(back.std_cell_m(r, k), t.std_cell_m(r, k)));
            }
        }
        let diffs = compare(&tables, &t);
        let both: Vec<_> = diffs.iter().filter(|d| d.status() == "both").collect();
        assert_eq!(both.len(), tables.present());
        assert!(both.iter().all(|d| d.mean_diff_m().unwrap().abs() < 1e-12));
        // The rest are the interior gaps the reference bridges (15° at 20–90 cm).
        let others: Vec<_> = diffs.iter().filter(|d| d.status() != "both").collect();
        assert_eq!(others.len(), diffs.len() - both.len());
        assert!(others.iter().all(|d| d.status() == "reference only"));
    }
}
