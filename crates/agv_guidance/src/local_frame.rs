//! Transformation of the global pose into the path-dependent local frame of
//! a line or curve segment, and the distance remaining in the segment
//! (thesis 5.7.1, 5.7.2, equations 5.20–5.30, 6.10.2).
//!
//! # Frame and direction (invariants)
//!
//! * The local frame is oriented along the *vehicle's* orientation on the
//!   path (`θ₀`), not along the direction of travel. This is the thesis'
//!   convention: headings in the command queue are vehicle headings, the
//!   odometry (5.19) keeps θ as the vehicle orientation and multiplies
//!   displacements by `d_n`, and the controller handles reverse travel by
//!   negating its gains (7.13). Hence in reverse `x` *decreases* as the
//!   vehicle progresses; the progress along the segment is `d_n·x`.
//! * `y` is positive to the right of `θ₀` (`(−sin θ₀, cos θ₀)`), `θ'` is
//!   `θ − θ₀` wrapped to `(−π, π]`.
//! * A curve's centre is `start + r·(−sin θ_s, cos θ_s)` (5.26, 5.27): a
//!   positive radius has its centre on the vehicle's right. Its curvature
//!   `κ_seg = 1/r` is `dθ/ds` for signed arc length `s` along `θ₀`, so a
//!   positive radius turns right when driven forward and θ *decreases*
//!   when it is driven in reverse.
//!
//! # Distance remaining
//!
//! The thesis computes `L` from squares (5.22) or an absolute value (5.29):
//! a magnitude, which `dmon` (6.10.2) watches for the first increase to
//! catch the end of a segment. [`SegmentLocal::remaining_m`] is the signed
//! distance instead (negative once the end is passed), so the end is simply
//! `remaining_m <= 0`; [`SegmentLocal::remaining_magnitude_m`] is the
//! thesis' `L`.
//!
//! The line transform is coded in the rotation form 5.25; the thesis'
//! projection form 5.20–5.24 gives the same `y` (tested in
//! `tests/local_frame_thesis.rs`).

use agv_types::angle::{wrap_pi, wrap_two_pi};
use agv_types::{Direction, LocalPose, Pose};

/// A straight segment: start point, the vehicle heading along it and its
/// length (the start and end of an LF or WF command).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinePath {
    pub start_x_m: f64,
    pub start_y_m: f64,
    /// Vehicle heading θ₀ on the line (its orientation, also in reverse).
    pub heading_rad: f64,
    /// Length ≥ 0 of the segment.
    pub length_m: f64,
    pub direction: Direction,
}

/// A circular segment (CF command).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePath {
    /// Start point `(X_s, Y_s)`: the end of the previous command.
    pub start_x_m: f64,
    pub start_y_m: f64,
    /// Vehicle heading θ_s at the start.
    pub start_heading_rad: f64,
    /// Signed radius: positive = centre on the vehicle's right (5.26, 5.27).
    pub radius_m: f64,
    /// Angle turned through, ≥ 0 (may exceed 2π).
    pub angle_rad: f64,
    pub direction: Direction,
}

/// Why a segment or pose could not be transformed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LocalFrameError {
    #[error("pose is not finite")]
    NonFinitePose,
    #[error("segment parameters are not finite or out of range")]
    InvalidSegment,
    #[error("vehicle is at the centre of the curve: local frame undefined")]
    AtCurveCentre,
}

/// The pose in a segment's local frame and the progress along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentLocal {
    /// `(x, y, θ')`; `x` measured along θ₀ from the segment start (for a
    /// curve: signed arc length along the reference curve, `r·(θ₀ − θ_s)`).
    pub local: LocalPose,
    /// Signed distance to the end of the segment along the path, in the
    /// direction of travel; ≤ 0 once the end is reached or passed.
    pub remaining_m: f64,
    /// For a curve: signed angle `θ₀ − θ_s` swept by the local frame,
    /// unwrapped (pass it back as the hint of the next call); 0 for a line.
    pub swept_rad: f64,
}

impl SegmentLocal {
    /// The thesis' `L` (5.22, 5.29): the magnitude of the remaining distance.
    pub fn remaining_magnitude_m(&self) -> f64 {
        self.remaining_m.abs()
    }
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl LinePath {
    /// Segment curvature κ_seg (7.40): zero.
    pub fn curvature_per_m(&self) -> f64 {
        0.0
    }

    /// End point of the segment.
    pub fn end(&self) -> (f64, f64) {
        let d = self.direction.sign() * self.length_m;
        (self.start_x_m + d * self.heading_rad.cos(), self.start_y_m + d * self.heading_rad.sin())
    }

    fn check(&self) -> Result<(), LocalFrameError> {
        if finite(&[self.start_x_m, self.start_y_m, self.heading_rad, self.length_m])
            && self.length_m >= 0.0
        {
            Ok(())
        } else {
            Err(LocalFrameError::InvalidSegment)
        }
    }

    /// Equation 5.25 (inverse of 4.3) with the frame at the segment start;
    /// remaining distance `length − d_n·x` (the "segment length minus local
    /// x" variant the thesis describes after 5.25).
    pub fn to_local(&self, pose: Pose) -> Result<SegmentLocal, LocalFrameError> {
        self.check()?;
        if !pose.is_finite() {
            return Err(LocalFrameError::NonFinitePose);
        }
        let (s, c) = self.heading_rad.sin_cos();
        let dx = pose.x_m - self.start_x_m;
        let dy = pose.y_m - self.start_y_m;
        let local = LocalPose {
            x_m: c * dx + s * dy,
            y_m: -s * dx + c * dy,
            heading_rad: wrap_pi(pose.heading_rad - self.heading_rad),
        };
        Ok(SegmentLocal {
            local,
            remaining_m: self.length_m - self.direction.sign() * local.x_m,
            swept_rad: 0.0,
        })
    }

    /// Equation 4.3: the global pose of a local pose.
    pub fn to_global(&self, local: LocalPose) -> Pose {
        let (s, c) = self.heading_rad.sin_cos();
        Pose {
            x_m: self.start_x_m + c * local.x_m - s * local.y_m,
            y_m: self.start_y_m + s * local.x_m + c * local.y_m,
            heading_rad: wrap_two_pi(self.heading_rad + local.heading_rad),
        }
    }
}

impl CurvePath {
    /// Segment curvature κ_seg = 1/r (7.23, 7.40).
    pub fn curvature_per_m(&self) -> f64 {
        1.0 / self.radius_m
    }

    /// Centre `(X_c, Y_c)`, equations 5.26 and 5.27.
    pub fn centre(&self) -> (f64, f64) {
        let (s, c) = self.start_heading_rad.sin_cos();
        (self.start_x_m - self.radius_m * s, self.start_y_m + self.radius_m * c)
    }

    /// Sign of `θ₀ − θ_s` as the vehicle progresses: `d_n·sgn(r)`.
    fn sweep_sign(&self) -> f64 {
        self.direction.sign() * self.radius_m.signum()
    }

    /// Vehicle heading at the end of the curve.
    pub fn end_heading_rad(&self) -> f64 {
        wrap_two_pi(self.start_heading_rad + self.sweep_sign() * self.angle_rad)
    }

    fn check(&self) -> Result<(), LocalFrameError> {
        if finite(&[
            self.start_x_m,
            self.start_y_m,
            self.start_heading_rad,
            self.radius_m,
            self.angle_rad,
        ]) && self.radius_m != 0.0
            && self.angle_rad >= 0.0
        {
            Ok(())
        } else {
            Err(LocalFrameError::InvalidSegment)
        }
    }

    /// Section 5.7.2. The local frame sits on the curve where the ray from
    /// the centre through the vehicle meets it, x-axis along the tangent.
    ///
    /// `swept_hint_rad` resolves the 2π ambiguity of the frame angle (5.29's
    /// "passing through the discontinuity between 0 and 2π"): the swept
    /// angle returned is the branch nearest the hint. Pass 0 on entry to
    /// the curve and the previous interval's `swept_rad` afterwards.
    ///
    /// * θ₀ from the centre-to-vehicle vector (5.28 with its quadrant
    ///   adjustment and the +π for left turns, written as one `atan2`);
    /// * `y = r − sgn(r)·|P − C|` (5.30);
    /// * `x = r·(θ₀ − θ_s)`, the signed arc length along θ₀;
    /// * remaining `= |r|·angle − d_n·x`. (5.29 prints `L = |r(θ₀ − θ_s)|`,
    ///   which with θ_s the *start* heading is the arc travelled; we read it
    ///   as measured from the terminating heading.)
    pub fn to_local(
        &self,
        pose: Pose,
        swept_hint_rad: f64,
    ) -> Result<SegmentLocal, LocalFrameError> {
        self.check()?;
        if !pose.is_finite() {
            return Err(LocalFrameError::NonFinitePose);
        }
        let hint = if swept_hint_rad.is_finite() { swept_hint_rad } else { 0.0 };
        let (xc, yc) = self.centre();
        let dx = pose.x_m - xc;
        let dy = pose.y_m - yc;
        let rho = dx.hypot(dy);
        if rho <= f64::EPSILON * self.radius_m.abs().max(1.0) {
            return Err(LocalFrameError::AtCurveCentre);
        }
        // P − C = −r·(−sin θ₀, cos θ₀) = r·(sin θ₀, −cos θ₀).
        let r = self.radius_m;
        let theta0 = (dx / r).atan2(-dy / r);
        let swept = hint + wrap_pi(theta0 - self.start_heading_rad - hint);
        let x = r * swept;
        let local = LocalPose {
            x_m: x,
            y_m: r - r.signum() * rho,
            heading_rad: wrap_pi(pose.heading_rad - theta0),
        };
        Ok(SegmentLocal {
            local,
            remaining_m: r.abs() * self.angle_rad - self.direction.sign() * x,
            swept_rad: swept,
        })
    }

    /// Inverse of [`CurvePath::to_local`]: the global pose of a local pose.
    pub fn to_global(&self, local: LocalPose) -> Pose {
        let (xc, yc) = self.centre();
        let r = self.radius_m;
        let theta0 = self.start_heading_rad + local.x_m / r;
        let (s, c) = theta0.sin_cos();
        // Foot point on the curve, then y along the right normal.
        let foot_x = xc + r * s;
        let foot_y = yc - r * c;
        Pose {
            x_m: foot_x - s * local.y_m,
            y_m: foot_y + c * local.y_m,
            heading_rad: wrap_two_pi(theta0 + local.heading_rad),
        }
    }
}

/// The thesis' distance monitor *dmon* (6.10.2): true once the magnitude
/// `L` has fallen to `target_m` (the ramp-down distance, or 0 for the end),
/// or as soon as `L` increases from the previous interval's value — its
/// trap for the end of a segment, where a magnitude cannot go below zero.
/// A replay that must match the rig uses this on
/// [`SegmentLocal::remaining_magnitude_m`]; new code can test
/// `remaining_m <= target_m` instead.
pub fn dmon_reached(previous_magnitude_m: Option<f64>, magnitude_m: f64, target_m: f64) -> bool {
    magnitude_m <= target_m || previous_magnitude_m.is_some_and(|p| magnitude_m > p)
}

/// A line or curve segment, for callers that hold either.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathSegment {
    Line(LinePath),
    Curve(CurvePath),
}

impl PathSegment {
    /// κ_seg of the segment.
    pub fn curvature_per_m(&self) -> f64 {
        match self {
            PathSegment::Line(l) => l.curvature_per_m(),
            PathSegment::Curve(c) => c.curvature_per_m(),
        }
    }

    /// The local pose and remaining distance; `swept_hint_rad` is used by
    /// curves only (see [`CurvePath::to_local`]).
    pub fn to_local(
        &self,
        pose: Pose,
        swept_hint_rad: f64,
    ) -> Result<SegmentLocal, LocalFrameError> {
        match self {
            PathSegment::Line(l) => l.to_local(pose),
            PathSegment::Curve(c) => c.to_local(pose, swept_hint_rad),
        }
    }

    pub fn to_global(&self, local: LocalPose) -> Pose {
        match self {
            PathSegment::Line(l) => l.to_global(local),
            PathSegment::Curve(c) => c.to_global(local),
        }
    }
}
