//! The replay driver: log records → frames → the guidance core → sinks.
//!
//! The setup comes from the log, through the core's one set-up path
//! ([`agv_guidance::prepare`]): vehicle configuration (`/agv/vehicle`),
//! the commands the core ran (`/agv/commands`), boards (`/agv/boards`),
//! and the run record (`/agv/run`: path start, initial estimate and bands,
//! whether board search ran, the calibration tables). Overrides replace
//! the configuration, single parameters or the calibration.
//!
//! Invariants: the replay is a pure function of (records, overrides); the
//! core is always stepped from the first frame (so that its state is
//! right), and `from_ns`/`to_ns` only select which frames reach the sinks
//! and the summary.

use std::collections::BTreeMap;

use agv_guidance::guidance::{Guidance, GuidanceSetup, SetupError, StepOutput};
use agv_guidance::prepare::{PrepareError, QueueSource, SetupRequest, prepare};
use agv_log::{CommandQueue, LogRecord, ReadReport, RunRecord, TimedRecord};
use agv_types::calibration::{Calibration, CalibrationSetError};
use agv_types::state::StepState;
use agv_types::{BoardMap, ControlFrame, EchoTruth, NotchPassage, TruthSample, VehicleConfig};

use crate::compare::first_difference;
use crate::overrides::{OverrideError, apply_set};
use crate::sink::{FrameRecord, Scene, Sink, SinkError};
use crate::summary::{Determinism, Mismatch, PoseError, Summary, Tally};

/// Why a log cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{source_name}: the log has no {topic} record")]
    Missing { source_name: String, topic: &'static str },
    #[error("{source_name}: the log has no encoder ticks: nothing to replay")]
    NoFrames { source_name: String },
    /// The logged queue or boards do not prepare (§6.7, §6.9).
    #[error(transparent)]
    Prepare(#[from] PrepareError),
    /// The log's calibration tables do not load.
    #[error("{source_name}: /agv/run calibration: {source}")]
    Calibration {
        source_name: String,
        #[source]
        source: Box<CalibrationSetError>,
    },
    #[error(transparent)]
    Override(#[from] OverrideError),
    #[error("{source_name}: guidance setup: {source}")]
    Setup {
        source_name: String,
        #[source]
        source: SetupError,
    },
    #[error(transparent)]
    Sink(#[from] SinkError),
}

/// A log, decoded for replay.
#[derive(Debug, Clone)]
pub struct LogInput {
    pub source: String,
    pub config: VehicleConfig,
    pub queue: CommandQueue,
    pub boards: BoardMap,
    pub run: RunRecord,
    pub frames: Vec<ControlFrame>,
    /// On-board states by stamp.
    pub states: BTreeMap<u64, StepState>,
    /// Ground truth by stamp.
    pub truth: BTreeMap<u64, TruthSample>,
    /// Simulator truth of every transmit (`/sim/echoes`), in log order.
    pub echo_truth: Vec<EchoTruth>,
    /// Simulator truth of the notch passages (`/sim/notch_passages`), in
    /// time order.
    pub passages: Vec<NotchPassage>,
    /// Recovered read problems and other warnings, for the summary.
    pub warnings: Vec<String>,
}

impl LogInput {
    /// Decode the records of a log (as `agv_log::LogReader` returns them).
    pub fn from_records(
        source: &str,
        records: &[TimedRecord],
        report: Option<&ReadReport>,
    ) -> Result<Self, ReplayError> {
        let missing = |topic| ReplayError::Missing { source_name: source.to_string(), topic };
        let mut config = None;
        let mut queue = None;
        let mut boards = None;
        let mut run = None;
        let mut states = BTreeMap::new();
        let mut truth = BTreeMap::new();
        let mut echo_truth = Vec::new();
        let mut passages = Vec::new();
        for r in records {
            match &r.record {
                LogRecord::Vehicle(v) => {
                    config.get_or_insert_with(|| v.config.clone());
                }
                LogRecord::Commands(q) => {
                    queue.get_or_insert_with(|| q.clone());
                }
                LogRecord::Boards(b) => {
                    boards.get_or_insert_with(|| b.clone());
                }
                LogRecord::Run(x) => {
                    run.get_or_insert_with(|| x.clone());
                }
                LogRecord::State(s) => {
                    states.insert(s.stamp_ns, s.clone());
                }
                LogRecord::Truth(t) => {
                    truth.insert(t.stamp_ns, *t);
                }
                LogRecord::Echo(e) => echo_truth.push(*e),
                LogRecord::Passage(p) => passages.push(*p),
                _ => {}
            }
        }
        let assembly = agv_log::assemble_frames(records);
        if assembly.frames.is_empty() {
            return Err(ReplayError::NoFrames { source_name: source.to_string() });
        }
        let mut warnings: Vec<String> =
            report.map(|r| r.issues.iter().map(|i| i.to_string()).collect()).unwrap_or_default();
        if assembly.trailing_echoes > 0 {
            warnings.push(format!(
                "{} echoes after the last encoder tick belong to no frame",
                assembly.trailing_echoes
            ));
        }
        Ok(Self {
            source: source.to_string(),
            config: config.ok_or_else(|| missing("/agv/vehicle"))?,
            queue: queue.ok_or_else(|| missing("/agv/commands"))?,
            boards: boards.ok_or_else(|| missing("/agv/boards"))?,
            run: run.ok_or_else(|| missing("/agv/run"))?,
            frames: assembly.frames,
            states,
            truth,
            echo_truth,
            passages,
            warnings,
        })
    }
}

/// What to change for this replay.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// A whole configuration (`--config`).
    pub config: Option<VehicleConfig>,
    /// `key=value` assignments (`--set`), applied after `config`.
    pub set: Vec<String>,
    /// Calibration tables (`--calibration DIR`).
    pub calibration: Option<Calibration>,
}

impl Overrides {
    pub fn is_empty(&self) -> bool {
        self.config.is_none() && self.set.is_empty() && self.calibration.is_none()
    }
}

/// Which frames reach the sinks and the summary.
#[derive(Debug, Clone, Copy, Default)]
pub struct Window {
    pub from_ns: Option<u64>,
    pub to_ns: Option<u64>,
}

impl Window {
    fn contains(&self, stamp_ns: u64) -> bool {
        self.from_ns.is_none_or(|f| stamp_ns >= f) && self.to_ns.is_none_or(|t| stamp_ns <= t)
    }
}

/// The core's setup for a log under overrides, through the core's one
/// set-up path ([`agv_guidance::prepare`]). The queue is the `commands`
/// the log stores — what the core ran, after `stpchk` — so replay never
/// re-derives it differently (the text `lines` are parsed only for a log
/// that stores no commands).
pub fn setup(input: &LogInput, overrides: &Overrides) -> Result<GuidanceSetup, ReplayError> {
    let base = overrides.config.clone().unwrap_or_else(|| input.config.clone());
    let config = apply_set(&base, &overrides.set)?;
    let calibration = match &overrides.calibration {
        Some(c) => c.clone(),
        None => Calibration::from_record(&input.run.calibration).map_err(|source| {
            ReplayError::Calibration { source_name: input.source.clone(), source: Box::new(source) }
        })?,
    };
    let source_name = format!("{}: /agv/commands", input.source);
    let text = input.queue.lines.join("\n");
    let queue = if input.queue.commands.is_empty() {
        QueueSource::Text { text: &text }
    } else {
        QueueSource::Commands { commands: &input.queue.commands }
    };
    let prepared = prepare(&SetupRequest {
        source_name: &source_name,
        queue,
        path_start: input.run.path_start,
        initial_estimate: input.run.initial_estimate,
        initial_bands: input.run.initial_bands,
        config: &config,
        boards: &input.boards,
        board_search: input.run.board_search,
        calibration: &calibration,
    })?;
    Ok(prepared.setup)
}

/// Replay a log. `progress(done, total)` is called after every frame.
pub fn replay(
    input: &LogInput,
    overrides: &Overrides,
    window: Window,
    sinks: &mut [&mut dyn Sink],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Summary, ReplayError> {
    let setup = setup(input, overrides)?;
    let goal = setup.queue.goal();
    let total = input.frames.len();
    let selected = input.frames.iter().filter(|f| window.contains(f.stamp_ns)).count();
    let scene = Scene {
        source: &input.source,
        config: &setup.config,
        queue: &setup.queue,
        boards: &input.boards,
        frames: selected,
        has_truth: !input.truth.is_empty(),
    };
    for s in sinks.iter_mut() {
        s.begin(&scene)?;
    }
    let mut core = Guidance::new(setup)
        .map_err(|source| ReplayError::Setup { source_name: input.source.clone(), source })?;
    let compare = overrides.is_empty() && !input.states.is_empty();
    let mut compared = 0usize;
    let mut first_mismatch: Option<Mismatch> = None;
    let mut tally = Tally::default();
    let mut last: Option<(StepOutput, Option<TruthSample>)> = None;
    for (index, frame) in input.frames.iter().enumerate() {
        let output = core.step(frame);
        let logged = input.states.get(&frame.stamp_ns);
        if compare && let Some(logged) = logged {
            compared += 1;
            if first_mismatch.is_none()
                && let Some((field, a, b)) = first_difference(logged, &output.state)
            {
                first_mismatch = Some(Mismatch {
                    frame: index,
                    stamp_ns: frame.stamp_ns,
                    field,
                    logged: a,
                    replayed: b,
                });
            }
        }
        let truth = input.truth.get(&frame.stamp_ns);
        if window.contains(frame.stamp_ns) {
            tally.add(&output);
            let record = FrameRecord { index, frame, output: &output, logged, truth };
            for s in sinks.iter_mut() {
                s.frame(&record)?;
            }
            last = Some((output, truth.copied()));
        }
        progress(index + 1, total);
    }
    let determinism = match (compare, first_mismatch) {
        (false, _) => Determinism::NotChecked,
        (true, None) => Determinism::Identical { frames_compared: compared },
        (true, Some(first)) => Determinism::Differs { frames_compared: compared, first },
    };
    let (final_status, final_estimate, final_truth) = match &last {
        Some((o, t)) => (o.state.status.clone(), o.state.pose, t.map(|t| t.pose)),
        None => (core.status().clone(), core.estimate(), None),
    };
    let summary = Summary {
        source: input.source.clone(),
        frames: tally.frames,
        duration_s: tally.duration_s(),
        corrections: tally.corrections,
        notches: tally.notches,
        lost_events: tally.lost_events,
        aborts: tally.aborts,
        final_status,
        final_estimate,
        goal,
        estimate_minus_goal: PoseError::between(final_estimate, goal),
        final_truth,
        estimate_minus_truth: final_truth.map(|t| PoseError::between(final_estimate, t)),
        truth_minus_goal: final_truth.map(|t| PoseError::between(t, goal)),
        determinism,
        read_issues: input.warnings.clone(),
        final_adaptation: last.as_ref().and_then(|(o, _)| o.state.adaptation),
    };
    for s in sinks.iter_mut() {
        s.end(&summary)?;
    }
    Ok(summary)
}
