//! Position relative to a correction board from the two sensors of one
//! side (§4.3, eqs. 4.1, 4.2) and compensation of the characterised range
//! offsets (§8.8, eqs. 8.16–8.20).
//!
//! # Geometry (§4.3, figure 4.1)
//!
//! The rear sensor is `s_r` *behind* the reference point and the front
//! sensor `s_f` ahead of it, both `w/2` out to the side that sees the
//! board; the sensor baseline is `s_r + s_f` (eq. 4.1). Reflection off
//! the board is specular (§4.5.2), so each sensor measures its
//! perpendicular distance to the board face, `y₁` (rear) and `y₂` (front).
//! In the board's own terms ([`BoardRelativePose`]) the reference point is
//! `y` from the board face and `θ'` is positive when the vehicle heads
//! *away* from the board; then
//!
//! * `θ' = asin((y₂ − y₁)/(s_r + s_f))` (eq. 4.1),
//! * `y = y₁ + (w/2) cos θ' + s_r sin θ'` (eq. 4.2).
//!
//! Both sides use the same formulas with their own pair
//! ([`SensorId::pair`](agv_types::SensorId::pair)); only the mapping to the
//! local path frame (y right of the path, θ' clockwise) differs, see
//! [`BoardRelativePose::to_path_frame`].
//!
//! # Offset compensation (§8.8)
//!
//! The table is indexed by *true* distance, the sensors give *measured*
//! ranges. Eq. 8.19/8.20 read literally (`y_{i+1} = y_i − f(y_i, θ'_i)`)
//! would subtract the offset again at every pass; we read them as the
//! fixed point `y_{k,i+1} = y_{k,0} − f(y_{k,i+1}, θ'_i)`, i.e. the true
//! distance whose characterised mean equals the measured range at the
//! current angle estimate, which
//! [`SonarCharacterisation::true_distance_m`] solves exactly in the
//! piecewise-linear table. Only θ' is then iterated (eq. 8.16): at most
//! `max_offset_iterations` passes, converged when θ' changes by less than
//! `offset_convergence_rad` (§8.8: five passes, 0.1°). Outside the measured
//! region (beyond the effective beam, outside 20–100 cm) the correction
//! is refused, never extrapolated. We evaluate the inverse sine exactly;
//! the rig used `sin θ' ≈ θ'` (8.8, 0.4° at 20°).

use agv_types::Side;
use agv_types::calibration::SonarCharacterisation;
use agv_types::config::{CorrectionConfig, Geometry};

/// Position of the reference point relative to a board face, as eqs. 4.1
/// and 4.2 give it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardRelativePose {
    /// `y` of eq. 4.2: perpendicular distance of the reference point from
    /// the board face (m), positive on the vehicle's side of the board.
    pub distance_m: f64,
    /// `θ'` of eq. 4.1 (rad): positive when heading away from the board.
    pub angle_rad: f64,
}

/// Lateral position and relative heading in a local path frame (y to the
/// right of the path, θ' clockwise; see `agv_types` conventions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathLateral {
    pub y_m: f64,
    pub heading_rad: f64,
}

impl BoardRelativePose {
    /// Map into the local frame of a path parallel to the board.
    /// `board_y_m` is the board face's local y (the perpendicular
    /// separation `y_lw` of §6.9, signed: positive to the right of the
    /// path). A board seen by the right sensors lies to the right of the
    /// vehicle, so the vehicle is at `board_y − y` and heading away from it
    /// is turning left (θ' < 0); for the left sensors both signs flip.
    pub fn to_path_frame(self, side: Side, board_y_m: f64) -> PathLateral {
        match side {
            Side::Right => {
                PathLateral { y_m: board_y_m - self.distance_m, heading_rad: -self.angle_rad }
            }
            Side::Left => {
                PathLateral { y_m: board_y_m + self.distance_m, heading_rad: self.angle_rad }
            }
        }
    }
}

/// Why (y, θ') cannot be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PositionError {
    #[error("sensor range is not finite (rear {rear_m}, front {front_m})")]
    NonFiniteRange { rear_m: f64, front_m: f64 },
    #[error("sensor geometry invalid: s_r + s_f = {baseline_m} m, w = {width_m} m")]
    BadGeometry { baseline_m: f64, width_m: f64 },
    #[error("range difference {difference_m} m exceeds the sensor baseline {baseline_m} m")]
    DifferenceExceedsBaseline { difference_m: f64, baseline_m: f64 },
}

fn baseline(geometry: &Geometry) -> Result<f64, PositionError> {
    let baseline_m = geometry.sensor_baseline_m();
    let width_m = geometry.width_m;
    if baseline_m.is_finite() && baseline_m > 0.0 && width_m.is_finite() && width_m >= 0.0 {
        Ok(baseline_m)
    } else {
        Err(PositionError::BadGeometry { baseline_m, width_m })
    }
}

/// `θ'` from the two perpendicular distances (eq. 4.1 / 8.16).
pub fn angle_from_ranges(
    geometry: &Geometry,
    rear_m: f64,
    front_m: f64,
) -> Result<f64, PositionError> {
    if !(rear_m.is_finite() && front_m.is_finite()) {
        return Err(PositionError::NonFiniteRange { rear_m, front_m });
    }
    let baseline_m = baseline(geometry)?;
    let difference_m = front_m - rear_m;
    if difference_m.abs() > baseline_m {
        return Err(PositionError::DifferenceExceedsBaseline { difference_m, baseline_m });
    }
    Ok((difference_m / baseline_m).asin())
}

/// (y, θ') from the rear and front perpendicular distances (eqs. 4.1, 4.2).
pub fn position_from_ranges(
    geometry: &Geometry,
    rear_m: f64,
    front_m: f64,
) -> Result<BoardRelativePose, PositionError> {
    let angle_rad = angle_from_ranges(geometry, rear_m, front_m)?;
    let (s, c) = angle_rad.sin_cos();
    let distance_m = rear_m + 0.5 * geometry.width_m * c + geometry.rear_sensor_offset_m * s; // eq. 4.2
    Ok(BoardRelativePose { distance_m, angle_rad })
}

/// The inverse of eqs. 4.1, 4.2: the perpendicular distances `(rear,
/// front)` the two sensors have at a pose (used by tests and simulators).
pub fn ranges_at(geometry: &Geometry, pose: BoardRelativePose) -> (f64, f64) {
    let (s, c) = pose.angle_rad.sin_cos();
    let rear = pose.distance_m - 0.5 * geometry.width_m * c - geometry.rear_sensor_offset_m * s;
    (rear, rear + geometry.sensor_baseline_m() * s)
}

/// Which sensor of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairSensor {
    Rear,
    Front,
}

/// The result of a converged or fail-safe compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompensatedPosition {
    pub pose: BoardRelativePose,
    /// Compensated (true) perpendicular distances.
    pub rear_m: f64,
    pub front_m: f64,
    /// The offsets removed, `measured − compensated` (eqs. 8.17, 8.18).
    pub rear_offset_m: f64,
    pub front_offset_m: f64,
}

/// Outcome of offset compensation (§8.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OffsetCompensation {
    /// θ' changed by less than the tolerance at pass `iterations`.
    Converged { iterations: u32, position: CompensatedPosition },
    /// The fail-safe exit after the iteration limit; `position` is the
    /// last estimate and `last_change_rad` the last change in θ'.
    NotConverged { position: CompensatedPosition, last_change_rad: f64 },
    /// A sensor's range at the current θ' estimate lies outside the
    /// measured region of the table, at pass `iteration` (1-based): the
    /// correction is refused.
    OutsideTable { sensor: PairSensor, iteration: u32, angle_rad: f64 },
}

impl OffsetCompensation {
    /// The compensated position when the iteration converged.
    pub fn converged(&self) -> Option<&CompensatedPosition> {
        match self {
            OffsetCompensation::Converged { position, .. } => Some(position),
            _ => None,
        }
    }
}

/// Remove the characterised offsets from the measured rear and front
/// ranges (the end points ŷ_kn of the fitted lines, §8.8) and compute
/// (y, θ') from the compensated distances.
pub fn compensate_offsets(
    table: &SonarCharacterisation,
    geometry: &Geometry,
    settings: &CorrectionConfig,
    rear_measured_m: f64,
    front_measured_m: f64,
) -> Result<OffsetCompensation, PositionError> {
    // i = 0: the measured ranges are the initial estimates (eq. 8.16).
    let mut angle_rad = angle_from_ranges(geometry, rear_measured_m, front_measured_m)?;
    let max_iterations = settings.max_offset_iterations.max(1);
    let mut iteration = 1;
    loop {
        // eqs. 8.17–8.20: the true distance whose mean range is the measured one.
        let outside = |sensor| OffsetCompensation::OutsideTable { sensor, iteration, angle_rad };
        let Some(rear_m) = table.true_distance_m(rear_measured_m, angle_rad) else {
            return Ok(outside(PairSensor::Rear));
        };
        let Some(front_m) = table.true_distance_m(front_measured_m, angle_rad) else {
            return Ok(outside(PairSensor::Front));
        };
        let pose = position_from_ranges(geometry, rear_m, front_m)?; // eqs. 8.16, 4.2
        let change_rad = (pose.angle_rad - angle_rad).abs();
        let position = CompensatedPosition {
            pose,
            rear_m,
            front_m,
            rear_offset_m: rear_measured_m - rear_m,
            front_offset_m: front_measured_m - front_m,
        };
        if change_rad < settings.offset_convergence_rad {
            return Ok(OffsetCompensation::Converged { iterations: iteration, position });
        }
        if iteration >= max_iterations {
            return Ok(OffsetCompensation::NotConverged { position, last_change_rad: change_rad });
        }
        angle_rad = pose.angle_rad;
        iteration += 1;
    }
}
