//! One CSV file as a stream of log records in time order: parse each line,
//! put it through a bounded reordering window, drop exact duplicates, and
//! apply the file's own checks (the encoder counters' wraps, jumps, gaps
//! and jitter).
//!
//! Invariants:
//! * memory is bounded by the window: at most `window_lines` buffered
//!   lines, and a line leaves the window once a line more than
//!   `window_ns` later has been read;
//! * records come out in non-decreasing time (ties in file order); a line
//!   earlier than a record already given out is refused (or, lenient,
//!   skipped and counted) — never emitted out of order;
//! * every line read is counted exactly once: as a record, a duplicate, or
//!   a skipped (malformed or invalid) line.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use agv_log::{LogRecord, StampedWheels};
use agv_types::{EncoderSample, Pose, SensorId, SonarEcho, TruthSample, WheelOutput};

use crate::csv::{CsvFile, Header};
use crate::error::{ImportError, IssueKind};
use crate::report::{EncoderReport, FileReport, Gap, LineNote};
use crate::run::{Clock, FieldIssue, digits, lossy};

/// A problem of one line: kind, canonical column, what is wrong.
pub(crate) type Issue = (IssueKind, Option<&'static str>, String);

fn at(column: &'static str) -> impl Fn(FieldIssue) -> Issue {
    move |(kind, problem)| (kind, Some(column), problem)
}

/// A kind of CSV file.
pub(crate) trait Kind {
    type Row: Clone + PartialEq;
    /// Parse the current line of `csv` (columns per `header`).
    fn parse(&self, csv: &CsvFile, header: &Header) -> Result<(u64, Self::Row), Issue>;
    /// Two rows at one time that describe the same thing (two lines for one
    /// sensor, two ticks): equal ones are duplicates, others a conflict.
    fn same_slot(a: &Self::Row, b: &Self::Row) -> bool;
    /// Checks in time order; the record to log.
    fn accept(&mut self, stamp_ns: u64, row: &Self::Row, line: u64) -> Result<LogRecord, Issue>;
}

#[derive(Debug, Clone)]
struct Entry<T> {
    stamp_ns: u64,
    line: u64,
    row: T,
}

impl<T> PartialEq for Entry<T> {
    fn eq(&self, other: &Self) -> bool {
        (self.stamp_ns, self.line) == (other.stamp_ns, other.line)
    }
}
impl<T> Eq for Entry<T> {}
impl<T> PartialOrd for Entry<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl<T> Ord for Entry<T> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.stamp_ns, self.line).cmp(&(other.stamp_ns, other.line))
    }
}

/// Limits of the reordering window.
#[derive(Debug, Clone, Copy)]
pub(crate) struct WindowLimits {
    pub(crate) window_ns: u64,
    pub(crate) window_lines: usize,
}

/// A CSV file being streamed.
pub(crate) struct Stream<K: Kind> {
    csv: CsvFile,
    header: Header,
    kind: K,
    limits: WindowLimits,
    lenient: bool,
    heap: BinaryHeap<Reverse<Entry<K::Row>>>,
    /// Latest time read so far.
    max_seen_ns: Option<u64>,
    /// Time of the last row given out, and the rows given out at it.
    emitted_ns: Option<u64>,
    at_emitted: Vec<K::Row>,
    eof: bool,
    pub(crate) report: FileReport,
}

impl<K: Kind> Stream<K> {
    pub(crate) fn new(
        mut csv: CsvFile,
        columns: &[(&str, bool)],
        rename: &std::collections::BTreeMap<String, String>,
        kind: K,
        limits: WindowLimits,
        lenient: bool,
    ) -> Result<Self, ImportError> {
        let header = Header::read(&mut csv, columns, rename)?;
        let file = csv
            .path
            .file_name()
            .map_or_else(|| csv.path.display().to_string(), |n| n.to_string_lossy().into_owned());
        let report =
            FileReport { file, ignored_columns: header.ignored.clone(), ..FileReport::default() };
        Ok(Self {
            csv,
            header,
            kind,
            limits,
            lenient,
            heap: BinaryHeap::new(),
            max_seen_ns: None,
            emitted_ns: None,
            at_emitted: Vec::new(),
            eof: false,
            report,
        })
    }

    pub(crate) fn kind(&self) -> &K {
        &self.kind
    }

    /// A refused line: an error, or (lenient) a note in the report.
    fn refuse(&mut self, line: u64, (kind, column, problem): Issue) -> Result<(), ImportError> {
        if self.lenient {
            self.report.note(LineNote { line, column: column.map(str::to_string), kind, problem });
            Ok(())
        } else {
            Err(ImportError::Line {
                path: self.csv.path.clone(),
                line,
                column: column.map(str::to_string),
                kind,
                problem,
            })
        }
    }

    fn ready(&self) -> bool {
        let Some(Reverse(first)) = self.heap.peek() else { return false };
        self.eof
            || self.heap.len() > self.limits.window_lines
            || self.max_seen_ns.is_some_and(|m| m - first.stamp_ns > self.limits.window_ns)
    }

    /// The next record in time order, `None` at the end.
    pub(crate) fn next_record(&mut self) -> Result<Option<(u64, LogRecord)>, ImportError> {
        loop {
            if self.ready()
                && let Some(Reverse(e)) = self.heap.pop()
            {
                if self.emitted_ns == Some(e.stamp_ns) {
                    if self.at_emitted.iter().any(|r| r == &e.row) {
                        self.report.duplicates_dropped += 1;
                        continue;
                    }
                    if self.at_emitted.iter().any(|r| K::same_slot(r, &e.row)) {
                        self.refuse(
                            e.line,
                            (
                                IssueKind::Conflict,
                                None,
                                format!(
                                    "a different line for the same time {} ns came first",
                                    e.stamp_ns
                                ),
                            ),
                        )?;
                        continue;
                    }
                } else {
                    self.at_emitted.clear();
                }
                match self.kind.accept(e.stamp_ns, &e.row, e.line) {
                    Ok(record) => {
                        self.emitted_ns = Some(e.stamp_ns);
                        self.at_emitted.push(e.row);
                        self.report.records += 1;
                        return Ok(Some((e.stamp_ns, record)));
                    }
                    Err(issue) => {
                        self.refuse(e.line, issue)?;
                        continue;
                    }
                }
            }
            if self.eof {
                return Ok(None);
            }
            if !self.csv.next_line()? {
                self.eof = true;
                continue;
            }
            self.report.lines += 1;
            let line = self.csv.line;
            if self.csv.field_count() != self.header.width {
                let issue = (
                    IssueKind::Malformed,
                    None,
                    format!(
                        "{} fields, the header has {}",
                        self.csv.field_count(),
                        self.header.width
                    ),
                );
                self.refuse(line, issue)?;
                continue;
            }
            let (stamp_ns, row) = match self.kind.parse(&self.csv, &self.header) {
                Ok(parsed) => parsed,
                Err(issue) => {
                    self.refuse(line, issue)?;
                    continue;
                }
            };
            if let Some(emitted) = self.emitted_ns
                && stamp_ns < emitted
            {
                let issue = (
                    IssueKind::OutOfWindow,
                    Some("time"),
                    format!(
                        "time {stamp_ns} ns comes after a line at {} ns already written; lines may be out of order by at most {} s or {} lines (--reorder-window)",
                        self.max_seen_ns.unwrap_or(emitted),
                        self.limits.window_ns as f64 * 1e-9,
                        self.limits.window_lines
                    ),
                );
                self.refuse(line, issue)?;
                continue;
            }
            match self.max_seen_ns {
                Some(m) if stamp_ns < m => {
                    self.report.reordered += 1;
                    self.report.max_displacement_ns =
                        self.report.max_displacement_ns.max(m - stamp_ns);
                }
                _ => self.max_seen_ns = Some(stamp_ns),
            }
            self.heap.push(Reverse(Entry { stamp_ns, line, row }));
        }
    }
}

/// Parse a field as a whole number that fits `u32`.
fn whole(field: &[u8], what: &str) -> Result<u32, FieldIssue> {
    if field.first() == Some(&b'-') && digits(&field[1..]).is_some() {
        return Err((IssueKind::Negative, format!("{what} {} is negative", lossy(field))));
    }
    match digits(field) {
        Some(v) => u32::try_from(v).map_err(|_| {
            (IssueKind::OutOfRange, format!("{what} {} is beyond 32 bits", lossy(field)))
        }),
        None => {
            Err((IssueKind::Malformed, format!("{what} {:?} is not a whole number", lossy(field))))
        }
    }
}

/// Parse a field as a finite float.
fn float(field: &[u8], what: &str) -> Result<f64, FieldIssue> {
    let text = std::str::from_utf8(field).unwrap_or("");
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err((IssueKind::NotFinite, format!("{what} is {v}"))),
        Err(_) => Err((IssueKind::Malformed, format!("{what} {:?} is not a number", lossy(field)))),
    }
}

fn column<'a>(csv: &'a CsvFile, header: &Header, i: usize) -> Option<&'a [u8]> {
    header.index.get(i).copied().flatten().map(|c| csv.field(c))
}

fn required<'a>(csv: &'a CsvFile, header: &Header, i: usize) -> &'a [u8] {
    column(csv, header, i).unwrap_or(&[])
}

// ---- encoders ----

/// `encoders.csv`: the counter checks (wrap, jump, gap, jitter).
#[derive(Debug)]
pub(crate) struct Encoders {
    pub(crate) clock: Clock,
    pub(crate) counter_bits: u32,
    pub(crate) interval_ns: u64,
    /// Largest wheel speed over metres per count: counts per second.
    pub(crate) max_counts_per_s: f64,
    pub(crate) gap_factor: f64,
    /// (stamp, left, right) of the last accepted tick.
    prev: Option<(u64, u32, u32)>,
    abs_deviation_sum_ns: f64,
    interval_sum_ns: f64,
    pub(crate) report: EncoderReport,
}

impl Encoders {
    pub(crate) fn new(
        clock: Clock,
        counter_bits: u32,
        interval_ns: u64,
        max_counts_per_s: f64,
        gap_factor: f64,
    ) -> Self {
        let report = EncoderReport {
            nominal_interval_ns: interval_ns,
            max_counts_per_tick: max_counts(max_counts_per_s, interval_ns),
            ..EncoderReport::default()
        };
        Self {
            clock,
            counter_bits: counter_bits.clamp(1, 32),
            interval_ns,
            max_counts_per_s,
            gap_factor,
            prev: None,
            abs_deviation_sum_ns: 0.0,
            interval_sum_ns: 0.0,
            report,
        }
    }

    fn modulus(&self) -> u64 {
        1u64 << self.counter_bits
    }

    /// The change from `a` to `b` of a counter wrapping at the modulus, as
    /// the shortest signed step, and whether it wrapped.
    fn step(&self, a: u32, b: u32) -> (i64, bool) {
        let m = self.modulus() as i64;
        let mut d = (i64::from(b) - i64::from(a)).rem_euclid(m);
        if d > m / 2 {
            d -= m;
        }
        let wrapped = (d > 0 && b < a) || (d < 0 && b > a);
        (d, wrapped)
    }

    /// Finish the jitter figures.
    pub(crate) fn final_report(&self) -> EncoderReport {
        let mut r = self.report.clone();
        if r.jitter.intervals > 0 {
            let n = r.jitter.intervals as f64;
            r.jitter.mean_interval_ns = self.interval_sum_ns / n;
            r.jitter.mean_abs_deviation_ns = self.abs_deviation_sum_ns / n;
        }
        r
    }
}

/// Most counts a wheel at `counts_per_s` can turn in `dt_ns`, plus one for
/// the quantisation.
fn max_counts(counts_per_s: f64, dt_ns: u64) -> u64 {
    ((counts_per_s * dt_ns as f64 * 1e-9).ceil() as u64).saturating_add(1)
}

impl Kind for Encoders {
    type Row = (u32, u32);

    fn parse(&self, csv: &CsvFile, h: &Header) -> Result<(u64, Self::Row), Issue> {
        let t = self.clock.stamp_ns(required(csv, h, 0)).map_err(at("time"))?;
        let counter = |i: usize, name: &'static str| {
            let v = whole(required(csv, h, i), "counter").map_err(at(name))?;
            if u64::from(v) >= self.modulus() {
                return Err((
                    IssueKind::OutOfRange,
                    Some(name),
                    format!("counter {v} does not fit the {}-bit counter", self.counter_bits),
                ));
            }
            Ok(v)
        };
        Ok((t, (counter(1, "left_counter")?, counter(2, "right_counter")?)))
    }

    fn same_slot(_: &Self::Row, _: &Self::Row) -> bool {
        true
    }

    fn accept(
        &mut self,
        stamp_ns: u64,
        &(l, r): &Self::Row,
        line: u64,
    ) -> Result<LogRecord, Issue> {
        if let Some((t0, l0, r0)) = self.prev {
            let dt = stamp_ns - t0;
            let limit = max_counts(self.max_counts_per_s, dt);
            let (dl, wl) = self.step(l0, l);
            let (dr, wr) = self.step(r0, r);
            for (d, name, a, b) in [(dl, "left_counter", l0, l), (dr, "right_counter", r0, r)] {
                if d.unsigned_abs() > limit {
                    return Err((
                        IssueKind::ImpossibleJump,
                        Some(name),
                        format!(
                            "counter {a} → {b} is {d:+} counts in {:.3} s; no wheel turns more than {limit}",
                            dt as f64 * 1e-9
                        ),
                    ));
                }
            }
            self.report.left_wraps += u64::from(wl);
            self.report.right_wraps += u64::from(wr);
            let gap_ns = self.gap_factor * self.interval_ns as f64;
            if dt as f64 > gap_ns {
                let ambiguous = limit >= self.modulus() / 2;
                let ticks_lost =
                    ((dt as f64 / self.interval_ns as f64).round() as u64).saturating_sub(1);
                let g = &mut self.report.gaps;
                g.count += 1;
                g.ticks_lost += ticks_lost;
                g.longest_ns = g.longest_ns.max(dt);
                if g.first.len() < crate::report::EXAMPLES {
                    g.first.push(Gap { after_ns: t0, length_ns: dt, ticks_lost, line, ambiguous });
                }
            } else {
                let j = &mut self.report.jitter;
                j.intervals += 1;
                let dev = dt.abs_diff(self.interval_ns);
                j.max_abs_deviation_ns = j.max_abs_deviation_ns.max(dev);
                self.abs_deviation_sum_ns += dev as f64;
                self.interval_sum_ns += dt as f64;
            }
        }
        self.prev = Some((stamp_ns, l, r));
        self.report.ticks += 1;
        Ok(LogRecord::Encoders(EncoderSample { stamp_ns, left_counter: l, right_counter: r }))
    }
}

// ---- sonar ----

/// `sonar.csv`.
#[derive(Debug)]
pub(crate) struct Sonar {
    pub(crate) clock: Clock,
    /// The rig's sensor labels (`[sensors]`), then the canonical names.
    pub(crate) labels: std::collections::BTreeMap<String, SensorId>,
    /// A time of flight beyond this (one transmit interval) is impossible.
    pub(crate) max_tof_ticks: u32,
}

fn sensor_by_name(name: &str) -> Option<SensorId> {
    SensorId::ALL.into_iter().find(|s| s.name() == name)
}

impl Kind for Sonar {
    type Row = (SensorId, Option<u32>);

    fn parse(&self, csv: &CsvFile, h: &Header) -> Result<(u64, Self::Row), Issue> {
        let t = self.clock.stamp_ns(required(csv, h, 0)).map_err(at("time"))?;
        let label = std::str::from_utf8(required(csv, h, 1)).unwrap_or("");
        let sensor = self.labels.get(label).copied().or_else(|| sensor_by_name(label)).ok_or_else(
            || {
                (
                    IssueKind::Malformed,
                    Some("sensor"),
                    format!(
                        "unknown sensor {label:?} (rear_left, front_left, rear_right, front_right, obstacle, or a [sensors] label)"
                    ),
                )
            },
        )?;
        let field = required(csv, h, 2);
        let tof = if field.is_empty() {
            None
        } else {
            let v = whole(field, "time of flight").map_err(at("tof_ticks"))?;
            if v > self.max_tof_ticks {
                return Err((
                    IssueKind::OutOfRange,
                    Some("tof_ticks"),
                    format!(
                        "time of flight {v} ticks is beyond one transmit interval ({} ticks)",
                        self.max_tof_ticks
                    ),
                ));
            }
            Some(v)
        };
        Ok((t, (sensor, tof)))
    }

    fn same_slot(a: &Self::Row, b: &Self::Row) -> bool {
        a.0 == b.0
    }

    fn accept(
        &mut self,
        stamp_ns: u64,
        &(sensor, tof_ticks): &Self::Row,
        _: u64,
    ) -> Result<LogRecord, Issue> {
        Ok(LogRecord::Sonar(SonarEcho { stamp_ns, sensor, tof_ticks }))
    }
}

// ---- wheels ----

/// `wheels.csv`.
#[derive(Debug)]
pub(crate) struct Wheels {
    pub(crate) clock: Clock,
}

impl Kind for Wheels {
    type Row = WheelOutput;

    fn parse(&self, csv: &CsvFile, h: &Header) -> Result<(u64, Self::Row), Issue> {
        let t = self.clock.stamp_ns(required(csv, h, 0)).map_err(at("time"))?;
        let left = float(required(csv, h, 1), "rate").map_err(at("left_steps_per_s"))?;
        let right = float(required(csv, h, 2), "rate").map_err(at("right_steps_per_s"))?;
        Ok((t, WheelOutput { left_steps_per_s: left, right_steps_per_s: right }))
    }

    fn same_slot(_: &Self::Row, _: &Self::Row) -> bool {
        true
    }

    fn accept(&mut self, stamp_ns: u64, wheels: &Self::Row, _: u64) -> Result<LogRecord, Issue> {
        Ok(LogRecord::Wheels(StampedWheels { stamp_ns, wheels: *wheels }))
    }
}

// ---- truth ----

/// `truth.csv` (its own clock: the rig's plus the truth offset).
#[derive(Debug)]
pub(crate) struct Truth {
    pub(crate) clock: Clock,
}

impl Kind for Truth {
    type Row = TruthSample;

    fn parse(&self, csv: &CsvFile, h: &Header) -> Result<(u64, Self::Row), Issue> {
        let t = self.clock.stamp_ns(required(csv, h, 0)).map_err(at("time"))?;
        let x = float(required(csv, h, 1), "x").map_err(at("x_m"))?;
        let y = float(required(csv, h, 2), "y").map_err(at("y_m"))?;
        let heading = float(required(csv, h, 3), "heading").map_err(at("heading_rad"))?;
        let optional = |i: usize, name: &'static str| match column(csv, h, i) {
            None | Some(&[]) => Ok(None),
            Some(f) => float(f, "wheel distance").map(Some).map_err(at(name)),
        };
        Ok((
            t,
            TruthSample {
                stamp_ns: t,
                pose: Pose::new(x, y, heading),
                left_wheel_distance_m: optional(4, "left_wheel_distance_m")?,
                right_wheel_distance_m: optional(5, "right_wheel_distance_m")?,
            },
        ))
    }

    fn same_slot(_: &Self::Row, _: &Self::Row) -> bool {
        true
    }

    fn accept(&mut self, _: u64, sample: &Self::Row, _: u64) -> Result<LogRecord, Issue> {
        Ok(LogRecord::Truth(*sample))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::RunToml;

    #[test]
    fn counter_steps_are_the_shortest_wrapped_difference() {
        let clock = RunToml::default().clock();
        let e = Encoders::new(clock, 16, 100_000_000, 1000.0, 1.5);
        assert_eq!(e.step(65530, 2), (8, true));
        assert_eq!(e.step(2, 65530), (-8, true));
        assert_eq!(e.step(10, 20), (10, false));
        assert_eq!(e.step(20, 10), (-10, false));
        assert_eq!(max_counts(1000.0, 100_000_000), 101);
    }

    #[test]
    fn fields_parse_with_their_kind_of_problem() {
        assert_eq!(whole(b"12", "c"), Ok(12));
        assert_eq!(whole(b"-3", "c").unwrap_err().0, IssueKind::Negative);
        assert_eq!(whole(b"1x", "c").unwrap_err().0, IssueKind::Malformed);
        assert_eq!(whole(b"99999999999", "c").unwrap_err().0, IssueKind::OutOfRange);
        assert_eq!(float(b"NaN", "x").unwrap_err().0, IssueKind::NotFinite);
        assert_eq!(float(b"-0.5", "x"), Ok(-0.5));
        assert_eq!(float(b"", "x").unwrap_err().0, IssueKind::Malformed);
    }
}
