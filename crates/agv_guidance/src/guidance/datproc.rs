//! *datproc* and *correct* (thesis 6.12, 4.3, 8.7–8.9): the interval's
//! echoes of the two sensors facing the board become lines, notches and a
//! position measurement, which corrects the estimate when it lies inside
//! the odometric error bands.
//!
//! Invariants: nothing here panics on any echo or estimate; a correction
//! moves the estimate only inside the bands (or, after a notch, to the one
//! board notch inside the x band), and resets the bands of exactly the
//! coordinates it corrected to the measurement's confidence interval.

use agv_types::angle::{angle_diff, wrap_two_pi};
use agv_types::calibration::SonarCharacterisation;
use agv_types::config::{IntervalSigma, VehicleConfig};
use agv_types::frame::LocalFrame;
use agv_types::state::PoseBands;
use agv_types::{LocalPose, Pose, SensorId, SonarEcho};

use crate::queue::BoardView;
use crate::sonar::confidence::{LineStats, characterised_half_width_m, position_interval};
use crate::sonar::lag;
use crate::sonar::notch::SensorMount;
use crate::sonar::notch::track::{IntervalResult, SensorTrack};
use crate::sonar::offset::{OffsetCompensation, compensate_offsets, position_from_ranges};
use crate::sonar::ranging::Ranger;
use agv_types::calibration::GradientThresholdTable;

use super::report::{
    CorrectionKind, CorrectionRefusal, DatprocReport, GuidanceEvent, Measurement, SensorReport,
};

/// Local-x accuracy of a notch fix (8.7: "about ±1 cm"), used as the x
/// band after a full correction.
pub const NOTCH_X_HALF_WIDTH_M: f64 = 0.01;

/// Headings within this of an axis count as axis-parallel (4.3).
const AXIS_TOLERANCE_RAD: f64 = 1e-3;

/// The four corner-sensor tracks, indexed like [`corner_index`].
#[derive(Debug, Clone)]
pub struct Tracks {
    tracks: Vec<SensorTrack>,
}

/// Index of a corner sensor in [`Tracks`].
fn corner_index(sensor: SensorId) -> Option<usize> {
    match sensor {
        SensorId::RearLeft => Some(0),
        SensorId::FrontLeft => Some(1),
        SensorId::RearRight => Some(2),
        SensorId::FrontRight => Some(3),
        SensorId::Obstacle => None,
    }
}

impl Tracks {
    pub fn new(cfg: &VehicleConfig, thresholds: &GradientThresholdTable) -> Self {
        let tracks =
            [SensorId::RearLeft, SensorId::FrontLeft, SensorId::RearRight, SensorId::FrontRight]
                .into_iter()
                .filter_map(|s| SensorMount::corner(s, &cfg.geometry))
                .map(|m| SensorTrack::new(&cfg.sonar, thresholds.clone(), m))
                .collect();
        Self { tracks }
    }

    /// Forget all sensor history (a new command segment or board).
    pub fn reset(&mut self) {
        self.tracks.iter_mut().for_each(SensorTrack::reset);
    }

    fn get_mut(&mut self, sensor: SensorId) -> Option<&mut SensorTrack> {
        corner_index(sensor).and_then(|i| self.tracks.get_mut(i))
    }
}

/// The interval context *datproc* needs.
#[derive(Debug, Clone, Copy)]
pub struct Interval<'a> {
    pub cfg: &'a VehicleConfig,
    pub characterisation: &'a SonarCharacterisation,
    pub ranger: Ranger,
    pub speed_of_sound_m_s: f64,
    pub board: &'a BoardView,
    /// Local x of the reference point at the previous and this tick, and
    /// the tick times, for the x association of 6.12.
    pub x_prev_m: f64,
    pub x_now_m: f64,
    pub t_prev_ns: u64,
    pub t_now_ns: u64,
    /// θ' at this tick (odometric).
    pub heading_local_rad: f64,
    /// Heading change per metre of travel commanded over this interval
    /// (the turn rate of the filter-lag compensation, [`crate::sonar::lag`]),
    /// in the heading sense of `agv_types`.
    pub turn_per_m: f64,
    /// Sum of the local-x shifts of full corrections in this segment: the
    /// tracks keep working in the uncorrected odometric x (track x = local
    /// x − offset), so that a correction does not tear the lines and notch
    /// edges they hold apart.
    pub track_offset_m: f64,
}

impl Interval<'_> {
    /// 6.12: each reading gets the local x interpolated over the interval.
    /// The thesis divides Δx evenly among the readings; interpolating by
    /// the transmit time is the same when every transmit echoes and stays
    /// right when some do not.
    fn x_at(&self, stamp_ns: u64) -> f64 {
        let span = self.t_now_ns.saturating_sub(self.t_prev_ns);
        if span == 0 {
            return self.x_now_m;
        }
        let f = (stamp_ns.saturating_sub(self.t_prev_ns) as f64 / span as f64).clamp(0.0, 1.0);
        self.x_prev_m + f * (self.x_now_m - self.x_prev_m)
    }

    /// The sensor's valid ranges with their x (in the tracks' frame, see
    /// [`Interval::track_offset_m`]); readings taken while the reference
    /// point was outside the board window `x0..x1` are dropped (a sensor
    /// off the board's end sees its edge, not the board).
    fn samples(&self, echoes: &[SonarEcho], sensor: SensorId) -> Vec<(f64, f64)> {
        echoes
            .iter()
            .filter(|e| e.sensor == sensor)
            .filter_map(|e| {
                let x = self.x_at(e.stamp_ns);
                if x < self.board.x0_m || x > self.board.x1_m {
                    return None;
                }
                let r = self.ranger.range_m(e, self.speed_of_sound_m_s).ok()?;
                Some((x - self.track_offset_m, r))
            })
            .collect()
    }
}

/// Run the two sensor tracks of the board's side over the interval.
pub fn process(
    tracks: &mut Tracks,
    ctx: &Interval<'_>,
    echoes: &[SonarEcho],
) -> (DatprocReport, [Option<IntervalResult>; 2]) {
    let (rear, front) = SensorId::pair(ctx.board.side);
    let mut sensors = Vec::with_capacity(2);
    let mut results: [Option<IntervalResult>; 2] = [None, None];
    for (slot, sensor) in [rear, front].into_iter().enumerate() {
        let samples = ctx.samples(echoes, sensor);
        let result =
            tracks.get_mut(sensor).map(|t| t.process_interval(&samples, ctx.heading_local_rad));
        sensors.push(SensorReport {
            sensor,
            readings: samples.len(),
            line: result.as_ref().and_then(|r| r.line),
            in_notch: result.as_ref().is_some_and(|r| r.in_notch),
            events: result.as_ref().map(|r| r.events.clone()).unwrap_or_default(),
            samples,
        });
        if let Some(r) = results.get_mut(slot) {
            *r = result;
        }
    }
    (DatprocReport { side: ctx.board.side, sensors, measurement: None }, results)
}

/// Whether either sensor of the pair faces one of the board's listed
/// notches (± half a notch and 2 cm). The detector's INNOTCH state alone
/// misses a notch whose detection was rejected (on depth or length) while
/// the sensor is still on its face; 8.6: the vehicle must know when a
/// sensor is opposite a notch "to prevent a false angle correction".
fn opposite_listed_notch(ctx: &Interval<'_>) -> bool {
    let g = &ctx.cfg.geometry;
    let reach_m = 0.5 * NOTCH_LENGTH_M + 0.02;
    let x = ctx.x_now_m;
    [x - g.rear_sensor_offset_m, x + g.front_sensor_offset_m]
        .iter()
        .any(|s| ctx.board.notch_x_m.iter().any(|n| (s - n).abs() <= reach_m))
}

/// Notch length along the board (4.2: 10 cm).
const NOTCH_LENGTH_M: f64 = 0.10;

/// (y, θ') with confidence intervals from the two lines (4.1, 4.2, 8.8,
/// 8.9), in the command's local frame.
pub fn measure(
    ctx: &Interval<'_>,
    results: &[Option<IntervalResult>; 2],
) -> Result<Measurement, CorrectionRefusal> {
    let [Some(rear), Some(front)] = results else {
        return Err(CorrectionRefusal::MissingLine);
    };
    if rear.in_notch || front.in_notch || opposite_listed_notch(ctx) {
        return Err(CorrectionRefusal::InNotch);
    }
    let (Some(rear_line), Some(front_line)) = (rear.line, front.line) else {
        return Err(CorrectionRefusal::MissingLine);
    };
    if rear.bad_fit || front.bad_fit {
        return Err(CorrectionRefusal::BadFit);
    }
    let g = &ctx.cfg.geometry;
    let cc = &ctx.cfg.correction;
    let (rear_measured, front_measured) = (rear_line.end_y_m(), front_line.end_y_m());
    let (rear_compensated_m, front_compensated_m, iterations) = if cc.compensate_offsets {
        match compensate_offsets(ctx.characterisation, g, cc, rear_measured, front_measured) {
            Ok(OffsetCompensation::Converged { iterations, position }) => {
                (position.rear_m, position.front_m, iterations)
            }
            Ok(OffsetCompensation::NotConverged { last_change_rad, .. }) => {
                return Err(CorrectionRefusal::NotConverged { last_change_rad });
            }
            Ok(OffsetCompensation::OutsideTable { .. }) => {
                return Err(CorrectionRefusal::OutsideTable);
            }
            Err(e) => return Err(CorrectionRefusal::Geometry { detail: e.to_string() }),
        }
    } else {
        (rear_measured, front_measured, 0)
    };
    let (rear_m, front_m) = (rear_compensated_m, front_compensated_m);
    let geometry_refusal = |e: crate::sonar::offset::PositionError| CorrectionRefusal::Geometry {
        detail: e.to_string(),
    };
    let mut board_pose = position_from_ranges(g, rear_m, front_m).map_err(geometry_refusal)?;
    // 8.2, eq. 8.10: the lines trail the truth by the filter's lag; refer
    // both distances to the end of the interval (`sonar::lag`).
    let (rear_m, front_m) = if cc.compensate_filter_lag {
        let x_tick_m = ctx.x_now_m - ctx.track_offset_m;
        // Board-relative θ' is −θ'_local on the right, +θ'_local on the
        // left (`BoardRelativePose::to_path_frame`).
        let side_sign = match ctx.board.side {
            agv_types::Side::Right => -1.0,
            agv_types::Side::Left => 1.0,
        };
        // Per metre of path x (travel is x / cos θ').
        let angle_rate_per_m = side_sign * ctx.turn_per_m / board_pose.angle_rad.cos();
        let (rear_rate, front_rate) = lag::range_rates(g, board_pose, angle_rate_per_m);
        let alpha = ctx.cfg.sonar.filter_alpha;
        let rear_m = rear_m + rear_rate * lag::lead_m(alpha, &rear_line, x_tick_m);
        let front_m = front_m + front_rate * lag::lead_m(alpha, &front_line, x_tick_m);
        board_pose = position_from_ranges(g, rear_m, front_m).map_err(geometry_refusal)?;
        (rear_m, front_m)
    } else {
        (rear_m, front_m)
    };
    let stats = |line: &crate::sonar::regression::LineFit| LineStats {
        n: line.n,
        x_end_m: line.x_last_m,
        x_mean_m: line.mean_x_m,
        sxx_m2: line.sxx_m2,
        residual_ss_m2: line.rss_m2,
    };
    // 8.9: the σ behind eq. 8.21 (see `sonar::confidence`).
    let half = |line: &crate::sonar::regression::LineFit, distance_m: f64| match cc.interval_sigma {
        IntervalSigma::Residual => stats(line).end_point_half_width_m(cc.sensor_confidence),
        IntervalSigma::Characterisation => characterised_half_width_m(
            &stats(line),
            ctx.characterisation,
            distance_m,
            board_pose.angle_rad,
            ctx.cfg.sonar.filter_alpha,
            cc.sensor_confidence,
        ),
    };
    let confidence = |e: crate::sonar::confidence::ConfidenceError| CorrectionRefusal::Confidence {
        detail: e.to_string(),
    };
    let rear_half = half(&rear_line, rear_m).map_err(confidence)?;
    let front_half = half(&front_line, front_m).map_err(confidence)?;
    let interval =
        position_interval(g, rear_m, front_m, rear_half, front_half).map_err(confidence)?;
    // The board face lies at local y = −y_lw (y_lw > 0: board on the left).
    let lateral = board_pose.to_path_frame(ctx.board.side, -ctx.board.y_lw_m);
    Ok(Measurement {
        y_m: lateral.y_m,
        heading_rad: lateral.heading_rad,
        half_y_m: interval.distance_half_width_m,
        half_heading_rad: interval.angle_half_width_rad,
        rear_m,
        front_m,
        rear_offset_m: rear_measured - rear_compensated_m,
        front_offset_m: front_measured - front_compensated_m,
        rear_half_width_m: rear_half,
        front_half_width_m: front_half,
        iterations,
    })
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

/// *correct* without a notch (4.3, 6.12): θ always, and Y (X) when the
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

/// 8.7, 6.12: the board notch whose local x lies within the current x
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

/// The lateral state a full correction uses (8.7: "y and θ' would have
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

/// The full correction after a notch (8.7, eq. 4.3): the pose is
/// `(x̂ + dx, y, θ')` in the segment frame; the new bands are ±1 cm along
/// the path (8.7) and the lateral half-widths across it, rotated into the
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
pub fn corrected_event(before: Pose, c: &Correction) -> GuidanceEvent {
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
