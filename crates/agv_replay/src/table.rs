//! One row per replayed frame, held column by column (for `--out`: the
//! table crate writes it as CSV or Parquet).
//!
//! Invariant: every column has exactly one value per frame pushed; values
//! absent in a frame (no truth, no measurement) are `None`, never a
//! sentinel number.

use agv_guidance::guidance::{CorrectionKind, GuidanceEvent};
use agv_types::state::Status;

use crate::sink::{FrameRecord, Scene, Sink, SinkError};
use crate::summary::Summary;

/// The values of one column.
#[derive(Debug, Clone, PartialEq)]
pub enum ColumnData {
    F64(Vec<Option<f64>>),
    U64(Vec<u64>),
    Bool(Vec<bool>),
    Str(Vec<String>),
}

impl ColumnData {
    pub fn len(&self) -> usize {
        match self {
            ColumnData::F64(v) => v.len(),
            ColumnData::U64(v) => v.len(),
            ColumnData::Bool(v) => v.len(),
            ColumnData::Str(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A named column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: &'static str,
    pub data: ColumnData,
}

/// The frame table being built.
#[derive(Debug, Clone, Default)]
pub struct FrameTable {
    columns: Vec<Column>,
    rows: usize,
}

/// One correction of a frame (a `Corrected` event).
struct Applied {
    kind: CorrectionKind,
    dx_m: f64,
    dy_m: f64,
    dheading_rad: f64,
}

fn status_name(s: &Status) -> &'static str {
    match s {
        Status::Running => "running",
        Status::Stopped => "stopped",
        Status::Finished => "finished",
        Status::Aborted { .. } => "aborted",
        Status::Lost { .. } => "lost",
    }
}

impl FrameTable {
    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// Drop the rows, keeping the columns' names and types (after a row
    /// group was written out).
    pub fn clear_rows(&mut self) {
        for c in &mut self.columns {
            match &mut c.data {
                ColumnData::F64(v) => v.clear(),
                ColumnData::U64(v) => v.clear(),
                ColumnData::Bool(v) => v.clear(),
                ColumnData::Str(v) => v.clear(),
            }
        }
        self.rows = 0;
    }

    fn f64(&mut self, i: &mut usize, name: &'static str, v: Option<f64>) {
        self.put(
            i,
            name,
            || ColumnData::F64(Vec::new()),
            |c| {
                if let ColumnData::F64(x) = c {
                    x.push(v)
                }
            },
        );
    }

    fn u64(&mut self, i: &mut usize, name: &'static str, v: u64) {
        self.put(
            i,
            name,
            || ColumnData::U64(Vec::new()),
            |c| {
                if let ColumnData::U64(x) = c {
                    x.push(v)
                }
            },
        );
    }

    fn bool(&mut self, i: &mut usize, name: &'static str, v: bool) {
        self.put(
            i,
            name,
            || ColumnData::Bool(Vec::new()),
            |c| {
                if let ColumnData::Bool(x) = c {
                    x.push(v)
                }
            },
        );
    }

    fn str(&mut self, i: &mut usize, name: &'static str, v: String) {
        self.put(
            i,
            name,
            || ColumnData::Str(Vec::new()),
            |c| {
                if let ColumnData::Str(x) = c {
                    x.push(v)
                }
            },
        );
    }

    /// Push into column `*i` (creating it on the first row), then advance.
    fn put(
        &mut self,
        i: &mut usize,
        name: &'static str,
        new: impl FnOnce() -> ColumnData,
        push: impl FnOnce(&mut ColumnData),
    ) {
        if self.columns.len() == *i {
            self.columns.push(Column { name, data: new() });
        }
        if let Some(c) = self.columns.get_mut(*i) {
            push(&mut c.data);
        }
        *i += 1;
    }

    /// Append the row of one frame.
    pub fn push(&mut self, r: &FrameRecord<'_>) {
        self.push_labelled(r, None);
    }

    /// Append the row of one frame, first with a `variant` column holding
    /// `variant` (an A/B replay's rows, one run after another; every row
    /// of a table must be pushed with a label or every row without).
    pub fn push_labelled(&mut self, r: &FrameRecord<'_>, variant: Option<&str>) {
        let s = &r.output.state;
        let mut i = 0;
        if let Some(v) = variant {
            self.str(&mut i, "variant", v.to_string());
        }
        self.u64(&mut i, "frame", r.index as u64);
        self.u64(&mut i, "stamp_ns", s.stamp_ns);
        self.str(&mut i, "status", status_name(&s.status).to_string());
        self.u64(&mut i, "command_index", s.command_index as u64);
        self.f64(&mut i, "x_m", Some(s.pose.x_m));
        self.f64(&mut i, "y_m", Some(s.pose.y_m));
        self.f64(&mut i, "heading_rad", Some(s.pose.heading_rad));
        self.f64(&mut i, "band_x_lo_m", Some(s.bands.x_lo_m));
        self.f64(&mut i, "band_x_hi_m", Some(s.bands.x_hi_m));
        self.f64(&mut i, "band_y_lo_m", Some(s.bands.y_lo_m));
        self.f64(&mut i, "band_y_hi_m", Some(s.bands.y_hi_m));
        self.f64(&mut i, "band_heading_lo_rad", Some(s.bands.heading_lo_rad));
        self.f64(&mut i, "band_heading_hi_rad", Some(s.bands.heading_hi_rad));
        self.f64(&mut i, "local_x_m", Some(s.local.x_m));
        self.f64(&mut i, "local_y_m", Some(s.local.y_m));
        self.f64(&mut i, "local_heading_rad", Some(s.local.heading_rad));
        self.f64(&mut i, "remaining_m", Some(s.remaining_m));
        self.f64(&mut i, "demand_speed_m_s", Some(s.demand_speed_m_s));
        self.f64(&mut i, "base_speed_m_s", Some(s.base_speed_m_s));
        self.f64(&mut i, "k_p", Some(s.k_p));
        self.f64(&mut i, "k_pd", Some(s.k_pd));
        self.f64(&mut i, "curvature_segment_per_m", Some(s.curvature.segment_per_m));
        self.f64(&mut i, "curvature_local_per_m", Some(s.curvature.local_position_per_m));
        self.f64(&mut i, "curvature_demand_per_m", Some(s.curvature.demand_per_m));
        self.f64(&mut i, "curvature_applied_per_m", Some(s.curvature.applied_per_m));
        self.f64(&mut i, "wheel_left_steps_per_s", Some(s.wheels.left_steps_per_s));
        self.f64(&mut i, "wheel_right_steps_per_s", Some(s.wheels.right_steps_per_s));
        self.bool(&mut i, "obstacle", s.obstacle);
        let d = r.output.datproc.as_ref();
        self.str(&mut i, "board_side", d.map_or(String::new(), |d| format!("{:?}", d.side)));
        let sensors = [
            (
                d.map(|d| &d.rear),
                ["rear_line_end_m", "rear_line_gradient", "rear_readings", "rear_in_notch"],
            ),
            (
                d.map(|d| &d.front),
                ["front_line_end_m", "front_line_gradient", "front_readings", "front_in_notch"],
            ),
        ];
        for (sr, [end_name, grad_name, readings_name, notch_name]) in sensors {
            let line = sr.and_then(|s| s.line);
            self.f64(&mut i, end_name, line.map(|l| l.end_y_m()));
            self.f64(&mut i, grad_name, line.map(|l| l.b1));
            self.u64(&mut i, readings_name, sr.map_or(0, |s| s.readings as u64));
            self.bool(&mut i, notch_name, sr.is_some_and(|s| s.in_notch));
        }
        let m = d.and_then(|d| d.measurement);
        self.f64(&mut i, "measured_y_m", m.map(|m| m.y_m));
        self.f64(&mut i, "measured_heading_rad", m.map(|m| m.heading_rad));
        self.f64(&mut i, "measured_half_y_m", m.map(|m| m.half_y_m));
        self.f64(&mut i, "measured_half_heading_rad", m.map(|m| m.half_heading_rad));
        // A frame may carry a lateral and one or two notch corrections: the
        // kinds are joined with '+', the changes summed.
        let corrections: Vec<Applied> = r
            .output
            .events
            .iter()
            .filter_map(|e| match *e {
                GuidanceEvent::Corrected { kind, dx_m, dy_m, dheading_rad } => {
                    Some(Applied { kind, dx_m, dy_m, dheading_rad })
                }
                _ => None,
            })
            .collect();
        let kinds: Vec<&str> = corrections.iter().map(|c| c.kind.name()).collect();
        let sum = |f: fn(&Applied) -> f64| {
            (!corrections.is_empty()).then(|| corrections.iter().map(f).sum::<f64>())
        };
        self.str(&mut i, "correction", kinds.join("+"));
        self.f64(&mut i, "correction_dx_m", sum(|c| c.dx_m));
        self.f64(&mut i, "correction_dy_m", sum(|c| c.dy_m));
        self.f64(&mut i, "correction_dheading_rad", sum(|c| c.dheading_rad));
        let refusals: Vec<&str> = r
            .output
            .events
            .iter()
            .filter_map(|e| match e {
                GuidanceEvent::CorrectionRefused { refusal } => Some(refusal.name()),
                _ => None,
            })
            .collect();
        self.str(&mut i, "refusal", refusals.join("+"));
        let notch = r.output.events.iter().find_map(|e| match e {
            GuidanceEvent::NotchIdentified { true_x_m, measured_x_m, .. } => {
                Some((*true_x_m, *measured_x_m))
            }
            _ => None,
        });
        self.f64(&mut i, "notch_true_x_m", notch.map(|n| n.0));
        self.f64(&mut i, "notch_measured_x_m", notch.map(|n| n.1));
        // The on-line odometric calibration (`adaptation.enabled`).
        let a = r.output.state.adaptation;
        self.f64(&mut i, "adapted_diameter_ratio", a.map(|a| a.diameter_ratio));
        self.f64(&mut i, "adapted_diameter_ratio_sigma", a.map(|a| a.diameter_ratio_sigma));
        self.f64(&mut i, "adapted_wheelbase_scale", a.map(|a| a.wheelbase_scale));
        self.f64(&mut i, "adapted_wheelbase_scale_sigma", a.map(|a| a.wheelbase_scale_sigma));
        self.u64(&mut i, "events", r.output.events.len() as u64);
        let t = r.truth.map(|t| t.pose);
        self.f64(&mut i, "truth_x_m", t.map(|p| p.x_m));
        self.f64(&mut i, "truth_y_m", t.map(|p| p.y_m));
        self.f64(&mut i, "truth_heading_rad", t.map(|p| p.heading_rad));
        self.rows += 1;
    }
}

/// Where a [`TableSink`] hands its rows, a row group at a time (the table
/// crate's Parquet and CSV writers).
pub trait RowGroups {
    /// Append `rows` as one row group.
    fn write(&mut self, rows: &FrameTable) -> Result<(), SinkError>;
    /// Complete the output (footer, atomic rename).
    fn finish(self: Box<Self>) -> Result<(), SinkError>;
}

/// A sink that builds the [`FrameTable`]: whole (`out` unset), or handed
/// to `out` every `rows_per_group` rows and at the end of each run, so
/// that memory holds one row group, not the log.
#[derive(Default)]
pub struct TableSink {
    pub table: FrameTable,
    /// Label the rows with this variant (`replay --variant`: set before
    /// each run, the baseline's included).
    pub variant: Option<String>,
    pub out: Option<Box<dyn RowGroups>>,
    /// Rows per group handed to `out` (0: only at the end of a run).
    pub rows_per_group: usize,
    /// Rows handed to `out` so far.
    pub rows_written: usize,
}

impl std::fmt::Debug for TableSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TableSink")
            .field("rows", &self.table.rows())
            .field("variant", &self.variant)
            .field("streaming", &self.out.is_some())
            .field("rows_written", &self.rows_written)
            .finish_non_exhaustive()
    }
}

/// Rows per Parquet row group by default (about 1 MiB of a frame table's
/// ~60 columns).
pub const ROWS_PER_GROUP: usize = 16_384;

impl TableSink {
    /// A sink writing row groups of `rows_per_group` rows to `out`.
    pub fn streaming(out: Box<dyn RowGroups>, rows_per_group: usize) -> Self {
        Self { out: Some(out), rows_per_group, ..Self::default() }
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        if let Some(out) = self.out.as_mut()
            && self.table.rows() > 0
        {
            out.write(&self.table)?;
            self.rows_written += self.table.rows();
            self.table.clear_rows();
        }
        Ok(())
    }
}

impl TableSink {
    /// Hand on the last rows and complete the output; the rows written.
    pub fn finish(mut self) -> Result<usize, SinkError> {
        self.flush()?;
        if let Some(out) = self.out.take() {
            out.finish()?;
        }
        Ok(self.rows_written)
    }
}

impl Sink for TableSink {
    fn begin(&mut self, _scene: &Scene<'_>) -> Result<(), SinkError> {
        Ok(())
    }

    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<(), SinkError> {
        self.table.push_labelled(record, self.variant.as_deref());
        if self.rows_per_group > 0 && self.table.rows() >= self.rows_per_group {
            self.flush()?;
        }
        Ok(())
    }

    fn end(&mut self, _summary: &Summary) -> Result<(), SinkError> {
        self.flush()
    }
}
