//! Where replay output goes. A [`Sink`] sees the static scene once, then
//! every replayed frame in order, then the summary. Sinks do their own I/O
//! (the replay driver does none); errors stop the replay.

use agv_guidance::guidance::StepOutput;
use agv_guidance::queue::PreparedQueue;
use agv_log::TruthSample;
use agv_types::state::StepState;
use agv_types::{BoardMap, ControlFrame, VehicleConfig};

use crate::summary::Summary;

/// What does not change during a run.
#[derive(Debug, Clone, Copy)]
pub struct Scene<'a> {
    /// The log's file name (or another label), for titles.
    pub source: &'a str,
    /// The configuration in force (the log's, after overrides).
    pub config: &'a VehicleConfig,
    /// The prepared queue: segments, board views, notch positions.
    pub queue: &'a PreparedQueue,
    pub boards: &'a BoardMap,
    /// Whether the log carries ground truth.
    pub has_truth: bool,
}

/// One replayed frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameRecord<'a> {
    /// Index of the frame in the log, from 0.
    pub index: usize,
    /// The frame the core stepped on (encoder tick + echoes since the last).
    pub frame: &'a ControlFrame,
    /// Everything the core computed for it.
    pub output: &'a StepOutput,
    /// The on-board state the log recorded for this frame, if any.
    pub logged: Option<&'a StepState>,
    /// Ground truth at the frame's tick (simulator logs).
    pub truth: Option<&'a TruthSample>,
}

/// A consumer of replay output.
pub trait Sink {
    /// Called once before the first frame.
    fn begin(&mut self, scene: &Scene<'_>) -> Result<(), SinkError>;
    /// Called for every frame inside the requested time range.
    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<(), SinkError>;
    /// Called once after the last frame.
    fn end(&mut self, summary: &Summary) -> Result<(), SinkError>;
}

/// A sink failed: which sink, and the error it met (kept as the source,
/// so that callers can walk the chain and match its type).
#[derive(Debug, thiserror::Error)]
#[error("{sink}: {source}")]
pub struct SinkError {
    pub sink: String,
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync + 'static>,
}

impl SinkError {
    /// A failure of sink `sink`; `source` is the error (or, for a broken
    /// protocol between driver and sink, a message).
    pub fn new(
        sink: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
    ) -> Self {
        Self { sink: sink.into(), source: source.into() }
    }
}
