//! Critical damping on a root locus: the gain at which the two dominant
//! closed-loop poles meet on the real axis (the breakaway point).
//!
//! For an open loop `K · N(x)/D(x)` the closed-loop poles are the roots of
//! `D + K N`. On a real-axis segment of the locus `K(σ) = −D(σ)/N(σ)`; the
//! breakaway point is its maximum between the two dominant (rightmost)
//! real open-loop poles, where `D'N − DN' = 0`. The same construction is
//! used in the s-plane (eq. 7.15, table 7.1) and in the w-plane (table 7.2):
//! the variable is only a name.

use super::AnalysisError;
use super::poly::Rational;

/// Gain and double closed-loop pole at critical damping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalPoint {
    /// The loop gain (here always `k_pd`) for critical damping.
    pub gain: f64,
    /// The double closed-loop pole, on the real axis.
    pub double_pole: f64,
}

/// Imaginary parts below this (relative) count as real poles.
const REAL_TOLERANCE: f64 = 1e-7;
/// Grid used to bracket the maximum of `K(σ)` before refining.
const GRID: usize = 2000;

/// Breakaway point between the two rightmost real open-loop poles of
/// `open_loop` (per unit gain).
pub fn dominant_breakaway(open_loop: &Rational) -> Result<CriticalPoint, AnalysisError> {
    let mut real_poles: Vec<f64> = open_loop
        .den
        .roots()?
        .into_iter()
        .filter(|p| p.im.abs() <= REAL_TOLERANCE * (1.0 + p.re.abs()))
        .map(|p| p.re)
        .collect();
    real_poles.sort_by(|a, b| b.total_cmp(a));
    match real_poles.as_slice() {
        [hi, lo, ..] => breakaway_between(open_loop, *lo, *hi),
        _ => Err(AnalysisError::NoBreakaway),
    }
}

/// Breakaway point of the locus segment between the real poles `lo < hi`.
pub fn breakaway_between(
    open_loop: &Rational,
    lo: f64,
    hi: f64,
) -> Result<CriticalPoint, AnalysisError> {
    let gain_at = |s: f64| -open_loop.den.eval(s) / open_loop.num.eval(s);
    let width = hi - lo;
    if width.is_nan() || width <= 0.0 {
        return Err(AnalysisError::NoBreakaway);
    }
    let sigma = |i: usize| lo + width * i as f64 / GRID as f64;
    let best = (1..GRID)
        .map(|i| (i, gain_at(sigma(i))))
        .filter(|(_, k)| k.is_finite())
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let Some((i_best, k_best)) = best else {
        return Err(AnalysisError::NoBreakaway);
    };
    if k_best <= 0.0 {
        return Err(AnalysisError::NoBreakaway);
    }
    // Refine: dK/dσ ∝ −(D'N − DN') changes sign inside the bracket.
    let slope = open_loop
        .den
        .derivative()
        .mul(&open_loop.num)
        .sub(&open_loop.den.mul(&open_loop.num.derivative()));
    let (mut a, mut b) = (sigma(i_best - 1), sigma(i_best + 1));
    let mut fa = slope.eval(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let fm = slope.eval(m);
        if (fa <= 0.0) == (fm <= 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    let double_pole = 0.5 * (a + b);
    Ok(CriticalPoint { gain: gain_at(double_pole), double_pole })
}
