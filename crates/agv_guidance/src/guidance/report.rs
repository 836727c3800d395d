//! What one step reports beyond the on-board [`StepState`]: the data
//! processing of the interval (§6.12, chapter 8) and typed events.
//!
//! Everything here is plain serde data, so that replay can compare it and
//! viewers can show it.

use agv_types::state::{AbortReason, LostReason, StepState};
use agv_types::{SensorId, Side};
use serde::{Deserialize, Serialize};

use crate::sonar::notch::events::SonarEvent;
use crate::sonar::regression::LineFit;

/// One step's complete output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepOutput {
    pub state: StepState,
    /// Present when *datproc* ran this interval (a line or wall follow
    /// beside a board found by board search).
    pub datproc: Option<DatprocReport>,
    pub events: Vec<GuidanceEvent>,
}

/// One valid range reading of the interval (§6.12).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RangeSample {
    /// The echo's transmit time.
    pub stamp_ns: u64,
    /// Local x of the reference point at the transmit, interpolated over
    /// the interval (§6.12), in the tracks' frame: the segment's local x
    /// less the shifts of this segment's full corrections.
    pub track_x_m: f64,
    /// Range from the time of flight, before filtering.
    pub range_m: f64,
}

/// One corner sensor's interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorReport {
    pub sensor: SensorId,
    /// Valid ranges (after the 10 cm floor and the range limit).
    pub readings: usize,
    /// The valid readings of the interval, in transmit order.
    pub samples: Vec<RangeSample>,
    /// The interval's fitted line (after any refit).
    pub line: Option<LineFit>,
    /// INNOTCH after this interval.
    pub in_notch: bool,
    pub events: Vec<SonarEvent>,
}

/// A position measurement from both sensors (§4.1, §4.2, §8.8, §8.9), in the
/// current command's local frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Local y of the reference point and θ' relative to the path.
    pub y_m: f64,
    pub heading_rad: f64,
    /// 95 % half-widths (eqs. 8.24–8.26).
    pub half_y_m: f64,
    pub half_heading_rad: f64,
    /// Perpendicular distances after offset compensation (rear, front)
    /// and, with `correction.compensate_filter_lag`, the filter-lag
    /// compensation that refers them to the end of the interval
    /// (`sonar::lag`): the fitted end point less the offset plus the lag.
    pub rear_m: f64,
    pub front_m: f64,
    /// Offsets removed (eqs. 8.17, 8.18), rear and front (measured end point −
    /// offset-compensated end point, before any lag compensation).
    pub rear_offset_m: f64,
    pub front_offset_m: f64,
    /// Half-widths `δŷ_kn` of the end-point intervals (eq. 8.22, at
    /// `correction.sensor_confidence`), rear and front.
    pub rear_half_width_m: f64,
    pub front_half_width_m: f64,
    /// Offset-compensation passes (§8.8).
    pub iterations: u32,
}

/// *datproc* of one interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatprocReport {
    pub side: Side,
    /// The rear and front sensor of `side`.
    pub rear: SensorReport,
    pub front: SensorReport,
    pub measurement: Option<Measurement>,
}

impl DatprocReport {
    /// The two sensors, rear first.
    pub fn sensors(&self) -> [&SensorReport; 2] {
        [&self.rear, &self.front]
    }
}

/// Which coordinates a correction changed (§4.3, §6.12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CorrectionKind {
    /// θ only: the path is not parallel to an axis.
    Heading,
    /// θ and the one global coordinate normal to an axis-parallel path.
    HeadingAndLateral,
    /// X, Y and θ after a notch was identified (§8.7).
    Full,
}

impl CorrectionKind {
    /// The one name of the kind, as serde writes it and tables print it.
    pub fn name(self) -> &'static str {
        match self {
            CorrectionKind::Heading => "heading",
            CorrectionKind::HeadingAndLateral => "heading_and_lateral",
            CorrectionKind::Full => "full",
        }
    }
}

impl std::fmt::Display for CorrectionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Why a measurement did not correct the estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum CorrectionRefusal {
    /// A sensor is opposite a notch (§6.12).
    InNotch,
    /// Not both sensors have a line this interval.
    MissingLine,
    /// The fitted line of a sensor is a bad fit.
    BadFit,
    /// (y, θ') cannot be computed from the end points.
    Geometry { detail: String },
    /// The ranges lie outside the measured region of the characterisation
    /// (§8.8: refused, not extrapolated).
    OutsideTable,
    /// Offset compensation hit its iteration limit (§8.8 fail-safe).
    NotConverged { last_change_rad: f64 },
    /// Confidence intervals could not be formed (§8.9).
    Confidence { detail: String },
    /// The measurement lies outside the odometric error bands (§6.12).
    OutsideBands { y_m: f64, heading_rad: f64 },
    /// Corrections are switched off.
    Disabled,
    /// A valid measurement skipped by `correction.use_every` (§8.10.2).
    Decimated { every: u32 },
}

impl CorrectionRefusal {
    /// Every reason's [`name`](Self::name), in declaration order.
    pub const NAMES: [&'static str; 10] = [
        "in_notch",
        "missing_line",
        "bad_fit",
        "geometry",
        "outside_table",
        "not_converged",
        "confidence",
        "outside_bands",
        "disabled",
        "decimated",
    ];

    /// The snake_case name of the reason, as the JSON's `reason` tag.
    pub fn name(&self) -> &'static str {
        let i = match self {
            Self::InNotch => 0,
            Self::MissingLine => 1,
            Self::BadFit => 2,
            Self::Geometry { .. } => 3,
            Self::OutsideTable => 4,
            Self::NotConverged { .. } => 5,
            Self::Confidence { .. } => 6,
            Self::OutsideBands { .. } => 7,
            Self::Disabled => 8,
            Self::Decimated { .. } => 9,
        };
        Self::NAMES[i]
    }
}

/// Something that happened in a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum GuidanceEvent {
    /// Execution moved to command `index` (§6.10).
    CommandStarted { index: usize, text: String },
    /// The encoder counters could not be differenced (odometry skipped).
    EncoderFault { detail: String },
    /// The pose could not be put into the segment's local frame (e.g. at a
    /// curve's centre); the interval used a zero local pose.
    LocalisationFailed { detail: String },
    /// A frame's stamp did not increase; the frame was ignored.
    TimeNotIncreasing { stamp_ns: u64, previous_ns: u64 },
    /// A correction was applied: the change it made to the estimate.
    Corrected { kind: CorrectionKind, dx_m: f64, dy_m: f64, dheading_rad: f64 },
    /// A measurement was not used.
    CorrectionRefused { refusal: CorrectionRefusal },
    /// A notch was matched to the board's notch list (§8.7).
    NotchIdentified { sensor: SensorId, measured_x_m: f64, true_x_m: f64 },
    /// A notch was detected with no board notch inside the x band (§6.12).
    SpuriousNotch { sensor: SensorId, measured_x_m: f64 },
    /// More than one board notch lies inside the x band: lost (§4.4.2 (2)).
    AmbiguousNotch { sensor: SensorId, measured_x_m: f64, candidates: usize },
    /// The front sensor's obstacle flag was raised or cleared (§6.17).
    Obstacle { set: bool, range_m: Option<f64> },
    /// The run was aborted: the abort rule (§6.14) or a fault of a stage.
    Aborted { reason: AbortReason },
    /// The vehicle is lost (§4.4.2, §6.12).
    Lost { reason: LostReason },
    /// The queue is complete.
    Finished,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusal_names_are_the_json_tags() {
        let all = [
            CorrectionRefusal::InNotch,
            CorrectionRefusal::MissingLine,
            CorrectionRefusal::BadFit,
            CorrectionRefusal::Geometry { detail: String::new() },
            CorrectionRefusal::OutsideTable,
            CorrectionRefusal::NotConverged { last_change_rad: 0.0 },
            CorrectionRefusal::Confidence { detail: String::new() },
            CorrectionRefusal::OutsideBands { y_m: 0.0, heading_rad: 0.0 },
            CorrectionRefusal::Disabled,
            CorrectionRefusal::Decimated { every: 20 },
        ];
        assert_eq!(all.len(), CorrectionRefusal::NAMES.len());
        for (r, name) in all.iter().zip(CorrectionRefusal::NAMES) {
            let json = serde_json::to_value(r).unwrap();
            assert_eq!(json["reason"], name, "{r:?}");
            assert_eq!(r.name(), name);
        }
    }
}
