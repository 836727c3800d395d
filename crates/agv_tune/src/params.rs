//! Estimated odometric parameters with their uncertainty.
//!
//! Invariant: every [`Estimate`] has a finite value, a finite
//! non-negative standard deviation and `lo ≤ value ≤ hi`; the interval is
//! `value ± q·sd` with `q` the two-sided quantile of the stated
//! confidence (Student t with the fit's residual degrees of freedom).

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// One estimated parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub value: f64,
    /// Standard deviation (from the fit's noise model).
    pub sd: f64,
    /// The confidence interval.
    pub lo: f64,
    pub hi: f64,
}

impl Estimate {
    /// `value ± t_{dof}(1 − (1 − confidence)/2) · sd`; `None` when the
    /// quantile cannot be formed (no degrees of freedom) or a number is
    /// not finite.
    pub fn with_interval(value: f64, sd: f64, dof: usize, confidence: f64) -> Option<Self> {
        if dof == 0 || !(value.is_finite() && sd.is_finite() && sd >= 0.0) {
            return None;
        }
        let t = StudentsT::new(0.0, 1.0, dof as f64).ok()?;
        let q = t.inverse_cdf(1.0 - 0.5 * (1.0 - confidence));
        q.is_finite().then_some(Self { value, sd, lo: value - q * sd, hi: value + q * sd })
    }

    /// `sd / |value|`.
    pub fn relative_sd(&self) -> f64 {
        self.sd / self.value.abs()
    }

    pub fn contains(&self, x: f64) -> bool {
        (self.lo..=self.hi).contains(&x)
    }
}

/// The calibrated odometric constants of a vehicle (the keys of
/// `agv_types::config::Geometry`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OdometricEstimate {
    /// `k`, the mean distance per count (`geometry.metres_per_count`).
    pub metres_per_count: Estimate,
    /// `E_d = D_right / D_left` (`geometry.diameter_ratio`).
    pub diameter_ratio: Estimate,
    /// `E_b` against the logs' `geometry.wheelbase_m`
    /// (`geometry.wheelbase_scale`).
    pub wheelbase_scale: Estimate,
    /// `W_b · E_b`, metres.
    pub effective_wheelbase_m: Estimate,
    /// Covariance of (k, E_d, E_b).
    pub covariance: [[f64; 3]; 3],
    /// The confidence of the intervals (0.95).
    pub confidence: f64,
    /// Windows of the heading fit and of the translation fit.
    pub heading_windows: usize,
    pub translation_windows: usize,
    /// Total travel and total absolute turn the windows hold.
    pub travel_m: f64,
    pub turned_rad: f64,
    /// `E_b` was held at the logs' value, not estimated
    /// (`TruthOptions::hold_wheelbase`): `wheelbase_scale` and
    /// `effective_wheelbase_m` are that value with σ 0, and the
    /// covariance's `E_b` row and column are 0.
    pub wheelbase_held: bool,
    /// The wheels' random travel noise the intervals rest on.
    pub wheel_noise: WheelNoise,
    /// `χ²/dof` of the heading and the translation fit at that noise (the
    /// quantisation dominates each window, so it stays near 1 even with a
    /// noise far off: the check is the likelihood interval of
    /// `wheel_noise`).
    pub heading_chi2_per_dof: f64,
    pub translation_chi2_per_dof: f64,
}

impl OdometricEstimate {
    /// The wheel noise was given and lies outside the interval the runs
    /// themselves allow (`WheelNoise::interval_m_per_sqrt_m`): the
    /// intervals rest on a noise these runs contradict.
    pub fn given_noise_contradicted(&self) -> bool {
        let n = &self.wheel_noise;
        let [lo, hi] = n.interval_m_per_sqrt_m;
        n.given && !(lo..=hi).contains(&n.sd_m_per_sqrt_m)
    }
}

/// The random part of the wheels' travel (a random walk: each wheel's
/// ground travel departs from its rotation by a variance proportional to
/// the distance travelled), given or estimated (`agv_tune::truth`, module
/// docs "Wheel noise").
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WheelNoise {
    /// σ per √metre travelled, each wheel.
    pub sd_m_per_sqrt_m: f64,
    /// The runs' own likelihood-ratio interval at the estimate's
    /// confidence (also when the noise is given: the check of that
    /// value). Its lower end is 0 when the runs cannot tell the noise from
    /// none.
    pub interval_m_per_sqrt_m: [f64; 2],
    /// Given (`TruthOptions::wheel_noise_m_per_sqrt_m`), not the runs'
    /// estimate.
    pub given: bool,
    /// σ per √metre of the travel both wheels share (floor texture and
    /// tiles: it moves the vehicle along, it does not turn it), estimated
    /// from the translation residuals beyond the wheels' own noise.
    pub common_sd_m_per_sqrt_m: f64,
}
