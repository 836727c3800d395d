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

/// One ultrasonic transmit and its first echo (§3.4.1): the raw time of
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

/// What physically produced (or failed to produce) one transmit's reading
/// in the simulator (thesis §4.5.2, §4.6.4, §8.3, §8.4): the ground truth a
/// validation scores the range filter and the notch detector against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EchoCause {
    /// A full echo from a board face (or a notch's face): a genuine
    /// reading, true range + offset + noise.
    Surface,
    /// A weakened echo where the beam's patch straddles a notch edge or a
    /// board end (§8.4, figure 8.5), detected late by up to a pulse length:
    /// the spikes of figure 8.4a.
    SplitEdge,
    /// An echo from something that is not a board (an obstacle, a person,
    /// a post).
    Obstacle,
    /// The transmit coupled onto the receiver (§8.3, §6.17): a spurious low
    /// reading unrelated to any surface.
    Spurious,
    /// Nothing in the beam's characterised region (§4.5.2): no echo.
    NoReflector,
    /// The echo came back after the next transmit and was lost (§4.4).
    Late,
    /// The sensor was silenced by an injected dropout.
    Dropout,
}

/// `/sim/echoes`: the simulator's ground truth of one transmit of one
/// sensor (one message per `/agv/sonar` message, same stamp and sensor).
/// It is never given to the core.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EchoTruth {
    pub stamp_ns: u64,
    pub sensor: SensorId,
    pub cause: EchoCause,
    /// True perpendicular range of the surface the first echo came from
    /// (absent when nothing echoed or the reading is spurious).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_range_m: Option<f64>,
    /// Angle between the sensor axis and the surface normal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incidence_rad: Option<f64>,
    /// The range the rig reported, before timer quantisation (absent when
    /// no echo was reported).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reading_m: Option<f64>,
    /// The noise-free reading of a full echo from that surface: the true
    /// range plus the rig's offset (Table 4.1 − true distance), without a
    /// split echo's late detection (§8.4) or noise. A reading far from it
    /// is a spike (§8.3). Absent in logs before format version 6.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expected_m: Option<f64>,
    /// Index (from 0, in `/agv/boards`) of the board under the beam's foot
    /// point, when the sensor faces one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub board: Option<usize>,
    /// Index (from 0, in that board's `notch_centres_m`) of the notch the
    /// beam's reflecting patch overlaps, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notch: Option<usize>,
}

/// `/sim/notch_passages`: the instant the foot of a corner sensor's beam
/// crossed a notch centre (the along-board position the notch detector of
/// §8.7 is meant to find), interpolated between transmits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct NotchPassage {
    pub stamp_ns: u64,
    pub sensor: SensorId,
    /// Board index (from 0, in `/agv/boards`) and notch index (from 0, in
    /// its `notch_centres_m`).
    pub board: usize,
    pub notch: usize,
    /// The notch centre along the board from its start (`notch_centres_m`).
    pub along_m: f64,
    /// True perpendicular range from the sensor to the board face there.
    pub true_range_m: f64,
    /// Angle between the sensor axis and the board normal.
    pub incidence_rad: f64,
    /// The board face returned an echo at that range and incidence (inside
    /// the characterised region): a passage a detector could see.
    pub visible: bool,
}
