//! The loop with the linear curvature rate limit block (§7.6).
//!
//! The limiter `κ_i = κ_{i−1} + k_l(κ_dem,i − κ_{i−1})` (eq. 7.39) is, in the
//! continuous approximation, the first-order lag
//! `G_lb(s) = (k_l/T_s)/(s + k_l/T_s)` (eq. 7.42, where the thesis' factor 10 is
//! `1/T_s` for `T_s = 0.1 s`), giving the open loop eq. 7.43
//! `G(s) = (k_l/T_s) k_p k_pd V² / (s (s + k_p V)(s + k_l/T_s))`.
//! Critical damping is the breakaway point of its root locus in `k_pd`
//! (§7.6, table 7.1).

use super::locus::{CriticalPoint, dominant_breakaway};
use super::poly::{Poly, Rational};
use super::response::{StepSummary, continuous_step};
use super::{AnalysisError, nonzero, positive};

/// Step disturbance `Δκ/(k_p k_pd k_l)` whose first control interval
/// demands a curvature change `Δκ` (table 7.1, last column, with
/// `Δκ = 0.8 m⁻¹`): the first output of eq. 7.39 after a step `y₀` is
/// `k_l k_p k_pd y₀`. Without a limiter pass `k_l = 1`.
pub fn stall_step_m(
    curvature_change_per_m: f64,
    k_p: f64,
    k_pd: f64,
    k_l: f64,
) -> Result<f64, AnalysisError> {
    let denom = nonzero("k_p", k_p)? * nonzero("k_pd", k_pd)? * positive("k_l", k_l)?;
    Ok(positive("curvature_change_per_m", curvature_change_per_m)? / denom.abs())
}

/// The continuous model of the rate-limited loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitedLoop {
    pub k_p: f64,
    pub k_pd: f64,
    pub speed_m_s: f64,
    /// `k_l` of eq. 7.39, in (0, 1].
    pub k_l: f64,
    /// Control interval `T_s` (0.1 s on the rig).
    pub sample_time_s: f64,
}

impl LimitedLoop {
    pub fn new(
        k_p: f64,
        k_pd: f64,
        speed_m_s: f64,
        k_l: f64,
        sample_time_s: f64,
    ) -> Result<Self, AnalysisError> {
        let k_l = positive("k_l", k_l)?;
        if k_l > 1.0 {
            return Err(AnalysisError::OutOfRange {
                name: "k_l",
                value: k_l,
                why: "must not exceed 1",
            });
        }
        Ok(Self {
            k_p: nonzero("k_p", k_p)?,
            k_pd: nonzero("k_pd", k_pd)?,
            speed_m_s: nonzero("speed_m_s", speed_m_s)?,
            k_l,
            sample_time_s: positive("sample_time_s", sample_time_s)?,
        })
    }

    /// The limit block's pole `−k_l/T_s` (eq. 7.42; −2 for `k_l = 0.2`).
    pub fn limit_pole(&self) -> f64 {
        -self.k_l / self.sample_time_s
    }

    /// `G_lb(s)` of eq. 7.42.
    pub fn limit_block(&self) -> Rational {
        let a = -self.limit_pole();
        Rational::new(Poly::new(vec![a]), Poly::new(vec![a, 1.0]))
    }

    /// Open loop 7.43 per unit `k_pd` (the root-locus gain).
    pub fn open_loop_per_k_pd(&self) -> Rational {
        let v = self.speed_m_s;
        let plant = Rational::new(
            Poly::new(vec![self.k_p * v * v]),
            Poly::new(vec![0.0, self.k_p * v, 1.0]),
        );
        plant.series(&self.limit_block())
    }

    /// Open loop eq. 7.43 with this loop's `k_pd`.
    pub fn open_loop(&self) -> Rational {
        self.open_loop_per_k_pd().scale(self.k_pd)
    }

    /// `k_pd` for critical damping and the double pole (§7.6: `k_pd = 0.81`
    /// for `k_p = 4, V = 0.2, k_l = 0.2`).
    pub fn critical(&self) -> Result<CriticalPoint, AnalysisError> {
        dominant_breakaway(&self.open_loop_per_k_pd())
    }

    /// Rise time and overshoot of the response to a step disturbance.
    pub fn step(&self) -> Result<StepSummary, AnalysisError> {
        continuous_step(&self.open_loop_per_k_pd(), self.k_pd)
    }

    /// Closed-loop poles (roots of `den + k_pd num` of eq. 7.43).
    pub fn poles(&self) -> Result<Vec<super::Complex>, AnalysisError> {
        self.open_loop_per_k_pd().characteristic(self.k_pd).roots()
    }
}
