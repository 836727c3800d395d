//! Shared vocabulary of agvtool: units, frames, geometry (sensor mounts,
//! path segments), sensor samples, commands, boards, the per-step guidance
//! state and the vehicle configuration.
//!
//! # Conventions (thesis §5.6, §5.7; written once, here)
//!
//! * **Global frame** `X, Y` in metres. Heading `θ` is measured **clockwise**
//!   from `+X` *as the thesis draws it*, so heading 90° points along `+Y`.
//!   Algebraically the direction of travel is `(cos θ, sin θ)`, and `θ`
//!   grows for a right turn: a positive curvature (or radius) is a right
//!   turn and `dθ/ds = κ`.
//! * **Local path frame** (§5.7): `x` along the path, `y` positive to the
//!   *right* of the path (the unit vector `(−sin θ₀, cos θ₀)`), `θ'` the
//!   heading relative to the path. Equation 4.3 maps local to global.
//! * **Units** are SI and named in identifiers (`range_m`, `heading_rad`,
//!   `stamp_ns`). Angles are radians everywhere inside; degrees appear only
//!   in the command-queue text format and in reports.
//! * **Time** is `u64` nanoseconds (`stamp_ns`) from the start of a run.
//!
//! This crate has no I/O beyond parsing text handed to it.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod angle;
pub mod board;
pub mod calibration;
pub mod command;
pub mod config;
pub mod frame;
pub mod geometry;
pub mod rig;
pub mod samples;
pub mod sensor;
pub mod state;

pub use board::{Board, BoardMap};
pub use command::{Command, Direction};
pub use config::VehicleConfig;
pub use frame::{LocalPose, Pose};
pub use rig::{RigNoise, RigRecord};
pub use samples::{
    ControlFrame, EchoCause, EchoTruth, EncoderSample, NotchPassage, SonarEcho, TruthSample,
    WheelOutput,
};
pub use sensor::{SensorId, Side};
