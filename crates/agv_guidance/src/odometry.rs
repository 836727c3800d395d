//! Odometry (thesis §4.4.1, §5.6 eqs. 5.1–5.19, §6.11): encoder counter
//! differencing and the constant-radius arc pose update per control
//! interval.
//!
//! # Model
//!
//! Over one interval the left and right wheels travel `Δd₁ = k₁ n₁` and
//! `Δd₂ = k₂ n₂` (eqs. 5.2, 5.3; the thesis has one `k_dr` for both, the
//! calibrated configuration one per wheel: `k₁ = k_dr·2/(E_d + 1)`,
//! `k₂ = k_dr·2E_d/(E_d + 1)`, Borenstein & Feng 1996, see
//! `agv_types::config::Geometry`). The heading changes by
//! `Δθ = (Δd₁ − Δd₂) / W_b` with the effective wheelbase `W_b·E_b` (eq. 5.4: more travel on the left turns the vehicle
//! right, i.e. θ grows, in the clockwise convention of `agv_types`) and the
//! reference point moves along an arc of radius `r = d̄ / Δθ` (eqs. 5.5–5.7),
//! `d̄ = (Δd₁ + Δd₂)/2`; when `n₁ == n₂` the path is a straight line (§4.4.1).
//!
//! [`advance`] / [`advance_by_distances`] use the clean vector form of that
//! arc, integrated exactly:
//!
//! ```text
//! Δ(X, Y) = d̄ · sinc(Δθ/2) · (cos(θ + Δθ/2), sin(θ + Δθ/2)),  sinc x = sin x / x
//! ```
//!
//! which equals `r sinΔθ (cos θ, sin θ) + r (1 − cos Δθ) (−sin θ, cos θ)`
//! (eqs. 5.14–5.16 with signed `r`, `Δθ`), reduces to `d̄ (cos θ, sin θ)` when
//! `Δθ = 0` (the thesis' straight case, exactly: `sinc 0 = 1`), and has no
//! `r → ∞` cancellation for tiny turns. All quantities are signed: reverse
//! travel has negative counts, a wheel turning backwards in a tight turn a
//! negative count.
//!
//! [`advance_eq_5_19`] is the thesis' own sign-variable form (eqs. 5.10–5.13,
//! 5.17–5.19) kept as a reference; the tests prove it equal to [`advance`].
//!
//! # Invariants
//!
//! * Pure, total functions: non-finite or out-of-range input yields an
//!   [`OdometryError`], never a panic and never a partly updated pose.
//! * Output headings lie in `[0, 2π)`.

use agv_types::angle::wrap_two_pi;
use agv_types::config::Geometry;
use agv_types::{Direction, EncoderSample, Pose};

/// Why an odometric update was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdometryError {
    /// An input quantity was NaN or infinite.
    #[error("odometry input `{what}` is not finite ({value})")]
    NonFinite { what: &'static str, value: f64 },
    /// A geometric constant was zero, negative or non-finite.
    #[error("odometry constant `{what}` must be finite and positive, got {value}")]
    BadConstant { what: &'static str, value: f64 },
    /// The encoder counter width is outside 1..=32 bits.
    #[error("encoder counter width must lie in 1..=32 bits, got {bits}")]
    CounterBits { bits: u32 },
    /// A latched counter value does not fit the configured counter width.
    #[error("encoder counter value {value} does not fit in {bits} bits")]
    CounterOutOfRange { value: u32, bits: u32 },
}

/// Largest count magnitude per interval that [`counts_delta`] recovers
/// unambiguously for a `bits`-wide counter: `2^(bits−1) − 1` (a true
/// count of `−2^(bits−1)` is also recovered; `+2^(bits−1)` and anything
/// larger in magnitude aliases). For the default 16-bit counters that is
/// 32767 counts ≈ 207 m per interval, far beyond the vehicle's 0.5 m/s.
pub fn max_unambiguous_counts(bits: u32) -> Result<u32, OdometryError> {
    check_bits(bits)?;
    Ok((1u32 << (bits - 1)) - 1)
}

fn check_bits(bits: u32) -> Result<(), OdometryError> {
    if (1..=32).contains(&bits) { Ok(()) } else { Err(OdometryError::CounterBits { bits }) }
}

/// Signed difference `cur − prev` of one `bits`-wide wrapping counter,
/// taken modulo `2^bits` and mapped into `[−2^(bits−1), 2^(bits−1))`.
fn wrapped_difference(prev: u32, cur: u32, bits: u32) -> Result<i32, OdometryError> {
    check_bits(bits)?;
    let modulus = 1u64 << bits;
    for value in [prev, cur] {
        if u64::from(value) >= modulus {
            return Err(OdometryError::CounterOutOfRange { value, bits });
        }
    }
    let diff = (u64::from(cur) + modulus - u64::from(prev)) % modulus;
    let half = modulus / 2;
    let signed = if diff >= half { diff as i64 - modulus as i64 } else { diff as i64 };
    // |signed| ≤ 2^31 and the top value is −2^31, so this always fits.
    i32::try_from(signed).map_err(|_| OdometryError::CounterBits { bits })
}

/// Incremental counts `(n₁, n₂)` = (left, right) between two latched
/// encoder samples (5.1; 6.11 *odom* reads them every interval), from the
/// wrapping `bits`-wide cumulative counters. See
/// [`max_unambiguous_counts`] for the largest motion it can disambiguate.
pub fn counts_delta(
    prev: &EncoderSample,
    cur: &EncoderSample,
    bits: u32,
) -> Result<(i32, i32), OdometryError> {
    Ok((
        wrapped_difference(prev.left_counter, cur.left_counter, bits)?,
        wrapped_difference(prev.right_counter, cur.right_counter, bits)?,
    ))
}

/// `sin x / x`, with its Taylor series near 0 (exact `1` at `x = 0`).
pub fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        let x2 = x * x;
        1.0 - x2 / 6.0 + x2 * x2 / 120.0
    } else {
        x.sin() / x
    }
}

fn finite(what: &'static str, value: f64) -> Result<f64, OdometryError> {
    if value.is_finite() { Ok(value) } else { Err(OdometryError::NonFinite { what, value }) }
}

fn positive(what: &'static str, value: f64) -> Result<f64, OdometryError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(OdometryError::BadConstant { what, value })
    }
}

fn check_pose(pose: Pose) -> Result<(), OdometryError> {
    finite("pose.x_m", pose.x_m)?;
    finite("pose.y_m", pose.y_m)?;
    finite("pose.heading_rad", pose.heading_rad)?;
    Ok(())
}

/// Heading change of eq. 5.4 from wheel distances: `(Δd₁ − Δd₂) / W_b`.
pub fn heading_change_rad(d1_m: f64, d2_m: f64, wheelbase_m: f64) -> f64 {
    (d1_m - d2_m) / wheelbase_m
}

/// Position increment `(ΔX, ΔY)` of the arc model (eqs. 5.5–5.16, clean vector
/// form, see the module docs) from start heading `heading_rad` and signed
/// wheel distances. Inputs are assumed finite (callers check).
pub fn arc_increment_m(heading_rad: f64, d1_m: f64, d2_m: f64, wheelbase_m: f64) -> (f64, f64) {
    let half_turn = 0.5 * heading_change_rad(d1_m, d2_m, wheelbase_m);
    let chord_m = 0.5 * (d1_m + d2_m) * sinc(half_turn);
    let (s, c) = (heading_rad + half_turn).sin_cos();
    (chord_m * c, chord_m * s)
}

/// Pose after the wheels travel the signed distances `d1_m` (left) and
/// `d2_m` (right), arc model (eqs. 5.4–5.16). Errors on non-finite input or a
/// non-positive wheelbase; the heading of the result is in `[0, 2π)`.
pub fn advance_by_distances(
    pose: Pose,
    d1_m: f64,
    d2_m: f64,
    wheelbase_m: f64,
) -> Result<Pose, OdometryError> {
    check_pose(pose)?;
    finite("d1_m", d1_m)?;
    finite("d2_m", d2_m)?;
    positive("wheelbase_m", wheelbase_m)?;
    let (dx, dy) = arc_increment_m(pose.heading_rad, d1_m, d2_m, wheelbase_m);
    Ok(Pose {
        x_m: pose.x_m + dx,
        y_m: pose.y_m + dy,
        heading_rad: wrap_two_pi(pose.heading_rad + heading_change_rad(d1_m, d2_m, wheelbase_m)),
    })
}

/// Signed wheel distances `(Δd₁, Δd₂)` of counts `n1` (left), `n2`
/// (right), eq. 5.2 with each wheel's calibrated distance per count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelTravel {
    pub left_m: f64,
    pub right_m: f64,
}

/// [`WheelTravel`] of signed counts, `Δd = k n` per wheel (eq. 5.2;
/// `k_dr` for both at the default `E_d = 1`). Errors on a non-positive or
/// non-finite distance per count or diameter ratio.
pub fn wheel_travel(n1: i32, n2: i32, geometry: &Geometry) -> Result<WheelTravel, OdometryError> {
    positive("metres_per_count", geometry.metres_per_count)?;
    positive("diameter_ratio", geometry.diameter_ratio)?;
    let k1 = positive("left_metres_per_count", geometry.left_metres_per_count())?;
    let k2 = positive("right_metres_per_count", geometry.right_metres_per_count())?;
    Ok(WheelTravel { left_m: k1 * f64::from(n1), right_m: k2 * f64::from(n2) })
}

/// The effective wheelbase `W_b·E_b` (eq. 5.4), checked finite and
/// positive.
pub fn effective_wheelbase_m(geometry: &Geometry) -> Result<f64, OdometryError> {
    positive("wheelbase_scale", geometry.wheelbase_scale)?;
    positive("wheelbase_m", geometry.effective_wheelbase_m())
}

/// Pose after signed incremental counts `n1` (left) and `n2` (right):
/// `Δd = k n` per wheel (eq. 5.2, [`wheel_travel`]) then
/// [`advance_by_distances`] with the effective wheelbase.
pub fn advance(pose: Pose, n1: i32, n2: i32, geometry: &Geometry) -> Result<Pose, OdometryError> {
    let travel = wheel_travel(n1, n2, geometry)?;
    advance_by_distances(pose, travel.left_m, travel.right_m, effective_wheelbase_m(geometry)?)
}

/// `s_x` of eq. 5.17: +1 in the first and fourth quadrants of θ ∈ [0, 2π),
/// −1 in the second and third. Quadrants are half-open,
/// `[0, π/2), [π/2, π), [π, 3π/2), [3π/2, 2π)`; on a boundary the factor it
/// multiplies, `|cos θ|`, is zero to rounding, so the choice is immaterial.
fn s_x(theta: f64) -> f64 {
    if !(std::f64::consts::FRAC_PI_2..3.0 * std::f64::consts::FRAC_PI_2).contains(&theta) {
        1.0
    } else {
        -1.0
    }
}

/// `s_y` of eq. 5.18: +1 in the first and second quadrants, −1 in the third
/// and fourth.
fn s_y(theta: f64) -> f64 {
    if theta < std::f64::consts::PI { 1.0 } else { -1.0 }
}

/// The thesis' own odometric update, eqs. 5.4, 5.6, 5.10–5.13, 5.17–5.19,
/// with the sign variables `s_x`, `s_y`, `d_n` and the moduli
/// `|sin θ|`, `|cos θ|`. Kept as the reference the tests prove
/// [`advance`] equal to; the estimator uses [`advance`].
///
/// # Reading of `d_n` (our choice, documented)
///
/// In eqs. 5.17–5.19 the direction enters only through `d_n`, so the thesis'
/// `n₁`, `n₂` are counts *in the direction of travel* (positive when both
/// wheels turn the way `d_n` says; the encoders of §3.4.2 count pulses and
/// the direction comes from the command). Signed counts `N` from an
/// up/down counter are therefore `N = d_n n`. With that reading eqs. 5.17–5.19
/// agree with the signed arc model exactly (tests `odometry_forms.rs`); if
/// instead signed counts were fed *and* `d_n = −1`, the along-track term
/// would be flipped twice and a reversing vehicle would move forwards (a
/// test shows this). The third row of the eq. 5.19 matrix prints
/// `θᵢ = θᵢ₋₁ + r d_n Δθ`, which is dimensionally a length; we read it as
/// `θᵢ = θᵢ₋₁ + d_n Δθ`, the only reading consistent with eq. 5.4 in reverse.
pub fn advance_eq_5_19(
    pose: Pose,
    n1_travel: i32,
    n2_travel: i32,
    direction: Direction,
    geometry: &Geometry,
) -> Result<Pose, OdometryError> {
    check_pose(pose)?;
    let k_dr = positive("metres_per_count", geometry.metres_per_count)?;
    let w_b = effective_wheelbase_m(geometry)?;
    let travel = wheel_travel(n1_travel, n2_travel, geometry)?;
    let d_n = direction.sign();
    let theta = wrap_two_pi(pose.heading_rad);
    let (sx, sy) = (s_x(theta), s_y(theta));
    let (abs_sin, abs_cos) = (theta.sin().abs(), theta.cos().abs());
    let n1 = f64::from(n1_travel);
    let n2 = f64::from(n2_travel);

    // The thesis' single k_dr when the wheels are equal (E_d = 1), so that
    // this reference form is the printed one; per-wheel distances else.
    let equal_wheels = geometry.diameter_ratio == 1.0;
    let straight =
        if equal_wheels { n1_travel == n2_travel } else { travel.left_m == travel.right_m };
    let (dx, dy, dtheta) = if straight {
        // Straight line (§4.4.1, §6.11): resolve the distance along θ.
        let d = if equal_wheels { k_dr * n1 } else { travel.left_m };
        (d_n * sx * d * abs_cos, d_n * sy * d * abs_sin, 0.0)
    } else {
        let (d_diff, d_sum) = if equal_wheels {
            (k_dr * (n1 - n2), k_dr * (n1 + n2))
        } else {
            // Distances in the direction of travel, as the counts are.
            (travel.left_m - travel.right_m, travel.left_m + travel.right_m)
        };
        let dtheta = d_diff / w_b; // eq. 5.4
        let r = d_sum / (2.0 * dtheta); // eq. 5.6
        let (sin_dt, one_minus_cos) = (dtheta.sin(), 1.0 - dtheta.cos());
        let dx1 = r * sin_dt * abs_cos; // eq. 5.10
        let dy1 = r * sin_dt * abs_sin; // eq. 5.11
        let dx2 = r * one_minus_cos * abs_sin; // eq. 5.12
        let dy2 = r * one_minus_cos * abs_cos; // eq. 5.13
        let dx = (d_n * sx) * (dx1 - (d_n * sx * sy) * dx2); // eq. 5.17
        let dy = (d_n * sy) * (dy1 + (d_n * sx * sy) * dy2); // eq. 5.18
        (dx, dy, dtheta)
    };
    Ok(Pose {
        x_m: pose.x_m + dx,
        y_m: pose.y_m + dy,
        heading_rad: wrap_two_pi(theta + d_n * dtheta), // eq. 5.19, third row
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(l: u32, r: u32) -> EncoderSample {
        EncoderSample { stamp_ns: 0, left_counter: l, right_counter: r }
    }

    #[test]
    fn wrapped_difference_edges() {
        assert_eq!(counts_delta(&sample(65_530, 3), &sample(4, 65_533), 16).unwrap(), (10, -6));
        assert_eq!(max_unambiguous_counts(16).unwrap(), 32_767);
        assert_eq!(
            counts_delta(&sample(0, 0), &sample(32_767, 32_768), 16).unwrap(),
            (32_767, -32_768)
        );
        assert_eq!(counts_delta(&sample(5, u32::MAX), &sample(2, 1), 32).unwrap(), (-3, 2));
        assert_eq!(
            counts_delta(&sample(70_000, 0), &sample(0, 0), 16),
            Err(OdometryError::CounterOutOfRange { value: 70_000, bits: 16 })
        );
        assert_eq!(
            counts_delta(&sample(0, 0), &sample(0, 0), 0),
            Err(OdometryError::CounterBits { bits: 0 })
        );
        assert_eq!(
            counts_delta(&sample(0, 0), &sample(0, 0), 33),
            Err(OdometryError::CounterBits { bits: 33 })
        );
    }

    #[test]
    fn sinc_is_continuous_at_the_series_switch() {
        assert_eq!(sinc(0.0), 1.0);
        let x = 1e-4;
        assert!((sinc(x * (1.0 - 1e-12)) - x.sin() / x).abs() < 1e-15);
    }

    fn calibrated(diameter_ratio: f64, wheelbase_scale: f64) -> Geometry {
        Geometry { diameter_ratio, wheelbase_scale, ..Geometry::default() }
    }

    #[test]
    fn unequal_wheels_curve_a_straight_count_run_by_the_analytic_amount() {
        // Equal counts on both wheels with E_d = D_R/D_L > 1: the right
        // wheel travels further, so the vehicle turns left (θ falls) on a
        // circle of radius d̄/Δθ per interval (eq. 5.4, 5.6).
        for e_d in [1.004, 0.995] {
            let g = calibrated(e_d, 1.0);
            let (n, intervals) = (30, 200);
            let mut pose = Pose::new(0.0, 0.0, 0.0);
            for _ in 0..intervals {
                pose = advance(pose, n, n, &g).unwrap();
            }
            let k = g.metres_per_count;
            let (k1, k2) = (k * 2.0 / (e_d + 1.0), k * 2.0 * e_d / (e_d + 1.0));
            let turn = f64::from(intervals) * f64::from(n) * (k1 - k2) / g.wheelbase_m;
            let travelled = f64::from(intervals) * f64::from(n) * k;
            let radius = travelled / turn;
            let heading = agv_types::angle::angle_diff(pose.heading_rad, 0.0);
            assert!((heading - turn).abs() < 1e-12, "{heading} vs {turn}");
            assert!((pose.x_m - radius * turn.sin()).abs() < 1e-9);
            assert!((pose.y_m - radius * (1.0 - turn.cos())).abs() < 1e-9);
            assert!(turn.signum() == (1.0 - e_d).signum() && turn.abs() > 0.01);
            // The thesis' own form agrees.
            let p =
                advance_eq_5_19(Pose::new(0.0, 0.0, 0.3), n, n, Direction::Forward, &g).unwrap();
            let q = advance(Pose::new(0.0, 0.0, 0.3), n, n, &g).unwrap();
            assert!((p.x_m - q.x_m).abs() < 1e-12 && (p.y_m - q.y_m).abs() < 1e-12);
            assert!((p.heading_rad - q.heading_rad).abs() < 1e-12);
        }
    }

    #[test]
    fn the_wheelbase_scale_divides_the_heading_change_exactly() {
        let base = Geometry::default();
        let start = Pose::new(1.0, 2.0, 0.5);
        for (n1, n2) in [(12, 4), (-3, 9), (40, -40)] {
            let plain = advance(start, n1, n2, &base).unwrap();
            for e_b in [0.98, 1.03] {
                let p = advance(start, n1, n2, &calibrated(1.0, e_b)).unwrap();
                let k = base.metres_per_count;
                let expect = k * f64::from(n1 - n2) / (base.wheelbase_m * e_b);
                let got = agv_types::angle::angle_diff(p.heading_rad, start.heading_rad);
                assert!((got - expect).abs() < 1e-14, "{got} vs {expect}");
                let plain_turn = agv_types::angle::angle_diff(plain.heading_rad, start.heading_rad);
                assert!((got * e_b - plain_turn).abs() < 1e-14);
            }
        }
        // Defaults: identical to the nominal constants bit for bit.
        let n = advance(start, 7, 5, &base).unwrap();
        let k = base.metres_per_count;
        let d = advance_by_distances(start, k * 7.0, k * 5.0, base.wheelbase_m).unwrap();
        assert_eq!(n, d);
    }

    #[test]
    fn bad_calibration_factors_are_refused() {
        for g in [calibrated(f64::NAN, 1.0), calibrated(1.0, 0.0), calibrated(-1.0, 1.0)] {
            assert!(matches!(
                advance(Pose::new(0.0, 0.0, 0.0), 1, 1, &g),
                Err(OdometryError::BadConstant { .. })
            ));
        }
    }
}
