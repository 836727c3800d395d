//! The demand path's segments and their local frames (thesis §5.7.1,
//! §5.7.2, eqs. 5.20–5.30, §6.10.2), and points along them.
//!
//! # Frame and direction (invariants)
//!
//! * The local frame is oriented along the *vehicle's* orientation on the
//!   path (`θ₀`), not along the direction of travel. This is the thesis'
//!   convention: headings in the command queue are vehicle headings, the
//!   odometry (eq. 5.19) keeps θ as the vehicle orientation and multiplies
//!   displacements by `d_n`, and the controller handles reverse travel by
//!   negating its gains (eq. 7.13). Hence in reverse `x` *decreases* as the
//!   vehicle progresses; the progress along the segment is `d_n·x`.
//! * `y` is positive to the right of `θ₀` (`(−sin θ₀, cos θ₀)`), `θ'` is
//!   `θ − θ₀` wrapped to `(−π, π]`.
//! * A curve's centre is `start + r·(−sin θ_s, cos θ_s)` (eqs. 5.26, 5.27):
//!   a positive radius has its centre on the vehicle's right. Its curvature
//!   `κ_seg = 1/r` is `dθ/ds` for signed arc length `s` along `θ₀`, so a
//!   positive radius turns right when driven forward and θ *decreases*
//!   when it is driven in reverse.
//! * Local → global is eq. 4.3 ([`LocalFrame::to_global`]): for a line in
//!   the frame at its start, for a curve in the frame at the foot point on
//!   the curve ([`CurvePath::frame_at`]). [`PathSegment::point_at`] is the
//!   path point a distance along the segment in the direction of travel;
//!   it is exact at both ends (`s = 0` is the start, `s = length` the end).
//!
//! # Distance remaining
//!
//! The thesis computes `L` from squares (eq. 5.22) or an absolute value
//! (eq. 5.29): a magnitude, which `dmon` (§6.10.2) watches for the first
//! increase to catch the end of a segment. [`SegmentLocal::remaining_m`] is
//! the signed distance instead (negative once the end is passed), so the
//! end is simply `remaining_m <= 0`; [`SegmentLocal::remaining_magnitude_m`]
//! is the thesis' `L`.
//!
//! The line transform is coded in the rotation form eq. 5.25; the thesis'
//! projection form eqs. 5.20–5.24 gives the same `y` (tested in
//! `agv_guidance/tests/local_frame_thesis.rs`).

use crate::angle::{wrap_pi, wrap_two_pi};
use crate::command::Direction;
use crate::frame::{LocalFrame, LocalPose, Pose};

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
    /// Signed radius: positive = centre on the vehicle's right (eqs. 5.26, 5.27).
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
    /// The thesis' `L` (eqs. 5.22, 5.29): the magnitude of the remaining distance.
    pub fn remaining_magnitude_m(&self) -> f64 {
        self.remaining_m.abs()
    }
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl LinePath {
    /// Segment curvature κ_seg (eq. 7.40): zero.
    pub fn curvature_per_m(&self) -> f64 {
        0.0
    }

    /// End point of the segment ([`PathSegment::point_at`] its length).
    pub fn end(&self) -> (f64, f64) {
        let p = PathSegment::Line(*self).point_at(self.length_m);
        (p.x_m, p.y_m)
    }

    /// The line's local frame: origin at the start, oriented along θ₀
    /// (§5.7.1).
    pub fn frame(&self) -> LocalFrame {
        LocalFrame {
            origin_x_m: self.start_x_m,
            origin_y_m: self.start_y_m,
            heading_rad: self.heading_rad,
        }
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

    /// Equation 5.25 (inverse of eq. 4.3) with the frame at the segment start;
    /// remaining distance `length − d_n·x` (the "segment length minus local
    /// x" variant the thesis describes after eq. 5.25).
    pub fn to_local(&self, pose: Pose) -> Result<SegmentLocal, LocalFrameError> {
        self.check()?;
        if !pose.is_finite() {
            return Err(LocalFrameError::NonFinitePose);
        }
        let local = self.frame().to_local(pose);
        Ok(SegmentLocal {
            local,
            remaining_m: self.length_m - self.direction.sign() * local.x_m,
            swept_rad: 0.0,
        })
    }

    /// Eq. 4.3: the global pose of a local pose.
    pub fn to_global(&self, local: LocalPose) -> Pose {
        self.frame().to_global(local)
    }
}

impl CurvePath {
    /// Segment curvature κ_seg = 1/r (eqs. 7.23, 7.40).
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
    /// `swept_hint_rad` resolves the 2π ambiguity of the frame angle (eq. 5.29's
    /// "passing through the discontinuity between 0 and 2π"): the swept
    /// angle returned is the branch nearest the hint. Pass 0 on entry to
    /// the curve and the previous interval's `swept_rad` afterwards.
    ///
    /// * θ₀ from the centre-to-vehicle vector (eq. 5.28 with its quadrant
    ///   adjustment and the +π for left turns, written as one `atan2`);
    /// * `y = r − sgn(r)·|P − C|` (eq. 5.30);
    /// * `x = r·(θ₀ − θ_s)`, the signed arc length along θ₀;
    /// * remaining `= |r|·angle − d_n·x`. (eq. 5.29 prints `L = |r(θ₀ − θ_s)|`,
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

    /// The local frame of §5.7.2 at signed arc length `x_m` along θ₀: origin
    /// at the foot point on the curve, oriented along its tangent
    /// `θ₀ = θ_s + x/r`.
    pub fn frame_at(&self, x_m: f64) -> LocalFrame {
        let (xc, yc) = self.centre();
        let r = self.radius_m;
        let theta0 = self.start_heading_rad + x_m / r;
        let (s, c) = theta0.sin_cos();
        LocalFrame { origin_x_m: xc + r * s, origin_y_m: yc - r * c, heading_rad: theta0 }
    }

    /// Inverse of [`CurvePath::to_local`]: the global pose of a local pose,
    /// eq. 4.3 in the frame at the foot point.
    pub fn to_global(&self, local: LocalPose) -> Pose {
        self.frame_at(local.x_m).to_global(LocalPose { x_m: 0.0, ..local })
    }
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

    /// Eq. 4.3 in the segment's frame (see [`LinePath::to_global`] and
    /// [`CurvePath::to_global`]).
    pub fn to_global(&self, local: LocalPose) -> Pose {
        match self {
            PathSegment::Line(l) => l.to_global(local),
            PathSegment::Curve(c) => c.to_global(local),
        }
    }

    /// Direction of travel along the segment.
    pub fn direction(&self) -> Direction {
        match self {
            PathSegment::Line(l) => l.direction,
            PathSegment::Curve(c) => c.direction,
        }
    }

    /// Length of the path travelled along the segment: a line's length, a
    /// curve's `|r|·angle`.
    pub fn length_m(&self) -> f64 {
        match self {
            PathSegment::Line(l) => l.length_m,
            PathSegment::Curve(c) => c.radius_m.abs() * c.angle_rad,
        }
    }

    /// The point of the path `distance_m` along it from the start, in the
    /// direction of travel (`local x = d_n·s`, `y = 0`), with the vehicle
    /// heading of the local frame there. `s = 0` is the start and
    /// `s = length_m()` the end; `s` is not clamped.
    pub fn point_at(&self, distance_m: f64) -> Pose {
        self.point_at_offset(distance_m, 0.0)
    }

    /// [`PathSegment::point_at`] displaced `right_m` to the right of the
    /// path (local `+y`; the LF distance offset of §7.3.1).
    pub fn point_at_offset(&self, distance_m: f64, right_m: f64) -> Pose {
        let x_m = self.direction().sign() * distance_m;
        self.to_global(LocalPose { x_m, y_m: right_m, heading_rad: 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn near(a: Pose, x_m: f64, y_m: f64) -> bool {
        (a.x_m - x_m).abs() < 1e-12 && (a.y_m - y_m).abs() < 1e-12
    }

    #[test]
    fn point_at_the_ends_of_a_line() {
        for direction in [Direction::Forward, Direction::Reverse] {
            let line = LinePath {
                start_x_m: 1.0,
                start_y_m: -2.0,
                heading_rad: 0.3,
                length_m: 2.5,
                direction,
            };
            let seg = PathSegment::Line(line);
            assert!(near(seg.point_at(0.0), 1.0, -2.0));
            let d = direction.sign() * 2.5;
            let (x, y) = (1.0 + d * 0.3f64.cos(), -2.0 + d * 0.3f64.sin());
            assert!(near(seg.point_at(seg.length_m()), x, y), "{direction:?}");
            assert_eq!(line.end(), (seg.point_at(2.5).x_m, seg.point_at(2.5).y_m));
            assert!((seg.point_at(1.0).heading_rad - 0.3).abs() < 1e-12);
            // Offset to the right of θ₀: (−sin θ₀, cos θ₀).
            let off = seg.point_at_offset(0.0, 0.1);
            assert!(near(off, 1.0 - 0.1 * 0.3f64.sin(), -2.0 + 0.1 * 0.3f64.cos()));
        }
    }

    #[test]
    fn point_at_the_ends_of_a_curve() {
        // The thesis' example (DESIGN.md): from (2, 0) heading 0, a right
        // turn of r = 0.9 through 90° ends at (2.9, 0.9) heading 90°.
        let curve = CurvePath {
            start_x_m: 2.0,
            start_y_m: 0.0,
            start_heading_rad: 0.0,
            radius_m: 0.9,
            angle_rad: FRAC_PI_2,
            direction: Direction::Forward,
        };
        let seg = PathSegment::Curve(curve);
        assert!(near(seg.point_at(0.0), 2.0, 0.0));
        let end = seg.point_at(seg.length_m());
        assert!(near(end, 2.9, 0.9), "{end:?}");
        assert!((end.heading_rad - curve.end_heading_rad()).abs() < 1e-12);
        // Every point is r from the centre, and the local frame there
        // gives it back at local (d_n·s, 0).
        for k in 0..=10 {
            let s = seg.length_m() * f64::from(k) / 10.0;
            let p = seg.point_at(s);
            assert!(((p.x_m - 2.0).hypot(p.y_m - 0.9) - 0.9).abs() < 1e-12);
            let back = curve.to_local(p, s / 0.9).unwrap();
            assert!((back.local.x_m - s).abs() < 1e-9 && back.local.y_m.abs() < 1e-12);
        }
        // Reversed along a left-hand radius: the same arc driven backwards
        // ends where eqs. 5.26/5.27 put it.
        let rev = CurvePath { radius_m: -0.9, direction: Direction::Reverse, ..curve };
        let seg = PathSegment::Curve(rev);
        let (xc, yc) = rev.centre();
        let end = seg.point_at(seg.length_m());
        assert!(((end.x_m - xc).hypot(end.y_m - yc) - 0.9).abs() < 1e-12);
        assert!((end.heading_rad - rev.end_heading_rad()).abs() < 1e-12);
    }

    #[test]
    fn line_frame_is_eq_4_3() {
        let line = LinePath {
            start_x_m: 1.0,
            start_y_m: 2.0,
            heading_rad: 1.0,
            length_m: 3.0,
            direction: Direction::Forward,
        };
        let local = LocalPose { x_m: 0.7, y_m: -0.2, heading_rad: 0.1 };
        assert_eq!(line.to_global(local), line.frame().to_global(local));
        let back = line.to_local(line.to_global(local)).unwrap();
        assert!((back.local.x_m - 0.7).abs() < 1e-12 && (back.remaining_m - 2.3).abs() < 1e-12);
    }
}
