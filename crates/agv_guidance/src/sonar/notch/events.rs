//! Typed events of the per-sensor pipeline (thesis §6.12: *datproc*
//! reports a status per call; here every stage reports what it did).

use serde::{Deserialize, Serialize};

use crate::sonar::regression::{FitError, RefitSkip};

use super::NotchObservation;

/// Why a candidate notch was dropped (§8.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum NotchRejection {
    /// Travelled more than 12 cm from the front edge.
    TravelExceeded { travel_m: f64 },
    /// Range outside minus range on the face not within 3–5 cm.
    DepthOutOfBounds { depth_m: f64 },
    /// Front-to-rear edge distance not within 8–12 cm.
    LengthOutOfBounds { length_m: f64 },
    /// The readings did not rise back through the mid-depth level within
    /// the maximum notch length after the rear edge (§8.7, see `notch`).
    NoRearCrossing { waited_m: f64 },
}

/// One thing that happened while processing a sensor's interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "event")]
pub enum SonarEvent {
    /// Readings with a non-finite x or range were skipped.
    NonFiniteReadings {
        count: usize,
    },
    /// A suspect reading confirmed as a new level (§8.3).
    LevelChange {
        x_m: f64,
        raw_m: f64,
    },
    /// A suspect reading filtered with a reduced α (§8.3, middle third).
    CautiousAlpha {
        x_m: f64,
        raw_m: f64,
        alpha: f64,
    },
    /// A singular spike filtered out with α = 0 (§8.3).
    SpikeRejected {
        x_m: f64,
        raw_m: f64,
        filtered_m: f64,
    },
    /// A suspect last reading is held for the next interval (§8.3).
    ReadingHeld,
    /// Travel over the interval outside the limits of §6.12 (too slow for a
    /// reliable gradient, or non-contiguous): no line this interval.
    TravelOutOfLimits {
        travel_m: f64,
    },
    /// Not enough / too many readings for the regression (§6.12: 2 < n < 20).
    TooFewEchoes {
        n: usize,
    },
    TooManyEchoes {
        n: usize,
    },
    /// The regression failed for another reason.
    FitFailed {
        error: FitError,
    },
    /// The first line of the interval had max |residual| > 1 cm (§8.6).
    BadFit {
        max_residual_m: f64,
        at_x_m: f64,
    },
    /// Refitted after the data maximum; `carried` readings move on (§6.12, §8.6).
    Refit {
        split_x_m: f64,
        head_n: usize,
        carried: usize,
    },
    /// A bad fit kept as it is.
    RefitSkipped {
        reason: RefitSkip,
    },
    /// OUTNOTCH → INNOTCH: a gradient change above the threshold (§8.6, fig 8.9b: 1).
    FrontEdge {
        x_m: f64,
        gradient_change: f64,
        threshold: f64,
    },
    /// On the notch face: depth within bounds (fig 8.9b: 2).
    DepthAccepted {
        x_m: f64,
        depth_m: f64,
    },
    /// Rear edge found and length within bounds (fig 8.9b: 3).
    NotchAccepted {
        observation: NotchObservation,
    },
    /// INNOTCH → OUTNOTCH without a notch.
    NotchRejected {
        x_m: f64,
        rejection: NotchRejection,
    },
}
