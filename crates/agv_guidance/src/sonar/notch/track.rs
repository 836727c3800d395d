//! The per-sensor, per-interval pipeline of *datproc* (thesis §6.12):
//! filter (§8.2, §8.3) → travel check (§6.12) → regression with one refit
//! and carry-over (§8.5, §8.6) → notch detection (§8.6, §8.7), every stage
//! reporting [`SonarEvent`]s.
//!
//! Input per interval: the sensor's valid ranges of the interval in time
//! order, each with the local x of the vehicle's reference point at that
//! reading (§6.12: the interval's change in x divided evenly among its
//! readings; the caller interpolates), and the interval's motion
//! ([`IntervalMotion`]: the tick's x and θ', the commanded turn rate).
//! With `sonar.notch_turn_compensation` the detector sees every reading in
//! the sensor's own frame (module doc of [`super`], "While turning"); the
//! returned line, which the position measurement uses, stays in the
//! reference point's x.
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

/// Where the vehicle was and how it turned over one interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalMotion {
    /// Local x of the reference point at the tick (the samples' frame).
    pub x_tick_m: f64,
    /// θ' at the tick.
    pub theta_local_rad: f64,
    /// Heading change per metre of travel over the interval (commanded,
    /// `guidance::commanded_turn_per_m`), in the sense of θ'.
    pub turn_per_m: f64,
}

impl IntervalMotion {
    /// A straight interval ending at `x_tick_m` with heading θ'.
    pub fn straight(x_tick_m: f64, theta_local_rad: f64) -> Self {
        Self { x_tick_m, theta_local_rad, turn_per_m: 0.0 }
    }
}

/// The rotation the track has followed since it began (module doc of
/// [`super`]): φ at the last tick, and where that tick was.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Turned {
    /// θ' when the track began (φ = 0).
    start_theta_rad: f64,
    /// φ at the last tick.
    rotation_rad: f64,
    /// The reference point's lateral motion beyond the straight line at
    /// the starting θ': `∫ (tan(θ'₀ + φ) − tan θ'₀) dx`.
    swerve_m: f64,
    x_tick_m: f64,
}

impl Turned {
    /// `tan(θ'₀ + φ) − tan θ'₀`: the reference point's lateral drift per
    /// metre beyond the straight line at the starting θ'.
    fn swerve_per_m(&self, rotation_rad: f64) -> f64 {
        (self.start_theta_rad + rotation_rad).tan() - self.start_theta_rad.tan()
    }
}

/// Readings kept in both frames, `(reference x, sensor x, range freed of
/// the turn)`: enough for the longest line plus its carried readings.
const KEEP_SENSOR_FRAME: usize = 64;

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
    /// The sensor's own frame (`sonar.notch_turn_compensation`).
    turn_compensation: bool,
    mount: SensorMount,
    turned: Option<Turned>,
    sensor_frame: Vec<(f64, f64, f64)>,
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
            turn_compensation: cfg.notch_turn_compensation,
            mount,
            turned: None,
            sensor_frame: Vec::new(),
        }
    }

    /// Forget everything (a new board or command segment).
    pub fn reset(&mut self) {
        self.filter.reset();
        self.detector.reset();
        self.carried.clear();
        self.last_x_m = None;
        self.turned = None;
        self.sensor_frame.clear();
    }

    pub fn in_notch(&self) -> bool {
        self.detector.in_notch()
    }

    /// The §8.6 gradient-change threshold at `range_m` (the calibrated
    /// table times `sonar.notch_threshold_scale`).
    pub fn threshold_at(&self, range_m: f64) -> f64 {
        self.thresholds.threshold_at(range_m) * self.threshold_scale
    }

    /// Process one control interval: `samples = [(x_m, range_m)]`.
    pub fn process_interval(
        &mut self,
        samples: &[(f64, f64)],
        motion: IntervalMotion,
    ) -> IntervalResult {
        let theta_local_rad = motion.theta_local_rad;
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
        if self.turn_compensation {
            self.advance_turn(motion);
            let sensor = self.sensor_frame_readings(&readings, motion);
            self.detector.record(&sensor);
        } else {
            self.detector.record(&readings);
        }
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
                match self.detector_line(&fit.line) {
                    Some(line) => {
                        result.notch = self.detector.step(&line, threshold, theta, &mut events);
                    }
                    None => self.detector.break_line_chain(),
                }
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

    /// θ' at the tick and the commanded turn per metre of path x (travel
    /// is x / cos θ'); non-finite input turns nothing.
    fn turn_rate(motion: IntervalMotion) -> (f64, f64) {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let theta = finite(motion.theta_local_rad);
        (theta, finite(motion.turn_per_m) / theta.cos().abs().max(0.5))
    }

    /// Follow the turn to this interval's tick: φ grows by the commanded
    /// turn over the travel since the last tick.
    fn advance_turn(&mut self, motion: IntervalMotion) {
        let (theta, per_x) = Self::turn_rate(motion);
        let x_tick_m = if motion.x_tick_m.is_finite() { motion.x_tick_m } else { return };
        let turned = self.turned.get_or_insert(Turned {
            start_theta_rad: theta,
            rotation_rad: 0.0,
            swerve_m: 0.0,
            x_tick_m,
        });
        let dx_m = x_tick_m - turned.x_tick_m;
        let rotation_rad = turned.rotation_rad + per_x * dx_m;
        // Trapezoidal rule over the interval (the turn rate is constant).
        turned.swerve_m += 0.5
            * (turned.swerve_per_m(turned.rotation_rad) + turned.swerve_per_m(rotation_rad))
            * dx_m;
        turned.rotation_rad = rotation_rad;
        turned.x_tick_m = x_tick_m;
    }

    /// The interval's readings in the sensor's own frame (module doc of
    /// [`super`], "While turning"), kept beside their reference x for
    /// [`Self::detector_line`].
    fn sensor_frame_readings(
        &mut self,
        readings: &[(f64, f64)],
        motion: IntervalMotion,
    ) -> Vec<(f64, f64)> {
        let (theta, per_x) = Self::turn_rate(motion);
        let x_tick_m = motion.x_tick_m;
        let Some(turned) = self.turned else {
            return readings.to_vec();
        };
        let start = turned.start_theta_rad;
        let side = self.mount.side().map_or(0.0, agv_types::Side::range_sign);
        let m = self.mount;
        let lateral = |t: f64| m.forward_m * t.sin() + m.lateral_m * t.cos();
        let at_start = lateral(start);
        let out: Vec<(f64, f64, f64)> = readings
            .iter()
            .map(|&(x, r)| {
                let back_m = x_tick_m - x;
                let back_rad = per_x * back_m;
                let rotation_rad = turned.rotation_rad - back_rad;
                let sensor_x = x + m.x_offset_m(theta - back_rad);
                let swerve_m = turned.swerve_m
                    - 0.5
                        * (turned.swerve_per_m(rotation_rad)
                            + turned.swerve_per_m(turned.rotation_rad))
                        * back_m;
                let moved_m = swerve_m + lateral(start + rotation_rad) - at_start;
                (x, sensor_x, r - side * moved_m)
            })
            .collect();
        self.sensor_frame.extend_from_slice(&out);
        let excess = self.sensor_frame.len().saturating_sub(KEEP_SENSOR_FRAME);
        self.sensor_frame.drain(..excess);
        out.iter().map(|&(_, u, c)| (u, c)).collect()
    }

    /// The line the detector steps on: the regression's own, or, in the
    /// sensor's frame, the least-squares line (eqs. 8.14, 8.15) through
    /// the same readings (those within the line's reference-x span).
    fn detector_line(&self, line: &LineFit) -> Option<LineFit> {
        if !self.turn_compensation {
            return Some(*line);
        }
        let (lo, hi) = (line.x_first_m.min(line.x_last_m), line.x_first_m.max(line.x_last_m));
        let points: Vec<(f64, f64)> = self
            .sensor_frame
            .iter()
            .filter(|(x, _, _)| (lo..=hi).contains(x))
            .map(|&(_, u, c)| (u, c))
            .collect();
        crate::sonar::regression::fit_line(&points).ok()
    }

    fn skip_interval(&mut self, non_contiguous: bool) {
        self.carried.clear();
        self.detector.break_line_chain();
        if non_contiguous {
            self.filter.reset();
            self.detector.reset();
            self.turned = None;
            self.sensor_frame.clear();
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
