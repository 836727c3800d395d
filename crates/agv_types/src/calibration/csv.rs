//! The CSV form of one characterisation table (see
//! `calibration/pears1989/README.md`): a header `true_distance_cm/incidence_deg,a₁,a₂,…`
//! with the angles in degrees, then one row per true distance in cm with
//! one value per angle in cm, `-` for a missing cell. Blank lines are
//! ignored; cells may carry surrounding whitespace.
//!
//! Parsing here checks only the form (numbers, finiteness, row lengths,
//! strictly increasing axes); the caller checks units and consistency.

use super::error::CalibrationProblem;

/// The first header cell: names both axes and their units.
pub const CORNER_CELL: &str = "true_distance_cm/incidence_deg";

/// One table as written, in its file units (cm, degrees).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RawTable {
    pub header_line: usize,
    pub angles_deg: Vec<f64>,
    pub distances_cm: Vec<f64>,
    /// `cells[row][column]`, in cm.
    pub cells: Vec<Vec<Option<f64>>>,
    /// 1-based line number of each data row.
    pub row_lines: Vec<usize>,
}

/// A problem located in a file (line, column are 1-based).
pub(super) type Located = (Option<usize>, Option<usize>, CalibrationProblem);

fn at(line: usize, column: usize, problem: CalibrationProblem) -> Located {
    (Some(line), Some(column), problem)
}

fn number(text: &str, line: usize, column: usize) -> Result<f64, Located> {
    let v: f64 = text
        .parse()
        .map_err(|_| at(line, column, CalibrationProblem::NotANumber { text: text.to_string() }))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(at(line, column, CalibrationProblem::NotFinite { text: text.to_string() }))
    }
}

fn increasing(
    axis: &'static str,
    previous: Option<f64>,
    value: f64,
    line: usize,
    column: usize,
) -> Result<(), Located> {
    match previous {
        Some(p) if value <= p => Err(at(
            line,
            column,
            CalibrationProblem::AxisNotIncreasing { axis, previous: p, value },
        )),
        _ => Ok(()),
    }
}

pub(super) fn parse(text: &str) -> Result<RawTable, Located> {
    let mut lines =
        text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err((None, None, CalibrationProblem::Empty));
    };
    let mut header_cells = header.split(',').map(str::trim);
    let corner = header_cells.next().unwrap_or("");
    if corner != CORNER_CELL {
        return Err(at(
            header_line,
            1,
            CalibrationProblem::BadHeader { expected: CORNER_CELL, found: corner.to_string() },
        ));
    }
    let mut angles_deg = Vec::new();
    for (i, cell) in header_cells.enumerate() {
        let column = i + 2;
        let a = number(cell, header_line, column)?;
        increasing("angle", angles_deg.last().copied(), a, header_line, column)?;
        angles_deg.push(a);
    }
    let mut table = RawTable {
        header_line,
        angles_deg,
        distances_cm: Vec::new(),
        cells: Vec::new(),
        row_lines: Vec::new(),
    };
    for (line, row) in lines {
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        let expected = table.angles_deg.len() + 1;
        if cells.len() != expected {
            return Err((
                Some(line),
                None,
                CalibrationProblem::RaggedRow { expected, found: cells.len() },
            ));
        }
        let mut cells = cells.into_iter();
        let d = number(cells.next().unwrap_or(""), line, 1)?;
        increasing("distance", table.distances_cm.last().copied(), d, line, 1)?;
        let mut values = Vec::with_capacity(expected - 1);
        for (i, cell) in cells.enumerate() {
            let column = i + 2;
            values.push(if cell == "-" {
                None
            } else {
                let v = number(cell, line, column)?;
                if v < 0.0 {
                    return Err(at(line, column, CalibrationProblem::Negative { value: v }));
                }
                Some(v)
            });
        }
        table.distances_cm.push(d);
        table.cells.push(values);
        table.row_lines.push(line);
    }
    if table.angles_deg.is_empty() || table.cells.is_empty() {
        return Err((Some(header_line), None, CalibrationProblem::Empty));
    }
    Ok(table)
}

/// Shortest decimal of `v` rounded to 1e-9 (the tables' printed values
/// survive the cm ↔ m and degree ↔ radian conversions exactly).
fn decimal(v: f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    if r == 0.0 { "0".to_string() } else { format!("{r}") }
}

pub(super) fn write(
    angles_deg: impl Iterator<Item = f64>,
    rows: impl Iterator<Item = (f64, Vec<Option<f64>>)>,
) -> String {
    let mut out = String::from(CORNER_CELL);
    for a in angles_deg {
        out.push(',');
        out.push_str(&decimal(a));
    }
    out.push('\n');
    for (d, cells) in rows {
        out.push_str(&decimal(d));
        for c in cells {
            out.push(',');
            out.push_str(&c.map_or_else(|| "-".to_string(), decimal));
        }
        out.push('\n');
    }
    out
}
