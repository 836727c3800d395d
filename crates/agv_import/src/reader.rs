//! [`RawReader`]: a raw run directory as log records — the header records
//! (made through the core's one set-up path, `agv_guidance::prepare`, as
//! the simulator makes them) and then the streams of the CSV files merged
//! in log order; [`import`] writes them with `agv_log::LogWriter`.
//!
//! Invariants: the header stores what the core will run — the prepared
//! commands (after `stpchk`), the queue lines (with an appended stop), the
//! path start, the initial estimate and bands, board search, the
//! calibration texts — exactly as `agv_sim::record::header_records` does;
//! records come out in (log time, channel order) order; memory is bounded
//! by the reordering windows of the four files; the output log appears
//! only complete (`LogWriter` is atomic), never after an error.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use agv_guidance::prepare::{QueueSource, SetupRequest};
use agv_log::{CommandQueue, LogRecord, LogWriter, RunRecord, TimedRecord, WriteSummary};
use agv_types::calibration::{
    Calibration, MEAN_FILE, SHIPPED_THRESHOLD_CSV, STD_FILE, THRESHOLD_FILE,
};
use agv_types::state::PoseBands;
use agv_types::{BoardMap, Pose, VehicleConfig};

use crate::csv::CsvFile;
use crate::error::ImportError;
use crate::report::ImportReport;
use crate::run::{ENCODER_COLUMNS, RunToml, SONAR_COLUMNS, TRUTH_COLUMNS, TimeUnit, WHEEL_COLUMNS};
use crate::stream::{Encoders, Kind, Sonar, Stream, Truth, Wheels, WindowLimits};
use crate::{
    BOARDS_FILE, ENCODERS_FILE, QUEUE_FILE, RUN_FILE, SONAR_FILE, TRUTH_FILE, VEHICLE_FILE,
    WHEELS_FILE,
};

/// How to import.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// Skip and count malformed and invalid lines instead of refusing.
    pub lenient: bool,
    /// A line may come this much log time late and still be reordered.
    pub reorder_window_ns: u64,
    /// At most this many lines are held for reordering (bounds memory).
    pub reorder_window_lines: usize,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self { lenient: false, reorder_window_ns: 1_000_000_000, reorder_window_lines: 100_000 }
    }
}

/// Multiple of `drive.max_speed_m_s` no wheel exceeds (default of
/// `[checks] max_wheel_speed_m_s`).
pub const DEFAULT_WHEEL_SPEED_FACTOR: f64 = 2.0;
/// Default `[checks] gap_factor`.
pub const DEFAULT_GAP_FACTOR: f64 = 1.5;

/// A CSV stream of any kind.
trait RecordStream {
    fn next_record(&mut self) -> Result<Option<(u64, LogRecord)>, ImportError>;
    fn report(&self) -> crate::report::FileReport;
}

impl<K: Kind> RecordStream for Stream<K> {
    fn next_record(&mut self) -> Result<Option<(u64, LogRecord)>, ImportError> {
        Stream::next_record(self)
    }
    fn report(&self) -> crate::report::FileReport {
        self.report.clone()
    }
}

/// A raw run directory being read; see the module docs.
pub struct RawReader {
    header: Vec<TimedRecord>,
    encoders: Stream<Encoders>,
    /// sonar, wheels, truth (those present).
    others: Vec<Box<dyn RecordStream>>,
    /// The next record of each stream (encoders first), `None` when taken.
    heads: Vec<Option<(u64, LogRecord)>>,
    done: Vec<bool>,
    report: ImportReport,
}

impl std::fmt::Debug for RawReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawReader").field("raw_dir", &self.report.raw_dir).finish_non_exhaustive()
    }
}

fn read_text(path: &Path) -> Result<String, ImportError> {
    std::fs::read_to_string(path).map_err(|source| ImportError::Io { path: path.into(), source })
}

fn read_optional(path: &Path) -> Result<Option<String>, ImportError> {
    match std::fs::read_to_string(path) {
        Ok(t) => Ok(Some(t)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(ImportError::Io { path: path.into(), source }),
    }
}

fn required_file(path: PathBuf) -> Result<PathBuf, ImportError> {
    if path.exists() { Ok(path) } else { Err(ImportError::Missing { path }) }
}

/// The calibration a `[calibration]` table names (files as for
/// `replay --calibration`), or the shipped one.
fn calibration(dir: &Path, run: &RunToml) -> Result<Calibration, ImportError> {
    let Some(spec) = &run.calibration else { return Ok(Calibration::shipped()?) };
    let cal = dir.join(&spec.dir);
    let mean = read_text(&cal.join(MEAN_FILE))?;
    let std = read_text(&cal.join(STD_FILE))?;
    let thresholds =
        read_optional(&cal.join(THRESHOLD_FILE))?.unwrap_or_else(|| SHIPPED_THRESHOLD_CSV.into());
    let name = spec.name.clone().unwrap_or_else(|| spec.dir.clone());
    Ok(Calibration::from_texts(&name, &mean, &std, &thresholds)?)
}

impl RawReader {
    /// Read the descriptions of `dir`, prepare the queue through
    /// `agv_guidance::prepare`, and open the CSV files.
    pub fn open(dir: &Path, options: &ImportOptions) -> Result<Self, ImportError> {
        let name = |file: &str| dir.join(file);
        let run_path = name(RUN_FILE);
        let run = match read_optional(&run_path)? {
            Some(text) => RunToml::from_toml_str(&text, &run_path)?,
            None => RunToml::default(),
        };
        let vehicle_path = name(VEHICLE_FILE);
        let vehicle = match read_optional(&vehicle_path)? {
            Some(text) => VehicleConfig::from_toml_str(&text, &vehicle_path.display().to_string())?,
            None => VehicleConfig::default(),
        };
        let boards_path = name(BOARDS_FILE);
        let boards = match read_optional(&boards_path)? {
            Some(text) => BoardMap::from_toml_str(&text, &boards_path.display().to_string())?,
            None => BoardMap::default(),
        };
        let queue_path = required_file(name(QUEUE_FILE))?;
        let queue_text = read_text(&queue_path)?;
        let calibration = calibration(dir, &run)?;
        let path_start = run.path_start.unwrap_or(Pose::new(0.0, 0.0, 0.0));
        let initial_estimate = run.initial_estimate.unwrap_or(path_start);
        let initial_bands = run.initial_bands.unwrap_or(PoseBands::at(initial_estimate));
        let board_search = run.board_search.unwrap_or(vehicle.correction.enabled);
        let source_name = queue_path.display().to_string();
        let prepared = agv_guidance::prepare::prepare(&SetupRequest {
            source_name: &source_name,
            queue: QueueSource::Text { text: &queue_text },
            path_start,
            initial_estimate,
            initial_bands,
            config: &vehicle,
            boards: &boards,
            board_search,
            calibration: &calibration,
        })?;
        // The queue's lines as the parser reads them (§6.2 text, comments
        // and blank lines dropped), plus the stop stpchk appended.
        let mut lines: Vec<String> = queue_text
            .lines()
            .map(|l| l.split('#').next().unwrap_or("").trim())
            .filter(|l| !l.is_empty())
            .map(str::to_string)
            .collect();
        if prepared.appended_stop()
            && let Some(stop) = prepared.setup.queue.commands.last()
        {
            lines.push(stop.text());
        }
        let g = &prepared.setup;
        let at0 = |record| TimedRecord { log_time_ns: 0, record };
        let header = vec![
            at0(LogRecord::vehicle(g.config.clone())),
            at0(LogRecord::Commands(CommandQueue { lines, commands: prepared.commands() })),
            at0(LogRecord::Boards(boards.clone())),
            at0(LogRecord::Run(RunRecord {
                path_start: g.queue.initial,
                initial_estimate: g.initial_estimate,
                initial_bands: g.initial_bands,
                board_search,
                calibration: calibration.record.clone(),
            })),
        ];

        let limits = WindowLimits {
            window_ns: options.reorder_window_ns,
            window_lines: options.reorder_window_lines.max(1),
        };
        let clock = run.clock();
        let interval_ns = vehicle.timing.control_interval_ns().max(1);
        let max_wheel_speed_m_s = run
            .checks
            .max_wheel_speed_m_s
            .unwrap_or(DEFAULT_WHEEL_SPEED_FACTOR * vehicle.drive.max_speed_m_s);
        let encoders = Stream::new(
            CsvFile::open(&required_file(name(ENCODERS_FILE))?)?,
            ENCODER_COLUMNS,
            &run.columns.encoders,
            Encoders::new(
                clock,
                vehicle.geometry.counter_bits,
                interval_ns,
                max_wheel_speed_m_s / vehicle.geometry.metres_per_count,
                run.checks.gap_factor.unwrap_or(DEFAULT_GAP_FACTOR),
            ),
            limits,
            options.lenient,
        )?;
        let mut others: Vec<Box<dyn RecordStream>> = Vec::new();
        let optional_csv = |file: &str| -> Result<Option<CsvFile>, ImportError> {
            let path = name(file);
            if path.exists() { CsvFile::open(&path).map(Some) } else { Ok(None) }
        };
        if let Some(csv) = optional_csv(SONAR_FILE)? {
            let max_tof_ticks =
                (vehicle.timing.sonar_interval_s * vehicle.timing.sonar_timer_hz).ceil() as u32;
            let labels: BTreeMap<_, _> = run.sensors.clone();
            others.push(Box::new(Stream::new(
                csv,
                SONAR_COLUMNS,
                &run.columns.sonar,
                Sonar { clock, labels, max_tof_ticks },
                limits,
                options.lenient,
            )?));
        }
        if let Some(csv) = optional_csv(WHEELS_FILE)? {
            others.push(Box::new(Stream::new(
                csv,
                WHEEL_COLUMNS,
                &run.columns.wheels,
                Wheels { clock },
                limits,
                options.lenient,
            )?));
        }
        if let Some(csv) = optional_csv(TRUTH_FILE)? {
            others.push(Box::new(Stream::new(
                csv,
                TRUTH_COLUMNS,
                &run.columns.truth,
                Truth { clock: run.truth_clock() },
                limits,
                options.lenient,
            )?));
        }
        let time_unit = match run.time.unit {
            TimeUnit::Ticks => format!("ticks at {} Hz", run.time.tick_hz.unwrap_or(1)),
            u => u.name().to_string(),
        };
        let report = ImportReport {
            raw_dir: dir.display().to_string(),
            lenient: options.lenient,
            time_unit,
            reorder_window_ns: limits.window_ns,
            reorder_window_lines: limits.window_lines as u64,
            appended_stop: prepared.appended_stop(),
            ..ImportReport::default()
        };
        let streams = 1 + others.len();
        Ok(Self {
            header,
            encoders,
            others,
            heads: (0..streams).map(|_| None).collect(),
            done: vec![false; streams],
            report,
        })
    }

    /// The static records, written at log time 0 (vehicle, commands,
    /// boards, run), as `agv_sim::record::header_records` makes them.
    pub fn header_records(&self) -> &[TimedRecord] {
        &self.header
    }

    /// The next stamped record in log order, `None` at the end.
    pub fn next_record(&mut self) -> Result<Option<TimedRecord>, ImportError> {
        for i in 0..self.heads.len() {
            if self.heads[i].is_none() && !self.done[i] {
                let next = if i == 0 {
                    self.encoders.next_record()?
                } else {
                    self.others[i - 1].next_record()?
                };
                self.done[i] = next.is_none();
                self.heads[i] = next;
            }
        }
        // Streams are in channel order (encoders, sonar, wheels, truth), so
        // the first of equal times is the reader's order too.
        let best = self
            .heads
            .iter()
            .enumerate()
            .filter_map(|(i, h)| h.as_ref().map(|(t, _)| (*t, i)))
            .min();
        Ok(best
            .and_then(|(_, i)| self.heads[i].take())
            .map(|(log_time_ns, record)| TimedRecord { log_time_ns, record }))
    }

    /// The report of everything read (complete after the last record).
    pub fn report(&self) -> ImportReport {
        let mut report = self.report.clone();
        report.files = std::iter::once(self.encoders.report.clone())
            .chain(self.others.iter().map(|s| s.report()))
            .collect();
        report.encoders = self.encoders.kind().final_report();
        report
    }
}

/// What [`import`] wrote.
#[derive(Debug, Clone)]
pub struct Imported {
    pub report: ImportReport,
    pub written: WriteSummary,
}

/// Import the run directory `dir` into the log `output` (atomically: on
/// any error no file appears at `output`). The report also goes into the
/// log as the metadata record `agvtool.import` (docs/log-format.md).
pub fn import(dir: &Path, output: &Path, options: &ImportOptions) -> Result<Imported, ImportError> {
    let mut raw = RawReader::open(dir, options)?;
    let mut writer = LogWriter::create(output)?;
    for r in raw.header_records() {
        writer.write_at(r.log_time_ns, &r.record)?;
    }
    while let Some(r) = raw.next_record()? {
        writer.write_at(r.log_time_ns, &r.record)?;
    }
    let report = raw.report();
    if report.encoders.ticks == 0 {
        return Err(ImportError::NoTicks { path: dir.join(ENCODERS_FILE) });
    }
    writer.write_metadata(agv_log::METADATA_IMPORT, crate::metadata(&report))?;
    let written = writer.finish()?;
    Ok(Imported { report, written })
}
