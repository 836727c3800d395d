//! Angle helpers. Invariant: every function here is total on finite input
//! and returns finite output for finite input.

use std::f64::consts::{PI, TAU};

/// Wrap an angle into `[0, 2π)`.
pub fn wrap_two_pi(angle_rad: f64) -> f64 {
    let a = angle_rad.rem_euclid(TAU);
    // rem_euclid can return exactly TAU for tiny negative inputs.
    if a >= TAU { 0.0 } else { a }
}

/// Wrap an angle into `(−π, π]`.
pub fn wrap_pi(angle_rad: f64) -> f64 {
    let a = wrap_two_pi(angle_rad);
    if a > PI { a - TAU } else { a }
}

/// Signed smallest difference `a − b`, in `(−π, π]`.
pub fn angle_diff(a_rad: f64, b_rad: f64) -> f64 {
    wrap_pi(a_rad - b_rad)
}

/// Degrees to radians.
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}

/// Radians to degrees.
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps() {
        assert!((wrap_two_pi(-0.1) - (TAU - 0.1)).abs() < 1e-12);
        assert_eq!(wrap_two_pi(TAU), 0.0);
        assert!(wrap_two_pi(-1e-300) < TAU);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_pi(PI) - PI).abs() < 1e-12);
        assert!((angle_diff(0.1, TAU - 0.1) - 0.2).abs() < 1e-12);
    }
}
