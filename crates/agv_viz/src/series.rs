//! Column buffers: time series and text-log rows are collected here and
//! sent with `send_columns`, one chunk per entity per block, instead of
//! one `log` call per sample (≈ 40× faster on rerun 0.36.3).
//!
//! Invariant: every buffered row carries both timelines, [`LOG_TIME`]
//! (duration, ns since the run's start) and [`FRAME`] (sequence), and
//! rows of one entity are sent in the order they were pushed.

use std::collections::BTreeMap;

use rerun::log::TimeColumn;
use rerun::{RecordingStream, RecordingStreamError, Scalars, SerializationError, TextLog};

/// Why buffered rows could not be sent to the recording; names the entity.
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    #[error("{path}: cannot serialise the columns: {source}")]
    Serialize { path: String, source: SerializationError },
    #[error("{path}: {source}")]
    Stream { path: String, source: RecordingStreamError },
}

/// Map a serialisation error of entity `path`.
pub(crate) fn serialize_err(path: &str) -> impl FnOnce(SerializationError) -> SendError + '_ {
    move |source| SendError::Serialize { path: path.to_string(), source }
}

/// Map a recording-stream error of entity `path`.
pub(crate) fn stream_err(path: &str) -> impl FnOnce(RecordingStreamError) -> SendError + '_ {
    move |source| SendError::Stream { path: path.to_string(), source }
}

/// Timeline of the frame stamps (ns from the start of the run).
pub const LOG_TIME: &str = "log_time";
/// Timeline of the frame index in the log.
pub const FRAME: &str = "frame";

/// Saturating `u64` → `i64` for timeline values.
pub fn time_value(v: u64) -> i64 {
    i64::try_from(v).unwrap_or(i64::MAX)
}

/// The two timelines of buffered rows.
#[derive(Debug, Default)]
pub struct Index {
    times_ns: Vec<i64>,
    frames: Vec<i64>,
}

impl Index {
    pub fn push(&mut self, stamp_ns: u64, frame: u64) {
        self.times_ns.push(time_value(stamp_ns));
        self.frames.push(time_value(frame));
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn take_columns(&mut self) -> [TimeColumn; 2] {
        [
            TimeColumn::new_duration_nanos(LOG_TIME, std::mem::take(&mut self.times_ns)),
            TimeColumn::new_sequence(FRAME, std::mem::take(&mut self.frames)),
        ]
    }
}

#[derive(Debug, Default)]
struct ScalarColumn {
    index: Index,
    values: Vec<f64>,
    /// Stamp and frame of the last sample pushed (kept across sends).
    last: Option<(u64, u64)>,
}

/// A series with no sample for longer than this (two and a half control
/// intervals) has a gap.
pub const GAP_NS: u64 = 250_000_000;

/// Buffered scalar series, keyed by entity path.
#[derive(Debug, Default)]
pub struct SeriesBuffer {
    series: BTreeMap<String, ScalarColumn>,
    rows: usize,
}

impl SeriesBuffer {
    /// Buffer one sample. Non-finite values are dropped. A sample more
    /// than [`GAP_NS`] after the series' previous one is preceded by a NaN
    /// 1 ns after that one: the viewer breaks a line at a NaN, so a stretch
    /// without data (no board, a curve) reads as a gap, not as a straight
    /// line across it.
    pub fn push(&mut self, path: &str, stamp_ns: u64, frame: u64, value: f64) {
        if !value.is_finite() {
            return;
        }
        let column = match self.series.get_mut(path) {
            Some(c) => c,
            None => self.series.entry(path.to_string()).or_default(),
        };
        if let Some((last_ns, last_frame)) = column.last
            && stamp_ns > last_ns.saturating_add(GAP_NS)
        {
            column.index.push(last_ns + 1, last_frame);
            column.values.push(f64::NAN);
            self.rows += 1;
        }
        column.index.push(stamp_ns, frame);
        column.values.push(value);
        column.last = Some((stamp_ns, frame));
        self.rows += 1;
    }

    /// Samples buffered since the last [`SeriesBuffer::send`].
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Send everything buffered, one chunk per entity.
    pub fn send(&mut self, rec: &RecordingStream) -> Result<(), SendError> {
        for (path, column) in &mut self.series {
            if column.values.is_empty() {
                continue;
            }
            let values = std::mem::take(&mut column.values);
            let data =
                Scalars::new(values).columns_of_unit_batches().map_err(serialize_err(path))?;
            rec.send_columns(path.as_str(), column.index.take_columns(), data)
                .map_err(stream_err(path))?;
        }
        self.rows = 0;
        Ok(())
    }
}

/// How loud a text-log row is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Debug,
    Info,
    Warn,
    Error,
}

impl Level {
    fn as_str(self) -> &'static str {
        match self {
            Level::Debug => rerun::components::TextLogLevel::DEBUG,
            Level::Info => rerun::components::TextLogLevel::INFO,
            Level::Warn => rerun::components::TextLogLevel::WARN,
            Level::Error => rerun::components::TextLogLevel::ERROR,
        }
    }
}

/// Buffered text-log rows of one entity.
#[derive(Debug, Default)]
pub struct TextBuffer {
    index: Index,
    texts: Vec<String>,
    levels: Vec<&'static str>,
}

impl TextBuffer {
    pub fn push(&mut self, stamp_ns: u64, frame: u64, level: Level, text: String) {
        self.index.push(stamp_ns, frame);
        self.texts.push(text);
        self.levels.push(level.as_str());
    }

    pub fn rows(&self) -> usize {
        self.texts.len()
    }

    pub fn send(&mut self, rec: &RecordingStream, path: &str) -> Result<(), SendError> {
        if self.texts.is_empty() {
            return Ok(());
        }
        let texts = std::mem::take(&mut self.texts);
        let levels = std::mem::take(&mut self.levels);
        let data = TextLog::update_fields()
            .with_many_text(texts)
            .with_many_level(levels)
            .columns_of_unit_batches()
            .map_err(serialize_err(path))?;
        rec.send_columns(path, self.index.take_columns(), data).map_err(stream_err(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_counts_finite_rows_only_and_send_empties_the_buffer() {
        let (rec, storage) = rerun::RecordingStreamBuilder::new("agv_viz_test").memory().unwrap();
        let mut b = SeriesBuffer::default();
        b.push("series/a", 0, 0, 1.0);
        b.push("series/a", 100, 1, f64::NAN);
        b.push("series/b", 100, 1, 2.0);
        b.push("series/a", 200, 2, f64::INFINITY);
        assert_eq!(b.rows(), 2);
        // A gap: a NaN 1 ns after the last sample, then the sample.
        b.push("series/b", 100 + GAP_NS + 1, 9, 3.0);
        assert_eq!(b.rows(), 4);
        let c = &b.series["series/b"];
        assert!(c.values[1].is_nan() && c.values[2] == 3.0, "{:?}", c.values);
        assert_eq!(c.index.times_ns, [100, 101, (100 + GAP_NS + 1) as i64]);
        // Within the gap length, no NaN.
        b.push("series/b", 100 + 2 * GAP_NS, 10, 4.0);
        assert_eq!(b.rows(), 5);
        b.send(&rec).unwrap();
        assert_eq!(b.rows(), 0);
        assert!(b.series.values().all(|c| c.values.is_empty() && c.index.frames.is_empty()));
        let mut t = TextBuffer::default();
        t.push(5, 0, Level::Warn, "lost".into());
        assert_eq!(t.rows(), 1);
        t.send(&rec, "events").unwrap();
        assert_eq!(t.rows(), 0);
        rec.flush_blocking().unwrap();
        assert!(storage.num_msgs() > 0);
    }

    #[test]
    fn time_values_saturate() {
        assert_eq!(time_value(u64::MAX), i64::MAX);
        assert_eq!(time_value(7), 7);
    }
}
