//! Responses of the closed loop to a step *output disturbance* (a position
//! correction, §7.1), for any open loop `K · N/D`: the remaining fraction of
//! the disturbance is the step response of `S = D / (D + K N)`. Because
//! `S + T = 1`, "95 % of a step change" (the thesis' rise time, footnote to
//! eq. 7.19) is the first time the remaining fraction falls to 5 %.
//!
//! Continuous responses are sampled exactly: the state transition matrix
//! of a controllable canonical realisation over a step `h` is summed as a
//! Taylor series with `‖A‖h ≤ 1/4` (error below 1e-16 per step), then the
//! 5 % crossing is interpolated within one step. Discrete responses run
//! the difference equation of `S(z)`.

use super::AnalysisError;
use super::poly::{Poly, Rational};

/// Fraction of the disturbance that counts as "reached" (95 %).
pub const SETTLED_FRACTION: f64 = 0.05;
/// Longest response simulated before giving up.
const HORIZON_S: f64 = 2000.0;
/// Finest simulation step.
const MAX_STEP_S: f64 = 1e-3;
/// Most steps simulated (continuous).
const MAX_STEPS: f64 = 1e7;
/// Most samples simulated (discrete; the response is kept in memory).
const MAX_SAMPLES: f64 = 1e6;

/// Largest overshoot past the new demand path and when it happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overshoot {
    /// `M_p`, as a fraction of the step (0 when the response never crosses).
    pub fraction: f64,
    /// `t_p`, seconds after the step.
    pub time_s: f64,
}

/// Summary of a step-disturbance response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSummary {
    /// Time to attain 95 % of the step change.
    pub rise_time_95_s: f64,
    pub overshoot: Overshoot,
}

/// Continuous-time disturbance response of unity feedback round
/// `gain · open_loop` (in `s`).
pub fn continuous_step(open_loop: &Rational, gain: f64) -> Result<StepSummary, AnalysisError> {
    let sens = Sensitivity::new(open_loop, gain)?;
    let n = sens.q.len();
    // Companion matrix of the monic denominator q (ascending, without the
    // leading 1): x' = A x + B u, y = r·x + d u.
    let norm = sens.q.iter().fold(1.0_f64, |m, c| m.max(c.abs()));
    let h = MAX_STEP_S.min(0.25 / norm);
    if HORIZON_S / h > MAX_STEPS {
        return Err(AnalysisError::OutOfRange {
            name: "closed loop coefficient",
            value: norm,
            why: "loop too fast to simulate over the horizon",
        });
    }
    // x(t+h) = Φ x(t) + Γ with Φ = Σ (A h)^k/k!, Γ = Σ A^k h^(k+1)/(k+1)! B.
    let series = |v: Vec<f64>, shift: usize| -> Vec<f64> {
        let mut sum = v.clone();
        let mut term = v;
        for k in 1..30 {
            let div = (k + shift) as f64;
            term = sens.apply_a(&term).iter().map(|t| t * h / div).collect();
            for (s, t) in sum.iter_mut().zip(&term) {
                *s += t;
            }
        }
        sum
    };
    let unit = |j: usize| -> Vec<f64> { (0..n).map(|i| if i == j { 1.0 } else { 0.0 }).collect() };
    let phi_columns: Vec<Vec<f64>> = (0..n).map(|j| series(unit(j), 0)).collect();
    let gamma = series(unit(n - 1).iter().map(|b| b * h).collect(), 1);
    let step = |x: &[f64]| -> Vec<f64> {
        let mut out = gamma.clone();
        for (column, xj) in phi_columns.iter().zip(x) {
            for (o, c) in out.iter_mut().zip(column) {
                *o += c * xj;
            }
        }
        out
    };
    let mut tracker = Tracker::new(1.0);
    let mut x = vec![0.0; n];
    let mut t = 0.0;
    while t < HORIZON_S {
        x = step(&x);
        t += h;
        tracker.push(t, sens.output(&x));
        if tracker.finished() {
            break;
        }
    }
    tracker.summary()
}

/// Discrete-time disturbance response of `gain · open_loop` (in `z`), one
/// value per sample from the step (sample 0 is the step itself).
pub fn discrete_response(
    open_loop: &Rational,
    gain: f64,
    samples: usize,
) -> Result<Vec<f64>, AnalysisError> {
    let sens = Sensitivity::new(open_loop, gain)?;
    let n = sens.q.len();
    // y_k + Σ_{i<n} q_i y_{k-n+i} = d + Σ_{i<n} r_i … ; in delay form with
    // a unit step input u_k = 1 (k ≥ 0): Q(z) Y = P(z) U.
    let p: Vec<f64> = (0..=n).map(|i| sens.p_coeff(i)).collect();
    let mut y: Vec<f64> = Vec::with_capacity(samples.min(1 << 16));
    for k in 0..samples {
        let mut acc = 0.0;
        for (i, pi) in p.iter().enumerate() {
            // u_{k-(n-i)} = 1 when k ≥ n − i.
            if k + i >= n {
                acc += pi;
            }
        }
        for (i, qi) in sens.q.iter().enumerate() {
            let lag = n - i;
            if let Some(prev) = k.checked_sub(lag).and_then(|j| y.get(j)) {
                acc -= qi * prev;
            }
        }
        y.push(acc);
    }
    Ok(y)
}

/// Rise time (first sample at or below 5 % remaining) and largest
/// overshoot of the sampled disturbance response.
pub fn discrete_step(
    open_loop: &Rational,
    gain: f64,
    sample_time_s: f64,
) -> Result<StepSummary, AnalysisError> {
    let samples = (HORIZON_S / sample_time_s).ceil();
    if !(1.0..=MAX_SAMPLES).contains(&samples) {
        return Err(AnalysisError::OutOfRange {
            name: "sample_time_s",
            value: sample_time_s,
            why: "too short (or long) to simulate over the horizon",
        });
    }
    let y = discrete_response(open_loop, gain, samples as usize)?;
    let mut tracker = Tracker::new(1.0);
    tracker.interpolate = false;
    for (k, v) in y.iter().enumerate().skip(1) {
        tracker.push(k as f64 * sample_time_s, *v);
        if tracker.finished() {
            break;
        }
    }
    tracker.summary()
}

/// `S = P/Q` normalised so that `Q` is monic; `q` holds the lower
/// coefficients of `Q`, `d` and `r` the direct term and strictly proper
/// numerator.
struct Sensitivity {
    q: Vec<f64>,
    r: Vec<f64>,
    d: f64,
}

impl Sensitivity {
    fn new(open_loop: &Rational, gain: f64) -> Result<Self, AnalysisError> {
        if !gain.is_finite() {
            return Err(AnalysisError::NonFinite("gain"));
        }
        let den = &open_loop.den;
        let q_full: Poly = open_loop.characteristic(gain);
        let n = q_full.degree();
        if n == 0 || den.degree() != n {
            return Err(AnalysisError::ImproperLoop);
        }
        let lead = q_full.coeff(n);
        let q: Vec<f64> = (0..n).map(|i| q_full.coeff(i) / lead).collect();
        let d = den.coeff(n) / lead;
        let r: Vec<f64> =
            (0..n).map(|i| den.coeff(i) / lead - d * q.get(i).copied().unwrap_or(0.0)).collect();
        if q.iter().chain(&r).any(|c| !c.is_finite()) {
            return Err(AnalysisError::NonFinite("closed loop coefficient"));
        }
        Ok(Self { q, r, d })
    }

    /// Coefficient `i` (ascending) of the normalised numerator `P`.
    fn p_coeff(&self, i: usize) -> f64 {
        if i == self.q.len() {
            self.d
        } else {
            self.r.get(i).copied().unwrap_or(0.0) + self.d * self.q.get(i).copied().unwrap_or(0.0)
        }
    }

    fn apply_a(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len();
        let mut out: Vec<f64> = x.iter().skip(1).copied().collect();
        out.push(-self.q.iter().zip(x).map(|(q, v)| q * v).sum::<f64>());
        out.truncate(n);
        out
    }

    fn output(&self, x: &[f64]) -> f64 {
        self.r.iter().zip(x).map(|(r, v)| r * v).sum::<f64>() + self.d
    }
}

/// Follows a response for the 5 % crossing and the deepest undershoot of
/// the remaining fraction (an overshoot of the path).
struct Tracker {
    prev: (f64, f64),
    rise: Option<f64>,
    peak: Overshoot,
    interpolate: bool,
    diverged: bool,
}

impl Tracker {
    fn new(initial: f64) -> Self {
        Self {
            prev: (0.0, initial),
            rise: None,
            peak: Overshoot { fraction: 0.0, time_s: 0.0 },
            interpolate: true,
            diverged: false,
        }
    }

    fn push(&mut self, t: f64, y: f64) {
        let (tp, yp) = self.prev;
        if self.rise.is_none() && y <= SETTLED_FRACTION {
            self.rise = Some(if self.interpolate && yp > SETTLED_FRACTION {
                tp + (t - tp) * (yp - SETTLED_FRACTION) / (yp - y)
            } else {
                t
            });
        }
        if -y > self.peak.fraction {
            self.peak = Overshoot { fraction: -y, time_s: t };
        }
        if !y.is_finite() || y.abs() > 1e6 {
            self.diverged = true;
        }
        self.prev = (t, y);
    }

    /// Done once risen, five rise times have passed (beyond the first,
    /// largest overshoot of these loops) and little is left.
    fn finished(&self) -> bool {
        self.diverged
            || self.rise.is_some_and(|rise| self.prev.0 >= 5.0 * rise && self.prev.1.abs() < 1e-3)
    }

    fn summary(&self) -> Result<StepSummary, AnalysisError> {
        match (self.diverged, self.rise) {
            (false, Some(rise_time_95_s)) => {
                Ok(StepSummary { rise_time_95_s, overshoot: self.peak })
            }
            _ => Err(AnalysisError::Unstable),
        }
    }
}
