//! Per-event tables of a validation (`agvtool validate --events DIR`),
//! in `agv_replay`'s polars-free typed columns: one row per true notch
//! passage with its match, one row per position fix, one row per frame
//! with the bands and the true error.
//!
//! Invariant: every column has one value per row; an absent value (no
//! match, no truth) is `None` (a null in the file), never a number.

use agv_replay::table::{Column, ColumnData};

use crate::collect::Observations;
use crate::metrics::{Scoring, match_notches};

/// A table: its columns and row count.
#[derive(Debug, Clone)]
pub struct EventTable {
    pub columns: Vec<Column>,
    pub rows: usize,
}

fn s(ns: u64) -> Option<f64> {
    Some(ns as f64 * 1e-9)
}

/// One row per true notch passage of every log under every variant.
pub fn passage_table(runs: &[(&str, &Observations)], scoring: &Scoring) -> EventTable {
    let (mut variant, mut log, mut sensor) = (Vec::new(), Vec::new(), Vec::new());
    let (mut board, mut notch, mut stamp, mut along) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut visible, mut eligible, mut matched) = (Vec::new(), Vec::new(), Vec::new());
    let mut reason = Vec::new();
    let (mut det_stamp, mut error, mut verdict) = (Vec::new(), Vec::new(), Vec::new());
    for (name, obs) in runs {
        let matches = match_notches(obs, scoring);
        for (pi, p) in obs.passages.iter().enumerate() {
            let m = matches.iter().find(|m| m.passage == pi);
            let d = m.and_then(|m| obs.detections.get(m.detection));
            variant.push(name.to_string());
            log.push(obs.source.clone());
            sensor.push(p.passage.sensor.name().to_string());
            board.push(p.passage.board as u64);
            notch.push(p.passage.notch as u64);
            stamp.push(s(p.passage.stamp_ns));
            along.push(Some(p.passage.along_m));
            visible.push(p.passage.visible);
            eligible.push(p.eligible);
            reason.push(p.ineligible.map_or("", |r| r.name()).to_string());
            matched.push(m.is_some());
            det_stamp.push(d.and_then(|d| s(d.stamp_ns)));
            error.push(m.map(|m| m.error_m));
            verdict.push(d.map_or(String::new(), |d| format!("{:?}", d.verdict).to_lowercase()));
        }
    }
    let rows = variant.len();
    EventTable {
        columns: vec![
            Column { name: "variant", data: ColumnData::Str(variant) },
            Column { name: "log", data: ColumnData::Str(log) },
            Column { name: "sensor", data: ColumnData::Str(sensor) },
            Column { name: "board", data: ColumnData::U64(board) },
            Column { name: "notch", data: ColumnData::U64(notch) },
            Column { name: "passage_s", data: ColumnData::F64(stamp) },
            Column { name: "along_m", data: ColumnData::F64(along) },
            Column { name: "visible", data: ColumnData::Bool(visible) },
            Column { name: "eligible", data: ColumnData::Bool(eligible) },
            Column { name: "ineligible_reason", data: ColumnData::Str(reason) },
            Column { name: "matched", data: ColumnData::Bool(matched) },
            Column { name: "detection_s", data: ColumnData::F64(det_stamp) },
            Column { name: "position_error_m", data: ColumnData::F64(error) },
            Column { name: "verdict", data: ColumnData::Str(verdict) },
        ],
        rows,
    }
}

/// One row per frame with a correction, of every log under every variant.
pub fn fix_table(runs: &[(&str, &Observations)]) -> EventTable {
    let (mut variant, mut log, mut stamp, mut kind) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut dist = Vec::new();
    let (mut ex, mut ey, mut eh, mut along, mut across) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (name, obs) in runs {
        for f in &obs.fixes {
            variant.push(name.to_string());
            log.push(obs.source.clone());
            stamp.push(s(f.stamp_ns));
            dist.push(Some(f.distance_m));
            kind.push(f.kind.name().to_string());
            ex.push(Some(f.error_x_m));
            ey.push(Some(f.error_y_m));
            eh.push(Some(f.error_heading_rad));
            along.push(f.error_along_m);
            across.push(f.error_across_m);
        }
    }
    let rows = variant.len();
    EventTable {
        columns: vec![
            Column { name: "variant", data: ColumnData::Str(variant) },
            Column { name: "log", data: ColumnData::Str(log) },
            Column { name: "stamp_s", data: ColumnData::F64(stamp) },
            Column { name: "distance_m", data: ColumnData::F64(dist) },
            Column { name: "kind", data: ColumnData::Str(kind) },
            Column { name: "error_x_m", data: ColumnData::F64(ex) },
            Column { name: "error_y_m", data: ColumnData::F64(ey) },
            Column { name: "error_heading_rad", data: ColumnData::F64(eh) },
            Column { name: "error_along_m", data: ColumnData::F64(along) },
            Column { name: "error_across_m", data: ColumnData::F64(across) },
        ],
        rows,
    }
}

/// One row per scored frame: the bands' half-widths, the true error and
/// whether the truth was inside.
pub fn band_table(runs: &[(&str, &Observations)]) -> EventTable {
    let (mut variant, mut log, mut stamp, mut dist) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut cols: [Vec<Option<f64>>; 6] = Default::default();
    let mut inside: [Vec<bool>; 3] = Default::default();
    for (name, obs) in runs {
        for b in &obs.bands {
            variant.push(name.to_string());
            log.push(obs.source.clone());
            stamp.push(s(b.stamp_ns));
            dist.push(Some(b.distance_m));
            for (c, v) in cols.iter_mut().zip([
                b.half_x_m,
                b.half_y_m,
                b.half_heading_rad,
                b.error_x_m,
                b.error_y_m,
                b.error_heading_rad,
            ]) {
                c.push(Some(v));
            }
            for (c, v) in inside.iter_mut().zip([b.inside_x, b.inside_y, b.inside_heading]) {
                c.push(v);
            }
        }
    }
    let rows = variant.len();
    let [hx, hy, hh, ex, ey, eh] = cols;
    let [ix, iy, ih] = inside;
    EventTable {
        columns: vec![
            Column { name: "variant", data: ColumnData::Str(variant) },
            Column { name: "log", data: ColumnData::Str(log) },
            Column { name: "stamp_s", data: ColumnData::F64(stamp) },
            Column { name: "distance_m", data: ColumnData::F64(dist) },
            Column { name: "half_x_m", data: ColumnData::F64(hx) },
            Column { name: "half_y_m", data: ColumnData::F64(hy) },
            Column { name: "half_heading_rad", data: ColumnData::F64(hh) },
            Column { name: "error_x_m", data: ColumnData::F64(ex) },
            Column { name: "error_y_m", data: ColumnData::F64(ey) },
            Column { name: "error_heading_rad", data: ColumnData::F64(eh) },
            Column { name: "inside_x", data: ColumnData::Bool(ix) },
            Column { name: "inside_y", data: ColumnData::Bool(iy) },
            Column { name: "inside_heading", data: ColumnData::Bool(ih) },
        ],
        rows,
    }
}
