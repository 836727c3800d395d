//! The sample table (polars): one row per transmit, with the cell it
//! snapped to and the segment it belongs to, and the per-cell counts.
//!
//! A *segment* is a run of consecutive transmits of one sensor in one log
//! that stay in one cell (a static test is one segment per sensor; a
//! board pass breaks into segments where it leaves a cell or comes near a
//! notch or board end). The recursive filter and the autocorrelation are
//! computed per segment, never across a break.
//!
//! Invariant: [`SampleTable::sorted`] is sorted by (source, row, column,
//! segment, stamp), so each cell and each segment is one contiguous
//! slice.

use std::collections::HashMap;

use agv_types::SensorId;
use polars::prelude::*;

use crate::grid::Grid;
use crate::input::{EchoSample, SampleSource};

/// Column names of the sample table.
pub mod columns {
    pub const SEGMENT: &str = "segment";
    pub const LOG: &str = "log";
    pub const SENSOR: &str = "sensor";
    pub const SOURCE: &str = "source";
    pub const ROW: &str = "row";
    pub const COL: &str = "col";
    pub const STAMP: &str = "stamp_ns";
    pub const ECHO: &str = "echo";
    pub const RANGE: &str = "range_m";
    pub const TICKS: &str = "tof_ticks";
    pub const TRUE_DISTANCE: &str = "true_distance_m";
    pub const INCIDENCE: &str = "incidence_rad";
    pub const OFFSET: &str = "offset_m";
}
use columns as c;

/// The samples as a polars frame plus the per-cell counts.
#[derive(Debug, Clone)]
pub struct SampleTable {
    /// Every transmit (off-grid ones with row = col = −1).
    pub all: DataFrame,
    /// On-grid transmits with an echo, sorted (see the module doc).
    pub sorted: DataFrame,
    /// Per (source, row, col): transmits and echoes.
    pub counts: DataFrame,
}

fn source_code(s: SampleSource) -> u8 {
    match s {
        SampleSource::Static => 0,
        SampleSource::Pass => 1,
    }
}

/// A grid node `(row, column)`, `None` off the grid.
type Cell = Option<(usize, usize)>;

/// Decode a source code of the table.
pub fn source_of(code: u8) -> SampleSource {
    if code == 0 { SampleSource::Static } else { SampleSource::Pass }
}

/// Build the table. Pass samples closer than `min_clearance_m` to a notch
/// edge or board end are kept off-grid (the split echoes there, §8.4, are
/// not the characterisation of a plain face).
pub fn build(
    samples: &[EchoSample],
    grid: &Grid,
    min_clearance_m: f64,
) -> PolarsResult<SampleTable> {
    let n = samples.len();
    let mut segment = Vec::with_capacity(n);
    let mut row = Vec::with_capacity(n);
    let mut column = Vec::with_capacity(n);
    let mut last: HashMap<(u32, SensorId), (Cell, u32)> = HashMap::new();
    let mut next_segment = 0u32;
    for s in samples {
        let usable = s.source == SampleSource::Static || s.clearance_m >= min_clearance_m;
        let cell = if usable { grid.snap(s.true_distance_m, s.incidence_rad) } else { None };
        let entry = last.entry((s.log, s.sensor)).or_insert((None, u32::MAX));
        if entry.1 == u32::MAX || entry.0 != cell {
            *entry = (cell, next_segment);
            next_segment += 1;
        }
        segment.push(entry.1);
        let (r, k) = cell.map_or((-1, -1), |(r, k)| (r as i32, k as i32));
        row.push(r);
        column.push(k);
    }
    let all = DataFrame::new(
        n,
        vec![
            Column::new(c::SEGMENT.into(), segment),
            Column::new(c::LOG.into(), samples.iter().map(|s| s.log).collect::<Vec<u32>>()),
            Column::new(
                c::SENSOR.into(),
                samples.iter().map(|s| s.sensor.name()).collect::<Vec<&str>>(),
            ),
            Column::new(
                c::SOURCE.into(),
                samples.iter().map(|s| u32::from(source_code(s.source))).collect::<Vec<u32>>(),
            ),
            Column::new(c::ROW.into(), row),
            Column::new(c::COL.into(), column),
            Column::new(c::STAMP.into(), samples.iter().map(|s| s.stamp_ns).collect::<Vec<u64>>()),
            Column::new(
                c::ECHO.into(),
                samples.iter().map(|s| s.range_m.is_some()).collect::<Vec<bool>>(),
            ),
            Column::new(
                c::RANGE.into(),
                samples.iter().map(|s| s.range_m).collect::<Vec<Option<f64>>>(),
            ),
            Column::new(
                c::TICKS.into(),
                samples
                    .iter()
                    .map(|s| s.range_m.and(s.tof_ticks).map(f64::from))
                    .collect::<Vec<Option<f64>>>(),
            ),
            Column::new(
                c::TRUE_DISTANCE.into(),
                samples.iter().map(|s| s.true_distance_m).collect::<Vec<f64>>(),
            ),
            Column::new(
                c::INCIDENCE.into(),
                samples.iter().map(|s| s.incidence_rad).collect::<Vec<f64>>(),
            ),
        ],
    )?;
    let on_grid = all
        .clone()
        .lazy()
        .filter(col(c::ROW).gt_eq(lit(0)))
        .with_column((col(c::RANGE) - col(c::TRUE_DISTANCE)).alias(c::OFFSET));
    let counts = on_grid
        .clone()
        .group_by([col(c::SOURCE), col(c::ROW), col(c::COL)])
        .agg([
            len().alias("transmits"),
            col(c::ECHO).cast(DataType::UInt32).sum().alias("echoes"),
            col(c::SEGMENT).n_unique().alias("segments"),
        ])
        .sort([c::SOURCE, c::ROW, c::COL], SortMultipleOptions::default())
        .collect()?;
    let sorted = on_grid
        .filter(col(c::ECHO))
        .sort(
            [c::SOURCE, c::ROW, c::COL, c::SEGMENT, c::STAMP],
            SortMultipleOptions::default().with_maintain_order(true),
        )
        .collect()?;
    Ok(SampleTable { all, sorted, counts })
}

/// A column as `f64` values (nulls as NaN).
pub fn f64s(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    Ok(df.column(name)?.f64()?.to_vec().into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// A column as `i64` values (nulls as −1), whatever its integer type.
pub fn ints(df: &DataFrame, name: &str) -> PolarsResult<Vec<i64>> {
    let s = df.column(name)?.cast(&DataType::Int64)?;
    Ok(s.i64()?.to_vec().into_iter().map(|v| v.unwrap_or(-1)).collect())
}
