//! Replay of agvtool logs through the guidance core, frame by frame.
//!
//! The driver turns a log's records into frames (one encoder tick plus the
//! echoes since the previous one), steps [`agv_guidance::guidance::Guidance`]
//! with the log's vehicle configuration, queue, boards and calibration (or
//! overrides), compares every step with the on-board state the log
//! recorded, and hands each frame to [`Sink`]s.
//!
//! Invariants: no I/O (sinks do their own); a replay is a pure function of
//! (log records, overrides, build): two replays give bit-identical outputs.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod compare;
pub mod input;
pub mod overrides;
pub mod replay;
pub mod sink;
pub mod summary;
pub mod table;

pub use input::{FrameBundle, LogFrames, LogHead, LogInput};
pub use overrides::{OverrideError, apply_set};
pub use replay::{Overrides, ReplayError, Window, replay, replay_stream, setup};
pub use sink::{FrameRecord, Scene, Sink, SinkError};
pub use summary::{Determinism, Mismatch, PoseError, Summary};
