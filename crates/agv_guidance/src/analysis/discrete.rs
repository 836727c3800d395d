//! The sampled loop of §7.7: zero-order-hold z-plane models and their
//! w-plane critical gains.
//!
//! * Without limiting (eqs. 7.44–7.46): `G(z) = (1 − z⁻¹) Z{K/(s²(s + a))}` with
//!   `K = k_p k_pd V²`, `a = k_p V`, which in closed form is
//!   `K/a² · [(aT − 1 + e^{−aT}) z + (1 − e^{−aT} − aT e^{−aT})] /
//!   ((z − 1)(z − e^{−aT}))`.
//! * With the linear limiter (eqs. 7.47–7.54): the limit block is
//!   `G_lb(z) = k_l z/(z − (1 − k_l))` (eq. 7.51) in series.
//!
//!   **Choice:** eq. 7.54 as printed drops the `z` of eq. 7.51's numerator
//!   (its gain is 7.53 × k_l but the zero at the origin is missing). We
//!   use eq. 7.51 as derived; it reproduces table 7.2's w-plane gains 0.670 and
//!   0.999, while the printed eq. 7.54 gives 0.651 and 0.957.
//! * The w-plane is the bilinear map `z = (1 + wT/2)/(1 − wT/2)`. Because
//!   it maps the real axis to the real axis and preserves the locus gain,
//!   critical damping in the w-plane is a double real closed-loop pole in
//!   the z-plane as well.

use super::locus::{CriticalPoint, dominant_breakaway};
use super::poly::{Poly, Rational};
use super::response::{StepSummary, discrete_step};
use super::{AnalysisError, nonzero, positive};

/// The sampled steering loop: constants, speed, interval and optional
/// linear limiter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteLoop {
    pub k_p: f64,
    pub speed_m_s: f64,
    /// `k_l` of eq. 7.39, or `None` for the unlimited loop.
    pub k_l: Option<f64>,
    pub sample_time_s: f64,
}

impl DiscreteLoop {
    pub fn new(
        k_p: f64,
        speed_m_s: f64,
        k_l: Option<f64>,
        sample_time_s: f64,
    ) -> Result<Self, AnalysisError> {
        if let Some(k) = k_l
            && positive("k_l", k)? > 1.0
        {
            return Err(AnalysisError::OutOfRange {
                name: "k_l",
                value: k,
                why: "must not exceed 1",
            });
        }
        Ok(Self {
            k_p: nonzero("k_p", k_p)?,
            speed_m_s: nonzero("speed_m_s", speed_m_s)?,
            k_l,
            sample_time_s: positive("sample_time_s", sample_time_s)?,
        })
    }

    /// ZOH equivalent of the plant `k_p V²/(s²(s + k_p V))` per unit
    /// `k_pd` (eqs. 7.44–7.46, 7.52–7.53).
    pub fn plant_z(&self) -> Rational {
        let v = self.speed_m_s;
        let a = self.k_p * v;
        let t = self.sample_time_s;
        let e = (-a * t).exp();
        let gain = self.k_p * v * v / (a * a);
        Rational::new(
            Poly::new(vec![gain * (1.0 - e - a * t * e), gain * (a * t - 1.0 + e)]),
            Poly::from_real_roots(&[1.0, e]),
        )
    }

    /// `G_lb(z) = k_l z/(z − (1 − k_l))` (eq. 7.51).
    pub fn limit_block_z(k_l: f64) -> Rational {
        Rational::new(Poly::new(vec![0.0, k_l]), Poly::from_real_roots(&[1.0 - k_l]))
    }

    /// The open loop in `z` per unit `k_pd` (7.46, or 7.53 · 7.51).
    pub fn open_loop_z(&self) -> Rational {
        match self.k_l {
            None => self.plant_z(),
            Some(k) => self.plant_z().series(&Self::limit_block_z(k)),
        }
    }

    /// The open loop in `w` (bilinear transform of [`Self::open_loop_z`]).
    pub fn open_loop_w(&self) -> Rational {
        to_w_plane(&self.open_loop_z(), self.sample_time_s)
    }

    /// `k_pd` for critical damping from the w-plane root locus (table 7.2).
    pub fn critical_w(&self) -> Result<CriticalPoint, AnalysisError> {
        dominant_breakaway(&self.open_loop_w())
    }

    /// Rise time (first sample with ≤ 5 % of the step left) and overshoot
    /// of the sampled response with gain `k_pd`.
    pub fn step(&self, k_pd: f64) -> Result<StepSummary, AnalysisError> {
        discrete_step(&self.open_loop_z(), nonzero("k_pd", k_pd)?, self.sample_time_s)
    }

    /// Closed-loop z-plane poles with gain `k_pd`.
    pub fn poles_z(&self, k_pd: f64) -> Result<Vec<super::Complex>, AnalysisError> {
        self.open_loop_z().characteristic(k_pd).roots()
    }
}

/// Bilinear (w-plane) transform `z = (1 + wT/2)/(1 − wT/2)` of a proper
/// rational function of `z`: numerator and denominator are multiplied by
/// `(1 − wT/2)^n`, `n` the denominator degree.
pub fn to_w_plane(g: &Rational, sample_time_s: f64) -> Rational {
    let half = sample_time_s / 2.0;
    let n = g.den.degree();
    let plus = Poly::new(vec![1.0, half]);
    let minus = Poly::new(vec![1.0, -half]);
    let map = |p: &Poly| -> Poly {
        p.coeffs().iter().enumerate().fold(Poly::new(Vec::new()), |acc, (k, &c)| {
            acc.add(&plus.pow(k).mul(&minus.pow(n.saturating_sub(k))).scale(c))
        })
    };
    Rational::new(map(&g.num), map(&g.den))
}
