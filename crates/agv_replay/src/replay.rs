//! The replay driver: log records → frames → the guidance core → sinks.
//!
//! The setup comes from the log, through the core's one set-up path
//! ([`agv_guidance::prepare`]): vehicle configuration (`/agv/vehicle`),
//! the commands the core ran (`/agv/commands`), boards (`/agv/boards`),
//! and the run record (`/agv/run`: path start, initial estimate and bands,
//! whether board search ran, the calibration tables). Overrides replace
//! the configuration, single parameters or the calibration.
//!
//! Two entries, one driver: [`replay`] over a log decoded whole
//! ([`LogInput`]), [`replay_stream`] over a [`RecordStream`] (memory
//! bounded by the reader's window and one frame, not by the log).
//!
//! Invariants: the replay is a pure function of (records, overrides), the
//! same through either entry (tested); the core is always stepped from
//! the first frame (so that its state is right), and `from_ns`/`to_ns`
//! only select which frames reach the sinks and the summary.

use std::collections::VecDeque;

use agv_guidance::guidance::{Guidance, GuidanceSetup, SetupError, StepOutput};
use agv_guidance::prepare::{PrepareError, QueueSource, SetupRequest, prepare};
use agv_log::{ReadError, RecordStream, Topic};
use agv_types::calibration::{Calibration, CalibrationSetError};
use agv_types::{TruthSample, VehicleConfig};

use crate::input::{FrameBundle, LogFrames, LogHead, LogInput, read_warnings};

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
    /// The log could not be read (unrecoverable damage).
    #[error(transparent)]
    Read(#[from] ReadError),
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
pub fn setup(input: &LogHead, overrides: &Overrides) -> Result<GuidanceSetup, ReplayError> {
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

/// Where the driver's frames come from.
trait FrameSource: Iterator<Item = Result<FrameBundle, ReplayError>> {
    /// After the last frame: the read warnings for the summary.
    fn warnings(&mut self) -> Result<Vec<String>, ReplayError>;
}

struct InputFrames<'a, I> {
    input: &'a LogInput,
    bundles: I,
}

impl<I: Iterator<Item = FrameBundle>> Iterator for InputFrames<'_, I> {
    type Item = Result<FrameBundle, ReplayError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.bundles.next().map(Ok)
    }
}

impl<I: Iterator<Item = FrameBundle>> FrameSource for InputFrames<'_, I> {
    fn warnings(&mut self) -> Result<Vec<String>, ReplayError> {
        Ok(self.input.warnings.clone())
    }
}

/// A stream's frames, the first ones held until the head is complete.
struct StreamFrames<'a> {
    held: VecDeque<FrameBundle>,
    frames: LogFrames<RecordStream<'a>>,
}

impl Iterator for StreamFrames<'_> {
    type Item = Result<FrameBundle, ReplayError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.held.pop_front().map(Ok).or_else(|| self.frames.next())
    }
}

impl FrameSource for StreamFrames<'_> {
    fn warnings(&mut self) -> Result<Vec<String>, ReplayError> {
        let trailing = self.frames.trailing_echoes();
        let end = self.frames.records_mut().finish()?;
        Ok(read_warnings(Some(&end.report), trailing))
    }
}

/// Replay a log decoded whole. `progress(done, total)` is called after
/// every frame.
pub fn replay(
    input: &LogInput,
    overrides: &Overrides,
    window: Window,
    sinks: &mut [&mut dyn Sink],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Summary, ReplayError> {
    let head = input.head();
    let mut frames = InputFrames { input, bundles: input.bundles() };
    let shape = Shape { has_truth: !input.truth.is_empty(), frames: input.frames.len() };
    drive(&head, shape, &mut frames, overrides, window, sinks, progress)
}

/// Replay a log as it is read: frames are stepped as they arrive (those
/// before the last head record are held until it comes). `progress(done,
/// total)` is called after every frame, `total` from the summary's
/// statistics (0 when the log has none).
pub fn replay_stream(
    mut stream: RecordStream<'_>,
    overrides: &Overrides,
    window: Window,
    sinks: &mut [&mut dyn Sink],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Summary, ReplayError> {
    let source = stream.source().to_string();
    let total = stream.expected_messages(Topic::Encoders).unwrap_or(0) as usize;
    // What the driver never looks at is not decoded (the simulator's
    // per-transmit and notch truth are half of a simulated log).
    stream.skip_topics(&[Topic::Echoes, Topic::Passages, Topic::Rig, Topic::Wheels]);
    let mut frames = LogFrames::new(&source, stream, false);
    let mut held = VecDeque::new();
    let head = loop {
        if let Some(head) = frames.head() {
            break head;
        }
        match frames.next() {
            Some(bundle) => held.push_back(bundle?),
            None if held.is_empty() => return Err(ReplayError::NoFrames { source_name: source }),
            None => break frames.require_head()?,
        }
    };
    // Chunk 0 holds the channels: known by the time the head is.
    let has_truth = frames.records_mut().has_channel(Topic::Truth);
    let mut frames = StreamFrames { held, frames };
    drive(
        &head,
        Shape { has_truth, frames: total },
        &mut frames,
        overrides,
        window,
        sinks,
        progress,
    )
}

/// What the driver knows of the log before its frames.
#[derive(Debug, Clone, Copy)]
struct Shape {
    has_truth: bool,
    /// Frames expected (progress only; 0 when unknown).
    frames: usize,
}

fn drive(
    head: &LogHead,
    shape: Shape,
    frames: &mut dyn FrameSource,
    overrides: &Overrides,
    window: Window,
    sinks: &mut [&mut dyn Sink],
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Summary, ReplayError> {
    let setup = setup(head, overrides)?;
    let goal = setup.queue.goal();
    let scene = Scene {
        source: &head.source,
        config: &setup.config,
        queue: &setup.queue,
        boards: &head.boards,
        has_truth: shape.has_truth,
    };
    for s in sinks.iter_mut() {
        s.begin(&scene)?;
    }
    let mut core = Guidance::new(setup)
        .map_err(|source| ReplayError::Setup { source_name: head.source.clone(), source })?;
    let compare = overrides.is_empty();
    let mut compared = 0usize;
    let mut first_mismatch: Option<Mismatch> = None;
    let mut tally = Tally::default();
    let mut last: Option<(StepOutput, Option<TruthSample>)> = None;
    let mut index = 0usize;
    for bundle in &mut *frames {
        let FrameBundle { frame, logged, truth } = bundle?;
        let output = core.step(&frame);
        if compare && let Some(logged) = &logged {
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
        if window.contains(frame.stamp_ns) {
            tally.add(&output);
            let record = FrameRecord {
                index,
                frame: &frame,
                output: &output,
                logged: logged.as_ref(),
                truth: truth.as_ref(),
            };
            for s in sinks.iter_mut() {
                s.frame(&record)?;
            }
            last = Some((output, truth));
        }
        index += 1;
        progress(index, shape.frames.max(index));
    }
    let read_issues = frames.warnings()?;
    let determinism = match (compare && compared > 0, first_mismatch) {
        (false, _) => Determinism::NotChecked,
        (true, None) => Determinism::Identical { frames_compared: compared },
        (true, Some(first)) => Determinism::Differs { frames_compared: compared, first },
    };
    let (final_status, final_estimate, final_truth) = match &last {
        Some((o, t)) => (o.state.status.clone(), o.state.pose, t.map(|t| t.pose)),
        None => (core.status().clone(), core.estimate(), None),
    };
    let summary = Summary {
        source: head.source.clone(),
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
        read_issues,
        final_adaptation: last.as_ref().and_then(|(o, _)| o.state.adaptation),
    };
    for s in sinks.iter_mut() {
        s.end(&summary)?;
    }
    Ok(summary)
}
