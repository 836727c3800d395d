//! Ultrasonic ranging and data processing settings (thesis §3.4.1, eq. 4.4,
//! §6.12, §6.17, §8.1–§8.7).
//!
//! Every value defaults to the thesis' figure; where the thesis prints no
//! number the default is our documented choice (marked *choice*).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

/// The range filter ahead of the regression (`sonar.filter`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RangeFilterKind {
    /// The thesis' recursive filter with the spike rule (§8.2, §8.3, eq. 8.1).
    #[default]
    Recursive,
    /// A causal running median of the last `median_window` readings (Tukey
    /// 1977; the median core of the Hampel filter): removes runs of up to
    /// (w − 1)/2 spikes outright, delays a step by (w − 1)/2 readings.
    Median,
    /// No filtering: the raw ranges go to the regression.
    None,
}

impl RangeFilterKind {
    /// Group delay of the filter in readings for a step: `(1 − α)/α` for
    /// eq. 8.1, `(w − 1)/2` for the running median, 0 without a filter.
    pub fn delay_readings(self, alpha: f64, median_window: usize) -> f64 {
        match self {
            RangeFilterKind::Recursive if alpha.is_finite() && alpha > 0.0 && alpha <= 1.0 => {
                (1.0 - alpha) / alpha
            }
            RangeFilterKind::Recursive | RangeFilterKind::None => 0.0,
            RangeFilterKind::Median => median_window.saturating_sub(1) as f64 / 2.0,
        }
    }
}

/// How the notch detector places the notch centre (`sonar.notch_detector`).
/// Both decide *whether* there is a notch the same way (§8.6); they differ
/// in the vehicle x they report for the centre (§8.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NotchDetectorKind {
    /// The mean of the filtered readings' two mid-depth crossings less the
    /// range filter's group delay (our refinement of §8.7, see
    /// `agv_guidance::sonar::notch`).
    #[default]
    MidDepth,
    /// §8.7 as printed: the mean of the front and rear edges' x at the
    /// junctions of the §8.6 gradient changes, plus the sensor's offset
    /// for θ' at the front edge; no mid-depth crossings, no lag correction.
    Thesis,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SonarConfig {
    /// The range filter (issue 10 variants; the thesis' is the default).
    pub filter: RangeFilterKind,
    /// Where the notch centre is placed (issue 10 variants; `mid_depth`,
    /// the current detector, is the default).
    pub notch_detector: NotchDetectorKind,
    /// Notch detection in the sensor's own frame (*choice*; off by
    /// default, see below): each reading is placed at the sensor's x
    /// along the board and its range freed of the vehicle's turning (the
    /// corner sensor's `a sin θ' + b cos θ'` and the reference point's
    /// swerve, with θ' followed through the interval by the commanded turn
    /// rate), so that a notch passed while the vehicle turns keeps the
    /// shape and length of §8.6. `false` is §8.7's assumption as printed:
    /// "the vehicle's heading ... constant as a sensor passes a notch"
    /// (readings at the reference point's x, the sensor offset added at one
    /// θ'), which loses the notches of §8.10.3's post-curve turn. Not yet
    /// the default (docs/validation.md, "Notches while turning"): it
    /// exposes a flaw of the mid-depth crossings whose fix waits on the
    /// tyre-change circuit's lost runs.
    pub notch_turn_compensation: bool,
    /// Readings in the running median of `filter = "median"` (odd, 3–15).
    pub median_window: usize,
    /// Factor on the notch gradient-change threshold (§8.6, the calibrated
    /// threshold table): below 1 the detector is more eager, above 1 more
    /// reluctant. `agvtool validate --sweep` traces precision–recall with it.
    pub notch_threshold_scale: f64,
    /// Ambient temperature for the speed of sound (eq. 4.4). Default 20 °C,
    /// the rig's default (§4.6.2: "a default value calculated for 20°C",
    /// 338.9 m/s by eq. 4.4; the same section's error example uses a
    /// nominal 16 °C, which is not a default).
    pub temperature_c: f64,
    /// Rate of the time-of-flight timer (§3.4.1: 0.8 MHz).
    pub timer_tick_hz: f64,
    /// Recursive filter constant α (eq. 8.1, §8.2: 0.2).
    pub filter_alpha: f64,
    /// A reading further than this from the filtered value is suspect
    /// (§8.3: 3 cm).
    pub spike_threshold_m: f64,
    /// Readings below this are ignored (§6.17, §8.3: 10 cm).
    pub min_range_m: f64,
    /// Readings above this are rejected (§4.6.1: the echo falls into the
    /// noise at about 2 m).
    pub max_range_m: f64,
    /// The front sensor flags an obstacle below this range (§6.17: 50 cm).
    pub obstacle_range_m: f64,
    /// A fitted line whose largest residual exceeds this is a bad fit
    /// (§6.12, §8.6: 1 cm).
    pub max_residual_m: f64,
    /// A line needs more than this many readings (§6.12: 2 < n).
    pub min_line_points_exclusive: usize,
    /// A line needs fewer than this many readings (§6.12: n < 20).
    pub max_line_points_exclusive: usize,
    /// Travel along the board in one interval below which the gradient is
    /// unreliable and the interval is skipped (§6.12 prints no value;
    /// *choice*: 2 mm, i.e. 0.02 m/s at 100 ms).
    pub min_interval_travel_m: f64,
    /// Travel in one interval above which the data are non-contiguous
    /// (§6.12: e.g. the first call after a curve; *choice*: 10 cm, twice the
    /// 0.5 m/s top speed times 100 ms).
    pub max_interval_travel_m: f64,
    /// Largest travel from a notch's front edge while INNOTCH (§8.6: 12 cm).
    pub notch_max_travel_m: f64,
    /// Accepted distance between the two edges of a notch (§8.6: 8–12 cm).
    pub notch_length_min_m: f64,
    pub notch_length_max_m: f64,
    /// Accepted notch depth, range outside minus range on the notch face
    /// (§8.6: 3–5 cm).
    pub notch_depth_min_m: f64,
    pub notch_depth_max_m: f64,
}

impl Default for SonarConfig {
    fn default() -> Self {
        Self {
            filter: RangeFilterKind::Recursive,
            notch_detector: NotchDetectorKind::MidDepth,
            notch_turn_compensation: false,
            median_window: 5,
            notch_threshold_scale: 1.0,
            temperature_c: 20.0,
            timer_tick_hz: 800_000.0,
            filter_alpha: 0.2,
            spike_threshold_m: 0.03,
            min_range_m: 0.10,
            max_range_m: 2.0,
            obstacle_range_m: 0.50,
            max_residual_m: 0.01,
            min_line_points_exclusive: 2,
            max_line_points_exclusive: 20,
            min_interval_travel_m: 0.002,
            max_interval_travel_m: 0.10,
            notch_max_travel_m: 0.12,
            notch_length_min_m: 0.08,
            notch_length_max_m: 0.12,
            notch_depth_min_m: 0.03,
            notch_depth_max_m: 0.05,
        }
    }
}

impl Validate for SonarConfig {
    fn validate(&self, i: &mut Issues) {
        i.in_range("temperature_c", self.temperature_c, -40.0, 60.0);
        i.positive("timer_tick_hz", self.timer_tick_hz);
        i.in_range("filter_alpha", self.filter_alpha, 1e-6, 1.0);
        i.in_range("notch_threshold_scale", self.notch_threshold_scale, 0.05, 20.0);
        if !(3..=15).contains(&self.median_window) || self.median_window.is_multiple_of(2) {
            i.push(
                "median_window",
                format!("must be odd and in 3..=15, got {}", self.median_window),
            );
        }
        i.positive("spike_threshold_m", self.spike_threshold_m);
        i.non_negative("min_range_m", self.min_range_m);
        i.positive("max_range_m", self.max_range_m);
        if self.max_range_m <= self.min_range_m {
            i.push("max_range_m", "must exceed min_range_m");
        }
        i.positive("obstacle_range_m", self.obstacle_range_m);
        i.positive("max_residual_m", self.max_residual_m);
        if self.min_line_points_exclusive < 1 {
            i.push("min_line_points_exclusive", "a line needs at least two points (use ≥ 1)");
        }
        if self.max_line_points_exclusive <= self.min_line_points_exclusive + 1 {
            i.push("max_line_points_exclusive", "leaves no admissible point count");
        }
        i.non_negative("min_interval_travel_m", self.min_interval_travel_m);
        i.positive("max_interval_travel_m", self.max_interval_travel_m);
        if self.max_interval_travel_m <= self.min_interval_travel_m {
            i.push("max_interval_travel_m", "must exceed min_interval_travel_m");
        }
        i.positive("notch_max_travel_m", self.notch_max_travel_m);
        i.positive("notch_length_min_m", self.notch_length_min_m);
        i.positive("notch_length_max_m", self.notch_length_max_m);
        if self.notch_length_max_m < self.notch_length_min_m {
            i.push("notch_length_max_m", "must not be below notch_length_min_m");
        }
        i.positive("notch_depth_min_m", self.notch_depth_min_m);
        i.positive("notch_depth_max_m", self.notch_depth_max_m);
        if self.notch_depth_max_m < self.notch_depth_min_m {
            i.push("notch_depth_max_m", "must not be below notch_depth_min_m");
        }
    }
}
