//! *correct* (§6.12, §4.3, §8.7): a position measurement or an identified
//! notch moves the estimate when it lies inside the odometric error bands.
//!
//! [`Corrector`] owns what correction remembers within a segment: the last
//! measurement (the wall-follow feedback, §5.2), the last accepted one
//! (the lateral state of a full correction, §8.7) and the track offset
//! (the sum of the local-x shifts of full corrections, which the sonar
//! tracks work around).
//!
//! Invariants (tests below and in `tests/guidance_step.rs`): nothing here
//! panics on any measurement or estimate; a correction moves the estimate
//! only inside the bands (or, after a notch, to the one board notch inside
//! the x band), resets the bands of exactly the coordinates it corrected
//! to the measurement's confidence interval and never widens a band; a
//! correction larger than `correction.max_correction_m` is refused and
//! reported as lost.

use agv_types::angle::{angle_diff, wrap_two_pi};
use agv_types::config::VehicleConfig;
use agv_types::frame::LocalFrame;
use agv_types::state::{LostReason, PoseBands};
use agv_types::{LocalPose, Pose};

use crate::bands::ErrorBands;
use crate::queue::BoardView;

use super::adapt::HeadingFix;
use super::datproc::Sensed;
use super::report::{CorrectionKind, CorrectionRefusal, GuidanceEvent, Measurement};

/// Local-x accuracy of a notch fix (§8.7: "about ±1 cm"), used as the x
/// band after a full correction.
pub const NOTCH_X_HALF_WIDTH_M: f64 = 0.01;

/// Headings within this of an axis count as axis-parallel (§4.3).
const AXIS_TOLERANCE_RAD: f64 = 1e-3;

/// Local y and θ' the controller steers on (§6.14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    pub y_m: f64,
    pub heading_rad: f64,
}

/// A measurement and the local x where it was made.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MeasuredAt {
    measurement: Measurement,
    local_x_m: f64,
}

/// An accepted measurement and the estimate's local y just after it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Accepted {
    measurement: Measurement,
    y_after_m: f64,
}

/// What *correct* is given for one interval beside a board.
#[derive(Debug, Clone, Copy)]
pub struct CorrectInput<'a> {
    pub cfg: &'a VehicleConfig,
    /// The straight frame of the segment (datproc's frame).
    pub frame: &'a LocalFrame,
    pub board: &'a BoardView,
    pub sensed: &'a Sensed,
    /// Local x of the estimate before any correction this interval.
    pub local_x_m: f64,
}

/// What *correct* did this interval.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CorrectOutcome {
    /// The estimate moved.
    pub corrected: bool,
    /// The vehicle is lost (the last reason, when more than one arose).
    pub lost: Option<LostReason>,
    /// The heading a valid lateral measurement gave (inside the bands,
    /// used or decimated).
    pub heading_fix: Option<HeadingFix>,
}

/// The (y, θ') intervals of §8.9 claim 95 % jointly: their half-width over
/// the normal 97.5 % point is the σ the odometric calibration takes.
const HALF_WIDTH_TO_SIGMA: f64 = 1.959_963_984_540_054;

/// The correction state of the executing segment.
#[derive(Debug, Clone, Default)]
pub struct Corrector {
    /// Sum of the local-x shifts of full corrections in this segment (see
    /// `datproc::Interval::track_offset_m`).
    track_offset_m: f64,
    last_measurement: Option<MeasuredAt>,
    last_accepted: Option<Accepted>,
    /// `CorrectionRefused { Disabled }` reported for this segment.
    disabled_reported: bool,
    /// Valid lateral measurements in this segment (`correction.use_every`).
    valid_measurements: u64,
}

/// How far a WF command may travel on its last sonar measurement before
/// the control falls back to odometry (§5.2, §6.12: notches are "filtered
/// as far as the control is concerned").
const WALL_FOLLOW_HOLD_M: f64 = 0.15;

impl Corrector {
    /// A new line, curve or wall-follow segment: forget everything.
    pub fn new_segment(&mut self) {
        *self = Self::default();
    }

    /// A stop: the measurements belong to the segment before; the track
    /// offset and the disabled report stay with the path it keeps.
    pub fn enter_stop(&mut self) {
        self.last_measurement = None;
        self.last_accepted = None;
    }

    pub fn track_offset_m(&self) -> f64 {
        self.track_offset_m
    }

    /// Wall following takes (y, θ') from the sonar directly (§5.2), held
    /// over a notch for [`WALL_FOLLOW_HOLD_M`] of travel.
    pub fn wall_follow_feedback(&self, local_x_m: f64) -> Option<Feedback> {
        let last = self.last_measurement?;
        ((local_x_m - last.local_x_m).abs() <= WALL_FOLLOW_HOLD_M).then_some(Feedback {
            y_m: last.measurement.y_m,
            heading_rad: last.measurement.heading_rad,
        })
    }

    /// *correct* of one interval: the lateral correction from the
    /// measurement (§4.3, §6.12), then a full correction for each notch
    /// sighting identified on the board (§8.7, eq. 4.3), rear first.
    pub fn correct(
        &mut self,
        input: &CorrectInput<'_>,
        estimate: &mut ErrorBands,
        events: &mut Vec<GuidanceEvent>,
    ) -> CorrectOutcome {
        let CorrectInput { cfg, frame, board, sensed, local_x_m } = *input;
        let enabled = cfg.correction.enabled;
        let mut outcome = CorrectOutcome::default();
        match &sensed.measurement {
            Ok(m) => {
                self.last_measurement = Some(MeasuredAt { measurement: *m, local_x_m });
                if !enabled {
                    if !self.disabled_reported {
                        self.disabled_reported = true;
                        events.push(GuidanceEvent::CorrectionRefused {
                            refusal: CorrectionRefusal::Disabled,
                        });
                    }
                } else {
                    let before = estimate.pose();
                    let every = cfg.correction.use_every.max(1);
                    match correct_lateral(frame, before, &estimate.bands(), m) {
                        Ok(c) => {
                            // The measured heading (a valid measurement,
                            // inside the bands), for the odometric
                            // calibration (`adapt`), whether used or not.
                            outcome.heading_fix = Some(HeadingFix {
                                heading_rad: c.pose.heading_rad,
                                sigma_rad: m.half_heading_rad / HALF_WIDTH_TO_SIGMA,
                            });
                            // §8.10.2: only every `use_every`-th valid set.
                            self.valid_measurements += 1;
                            if !self.valid_measurements.is_multiple_of(u64::from(every)) {
                                events.push(GuidanceEvent::CorrectionRefused {
                                    refusal: CorrectionRefusal::Decimated { every },
                                });
                            } else if apply(cfg, estimate, before, c, events, &mut outcome) {
                                let y_after_m = frame.to_local(estimate.pose()).y_m;
                                self.last_accepted = Some(Accepted { measurement: *m, y_after_m });
                            }
                        }
                        Err(refusal) => events.push(GuidanceEvent::CorrectionRefused { refusal }),
                    }
                }
            }
            Err(refusal) => {
                events.push(GuidanceEvent::CorrectionRefused { refusal: refusal.clone() })
            }
        }

        // Sightings are in the tracks' frame of the interval's start: both
        // take the offset before this interval's corrections.
        let offset_m = self.track_offset_m;
        for sighting in &sensed.notches {
            let (sensor, measured_x_m) = (sighting.sensor, sighting.track_x_m + offset_m);
            let before = estimate.pose();
            let bands = estimate.bands();
            let lb = local_bands(frame, before, &bands);
            let estimate_x_m = frame.to_local(before).x_m;
            match match_notch(measured_x_m, estimate_x_m, &lb, &board.notch_x_m) {
                NotchMatch::Identified { true_x_m } => {
                    events.push(GuidanceEvent::NotchIdentified { sensor, measured_x_m, true_x_m });
                    if enabled {
                        let lateral = self.lateral(frame, before, &lb);
                        let dx_m = true_x_m - measured_x_m;
                        let c = correct_full(frame, before, &bands, dx_m, lateral);
                        if apply(cfg, estimate, before, c, events, &mut outcome) {
                            self.track_offset_m += dx_m;
                        }
                    }
                }
                NotchMatch::Spurious => {
                    events.push(GuidanceEvent::SpuriousNotch { sensor, measured_x_m })
                }
                NotchMatch::Ambiguous { candidates } => {
                    events.push(GuidanceEvent::AmbiguousNotch { sensor, measured_x_m, candidates });
                    if enabled {
                        lose(LostReason::AmbiguousNotch, events, &mut outcome);
                        break;
                    }
                }
            }
        }
        outcome
    }

    /// The lateral state for a full correction (§8.7: "y and θ' would have
    /// been corrected immediately before the notch"): θ' of the estimate
    /// (corrected at every accepted measurement) and y of the last accepted
    /// measurement carried forward by the odometric change in y since — on
    /// an axis-parallel path that is the estimate's own y, on an oblique one
    /// it puts the measured y into the global pose. Half-widths: the
    /// measurement's δy and the current heading band.
    fn lateral(&self, frame: &LocalFrame, estimate: Pose, lb: &LocalBands) -> Lateral {
        let local = frame.to_local(estimate);
        let half_heading_rad = 0.5 * (lb.heading.1 - lb.heading.0);
        match self.last_accepted {
            Some(Accepted { measurement: m, y_after_m }) => Lateral {
                y_m: m.y_m + (local.y_m - y_after_m),
                heading_rad: local.heading_rad,
                half_y_m: m.half_y_m,
                half_heading_rad,
            },
            None => Lateral {
                y_m: local.y_m,
                heading_rad: local.heading_rad,
                half_y_m: 0.5 * (lb.y.1 - lb.y.0),
                half_heading_rad,
            },
        }
    }
}

/// §4.4.2 (2): lost when the band along a board with two or more notches
/// spans ±0.5 m (a notch could no longer be told from its neighbour).
pub fn lost_along_board(
    cfg: &VehicleConfig,
    estimate: &ErrorBands,
    frame: &LocalFrame,
    board: &BoardView,
) -> bool {
    cfg.correction.enabled
        && board.notch_x_m.len() >= 2
        && estimate.is_lost_along(frame.heading_rad, &cfg.bands)
}

fn lose(reason: LostReason, events: &mut Vec<GuidanceEvent>, outcome: &mut CorrectOutcome) {
    events.push(GuidanceEvent::Lost { reason: reason.clone() });
    outcome.lost = Some(reason);
}

/// Apply a correction unless it is implausibly large (lost, §6.12); with
/// `bands.count_quantisation` the new bands keep the one-count margin.
fn apply(
    cfg: &VehicleConfig,
    estimate: &mut ErrorBands,
    before: Pose,
    c: Correction,
    events: &mut Vec<GuidanceEvent>,
    outcome: &mut CorrectOutcome,
) -> bool {
    let moved_m = (c.pose.x_m - before.x_m).hypot(c.pose.y_m - before.y_m);
    if moved_m > cfg.correction.max_correction_m {
        lose(LostReason::CorrectionTooLarge { moved_m }, events, outcome);
        return false;
    }
    let bands = if cfg.bands.count_quantisation {
        let margin = crate::bands::quantisation_margin(&cfg.geometry);
        crate::bands::with_quantisation(&estimate.bands(), &c.bands, margin)
    } else {
        c.bands
    };
    match estimate.reset(c.pose, bands) {
        Ok(()) => {
            events.push(corrected_event(before, &c));
            outcome.corrected = true;
            true
        }
        Err(e) => {
            events.push(GuidanceEvent::CorrectionRefused {
                refusal: CorrectionRefusal::Geometry { detail: e.to_string() },
            });
            false
        }
    }
}

/// Bounds of the global error bands seen in a straight local frame: x and
/// y from the corners of the X/Y rectangle, θ' from the heading band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalBands {
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub heading: (f64, f64),
}

pub fn local_bands(frame: &LocalFrame, estimate: Pose, bands: &PoseBands) -> LocalBands {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for (cx, cy) in [
        (bands.x_lo_m, bands.y_lo_m),
        (bands.x_lo_m, bands.y_hi_m),
        (bands.x_hi_m, bands.y_lo_m),
        (bands.x_hi_m, bands.y_hi_m),
    ] {
        let l = frame.to_local(Pose::new(cx, cy, frame.heading_rad));
        x = (x.0.min(l.x_m), x.1.max(l.x_m));
        y = (y.0.min(l.y_m), y.1.max(l.y_m));
    }
    let centre = angle_diff(estimate.heading_rad, frame.heading_rad);
    let heading = (
        centre - (estimate.heading_rad - bands.heading_lo_rad),
        centre + (bands.heading_hi_rad - estimate.heading_rad),
    );
    LocalBands { x, y, heading }
}

/// Which global axis a straight frame is parallel to.
fn axis_of(heading_rad: f64) -> Option<Axis> {
    let h = wrap_two_pi(heading_rad);
    let near = |target: f64| angle_diff(h, target).abs() < AXIS_TOLERANCE_RAD;
    use std::f64::consts::{FRAC_PI_2, PI};
    if near(0.0) || near(PI) {
        Some(Axis::X)
    } else if near(FRAC_PI_2) || near(3.0 * FRAC_PI_2) {
        Some(Axis::Y)
    } else {
        None
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Axis {
    X,
    Y,
}

/// The corrected estimate and bands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction {
    pub pose: Pose,
    pub bands: PoseBands,
    pub kind: CorrectionKind,
}

/// *correct* without a notch (§4.3, §6.12): θ always, and Y (X) when the
/// path is parallel to the X (Y) axis; the measurement must lie inside the
/// bands. The corrected bands are the measurement's 95 % intervals.
pub fn correct_lateral(
    frame: &LocalFrame,
    estimate: Pose,
    bands: &PoseBands,
    m: &Measurement,
) -> Result<Correction, CorrectionRefusal> {
    let lb = local_bands(frame, estimate, bands);
    let inside = |v: f64, (lo, hi): (f64, f64)| v >= lo && v <= hi;
    if !(inside(m.y_m, lb.y) && inside(m.heading_rad, lb.heading)) {
        return Err(CorrectionRefusal::OutsideBands { y_m: m.y_m, heading_rad: m.heading_rad });
    }
    let heading_rad = wrap_two_pi(frame.heading_rad + m.heading_rad);
    let mut pose = Pose { heading_rad, ..estimate };
    let mut new_bands = PoseBands {
        heading_lo_rad: heading_rad - m.half_heading_rad,
        heading_hi_rad: heading_rad + m.half_heading_rad,
        ..*bands
    };
    // Keep the X/Y bands around the estimate they were built for.
    // On an axis-parallel path local y is one global coordinate (eq. 4.3
    // with θ₀ = 0, π: Y; π/2, 3π/2: X), which the measurement then sets.
    let axis = axis_of(frame.heading_rad);
    if axis.is_some() {
        let lateral = frame.to_global(LocalPose { y_m: m.y_m, ..frame.to_local(estimate) });
        if axis == Some(Axis::X) {
            pose.y_m = lateral.y_m;
            (new_bands.y_lo_m, new_bands.y_hi_m) = (pose.y_m - m.half_y_m, pose.y_m + m.half_y_m);
        } else {
            pose.x_m = lateral.x_m;
            (new_bands.x_lo_m, new_bands.x_hi_m) = (pose.x_m - m.half_y_m, pose.x_m + m.half_y_m);
        }
    }
    let kind =
        if axis.is_some() { CorrectionKind::HeadingAndLateral } else { CorrectionKind::Heading };
    Ok(Correction { pose, bands: new_bands, kind })
}

/// What matching a detected notch against the board's notches gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotchMatch {
    Identified { true_x_m: f64 },
    Spurious,
    Ambiguous { candidates: usize },
}

/// §8.7, §6.12: the board notch whose local x lies within the current x
/// band of the measured one. The measured notch position `m` carries the
/// odometric x error `e = x̂ − x_true ∈ [x̂ − x_hi, x̂ − x_lo]`, so the true
/// notch `m − e` lies in `[m − (x̂ − x_lo), m + (x_hi − x̂)]`.
pub fn match_notch(
    measured_notch_x_m: f64,
    estimate_x_m: f64,
    lb: &LocalBands,
    notch_x_m: &[f64],
) -> NotchMatch {
    let lo = measured_notch_x_m - (estimate_x_m - lb.x.0);
    let hi = measured_notch_x_m + (lb.x.1 - estimate_x_m);
    let mut found = notch_x_m.iter().copied().filter(|n| *n >= lo && *n <= hi);
    match (found.next(), found.count()) {
        (None, _) => NotchMatch::Spurious,
        (Some(true_x_m), 0) => NotchMatch::Identified { true_x_m },
        (Some(_), more) => NotchMatch::Ambiguous { candidates: more + 1 },
    }
}

/// The lateral state a full correction uses (§8.7: "y and θ' would have
/// been corrected immediately before the notch"): the last measurement of
/// the segment, or the estimate with its current local band when there is
/// none yet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lateral {
    pub y_m: f64,
    pub heading_rad: f64,
    pub half_y_m: f64,
    pub half_heading_rad: f64,
}

/// The full correction after a notch (§8.7, eq. 4.3): the pose is
/// `(x̂ + dx, y, θ')` in the segment frame; the new bands are ±1 cm along
/// the path (§8.7) and the lateral half-widths across it, rotated into the
/// global frame — never wider than the bands before.
pub fn correct_full(
    frame: &LocalFrame,
    estimate: Pose,
    bands: &PoseBands,
    dx_m: f64,
    lateral: Lateral,
) -> Correction {
    let local = frame.to_local(estimate);
    let pose = frame.to_global(LocalPose {
        x_m: local.x_m + dx_m,
        y_m: lateral.y_m,
        heading_rad: lateral.heading_rad,
    });
    let (s, c) = frame.heading_rad.sin_cos();
    let half_x =
        (c.abs() * NOTCH_X_HALF_WIDTH_M + s.abs() * lateral.half_y_m).min(0.5 * bands.width_x_m());
    let half_y =
        (s.abs() * NOTCH_X_HALF_WIDTH_M + c.abs() * lateral.half_y_m).min(0.5 * bands.width_y_m());
    let half_h = lateral.half_heading_rad.min(0.5 * bands.width_heading_rad());
    Correction {
        pose,
        bands: PoseBands::around(pose, half_x, half_y, half_h),
        kind: CorrectionKind::Full,
    }
}

/// The events of a correction that moved the estimate.
fn corrected_event(before: Pose, c: &Correction) -> GuidanceEvent {
    GuidanceEvent::Corrected {
        kind: c.kind,
        dx_m: c.pose.x_m - before.x_m,
        dy_m: c.pose.y_m - before.y_m,
        dheading_rad: angle_diff(c.pose.heading_rad, before.heading_rad),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn m(y: f64, h: f64) -> Measurement {
        Measurement {
            y_m: y,
            heading_rad: h,
            half_y_m: 0.002,
            half_heading_rad: 0.001,
            rear_m: 0.0,
            front_m: 0.0,
            rear_offset_m: 0.0,
            front_offset_m: 0.0,
            rear_half_width_m: 0.001,
            front_half_width_m: 0.001,
            iterations: 1,
        }
    }

    #[test]
    fn lateral_correction_on_x_axis_sets_y_and_heading() {
        let frame = LocalFrame { origin_x_m: 0.0, origin_y_m: 0.0, heading_rad: 0.0 };
        let est = Pose::new(1.0, 0.05, 0.02);
        let bands = PoseBands::around(est, 0.1, 0.1, 0.05);
        let c = correct_lateral(&frame, est, &bands, &m(0.01, 0.0)).unwrap();
        assert_eq!(c.kind, CorrectionKind::HeadingAndLateral);
        assert!((c.pose.y_m - 0.01).abs() < 1e-12 && c.pose.x_m == 1.0);
        assert!(c.pose.heading_rad.abs() < 1e-12);
        assert!((c.bands.width_y_m() - 0.004).abs() < 1e-12);
        assert_eq!((c.bands.x_lo_m, c.bands.x_hi_m), (bands.x_lo_m, bands.x_hi_m));
    }

    #[test]
    fn lateral_correction_on_y_axis_sets_x() {
        // Heading +Y: local right (+y) is global −X.
        let frame = LocalFrame { origin_x_m: 2.0, origin_y_m: 0.0, heading_rad: FRAC_PI_2 };
        let est = Pose::new(2.0, 1.0, FRAC_PI_2);
        let bands = PoseBands::around(est, 0.1, 0.1, 0.05);
        let c = correct_lateral(&frame, est, &bands, &m(0.03, 0.01)).unwrap();
        assert!((c.pose.x_m - 1.97).abs() < 1e-12 && (c.pose.y_m - 1.0).abs() < 1e-12);
        assert!((c.pose.heading_rad - (FRAC_PI_2 + 0.01)).abs() < 1e-12);
    }

    #[test]
    fn oblique_path_corrects_heading_only_and_gates_by_bands() {
        let frame = LocalFrame { origin_x_m: 0.0, origin_y_m: 0.0, heading_rad: 0.5 };
        let est = Pose::new(1.0, 0.5, 0.5);
        let bands = PoseBands::around(est, 0.1, 0.1, 0.05);
        let c = correct_lateral(&frame, est, &bands, &m(0.0, 0.01)).unwrap();
        assert_eq!(c.kind, CorrectionKind::Heading);
        assert_eq!((c.pose.x_m, c.pose.y_m), (est.x_m, est.y_m));
        let err = correct_lateral(&frame, est, &bands, &m(0.0, 0.2)).unwrap_err();
        assert!(matches!(err, CorrectionRefusal::OutsideBands { .. }));
    }

    #[test]
    fn notch_matching_uses_the_x_band() {
        let lb = LocalBands { x: (0.9, 1.2), y: (0.0, 0.0), heading: (0.0, 0.0) };
        let obs = |x: f64| x;
        let notches = [0.5, 1.5, 2.5];
        // Estimate x = 1.0, band [0.9, 1.2]: the vehicle may be up to 0.1 m
        // behind or 0.2 m ahead of its estimate, so the true notch lies in
        // [measured − 0.1, measured + 0.2].
        assert_eq!(
            match_notch(obs(1.35), 1.0, &lb, &notches),
            NotchMatch::Identified { true_x_m: 1.5 }
        );
        assert_eq!(
            match_notch(obs(1.6), 1.0, &lb, &notches),
            NotchMatch::Identified { true_x_m: 1.5 }
        );
        assert_eq!(match_notch(obs(1.65), 1.0, &lb, &notches), NotchMatch::Spurious);
        assert_eq!(match_notch(obs(1.25), 1.0, &lb, &notches), NotchMatch::Spurious);
        let wide = LocalBands { x: (0.0, 2.0), ..lb };
        assert_eq!(
            match_notch(obs(1.6), 1.0, &wide, &notches),
            NotchMatch::Ambiguous { candidates: 2 }
        );
    }

    #[test]
    fn full_correction_uses_the_measured_lateral_state_and_never_widens() {
        // Along +Y: local x is global Y, local y (right) is global −X.
        let frame = LocalFrame { origin_x_m: 0.0, origin_y_m: 0.0, heading_rad: FRAC_PI_2 };
        let est = Pose::new(0.0, 1.0, FRAC_PI_2);
        let bands = PoseBands::around(est, 0.02, 0.3, 0.01);
        let lat =
            Lateral { y_m: 0.005, heading_rad: 0.002, half_y_m: 0.003, half_heading_rad: 0.004 };
        let c = correct_full(&frame, est, &bands, -0.1, lat);
        assert!((c.pose.y_m - 0.9).abs() < 1e-12 && (c.pose.x_m + 0.005).abs() < 1e-12);
        assert!((c.pose.heading_rad - (FRAC_PI_2 + 0.002)).abs() < 1e-12);
        assert!((c.bands.width_y_m() - 2.0 * NOTCH_X_HALF_WIDTH_M).abs() < 1e-9);
        assert!((c.bands.width_x_m() - 0.006).abs() < 1e-9);
        // At 45°, the rotated bands are capped by the bands before.
        let frame = LocalFrame { heading_rad: FRAC_PI_2 / 2.0, ..frame };
        let tight = PoseBands::around(est, 0.005, 0.005, 0.01);
        let c = correct_full(&frame, est, &tight, 0.0, Lateral { half_y_m: 0.01, ..lat });
        assert!(c.bands.width_x_m() <= tight.width_x_m() + 1e-12);
        assert!(c.bands.width_y_m() <= tight.width_y_m() + 1e-12);
    }
}
