//! The import (loss) report: everything an import did to the data, per
//! file, summarised — exact counts plus the first few examples, never one
//! line per message.
//!
//! Invariants: counts are exact; each example list holds at most
//! [`EXAMPLES`] entries, the first met in file order; the report
//! serialises to JSON (`--json`, the log's `agvtool.import` metadata) and
//! reads back equal.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::IssueKind;

/// Most examples kept of each kind of note.
pub const EXAMPLES: usize = 5;

/// One skipped line (with `--lenient`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LineNote {
    pub line: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub column: Option<String>,
    pub kind: IssueKind,
    pub problem: String,
}

/// A count and its first examples.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Examples<T> {
    pub count: u64,
    pub first: Vec<T>,
}

impl<T> Default for Examples<T> {
    fn default() -> Self {
        Self { count: 0, first: Vec::new() }
    }
}

impl<T> Examples<T> {
    pub(crate) fn add(&mut self, example: T) {
        self.count += 1;
        if self.first.len() < EXAMPLES {
            self.first.push(example);
        }
    }
}

/// What happened to one CSV file.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FileReport {
    /// File name inside the run directory, e.g. `encoders.csv`.
    pub file: String,
    /// Data lines read (not the header, comments or blank lines).
    pub lines: u64,
    /// Records written to the log.
    pub records: u64,
    /// Columns of the file that no canonical column maps to.
    pub ignored_columns: Vec<String>,
    /// Lines identical to an earlier one at the same time, dropped.
    pub duplicates_dropped: u64,
    /// Lines earlier than a line before them, put in time order.
    pub reordered: u64,
    /// The largest time by which a reordered line came late.
    pub max_displacement_ns: u64,
    /// Lines skipped as malformed (`--lenient`).
    pub malformed: Examples<LineNote>,
    /// Lines skipped for their values (`--lenient`), and per kind.
    pub invalid: Examples<LineNote>,
    pub invalid_by_kind: BTreeMap<IssueKind, u64>,
}

impl FileReport {
    pub(crate) fn note(&mut self, note: LineNote) {
        if note.kind.is_malformed() {
            self.malformed.add(note);
        } else {
            *self.invalid_by_kind.entry(note.kind).or_default() += 1;
            self.invalid.add(note);
        }
    }

    /// Nothing was dropped, reordered or skipped.
    pub fn is_clean(&self) -> bool {
        self.duplicates_dropped == 0
            && self.reordered == 0
            && self.malformed.count == 0
            && self.invalid.count == 0
    }
}

/// A run of lost encoder ticks.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Gap {
    /// The tick before the gap (log time).
    pub after_ns: u64,
    /// Time from that tick to the next.
    pub length_ns: u64,
    /// Ticks missing in between (length / T_s − 1, rounded).
    pub ticks_lost: u64,
    /// Line of the tick after the gap.
    pub line: u64,
    /// The wheels could have turned half a counter range in the gap, so
    /// the counter difference across it is ambiguous.
    pub ambiguous: bool,
}

/// The gaps of the encoder file.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Gaps {
    pub count: u64,
    pub ticks_lost: u64,
    pub longest_ns: u64,
    pub first: Vec<Gap>,
}

/// Tick-time jitter: intervals (gaps excluded) against T_s.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Jitter {
    pub intervals: u64,
    pub mean_interval_ns: f64,
    pub mean_abs_deviation_ns: f64,
    pub max_abs_deviation_ns: u64,
}

/// What the encoder ticks showed.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EncoderReport {
    pub ticks: u64,
    /// T_s of the vehicle (`timing.control_interval_s`).
    pub nominal_interval_ns: u64,
    /// Counter wraps at 2^counter_bits met (either direction).
    pub left_wraps: u64,
    pub right_wraps: u64,
    /// The largest counter change one tick may show (from
    /// `max_wheel_speed_m_s` over T_s).
    pub max_counts_per_tick: u64,
    pub gaps: Gaps,
    pub jitter: Jitter,
}

/// Everything an import did.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ImportReport {
    /// The run directory as given.
    pub raw_dir: String,
    pub lenient: bool,
    /// `[time] unit` (and rate) of the CSV files.
    pub time_unit: String,
    /// The reordering window (log time and lines).
    pub reorder_window_ns: u64,
    pub reorder_window_lines: u64,
    /// The queue did not end with a stop: `stpchk` appended one (§6.10).
    pub appended_stop: bool,
    /// The CSV files read, in the order encoders, sonar, wheels, truth.
    pub files: Vec<FileReport>,
    pub encoders: EncoderReport,
}

impl ImportReport {
    /// Nothing dropped, reordered, skipped, and no gap.
    pub fn is_clean(&self) -> bool {
        self.files.iter().all(FileReport::is_clean) && self.encoders.gaps.count == 0
    }

    /// One line: counts only (for `agvtool info`).
    pub fn one_line(&self) -> String {
        let sum = |f: fn(&FileReport) -> u64| self.files.iter().map(f).sum::<u64>();
        let e = &self.encoders;
        format!(
            "{} records from {} lines; {} wraps; {} gaps ({} ticks lost); {} reordered; {} duplicates dropped; {} malformed and {} invalid lines skipped",
            sum(|f| f.records),
            sum(|f| f.lines),
            e.left_wraps + e.right_wraps,
            e.gaps.count,
            e.gaps.ticks_lost,
            sum(|f| f.reordered),
            sum(|f| f.duplicates_dropped),
            sum(|f| f.malformed.count),
            sum(|f| f.invalid.count),
        )
    }
}

fn ms(ns: u64) -> String {
    format!("{:.3} s", ns as f64 * 1e-9)
}

impl fmt::Display for ImportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "import of {} (times in {}; reordering window {} / {} lines{})",
            self.raw_dir,
            self.time_unit,
            ms(self.reorder_window_ns),
            self.reorder_window_lines,
            if self.lenient { "; lenient" } else { "" }
        )?;
        for r in &self.files {
            writeln!(f, "  {}: {} lines, {} records", r.file, r.lines, r.records)?;
            if !r.ignored_columns.is_empty() {
                writeln!(f, "    ignored columns: {}", r.ignored_columns.join(", "))?;
            }
            if r.duplicates_dropped > 0 {
                writeln!(f, "    duplicate lines dropped: {}", r.duplicates_dropped)?;
            }
            if r.reordered > 0 {
                writeln!(
                    f,
                    "    out-of-order lines reordered: {} (latest by {})",
                    r.reordered,
                    ms(r.max_displacement_ns)
                )?;
            }
            for (what, ex) in [("malformed", &r.malformed), ("invalid", &r.invalid)] {
                if ex.count == 0 {
                    continue;
                }
                writeln!(f, "    {what} lines skipped: {}", ex.count)?;
                for n in &ex.first {
                    let col = n.column.as_ref().map(|c| format!(" column {c}")).unwrap_or_default();
                    writeln!(f, "      {}:{}{col}: {}: {}", r.file, n.line, n.kind, n.problem)?;
                }
                if ex.count > ex.first.len() as u64 {
                    writeln!(f, "      … and {} more", ex.count - ex.first.len() as u64)?;
                }
            }
        }
        let e = &self.encoders;
        writeln!(
            f,
            "  encoder ticks: {}; counter wraps unwrapped: left {}, right {}",
            e.ticks, e.left_wraps, e.right_wraps
        )?;
        let j = &e.jitter;
        writeln!(
            f,
            "  tick jitter: {} intervals, mean {:.3} ms (nominal {:.3} ms), mean |deviation| {:.1} µs, max {:.1} µs",
            j.intervals,
            j.mean_interval_ns * 1e-6,
            e.nominal_interval_ns as f64 * 1e-6,
            j.mean_abs_deviation_ns * 1e-3,
            j.max_abs_deviation_ns as f64 * 1e-3
        )?;
        if e.gaps.count == 0 {
            writeln!(f, "  encoder gaps: none")?;
        } else {
            writeln!(
                f,
                "  encoder gaps: {} ({} ticks lost, longest {})",
                e.gaps.count,
                e.gaps.ticks_lost,
                ms(e.gaps.longest_ns)
            )?;
            for g in &e.gaps.first {
                writeln!(
                    f,
                    "    after {}: {} ({} ticks lost; encoders.csv:{}){}",
                    ms(g.after_ns),
                    ms(g.length_ns),
                    g.ticks_lost,
                    g.line,
                    if g.ambiguous { "; counter difference ambiguous" } else { "" }
                )?;
            }
            if e.gaps.count > e.gaps.first.len() as u64 {
                writeln!(f, "    … and {} more", e.gaps.count - e.gaps.first.len() as u64)?;
            }
        }
        if self.appended_stop {
            writeln!(f, "  queue: did not end with a stop; appended ST,0 (stpchk, §6.10)")?;
        }
        Ok(())
    }
}
