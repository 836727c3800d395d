//! The guidance core's output for one control interval: what the rig
//! keeps on board and what replay must reproduce bit for bit.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::frame::{LocalPose, Pose};
use crate::samples::WheelOutput;

mod reasons;
pub use reasons::{AbortReason, AbortRule, FaultStage, LostReason};

/// Odometric error bands (§4.4.2): lower and upper bounds of each global
/// coordinate. Heading bounds are unwrapped around the estimate (the lower
/// bound may be below 0 or the upper above 2π).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct PoseBands {
    pub x_lo_m: f64,
    pub x_hi_m: f64,
    pub y_lo_m: f64,
    pub y_hi_m: f64,
    pub heading_lo_rad: f64,
    pub heading_hi_rad: f64,
}

impl PoseBands {
    /// Bands of zero width at a pose.
    pub fn at(pose: Pose) -> Self {
        Self {
            x_lo_m: pose.x_m,
            x_hi_m: pose.x_m,
            y_lo_m: pose.y_m,
            y_hi_m: pose.y_m,
            heading_lo_rad: pose.heading_rad,
            heading_hi_rad: pose.heading_rad,
        }
    }

    /// Bands of the given half-widths around a pose.
    pub fn around(pose: Pose, half_x_m: f64, half_y_m: f64, half_heading_rad: f64) -> Self {
        Self {
            x_lo_m: pose.x_m - half_x_m,
            x_hi_m: pose.x_m + half_x_m,
            y_lo_m: pose.y_m - half_y_m,
            y_hi_m: pose.y_m + half_y_m,
            heading_lo_rad: pose.heading_rad - half_heading_rad,
            heading_hi_rad: pose.heading_rad + half_heading_rad,
        }
    }

    pub fn width_x_m(&self) -> f64 {
        self.x_hi_m - self.x_lo_m
    }
    pub fn width_y_m(&self) -> f64 {
        self.y_hi_m - self.y_lo_m
    }
    pub fn width_heading_rad(&self) -> f64 {
        self.heading_hi_rad - self.heading_lo_rad
    }
}

/// What the vehicle is doing.
///
/// On the wire the reasons are their fixed texts (`reasons`), so logs of
/// earlier builds read as the same typed reason.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Status {
    /// Executing a line, curve or wall-follow segment.
    #[default]
    Running,
    /// In a stop command, waiting.
    Stopped,
    /// The queue is done.
    Finished,
    /// Stopped by the abort rule (§6.14) or a guidance fault.
    Aborted {
        #[schemars(with = "String")]
        reason: AbortReason,
    },
    /// Stopped because the error bands or a correction say the vehicle is
    /// lost (§4.4.2, §6.12).
    Lost {
        #[schemars(with = "String")]
        reason: LostReason,
    },
}

impl Status {
    /// True once the vehicle will not move again.
    pub fn is_terminal(&self) -> bool {
        matches!(self, Status::Finished | Status::Aborted { .. } | Status::Lost { .. })
    }
}

/// Curvatures of one interval (§7.1, §7.2, §6.15).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Curvatures {
    /// κ_seg of the current segment.
    pub segment_per_m: f64,
    /// κ_lp from local position.
    pub local_position_per_m: f64,
    /// κ_dem = κ_lp + κ_seg, before limiting.
    pub demand_per_m: f64,
    /// κ after curvature-rate limiting: what the wheels are asked for.
    pub applied_per_m: f64,
}

/// The full state after one step.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct StepState {
    pub stamp_ns: u64,
    /// Index of the frame in the run, from 0.
    pub frame: u64,
    pub status: Status,
    /// Index of the executing command in the queue.
    pub command_index: usize,
    /// Odometric (and corrected) global pose estimate.
    pub pose: Pose,
    pub bands: PoseBands,
    /// Pose in the current segment's local frame.
    pub local: LocalPose,
    /// Distance remaining in the segment, L (eq. 5.22).
    pub remaining_m: f64,
    /// Demand speed of the segment and base speed V after ramping (§6.13).
    pub demand_speed_m_s: f64,
    pub base_speed_m_s: f64,
    /// Gains in force this interval.
    pub k_p: f64,
    pub k_pd: f64,
    pub curvature: Curvatures,
    /// Wheel speed outputs after stepper quantisation.
    pub wheels: WheelOutput,
    /// Front obstacle flag (§6.17).
    pub obstacle: bool,
    /// The on-line odometric calibration (`adaptation.enabled`), absent
    /// otherwise (and in logs of cores without it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptation: Option<AdaptationState>,
}

/// The odometric factors the core is using, estimated on line from its
/// corrections (issue 11), with their standard deviations.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct AdaptationState {
    /// E_d = D_right/D_left in use.
    pub diameter_ratio: f64,
    /// E_b in use.
    pub wheelbase_scale: f64,
    pub diameter_ratio_sigma: f64,
    pub wheelbase_scale_sigma: f64,
    /// Corrections used so far.
    pub fixes: u64,
    /// With `adaptation.bands`: the ε of the band constants on a straight
    /// step (α = 1 + ε, β = 1 − ε; at least `band_floor`, and odometry
    /// caps it at the configured α − 1 and 1 − β).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band_epsilon: Option<f64>,
}
