//! Raw sensor samples as the rig records them, and the control frame the
//! guidance core steps on.
//!
//! A *frame* is one control interval (100 ms on the rig): the encoder
//! counters latched at its tick plus every sonar transmit since the
//! previous tick.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::frame::Pose;
use crate::sensor::SensorId;

/// Cumulative encoder counter values of both drive wheels, latched at a
/// control tick. The counters are `counter_bits` wide (vehicle config) and
/// wrap; the core takes wrapped differences.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
pub struct EncoderSample {
    pub stamp_ns: u64,
    pub left_counter: u32,
    pub right_counter: u32,
}

/// One ultrasonic transmit and its first echo (3.4.1): the raw time of
/// flight in timer ticks (0.8 MHz on the rig), or `None` when no echo came
/// back before the next transmit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct SonarEcho {
    /// Time of the transmit.
    pub stamp_ns: u64,
    pub sensor: SensorId,
    pub tof_ticks: Option<u32>,
}

/// Wheel speed outputs as commanded to the stepper drives, signed
/// (negative = wheel turning backwards), in motor steps per second.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct WheelOutput {
    pub left_steps_per_s: f64,
    pub right_steps_per_s: f64,
}

/// Everything the core consumes in one control interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ControlFrame {
    pub stamp_ns: u64,
    pub encoders: EncoderSample,
    /// Transmits since the previous frame, in time order.
    pub echoes: Vec<SonarEcho>,
}

// The doc comments below are part of the log's JSON schema (`/sim/truth`).
/// `/sim/truth`: the simulator's ground-truth pose, optionally with the
/// true distances travelled by each wheel since the start of the run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct TruthSample {
    pub stamp_ns: u64,
    pub pose: Pose,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_wheel_distance_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_wheel_distance_m: Option<f64>,
}
