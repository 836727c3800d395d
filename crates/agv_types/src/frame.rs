//! Global pose and the path-dependent local frame (thesis §4.3, §5.7).
//!
//! See the crate docs for the sign conventions. `LocalFrame::to_global` is
//! eq. 4.3, the one place it is coded (sensor placement and the path
//! segments of [`crate::geometry`] call it); `LocalFrame::to_local` is its
//! inverse (eqs. 5.20–5.21).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::angle::{wrap_pi, wrap_two_pi};

/// A pose in the global frame. `heading_rad` is kept in `[0, 2π)` by
/// the functions that produce poses.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
}

impl Pose {
    pub const fn new(x_m: f64, y_m: f64, heading_rad: f64) -> Self {
        Self { x_m, y_m, heading_rad }
    }

    /// Unit vector of the direction of travel, `(cos θ, sin θ)`.
    pub fn direction(&self) -> (f64, f64) {
        (self.heading_rad.cos(), self.heading_rad.sin())
    }

    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.heading_rad.is_finite()
    }
}

/// A pose in a path-dependent local frame: `x` along the path, `y` to the
/// right of it, `heading_rad` = θ' relative to the path, in `(−π, π]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct LocalPose {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
}

/// A straight local frame: origin `(X₀, Y₀)` and orientation `θ₀`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct LocalFrame {
    pub origin_x_m: f64,
    pub origin_y_m: f64,
    pub heading_rad: f64,
}

impl LocalFrame {
    /// A frame at `pose`: origin at its position, oriented along its
    /// heading (the vehicle frame of [`crate::geometry::SensorMount`]).
    pub const fn at(pose: Pose) -> Self {
        Self { origin_x_m: pose.x_m, origin_y_m: pose.y_m, heading_rad: pose.heading_rad }
    }

    /// Eq. 4.3: `[X Y θ] = [X₀ Y₀ θ₀] + R(θ₀) [x y θ']`.
    pub fn to_global(&self, local: LocalPose) -> Pose {
        self.to_global_rotated(self.heading_rad.sin_cos(), local)
    }

    /// Eq. 4.3 with `(sin θ₀, cos θ₀)` evaluated by the caller (the
    /// simulator's truth geometry evaluates them with `libm`, see
    /// [`crate::geometry`]).
    pub(crate) fn to_global_rotated(self, (s, c): (f64, f64), local: LocalPose) -> Pose {
        Pose {
            x_m: self.origin_x_m + c * local.x_m - s * local.y_m,
            y_m: self.origin_y_m + s * local.x_m + c * local.y_m,
            heading_rad: wrap_two_pi(self.heading_rad + local.heading_rad),
        }
    }

    /// Inverse of equation 4.3.
    pub fn to_local(&self, pose: Pose) -> LocalPose {
        let (s, c) = self.heading_rad.sin_cos();
        let dx = pose.x_m - self.origin_x_m;
        let dy = pose.y_m - self.origin_y_m;
        LocalPose {
            x_m: c * dx + s * dy,
            y_m: -s * dx + c * dy,
            heading_rad: wrap_pi(pose.heading_rad - self.heading_rad),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn right_of_path_is_positive_y() {
        // Travelling along +X, the right (clockwise side) is +Y.
        let f = LocalFrame { origin_x_m: 0.0, origin_y_m: 0.0, heading_rad: 0.0 };
        let l = f.to_local(Pose::new(1.0, 0.5, 0.0));
        assert!((l.y_m - 0.5).abs() < 1e-12);
        // Travelling along +Y (heading 90°), the right is −X.
        let f = LocalFrame { heading_rad: std::f64::consts::FRAC_PI_2, ..f };
        let l = f.to_local(Pose::new(-0.5, 1.0, std::f64::consts::FRAC_PI_2));
        assert!((l.y_m - 0.5).abs() < 1e-12 && (l.x_m - 1.0).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn round_trip(x0 in -50.0..50.0f64, y0 in -50.0..50.0f64, t0 in 0.0..std::f64::consts::TAU,
                      x in -10.0..10.0f64, y in -10.0..10.0f64, t in -3.1..3.1f64) {
            let f = LocalFrame { origin_x_m: x0, origin_y_m: y0, heading_rad: t0 };
            let l = LocalPose { x_m: x, y_m: y, heading_rad: t };
            let back = f.to_local(f.to_global(l));
            prop_assert!((back.x_m - x).abs() < 1e-9);
            prop_assert!((back.y_m - y).abs() < 1e-9);
            prop_assert!((back.heading_rad - t).abs() < 1e-9);
        }
    }
}
