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
    /// Number of frames that will be replayed.
    pub frames: usize,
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

/// A sink failed; the message says where and why.
#[derive(Debug, thiserror::Error)]
#[error("{sink}: {message}")]
pub struct SinkError {
    pub sink: String,
    pub message: String,
}

impl SinkError {
    pub fn new(sink: impl Into<String>, message: impl std::fmt::Display) -> Self {
        Self { sink: sink.into(), message: message.to_string() }
    }
}
