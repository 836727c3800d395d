//! *datproc* (§6.12, §4.1–§4.2, §8.2–§8.9): the interval's echoes of the
//! two sensors facing the board become lines, notch sightings and a
//! position measurement with its confidence interval. Whether the
//! measurement corrects the estimate is *correct*'s business
//! (`super::correct`).
//!
//! Invariants: nothing here panics on any echo; the estimate is never
//! touched (datproc only reads the interval's local x and θ'); every range
//! sample keeps the stamp of the echo it came from.

use agv_types::calibration::SonarCharacterisation;
use agv_types::config::{IntervalSigma, VehicleConfig};
use agv_types::{SensorId, SonarEcho};

use crate::queue::BoardView;
use crate::sonar::confidence::{LineStats, characterised_half_width_m, position_interval};
use crate::sonar::lag;
use crate::sonar::notch::SensorMount;
use crate::sonar::notch::track::{IntervalMotion, IntervalResult, SensorTrack};
use crate::sonar::offset::{OffsetCompensation, compensate_offsets, position_from_ranges};
use crate::sonar::ranging::Ranger;
use crate::sonar::regression::LineFit;
use agv_types::calibration::GradientThresholdTable;

use super::report::{CorrectionRefusal, DatprocReport, Measurement, RangeSample, SensorReport};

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
    /// the tick times, for the x association of §6.12.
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
    /// Half-width of the error bands along the path
    /// (`bands::half_width_along_m`): how far the reference point may
    /// truly be from `x_now_m` (§4.4.2).
    pub along_half_width_m: f64,
}

impl Interval<'_> {
    /// §6.12: each reading gets the local x interpolated over the interval.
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
    /// [`Interval::track_offset_m`]) and stamps; readings taken while the
    /// reference point was outside the board window `x0..x1` are dropped
    /// (a sensor off the board's end sees its edge, not the board).
    fn samples(&self, echoes: &[SonarEcho], sensor: SensorId) -> Vec<RangeSample> {
        echoes
            .iter()
            .filter(|e| e.sensor == sensor)
            .filter_map(|e| {
                let x = self.x_at(e.stamp_ns);
                if x < self.board.x0_m || x > self.board.x1_m {
                    return None;
                }
                let range_m = self.ranger.range_m(e, self.speed_of_sound_m_s).ok()?;
                Some(RangeSample {
                    stamp_ns: e.stamp_ns,
                    track_x_m: x - self.track_offset_m,
                    range_m,
                })
            })
            .collect()
    }
}

/// A notch a sensor detected this interval (§8.7), at the notch centre's
/// local x in the tracks' frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotchSighting {
    pub sensor: SensorId,
    pub track_x_m: f64,
}

/// What *datproc* made of one interval.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensed {
    /// The report of the interval; its `measurement` is `measurement.ok()`.
    pub report: DatprocReport,
    /// (y, θ') with intervals, or why there is none this interval.
    pub measurement: Result<Measurement, CorrectionRefusal>,
    /// Rear sensor's sighting first, then the front's.
    pub notches: Vec<NotchSighting>,
}

/// One sensor's part of the interval.
struct SensorInterval {
    report: SensorReport,
    result: Option<IntervalResult>,
}

/// Run the board side's rear and front sensor tracks over the interval
/// and measure the position from their lines.
pub fn datproc(tracks: &mut Tracks, ctx: &Interval<'_>, echoes: &[SonarEcho]) -> Sensed {
    let (rear, front) = SensorId::pair(ctx.board.side);
    let mut run = |sensor: SensorId| {
        let samples = ctx.samples(echoes, sensor);
        let pairs: Vec<(f64, f64)> = samples.iter().map(|s| (s.track_x_m, s.range_m)).collect();
        let motion = IntervalMotion {
            x_tick_m: ctx.x_now_m - ctx.track_offset_m,
            theta_local_rad: ctx.heading_local_rad,
            turn_per_m: ctx.turn_per_m,
        };
        let result = tracks.get_mut(sensor).map(|t| t.process_interval(&pairs, motion));
        let report = SensorReport {
            sensor,
            readings: samples.len(),
            line: result.as_ref().and_then(|r| r.line),
            in_notch: result.as_ref().is_some_and(|r| r.in_notch),
            events: result.as_ref().map(|r| r.events.clone()).unwrap_or_default(),
            samples,
        };
        SensorInterval { report, result }
    };
    let (rear, front) = (run(rear), run(front));
    // The §8.6 threshold at the farther line's range, for the pair check
    // (`correction.pair_gradient_check`; not looked up without it).
    let pair_threshold = if ctx.cfg.correction.pair_gradient_check {
        let far_m = [&rear, &front]
            .iter()
            .filter_map(|s| s.result.as_ref().and_then(|r| r.line))
            .map(|l| l.end_y_m())
            .fold(f64::NAN, f64::max);
        tracks.get_mut(rear.report.sensor).map(|t| t.threshold_at(far_m))
    } else {
        None
    };
    let measurement = measure(ctx, rear.result.as_ref(), front.result.as_ref(), pair_threshold);
    let notches = [&rear, &front]
        .into_iter()
        .filter_map(|s| {
            let notch = s.result.as_ref().and_then(|r| r.notch)?;
            Some(NotchSighting { sensor: s.report.sensor, track_x_m: notch.notch_x_m })
        })
        .collect();
    let report = DatprocReport {
        side: ctx.board.side,
        rear: rear.report,
        front: front.report,
        measurement: measurement.as_ref().ok().copied(),
    };
    Sensed { report, measurement, notches }
}

/// Whether either sensor of the pair may face one of the board's listed
/// notches (± half a notch and 2 cm; with `correction.notch_guard =
/// "bands"` widened by the bands' half-width along the path). The
/// detector's INNOTCH state alone misses a notch whose detection was
/// rejected (on depth or length) while the sensor is still on its face;
/// §8.6: the vehicle must know when a sensor is opposite a notch "to
/// prevent a false angle correction". The thesis judges this at the
/// estimated x. After a long stretch without a notch fix the bands allow
/// the reference point to be decimetres from it, and a sensor the
/// estimate places clear of a notch can truly be at its edge, reading
/// onto the protruding face (or the split echo, §8.4) with a range that
/// changes by centimetres smoothly enough to pass the 1 cm residual test;
/// taken as an angle correction inside equally wide bands, such a
/// measurement turned the heading by 45 mrad and lost runs of the
/// tyre-change circuit (docs/validation.md; `correction.pair_gradient_check`
/// catches the same case from the lines).
/// `"bands"` waits until the bands rule the notches out.
fn opposite_listed_notch(ctx: &Interval<'_>) -> bool {
    let g = &ctx.cfg.geometry;
    let widening_m = match ctx.cfg.correction.notch_guard {
        agv_types::config::NotchGuard::Estimate => 0.0,
        agv_types::config::NotchGuard::Bands => ctx.along_half_width_m,
    };
    let reach_m = 0.5 * NOTCH_LENGTH_M + 0.02 + widening_m;
    let x = ctx.x_now_m;
    [x - g.rear_sensor_offset_m, x + g.front_sensor_offset_m]
        .iter()
        .any(|s| ctx.board.notch_x_m.iter().any(|n| (s - n).abs() <= reach_m))
}

/// Notch length along the board (§4.2: 10 cm).
const NOTCH_LENGTH_M: f64 = 0.10;

/// (y, θ') with confidence intervals from the two lines (§4.1, §4.2,
/// §8.8, §8.9), in the command's local frame.
fn measure(
    ctx: &Interval<'_>,
    rear: Option<&IntervalResult>,
    front: Option<&IntervalResult>,
    pair_threshold: Option<f64>,
) -> Result<Measurement, CorrectionRefusal> {
    let (Some(rear), Some(front)) = (rear, front) else {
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
    // Board-relative θ' is −θ'_local on the right, +θ'_local on the left
    // (`BoardRelativePose::to_path_frame`); the turn per metre of path x
    // (travel is x / cos θ').
    let side_sign = ctx.board.side.range_sign();
    let angle_rate_per_m = side_sign * ctx.turn_per_m / board_pose.angle_rad.cos();
    let (rear_rate, front_rate) = lag::range_rates(g, board_pose, angle_rate_per_m);
    // Both sensors on the same flat board: their gradients differ by the
    // turn's share alone (`correction.pair_gradient_check`).
    if let Some(threshold) = pair_threshold {
        let excess = (front_line.b1 - rear_line.b1) - (front_rate - rear_rate);
        if excess.is_nan() || threshold.is_nan() || excess.abs() > threshold {
            return Err(CorrectionRefusal::BadFit);
        }
    }
    // §8.2, eq. 8.10: the lines trail the truth by the filter's lag; refer
    // both distances to the end of the interval (`sonar::lag`).
    let (rear_m, front_m) = if cc.compensate_filter_lag {
        let x_tick_m = ctx.x_now_m - ctx.track_offset_m;
        let alpha = ctx.cfg.sonar.filter_alpha;
        let rear_m = rear_m + rear_rate * lag::lead_m(alpha, &rear_line, x_tick_m);
        let front_m = front_m + front_rate * lag::lead_m(alpha, &front_line, x_tick_m);
        board_pose = position_from_ranges(g, rear_m, front_m).map_err(geometry_refusal)?;
        (rear_m, front_m)
    } else {
        (rear_m, front_m)
    };
    // §8.9: the σ behind eq. 8.21 (see `sonar::confidence`).
    let half = |line: &LineFit, distance_m: f64| match cc.interval_sigma {
        IntervalSigma::Residual => {
            LineStats::from(line).end_point_half_width_m(cc.sensor_confidence)
        }
        IntervalSigma::Characterisation => characterised_half_width_m(
            &LineStats::from(line),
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
