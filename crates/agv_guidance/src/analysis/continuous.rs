//! The linearised basic steering loop in the continuous domain (§7.2–§7.5).
//!
//! Control law (eqs. 7.1–7.3, `y_lw = 0`): `θ'_r = −k_pd y`, `κ = k_p(θ'_r − θ')`.
//! Small-angle kinematics (eqs. 7.6, 7.7): `ẏ = V θ'`, `θ̇' = V κ`. Hence the
//! state equation 7.11 / 7.34, the characteristic equation 7.13
//! `s² + k_p V s + k_p k_pd V² = 0` and the open loop eq. 7.36
//! `G(s) = k_pd k_p V² / (s (s + k_p V))`.
//!
//! The step response here is the response to a step *output disturbance*
//! of size 1 (a position correction, §7.3.1): `remaining_fraction(t)` is
//! `y(t)/y(0)` with `θ'(0) = 0`, and `step_response(t) = 1 − remaining`
//! is the fraction of the step change attained, whose 95 % time is the
//! thesis' rise time `t_r` (eq. 7.19). Reverse driving (negative `V`) is
//! stable only with negative `k_p` and `k_pd` (the `d_n` of §7.2).

use super::poly::{Complex, Poly, Rational, quadratic_roots};
use super::response::{Overshoot, SETTLED_FRACTION};
use super::{AnalysisError, finite, nonzero};

/// Relative size of the discriminant of eq. 7.14 below which the loop counts
/// as critically damped.
const CRITICAL_TOLERANCE: f64 = 1e-12;

/// The three cases of eq. 7.15.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Damping {
    /// `k_p < 4 k_pd`: overshoots.
    Under,
    /// `k_p = 4 k_pd`, `ξ = 1`.
    Critical,
    /// `k_p > 4 k_pd`.
    Over,
}

/// The basic (unlimited) loop: control constants and base speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BasicLoop {
    pub k_p: f64,
    pub k_pd: f64,
    pub speed_m_s: f64,
}

/// `k_pd` for critical damping given `k_p` (eq. 7.15: `k_p = 4 k_pd`).
pub fn critical_k_pd(k_p: f64) -> f64 {
    k_p / 4.0
}

impl BasicLoop {
    /// Checks that every constant is finite and non-zero.
    pub fn new(k_p: f64, k_pd: f64, speed_m_s: f64) -> Result<Self, AnalysisError> {
        Ok(Self {
            k_p: nonzero("k_p", k_p)?,
            k_pd: nonzero("k_pd", k_pd)?,
            speed_m_s: nonzero("speed_m_s", speed_m_s)?,
        })
    }

    /// `A` of eq. 7.11 for the state `(θ', κ)`.
    pub fn state_matrix(&self) -> [[f64; 2]; 2] {
        let v = self.speed_m_s;
        [[0.0, v], [-self.k_p * self.k_pd * v, -self.k_p * v]]
    }

    /// `s² + k_p V s + k_p k_pd V²` (eq. 7.13).
    pub fn characteristic(&self) -> Poly {
        let v = self.speed_m_s;
        Poly::new(vec![self.k_p * self.k_pd * v * v, self.k_p * v, 1.0])
    }

    /// `G(s) = k_pd k_p V² / (s (s + k_p V))` (eq. 7.36).
    pub fn open_loop(&self) -> Rational {
        let v = self.speed_m_s;
        Rational::new(
            Poly::new(vec![self.k_pd * self.k_p * v * v]),
            Poly::new(vec![0.0, self.k_p * v, 1.0]),
        )
    }

    /// Closed-loop poles (eq. 7.14), larger real part first.
    pub fn poles(&self) -> [Complex; 2] {
        let v = self.speed_m_s;
        quadratic_roots(1.0, self.k_p * v, self.k_p * self.k_pd * v * v)
    }

    /// Both poles in the left half plane (Routh–Hurwitz on eq. 7.13).
    pub fn is_stable(&self) -> bool {
        self.k_p * self.speed_m_s > 0.0 && self.k_p * self.k_pd > 0.0
    }

    /// Which case of eq. 7.15 applies.
    pub fn damping(&self) -> Damping {
        let disc = self.k_p * self.k_p - 4.0 * self.k_p * self.k_pd;
        if disc.abs() <= CRITICAL_TOLERANCE * self.k_p * self.k_p {
            Damping::Critical
        } else if disc < 0.0 {
            Damping::Under
        } else {
            Damping::Over
        }
    }

    /// Undamped natural frequency `ω = |V| √(k_p k_pd)` of eq. 7.16.
    pub fn natural_frequency_rad_s(&self) -> f64 {
        (self.k_p * self.k_pd).sqrt() * self.speed_m_s.abs()
    }

    /// `T = 1/(k_pd V)` of eq. 7.17.
    pub fn time_constant_s(&self) -> f64 {
        1.0 / (self.k_pd * self.speed_m_s)
    }

    /// Damping factor `ξ = Tω/2 = √(k_p k_pd)/(2 k_pd)` (eq. 7.18).
    pub fn damping_factor(&self) -> f64 {
        self.time_constant_s() * self.natural_frequency_rad_s() / 2.0
    }

    /// Fraction of a step disturbance remaining at `t_s` after it
    /// (`y(t)/y(0)`, `θ'(0) = 0`), in closed form for each damping case.
    pub fn remaining_fraction(&self, t_s: f64) -> Result<f64, AnalysisError> {
        if !self.is_stable() {
            return Err(AnalysisError::Unstable);
        }
        let t = finite("t_s", t_s)?;
        if t < 0.0 {
            return Err(AnalysisError::OutOfRange {
                name: "t_s",
                value: t,
                why: "must not precede the step",
            });
        }
        let [p1, p2] = self.poles();
        Ok(match self.damping() {
            Damping::Critical => {
                // Double pole −p: (1 + p t) e^{−p t} (the left side of eq. 7.19).
                let p = self.k_p * self.speed_m_s / 2.0;
                (1.0 + p * t) * (-p * t).exp()
            }
            Damping::Under => {
                let sigma = -p1.re;
                let omega_d = p1.im.abs();
                (-sigma * t).exp() * ((omega_d * t).cos() + sigma / omega_d * (omega_d * t).sin())
            }
            Damping::Over => {
                let (a, b) = (p1.re, p2.re);
                (a * (b * t).exp() - b * (a * t).exp()) / (a - b)
            }
        })
    }

    /// Fraction of the step change attained, `1 − remaining_fraction`.
    pub fn step_response(&self, t_s: f64) -> Result<f64, AnalysisError> {
        Ok(1.0 - self.remaining_fraction(t_s)?)
    }

    /// Distance error `y(t)` after a step disturbance `step_m` (§7.3.1).
    pub fn distance_error_m(&self, step_m: f64, t_s: f64) -> Result<f64, AnalysisError> {
        Ok(finite("step_m", step_m)? * self.remaining_fraction(t_s)?)
    }

    /// Rise time `t_r`: first time 95 % of the step is attained (eq. 7.19 and
    /// its footnote), by bisection on a bracket where the closed form is
    /// monotone (up to `t_p` when underdamped).
    pub fn rise_time_95_s(&self) -> Result<f64, AnalysisError> {
        let mut hi = match self.damping() {
            Damping::Under => self.peak_overshoot()?.time_s,
            _ => 1.0 / self.natural_frequency_rad_s(),
        };
        while self.remaining_fraction(hi)? > SETTLED_FRACTION {
            hi *= 2.0;
            if hi > 1e9 {
                return Err(AnalysisError::NoConvergence("rise time"));
            }
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.remaining_fraction(mid)? > SETTLED_FRACTION {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(0.5 * (lo + hi))
    }

    /// Peak overshoot `M_p` (eq. 7.20) at `t_p` (eq. 7.21); only the
    /// underdamped loop has one.
    pub fn peak_overshoot(&self) -> Result<Overshoot, AnalysisError> {
        if !self.is_stable() {
            return Err(AnalysisError::Unstable);
        }
        if self.damping() != Damping::Under {
            return Err(AnalysisError::NoOvershoot);
        }
        let xi = self.damping_factor();
        let root = (1.0 - xi * xi).sqrt();
        Ok(Overshoot {
            fraction: (-std::f64::consts::PI * xi / root).exp(),
            time_s: std::f64::consts::PI / (self.natural_frequency_rad_s() * root),
        })
    }
}

/// Steady-state offset `y_ss` when following a curve of signed radius
/// `r_seg_m` (positive = right turn) with `feedforward_curvature_per_m`
/// added to the controller output (eqs. 7.26–7.31 generalised).
///
/// In the steady state `θ'_ss = 0` (eq. 7.27) and the vehicle runs on the
/// concentric circle of curvature `κ_ss = 1/(r_seg − y_ss)` (eq. 7.28); the
/// controller supplies `κ_ss − κ_ff = −k_p k_pd y_ss` (eq. 7.26). With
/// `κ_ff = 0` this is the quadratic eq. 7.30, solved by eq. 7.31; with
/// `κ_ff = κ_seg = 1/r_seg` (eqs. 7.32–7.34) the offset is zero. Of the two
/// roots the one on the vehicle's side of the centre (`|y| < |r_seg|`) is
/// returned.
pub fn steady_curve_offset_m(
    r_seg_m: f64,
    k_p: f64,
    k_pd: f64,
    feedforward_curvature_per_m: f64,
) -> Result<f64, AnalysisError> {
    let r = nonzero("r_seg_m", r_seg_m)?;
    let k = nonzero("k_p", k_p)? * nonzero("k_pd", k_pd)?;
    let ff = finite("feedforward_curvature_per_m", feedforward_curvature_per_m)?;
    // k y² − (k r + κ_ff) y + (κ_ff r − 1) = 0.
    let roots = quadratic_roots(k, -(k * r + ff), ff * r - 1.0);
    roots
        .iter()
        .filter(|y| y.im == 0.0 && y.re.abs() < r.abs())
        .map(|y| y.re)
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        .ok_or(AnalysisError::OutOfRange {
            name: "r_seg_m",
            value: r,
            why: "no steady state on this curve for these constants",
        })
}

/// Steady-state curvature `κ_ss = 1/(r_seg − y_ss)` (eq. 7.28).
pub fn steady_curve_curvature_per_m(r_seg_m: f64, y_ss_m: f64) -> Result<f64, AnalysisError> {
    Ok(1.0 / nonzero("r_seg_m − y_ss_m", finite("r_seg_m", r_seg_m)? - finite("y_ss_m", y_ss_m)?)?)
}
