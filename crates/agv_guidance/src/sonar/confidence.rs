//! Confidence intervals on the ultrasonic position measurement (§8.9,
//! eqs. 8.21–8.26).
//!
//! Each sensor's regression line (§8.5) predicts its end point `ŷ_kn` at
//! `x_n`. With Gaussian residuals of variance σ², estimated from the
//! residuals on `n − 2` degrees of freedom,
//!
//! * `s.d.(ŷ_kn) = σ √(1/n + (x_n − x̄)²/Sxx)` (eq. 8.21),
//! * `δŷ_kn = t(n − 2, 1 − α/2) · s.d.(ŷ_kn)` (eq. 8.22) with α = 0.025, i.e.
//!   a 97.5 % two-sided interval: the quantile is `t(n − 2, 0.9875)`,
//! * the true distance lies in `ŷ_kn ± δŷ_kn` with 97.5 % confidence (eq. 8.23).
//!
//! The two sensors are independent, so both lie in their intervals with
//! probability 0.975² ≈ 0.95, and the (y, θ') computed from any pair of
//! distances in the two intervals (eqs. 4.1, 4.2) bounds the true (y, θ')
//! with (at least) that confidence (eqs. 8.24–8.26). `δθ'` is the thesis'
//! small-angle eq. 8.25; `δy` (eq. 8.26) is taken, as §8.9 says, from the
//! minimum and maximum end points put through eqs. 4.1 and 4.2: the largest
//! deviation of y over the four corner combinations (y is monotone in
//! each distance for |θ'| < 90°, so the corners bound the whole box). The
//! exact corner ranges of both coordinates are reported as well.
//!
//! σ comes from one of two places ([`IntervalSigma`], §8.9 is
//! inconsistent about it):
//!
//! * `residual` — the residual estimate `s² = RSS/(n − 2)`, as the n − 2
//!   degrees of freedom of eq. 8.22 imply ([`LineStats::end_point_half_width_m`]);
//! * `characterisation` (default) — the σ of a filtered *static* reading
//!   (Table 4.2, §4.6.3), as §8.9's text requires ("variance roughly equal
//!   to that of measurements made by a static sensor"), with eq. 8.21's
//!   factor inflated for the filter's serial correlation
//!   ([`characterised_half_width_m`], [`ar1_inflation`]).
//!
//! Why the inflation: the readings behind a line are outputs of the
//! recursive filter of §8.2, `f_k = (1 − α) f_{k−1} + α r_k`, an AR(1)
//! sequence with coefficient φ = 1 − α. The variance of a least-squares
//! prediction from n such readings is `k(n, φ)` times the
//! independent-reading value ([`ar1_inflation`]: exact for equally
//! spaced readings; towards `(1 + φ)/(1 − φ) = 9` for α = 0.2 and many
//! readings). Eq. 8.21 with the static σ alone would claim intervals too
//! narrow; the residual σ is narrower still, because correlated readings
//! scatter little about their own line. `agvtool validate` measures both.
//!
//! Why this σ is the right one for the default: the claim of eq. 8.23 is
//! about the *error* of ŷ_kn, which for a line through filtered readings
//! is the OLS combination of their errors. With the readings' systematic
//! parts removed — the characterised offsets (§8.8) and the filter's lag
//! (eq. 8.10, [`super::lag`]) — what remains is (i) the filtered static
//! noise, whose σ Table 4.2 gives directly (it is the σ of *filtered*
//! readings, §4.6.3) and whose serial correlation the filter fixes
//! (`φ = 1 − α`), so `σ² k(n, φ) (1/n + (x_n − x̄)²/Sxx)` is its exact
//! variance; and (ii) model error that the static test cannot show
//! (surface curvature, split echoes near notch edges, §8.4, §8.9), which
//! the residual variance estimates. Both are independent, so their
//! variances add; the quantile is normal because (i) is known and (ii) is
//! small. Against simulator truth (100 seeds each of the §8.10.1 and
//! §8.10.3 scenarios, whose readings reproduce Table 4.2 after the filter)
//! the end points cover 97.1 % [96.9, 97.3] and 97.3 % [97.1, 97.5]
//! against the nominal 97.5 %; without the lag compensation §8.10.3 gave
//! 91.5 %. The remaining shortfall is not Gaussian noise but a heavy
//! tail of single large errors (up to ~2 cm, near notch edges: split
//! echoes the in-notch refusal of §8.6 does not all catch); in §8.10.3 the
//! rear sensors cover a little above nominal (the residual term re-counts
//! some of (i)) and the front sensors below.

use agv_types::calibration::SonarCharacterisation;
use agv_types::config::Geometry;
use statrs::distribution::{ContinuousCDF, Normal, StudentsT};

use super::offset::{PositionError, position_from_ranges};

/// The statistics of one sensor's least-squares line (§8.5, eqs. 8.14, 8.15)
/// needed for its end-point interval. Lengths in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineStats {
    /// Number of points in the fit.
    pub n: usize,
    /// `x_n`, the predictor (local x) of the end point.
    pub x_end_m: f64,
    /// `x̄`, mean predictor.
    pub x_mean_m: f64,
    /// `Sxx = Σ (x_i − x̄)²`.
    pub sxx_m2: f64,
    /// Residual sum of squares `Σ (y_i − ŷ_i)²`.
    pub residual_ss_m2: f64,
}

impl From<&super::regression::LineFit> for LineStats {
    /// The one conversion from a fitted line to its interval statistics.
    fn from(line: &super::regression::LineFit) -> Self {
        LineStats {
            n: line.n,
            x_end_m: line.x_last_m,
            x_mean_m: line.mean_x_m,
            sxx_m2: line.sxx_m2,
            residual_ss_m2: line.rss_m2,
        }
    }
}

/// Why an interval cannot be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ConfidenceError {
    #[error("{n} points leave no degrees of freedom for σ (need n > 2)")]
    TooFewPoints { n: usize },
    #[error("the predictor has no spread (Sxx = {sxx_m2})")]
    NoSpread { sxx_m2: f64 },
    #[error("{field} is not finite")]
    NonFinite { field: &'static str },
    #[error("{field} is negative ({value})")]
    Negative { field: &'static str, value: f64 },
    #[error("degrees of freedom {dof} must be at least 1")]
    BadDegreesOfFreedom { dof: f64 },
    #[error("confidence or probability {confidence} must lie within [1e-9, 1 − 1e-9]")]
    BadConfidence { confidence: f64 },
    #[error(
        "the characterisation has no σ at distance {distance_m} m, incidence {incidence_rad} rad"
    )]
    OutsideCharacterisation { distance_m: f64, incidence_rad: f64 },
    #[error("filter constant α = {alpha} must lie in (0, 1]")]
    BadFilterAlpha { alpha: f64 },
    #[error(transparent)]
    Position(#[from] PositionError),
}

fn finite(field: &'static str, value: f64) -> Result<f64, ConfidenceError> {
    if value.is_finite() { Ok(value) } else { Err(ConfidenceError::NonFinite { field }) }
}

/// Above this many degrees of freedom the normal quantile is used: t
/// differs from it by under 3e-5 there, and statrs' t inverse loses
/// accuracy (1.8266 for t(1e7, 0.975)) and stops returning (1e9) beyond.
const NORMAL_ABOVE_DOF: f64 = 1e5;

/// Probabilities closer to 0 or 1 than this are refused: statrs' inverse
/// panics inside its incomplete beta function for p = 1e-300.
const MIN_TAIL: f64 = 1e-9;

/// Quantile `t(dof, p)` of Student's t distribution for
/// `1e-9 ≤ p ≤ 1 − 1e-9` and `dof ≥ 1` (a regression has `n − 2 ≥ 1`).
pub fn t_quantile(p: f64, dof: f64) -> Result<f64, ConfidenceError> {
    if !(MIN_TAIL..=1.0 - MIN_TAIL).contains(&p) {
        return Err(ConfidenceError::BadConfidence { confidence: p });
    }
    if !(dof.is_finite() && dof >= 1.0) {
        return Err(ConfidenceError::BadDegreesOfFreedom { dof });
    }
    if dof > NORMAL_ABOVE_DOF {
        let z = Normal::new(0.0, 1.0).map_err(|_| ConfidenceError::BadDegreesOfFreedom { dof })?;
        return Ok(z.inverse_cdf(p));
    }
    let t =
        StudentsT::new(0.0, 1.0, dof).map_err(|_| ConfidenceError::BadDegreesOfFreedom { dof })?;
    Ok(t.inverse_cdf(p))
}

impl LineStats {
    fn check(&self) -> Result<(), ConfidenceError> {
        if self.n <= 2 {
            return Err(ConfidenceError::TooFewPoints { n: self.n });
        }
        finite("x_end_m", self.x_end_m)?;
        finite("x_mean_m", self.x_mean_m)?;
        let sxx = finite("sxx_m2", self.sxx_m2)?;
        let rss = finite("residual_ss_m2", self.residual_ss_m2)?;
        if sxx <= 0.0 {
            return Err(ConfidenceError::NoSpread { sxx_m2: sxx });
        }
        if rss < 0.0 {
            return Err(ConfidenceError::Negative { field: "residual_ss_m2", value: rss });
        }
        Ok(())
    }

    /// Degrees of freedom of σ, `n − 2`.
    pub fn dof(&self) -> f64 {
        self.n.saturating_sub(2) as f64
    }

    /// `s`, the residual standard deviation `√(RSS/(n − 2))`.
    pub fn residual_sd_m(&self) -> Result<f64, ConfidenceError> {
        self.check()?;
        Ok((self.residual_ss_m2 / self.dof()).sqrt())
    }

    /// `s.d.(ŷ_kn)` of eq. 8.21.
    pub fn end_point_sd_m(&self) -> Result<f64, ConfidenceError> {
        let s = self.residual_sd_m()?;
        let dx = self.x_end_m - self.x_mean_m;
        Ok(s * (1.0 / self.n as f64 + dx * dx / self.sxx_m2).sqrt())
    }

    /// Half-width `δŷ_kn` of the two-sided interval of the given
    /// confidence on the end point (eq. 8.22; §8.9 uses 0.975).
    pub fn end_point_half_width_m(&self, confidence: f64) -> Result<f64, ConfidenceError> {
        if !(confidence > 0.0 && confidence < 1.0) {
            return Err(ConfidenceError::BadConfidence { confidence });
        }
        let sd = self.end_point_sd_m()?;
        let alpha = 1.0 - confidence;
        Ok(t_quantile(1.0 - alpha / 2.0, self.dof())? * sd)
    }
}

/// How much serial correlation inflates the variance of a least-squares
/// end-point prediction: `Var(ŷ_n)` for readings with AR(1) errors of
/// coefficient φ (the recursive filter of §8.2 makes `φ = 1 − α`) over the
/// variance for independent errors, for `n` readings equally spaced in x
/// (one per 10 ms transmit at constant speed) and the prediction at the
/// last one: `Σ_ij w_i w_j φ^|i−j| / Σ_i w_i²` with the OLS weights
/// `w_i = 1/n + (x_n − x̄)(x_i − x̄)/Sxx`. Exact for those assumptions;
/// it grows from 1 (φ = 0) towards `(1 + φ)/(1 − φ)` for `n` well above
/// the correlation length.
pub fn ar1_inflation(n: usize, phi: f64) -> f64 {
    if n < 2 || !(0.0..1.0).contains(&phi) {
        return 1.0;
    }
    let nf = n as f64;
    let mean = (nf - 1.0) / 2.0;
    let sxx = nf * (nf * nf - 1.0) / 12.0;
    let w: Vec<f64> =
        (0..n).map(|i| 1.0 / nf + (nf - 1.0 - mean) * (i as f64 - mean) / sxx).collect();
    let independent: f64 = w.iter().map(|x| x * x).sum();
    let mut correlated = 0.0;
    for (i, wi) in w.iter().enumerate() {
        for (j, wj) in w.iter().enumerate() {
            correlated += wi * wj * phi.powi(i.abs_diff(j) as i32);
        }
    }
    correlated / independent
}

/// Half-width `δŷ_kn` of the end-point interval with σ from the static
/// characterisation (Table 4.2, §8.9): `z(1 − α_c/2) · σ_f(d, |θ'|) ·
/// √(k(n, 1 − α)) · √(1/n + (x_n − x̄)²/Sxx)` (eq. 8.21 with the filter's
/// variance inflation [`ar1_inflation`] `k`, see the module docs), where `α_c = 1 − confidence`
/// and `α` is the recursive filter's constant (§8.2). The normal quantile
/// is used because σ is known, not estimated from the line.
pub fn characterised_half_width_m(
    line: &LineStats,
    characterisation: &SonarCharacterisation,
    distance_m: f64,
    incidence_rad: f64,
    filter_alpha: f64,
    confidence: f64,
) -> Result<f64, ConfidenceError> {
    line.check()?;
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(ConfidenceError::BadConfidence { confidence });
    }
    if !(filter_alpha > 0.0 && filter_alpha <= 1.0) {
        return Err(ConfidenceError::BadFilterAlpha { alpha: filter_alpha });
    }
    let sigma_m = characterisation
        .std_range_m(distance_m, incidence_rad.abs())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .ok_or(ConfidenceError::OutsideCharacterisation { distance_m, incidence_rad })?;
    let dx = line.x_end_m - line.x_mean_m;
    let leverage = 1.0 / line.n as f64 + dx * dx / line.sxx_m2;
    let inflation = ar1_inflation(line.n, 1.0 - filter_alpha);
    // Model error the line's own scatter shows (curvature, split echoes:
    // "the variance of residuals around the regression line exceeds that
    // due to random errors", §8.9), independent of the static noise.
    let residual_var_m2 = line.residual_ss_m2 / line.dof();
    let z = Normal::new(0.0, 1.0)
        .map_err(|_| ConfidenceError::BadConfidence { confidence })?
        .inverse_cdf(1.0 - (1.0 - confidence) / 2.0);
    Ok(z * ((sigma_m * sigma_m * inflation + residual_var_m2) * leverage).sqrt())
}

/// The error bands on (y, θ') after a correction (eqs. 8.24–8.26), in the
/// board-relative terms of [`super::offset::BoardRelativePose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionInterval {
    /// `δŷ_1n`, `δŷ_2n` (eq. 8.22).
    pub rear_half_width_m: f64,
    pub front_half_width_m: f64,
    /// `δθ'` of eq. 8.25 (small angles).
    pub angle_half_width_rad: f64,
    /// `δy` of eq. 8.26: largest deviation of y over the corners.
    pub distance_half_width_m: f64,
    /// Exact ranges of θ' and y over the four corner combinations.
    pub angle_range_rad: (f64, f64),
    pub distance_range_m: (f64, f64),
}

/// Intervals on (y, θ') from the two end points (compensated, §8.8) and
/// their half-widths (eq. 8.22). Every corner must be a valid sensor pair for
/// eq. 4.1.
pub fn position_interval(
    geometry: &Geometry,
    rear_m: f64,
    front_m: f64,
    rear_half_width_m: f64,
    front_half_width_m: f64,
) -> Result<PositionInterval, ConfidenceError> {
    for (field, v) in
        [("rear_half_width_m", rear_half_width_m), ("front_half_width_m", front_half_width_m)]
    {
        if finite(field, v)? < 0.0 {
            return Err(ConfidenceError::Negative { field, value: v });
        }
    }
    let centre = position_from_ranges(geometry, rear_m, front_m)?;
    let mut angle_range = (centre.angle_rad, centre.angle_rad);
    let mut distance_range = (centre.distance_m, centre.distance_m);
    for dr in [-rear_half_width_m, rear_half_width_m] {
        for df in [-front_half_width_m, front_half_width_m] {
            let p = position_from_ranges(geometry, rear_m + dr, front_m + df)?;
            angle_range = (angle_range.0.min(p.angle_rad), angle_range.1.max(p.angle_rad));
            distance_range =
                (distance_range.0.min(p.distance_m), distance_range.1.max(p.distance_m));
        }
    }
    let distance_half_width_m =
        (centre.distance_m - distance_range.0).max(distance_range.1 - centre.distance_m);
    Ok(PositionInterval {
        rear_half_width_m,
        front_half_width_m,
        angle_half_width_rad: (rear_half_width_m + front_half_width_m)
            / geometry.sensor_baseline_m(), // eq. 8.25
        distance_half_width_m, // eq. 8.26
        angle_range_rad: angle_range,
        distance_range_m: distance_range,
    })
}

#[cfg(test)]
mod ar1_tests {
    use super::*;

    #[test]
    fn ar1_inflation_is_one_without_correlation_and_tends_to_the_long_run_variance() {
        assert!((ar1_inflation(10, 0.0) - 1.0).abs() < 1e-12);
        let phi: f64 = 0.8;
        let long_run = (1.0 + phi) / (1.0 - phi);
        let k10 = ar1_inflation(10, phi);
        let k2000 = ar1_inflation(2000, phi);
        assert!(k10 > 1.0 && k10 < k2000, "{k10} {k2000}");
        assert!((k2000 - long_run).abs() / long_run < 0.01, "{k2000}");
        assert!(ar1_inflation(10, 0.5) < k10);
    }

    #[test]
    fn ar1_inflation_matches_a_direct_simulation() {
        // Var of the OLS end-point prediction under AR(1) errors, by Monte
        // Carlo with a fixed LCG (no randomness crate in the core).
        let (n, phi) = (10usize, 0.8f64);
        let mut state: u64 = 1989;
        let mut uniform = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut gauss = || {
            let (u, v) = (uniform(), uniform());
            (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
        };
        let xs: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let (mut s_ind, mut s_cor) = (0.0, 0.0);
        let trials = 20_000;
        for _ in 0..trials {
            let mut e = gauss();
            let mut cor = vec![0.0; n];
            let mut ind = vec![0.0; n];
            for i in 0..n {
                if i > 0 {
                    e = phi * e + (1.0 - phi * phi).sqrt() * gauss();
                }
                cor[i] = e;
                ind[i] = gauss();
            }
            for (acc, ys) in [(&mut s_cor, &cor), (&mut s_ind, &ind)] {
                let pts: Vec<(f64, f64)> = xs.iter().copied().zip(ys.iter().copied()).collect();
                let fit = crate::sonar::regression::fit_line(&pts).unwrap();
                *acc += fit.predict_m(xs[n - 1]).powi(2);
            }
        }
        let simulated = s_cor / s_ind;
        let k = ar1_inflation(n, phi);
        assert!((simulated - k).abs() / k < 0.05, "simulated {simulated}, formula {k}");
    }
}
