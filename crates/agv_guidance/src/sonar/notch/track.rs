//! The per-sensor, per-interval pipeline of *datproc* (thesis §6.12):
//! filter (§8.2, §8.3) → travel check (§6.12) → regression with one refit
//! and carry-over (§8.5, §8.6) → notch detection (§8.6, §8.7), every stage
//! reporting [`SonarEvent`]s.
//!
//! Input per interval: the sensor's valid ranges of the interval in time
//! order, each with the local x of the vehicle's reference point at that
//! reading (§6.12: the interval's change in x divided evenly among its
//! readings; the caller interpolates), and θ' at the interval's end.
//!
//! Invariants: deterministic, no panics on any input; a skipped interval
//! (too few readings, travel out of limits) breaks the chain of lines so
//! no gradient change is taken across the gap.

use agv_types::config::SonarConfig;
use serde::{Deserialize, Serialize};

use crate::sonar::filter::{FilterVerdict, RangeFilter};
use crate::sonar::regression::{
    FitError, FitLimits, IntervalFit, LineFit, RefitOutcome, fit_interval,
};

use super::events::SonarEvent;
use agv_types::calibration::GradientThresholdTable;

use super::{NotchDetector, NotchLimits, NotchObservation, SensorMount};

/// What one interval produced for one sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntervalResult {
    /// The interval's line (after any refit), if one could be fitted.
    pub line: Option<LineFit>,
    /// The returned line still has max |residual| > 1 cm.
    pub bad_fit: bool,
    /// A notch accepted in this interval.
    pub notch: Option<NotchObservation>,
    /// The sensor is opposite a notch (INNOTCH) after this interval: no
    /// angle correction may use it (§6.12, §8.6).
    pub in_notch: bool,
    pub events: Vec<SonarEvent>,
}

/// One sensor's processing state across intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorTrack {
    filter: RangeFilter,
    fit_limits: FitLimits,
    detector: NotchDetector,
    thresholds: GradientThresholdTable,
    /// `sonar.notch_threshold_scale`.
    threshold_scale: f64,
    min_travel_m: f64,
    max_travel_m: f64,
    /// Filtered readings after the last refit split, for the next interval.
    carried: Vec<(f64, f64)>,
    /// Last x seen, for the travel check.
    last_x_m: Option<f64>,
}

impl SensorTrack {
    pub fn new(cfg: &SonarConfig, thresholds: GradientThresholdTable, mount: SensorMount) -> Self {
        Self {
            filter: RangeFilter::from_config(cfg),
            fit_limits: FitLimits::from_config(cfg),
            detector: NotchDetector::new(NotchLimits::from_config(cfg), mount),
            thresholds,
            threshold_scale: cfg.notch_threshold_scale,
            min_travel_m: cfg.min_interval_travel_m,
            max_travel_m: cfg.max_interval_travel_m,
            carried: Vec::new(),
            last_x_m: None,
        }
    }

    /// Forget everything (a new board or command segment).
    pub fn reset(&mut self) {
        self.filter.reset();
        self.detector.reset();
        self.carried.clear();
        self.last_x_m = None;
    }

    pub fn in_notch(&self) -> bool {
        self.detector.in_notch()
    }

    /// Process one control interval: `samples = [(x_m, range_m)]`.
    pub fn process_interval(
        &mut self,
        samples: &[(f64, f64)],
        theta_local_rad: f64,
    ) -> IntervalResult {
        let mut events = Vec::new();
        let finite: Vec<(f64, f64)> =
            samples.iter().copied().filter(|(x, r)| x.is_finite() && r.is_finite()).collect();
        if finite.len() < samples.len() {
            events.push(SonarEvent::NonFiniteReadings { count: samples.len() - finite.len() });
        }
        let filtered = self.filter.filter_batch(&finite);
        for f in &filtered {
            match f.verdict {
                FilterVerdict::LevelChange => {
                    events.push(SonarEvent::LevelChange { x_m: f.x_m, raw_m: f.raw_m })
                }
                FilterVerdict::Cautious => events.push(SonarEvent::CautiousAlpha {
                    x_m: f.x_m,
                    raw_m: f.raw_m,
                    alpha: f.alpha,
                }),
                FilterVerdict::Spike => events.push(SonarEvent::SpikeRejected {
                    x_m: f.x_m,
                    raw_m: f.raw_m,
                    filtered_m: f.filtered_m,
                }),
                FilterVerdict::Initial | FilterVerdict::Normal => {}
            }
        }
        let readings: Vec<(f64, f64)> = filtered.iter().map(|f| (f.x_m, f.filtered_m)).collect();
        self.detector.record(&readings);
        if self.filter.has_held_reading() {
            events.push(SonarEvent::ReadingHeld);
        }
        let theta = if theta_local_rad.is_finite() { theta_local_rad } else { 0.0 };
        let mut result = IntervalResult {
            line: None,
            bad_fit: false,
            notch: None,
            in_notch: false,
            events: Vec::new(),
        };

        // Travel check (§6.12): too slow or non-contiguous → no line.
        let new_last_x = finite.last().map(|p| p.0);
        if let (Some(prev_x), Some(x)) = (self.last_x_m, new_last_x) {
            let travel_m = (x - prev_x).abs();
            if travel_m < self.min_travel_m || travel_m > self.max_travel_m {
                events.push(SonarEvent::TravelOutOfLimits { travel_m });
                self.skip_interval(travel_m > self.max_travel_m);
                self.last_x_m = new_last_x;
                return self.finish(result, events);
            }
        }
        if new_last_x.is_some() {
            self.last_x_m = new_last_x;
        }

        let mut points = std::mem::take(&mut self.carried);
        points.extend_from_slice(&readings);
        match fit_interval(&points, &self.fit_limits) {
            Ok(fit) => {
                self.report_fit(&fit, &mut events);
                let threshold =
                    self.thresholds.threshold_at(fit.line.end_y_m()) * self.threshold_scale;
                result.notch = self.detector.step(&fit.line, threshold, theta, &mut events);
                result.line = Some(fit.line);
                result.bad_fit = fit.bad_fit;
                self.carried = fit.carried;
            }
            Err(error) => {
                events.push(match error {
                    FitError::TooFew { n, .. } => SonarEvent::TooFewEchoes { n },
                    FitError::TooMany { n, .. } => SonarEvent::TooManyEchoes { n },
                    other => SonarEvent::FitFailed { error: other },
                });
                self.detector.break_line_chain();
            }
        }
        self.finish(result, events)
    }

    fn skip_interval(&mut self, non_contiguous: bool) {
        self.carried.clear();
        self.detector.break_line_chain();
        if non_contiguous {
            self.filter.reset();
            self.detector.reset();
        }
    }

    fn report_fit(&self, fit: &IntervalFit, events: &mut Vec<SonarEvent>) {
        match fit.refit {
            RefitOutcome::NotNeeded => {}
            RefitOutcome::Split { split_x_m, head_n, carried, first_fit } => {
                events.push(SonarEvent::BadFit {
                    max_residual_m: first_fit.max_abs_residual_m,
                    at_x_m: first_fit.max_residual_x_m,
                });
                events.push(SonarEvent::Refit { split_x_m, head_n, carried });
            }
            RefitOutcome::Skipped(reason) => {
                events.push(SonarEvent::BadFit {
                    max_residual_m: fit.line.max_abs_residual_m,
                    at_x_m: fit.line.max_residual_x_m,
                });
                events.push(SonarEvent::RefitSkipped { reason });
            }
        }
    }

    fn finish(&self, mut result: IntervalResult, events: Vec<SonarEvent>) -> IntervalResult {
        result.in_notch = self.detector.in_notch();
        result.events = events;
        result
    }
}
