//! From log records to what replay steps on: the log's head (vehicle
//! configuration, commands, boards, run record) and its frames, each with
//! the on-board state and ground truth logged at its tick.
//!
//! Invariants: one definition of a frame ([`agv_log::FrameAssembler`]);
//! records are consumed in reader order, so [`LogFrames`] holds one frame
//! at a time (the one whose tick was last seen, waiting for the state and
//! truth logged at its stamp) and never the log; the first record of each
//! head topic wins; whole-log inputs ([`LogInput`]) are built through the
//! same adaptor.

use std::collections::BTreeMap;

use agv_log::{
    CommandQueue, FrameAssembler, LogRecord, ReadError, ReadReport, RecordStream, RigRecord,
    RunRecord, TimedRecord,
};
use agv_types::state::StepState;
use agv_types::{BoardMap, ControlFrame, EchoTruth, NotchPassage, TruthSample, VehicleConfig};

use crate::replay::ReplayError;

/// What the core's setup takes from a log.
#[derive(Debug, Clone)]
pub struct LogHead {
    pub source: String,
    pub config: VehicleConfig,
    pub queue: CommandQueue,
    pub boards: BoardMap,
    pub run: RunRecord,
}

/// One control frame with what the log recorded at its tick.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameBundle {
    pub frame: ControlFrame,
    /// The on-board state logged for this frame, if any.
    pub logged: Option<StepState>,
    /// Ground truth at the tick (simulator logs).
    pub truth: Option<TruthSample>,
}

/// Head records seen so far.
#[derive(Debug, Clone, Default)]
struct HeadParts {
    config: Option<VehicleConfig>,
    queue: Option<CommandQueue>,
    boards: Option<BoardMap>,
    run: Option<RunRecord>,
    /// `/sim/rig`, kept with the event truth (validate) only.
    rig: Option<RigRecord>,
}

/// Frames out of a record stream; see the module docs.
pub struct LogFrames<I> {
    source: String,
    records: I,
    assembler: FrameAssembler,
    head: HeadParts,
    open: Option<FrameBundle>,
    /// Keep the simulator's per-transmit and notch truth (validate).
    keep_event_truth: bool,
    echo_truth: Vec<EchoTruth>,
    passages: Vec<NotchPassage>,
    frames: usize,
    ended: bool,
}

impl<I> std::fmt::Debug for LogFrames<I> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogFrames")
            .field("source", &self.source)
            .field("frames", &self.frames)
            .field("open", &self.open.as_ref().map(|o| o.frame.stamp_ns))
            .finish_non_exhaustive()
    }
}

impl<I: Iterator<Item = Result<TimedRecord, ReadError>>> LogFrames<I> {
    pub fn new(source: &str, records: I, keep_event_truth: bool) -> Self {
        Self {
            source: source.to_string(),
            records,
            assembler: FrameAssembler::default(),
            head: HeadParts::default(),
            open: None,
            keep_event_truth,
            echo_truth: Vec::new(),
            passages: Vec::new(),
            frames: 0,
            ended: false,
        }
    }

    /// The head, once every head record has been seen.
    pub fn head(&self) -> Option<LogHead> {
        let h = &self.head;
        Some(LogHead {
            source: self.source.clone(),
            config: h.config.clone()?,
            queue: h.queue.clone()?,
            boards: h.boards.clone()?,
            run: h.run.clone()?,
        })
    }

    /// The head, or the error naming the first missing topic.
    pub fn require_head(&self) -> Result<LogHead, ReplayError> {
        let missing = |topic| ReplayError::Missing { source_name: self.source.clone(), topic };
        let h = &self.head;
        Ok(LogHead {
            source: self.source.clone(),
            config: h.config.clone().ok_or_else(|| missing("/agv/vehicle"))?,
            queue: h.queue.clone().ok_or_else(|| missing("/agv/commands"))?,
            boards: h.boards.clone().ok_or_else(|| missing("/agv/boards"))?,
            run: h.run.clone().ok_or_else(|| missing("/agv/run"))?,
        })
    }

    /// Frames handed on so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Echoes after the last encoder tick (known at the end).
    pub fn trailing_echoes(&self) -> usize {
        self.assembler.pending_echoes()
    }

    /// The kept per-transmit and notch truth, and the record stream.
    pub fn into_parts(self) -> (Vec<EchoTruth>, Vec<NotchPassage>, I) {
        (self.echo_truth, self.passages, self.records)
    }

    /// The record stream (to finish it and take its report).
    pub fn records_mut(&mut self) -> &mut I {
        &mut self.records
    }

    fn take_record(&mut self, timed: TimedRecord) -> Option<FrameBundle> {
        // A record later than the open frame's tick closes it.
        let closes = self.open.as_ref().is_some_and(|o| timed.log_time_ns > o.frame.stamp_ns);
        let done = if closes { self.open.take() } else { None };
        match timed.record {
            LogRecord::Vehicle(v) => {
                self.head.config.get_or_insert(v.config);
            }
            LogRecord::Commands(q) => {
                self.head.queue.get_or_insert(q);
            }
            LogRecord::Boards(b) => {
                self.head.boards.get_or_insert(b);
            }
            LogRecord::Run(r) => {
                self.head.run.get_or_insert(r);
            }
            LogRecord::State(s) => {
                if let Some(o) = self.open.as_mut().filter(|o| o.frame.stamp_ns == s.stamp_ns) {
                    o.logged = Some(s);
                }
            }
            LogRecord::Truth(t) => {
                if let Some(o) = self.open.as_mut().filter(|o| o.frame.stamp_ns == t.stamp_ns) {
                    o.truth = Some(t);
                }
            }
            LogRecord::Rig(r) if self.keep_event_truth => {
                self.head.rig.get_or_insert(*r);
            }
            LogRecord::Echo(e) if self.keep_event_truth => self.echo_truth.push(e),
            LogRecord::Passage(p) if self.keep_event_truth => self.passages.push(p),
            record @ (LogRecord::Encoders(_) | LogRecord::Sonar(_)) => {
                let timed = TimedRecord { log_time_ns: timed.log_time_ns, record };
                if let Some(frame) = self.assembler.push(&timed) {
                    // A second tick at the same stamp also closes the frame.
                    let previous =
                        self.open.replace(FrameBundle { frame, logged: None, truth: None });
                    if previous.is_some() {
                        return previous;
                    }
                }
            }
            _ => {}
        }
        done
    }
}

impl<I: Iterator<Item = Result<TimedRecord, ReadError>>> Iterator for LogFrames<I> {
    type Item = Result<FrameBundle, ReplayError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.ended {
            return None;
        }
        loop {
            match self.records.next() {
                Some(Ok(timed)) => {
                    if let Some(bundle) = self.take_record(timed) {
                        self.frames += 1;
                        return Some(Ok(bundle));
                    }
                }
                Some(Err(e)) => {
                    self.ended = true;
                    return Some(Err(e.into()));
                }
                None => {
                    self.ended = true;
                    let last = self.open.take()?;
                    self.frames += 1;
                    return Some(Ok(last));
                }
            }
        }
    }
}

/// A log decoded whole (validate, tune and calibrate work on all of it).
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
    /// The simulated rig as it physically is (`/sim/rig`; absent in a
    /// rig's own log and before format version 6).
    pub rig: Option<RigRecord>,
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
        let mut frames = LogFrames::new(source, records.iter().cloned().map(Ok), true);
        let mut input = Self::collect(&mut frames)?;
        input.warnings = read_warnings(report, frames.trailing_echoes());
        (input.echo_truth, input.passages, _) = frames.into_parts();
        Ok(input)
    }

    /// Read a streamed log whole, without holding its records.
    pub fn from_stream(source: &str, stream: RecordStream<'_>) -> Result<Self, ReplayError> {
        let mut frames = LogFrames::new(source, stream, true);
        let mut input = Self::collect(&mut frames)?;
        let trailing = frames.trailing_echoes();
        let (echo_truth, passages, mut stream) = frames.into_parts();
        let end = stream.finish()?;
        input.warnings = read_warnings(Some(&end.report), trailing);
        (input.echo_truth, input.passages) = (echo_truth, passages);
        Ok(input)
    }

    fn collect<I: Iterator<Item = Result<TimedRecord, ReadError>>>(
        frames: &mut LogFrames<I>,
    ) -> Result<Self, ReplayError> {
        let mut list = Vec::new();
        let mut states = BTreeMap::new();
        let mut truth = BTreeMap::new();
        for bundle in frames.by_ref() {
            let b = bundle?;
            if let Some(s) = b.logged {
                states.insert(b.frame.stamp_ns, s);
            }
            if let Some(t) = b.truth {
                truth.insert(b.frame.stamp_ns, t);
            }
            list.push(b.frame);
        }
        if list.is_empty() {
            return Err(ReplayError::NoFrames { source_name: frames.source.clone() });
        }
        let head = frames.require_head()?;
        Ok(Self {
            source: head.source,
            config: head.config,
            queue: head.queue,
            boards: head.boards,
            run: head.run,
            frames: list,
            states,
            truth,
            echo_truth: Vec::new(),
            passages: Vec::new(),
            rig: frames.head.rig.clone(),
            warnings: Vec::new(),
        })
    }

    /// The head of this log.
    pub fn head(&self) -> LogHead {
        LogHead {
            source: self.source.clone(),
            config: self.config.clone(),
            queue: self.queue.clone(),
            boards: self.boards.clone(),
            run: self.run.clone(),
        }
    }

    /// The frames with the states and truth logged at their ticks.
    pub fn bundles(&self) -> impl Iterator<Item = FrameBundle> + '_ {
        self.frames.iter().map(|f| FrameBundle {
            frame: f.clone(),
            logged: self.states.get(&f.stamp_ns).cloned(),
            truth: self.truth.get(&f.stamp_ns).copied(),
        })
    }
}

/// The reader's issues and the frame assembly's, as summary warnings.
pub(crate) fn read_warnings(report: Option<&ReadReport>, trailing_echoes: usize) -> Vec<String> {
    let mut warnings: Vec<String> =
        report.map(|r| r.issues.iter().map(|i| i.to_string()).collect()).unwrap_or_default();
    if trailing_echoes > 0 {
        warnings.push(format!(
            "{trailing_echoes} echoes after the last encoder tick belong to no frame"
        ));
    }
    warnings
}
