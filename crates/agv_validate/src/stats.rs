//! The statistics a validation reports: proportions with their exact
//! Clopper–Pearson interval, summaries of signed errors, medians, and the
//! exact two-sided sign test for paired comparisons.
//!
//! Invariants (tested below): the Clopper–Pearson interval always contains
//! the observed rate, is `[0, 1]` for no trials, reaches 0 (1) exactly when
//! no (every) trial succeeded, and matches published values; summaries of
//! no values are `None`, never zero.

use serde::{Deserialize, Serialize};
use statrs::distribution::{Beta, ContinuousCDF};

/// Two-sided confidence level of every interval a validation reports.
pub const CONFIDENCE: f64 = 0.95;

/// `hits` successes in `trials`, with the exact (Clopper–Pearson, 1934)
/// 95 % interval on the underlying rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Proportion {
    pub hits: u64,
    pub trials: u64,
    /// `hits / trials`; `None` without trials.
    pub rate: Option<f64>,
    pub ci_low: f64,
    pub ci_high: f64,
}

impl Proportion {
    pub fn new(hits: u64, trials: u64) -> Self {
        let (ci_low, ci_high) = clopper_pearson(hits, trials, CONFIDENCE);
        Self {
            hits,
            trials,
            rate: (trials > 0).then(|| hits as f64 / trials as f64),
            ci_low,
            ci_high,
        }
    }

    /// Whether a claimed rate is consistent with the data: inside the
    /// Clopper–Pearson interval (`None` without trials).
    pub fn contains(&self, claimed: f64) -> Option<bool> {
        (self.trials > 0).then_some(self.ci_low <= claimed && claimed <= self.ci_high)
    }

    /// Sum of two tallies of the same thing.
    pub fn plus(&self, other: &Proportion) -> Proportion {
        Proportion::new(self.hits + other.hits, self.trials + other.trials)
    }
}

/// The exact interval of Clopper and Pearson: the `α/2` quantile of
/// Beta(k, n − k + 1) and the `1 − α/2` quantile of Beta(k + 1, n − k).
pub fn clopper_pearson(hits: u64, trials: u64, confidence: f64) -> (f64, f64) {
    if trials == 0 || hits > trials {
        return (0.0, 1.0);
    }
    let alpha = 1.0 - confidence;
    let (k, n) = (hits as f64, trials as f64);
    let low = if hits == 0 {
        0.0
    } else {
        Beta::new(k, n - k + 1.0).map_or(0.0, |b| b.inverse_cdf(alpha / 2.0))
    };
    let high = if hits == trials {
        1.0
    } else {
        Beta::new(k + 1.0, n - k).map_or(1.0, |b| b.inverse_cdf(1.0 - alpha / 2.0))
    };
    (low.clamp(0.0, 1.0), high.clamp(0.0, 1.0))
}

/// Summary of signed errors (metres or radians, as named by the field
/// that holds it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorSummary {
    pub n: usize,
    /// Signed mean (bias).
    pub mean: f64,
    pub mean_abs: f64,
    /// Sample standard deviation (0 for one value).
    pub sd: f64,
    pub rms: f64,
    /// Largest |error|, with its sign.
    pub worst: f64,
}

impl ErrorSummary {
    /// `None` for no values (never a zero that looks like a perfect score).
    pub fn of(values: &[f64]) -> Option<Self> {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if finite.is_empty() {
            return None;
        }
        let n = finite.len();
        let nf = n as f64;
        let mean = finite.iter().sum::<f64>() / nf;
        let mean_abs = finite.iter().map(|v| v.abs()).sum::<f64>() / nf;
        let rms = (finite.iter().map(|v| v * v).sum::<f64>() / nf).sqrt();
        let sd = if n > 1 {
            (finite.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (nf - 1.0)).sqrt()
        } else {
            0.0
        };
        let worst =
            finite.iter().copied().fold(0.0_f64, |w, v| if v.abs() > w.abs() { v } else { w });
        Some(Self { n, mean, mean_abs, sd, rms, worst })
    }
}

/// Median of the finite values (`None` if there are none).
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 { v[m] } else { 0.5 * (v[m - 1] + v[m]) })
}

/// Exact two-sided sign test of paired differences (zeros dropped): the
/// probability, under "no difference", of a split at least as uneven.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SignTest {
    pub better: usize,
    pub worse: usize,
    pub ties: usize,
    pub p_value: f64,
}

impl SignTest {
    /// `deltas` are variant − baseline; `higher_is_better` says which sign
    /// is an improvement.
    pub fn of(deltas: &[f64], higher_is_better: bool) -> Self {
        let (mut better, mut worse, mut ties) = (0, 0, 0);
        for &d in deltas.iter().filter(|d| d.is_finite()) {
            if d == 0.0 {
                ties += 1;
            } else if (d > 0.0) == higher_is_better {
                better += 1;
            } else {
                worse += 1;
            }
        }
        Self { better, worse, ties, p_value: sign_test_p(better, worse) }
    }
}

/// `2 · P(X ≤ min(a, b))` for X ~ Binomial(a + b, ½), at most 1.
fn sign_test_p(a: usize, b: usize) -> f64 {
    let n = a + b;
    if n == 0 {
        return 1.0;
    }
    let k = a.min(b);
    // Sum in log space: C(n, i) / 2^n.
    let ln2n = n as f64 * std::f64::consts::LN_2;
    let mut ln_c = 0.0_f64; // ln C(n, 0)
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_c - ln2n).exp();
    }
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clopper_pearson_matches_published_values() {
        // 7 of 10: (0.347547, 0.933260) (e.g. R binom.test, Clopper & Pearson 1934).
        let (lo, hi) = clopper_pearson(7, 10, 0.95);
        assert!((lo - 0.347_547).abs() < 1e-5 && (hi - 0.933_260).abs() < 1e-5, "{lo} {hi}");
        // 0 of 20: upper = 1 − 0.025^(1/20).
        let (lo, hi) = clopper_pearson(0, 20, 0.95);
        assert_eq!(lo, 0.0);
        assert!((hi - (1.0 - 0.025_f64.powf(1.0 / 20.0))).abs() < 1e-9);
        let (lo, hi) = clopper_pearson(20, 20, 0.95);
        assert!((lo - 0.025_f64.powf(1.0 / 20.0)).abs() < 1e-9 && hi == 1.0);
        assert_eq!(clopper_pearson(0, 0, 0.95), (0.0, 1.0));
    }

    #[test]
    fn the_interval_contains_the_rate_and_narrows_with_trials() {
        for n in [1u64, 5, 40, 1000] {
            for k in 0..=n.min(40) {
                let p = Proportion::new(k, n);
                let r = p.rate.unwrap();
                assert!(p.ci_low <= r && r <= p.ci_high, "{k}/{n}");
            }
        }
        let small = Proportion::new(59, 100);
        let big = Proportion::new(590, 1000);
        assert!(big.ci_high - big.ci_low < small.ci_high - small.ci_low);
        assert_eq!(small.contains(0.95), Some(false));
        assert_eq!(Proportion::new(0, 0).contains(0.95), None);
    }

    #[test]
    fn summaries_of_nothing_are_absent() {
        assert_eq!(ErrorSummary::of(&[]), None);
        assert_eq!(median(&[f64::NAN]), None);
        let s = ErrorSummary::of(&[1.0, -3.0, 2.0]).unwrap();
        assert_eq!((s.n, s.mean, s.worst), (3, 0.0, -3.0));
        assert!((s.mean_abs - 2.0).abs() < 1e-12 && (s.sd - 7f64.sqrt()).abs() < 1e-12);
        assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), Some(2.5));
    }

    #[test]
    fn sign_test_is_exact() {
        // 9 better of 10: p = 2·(1 + 10)/1024.
        let t =
            SignTest::of(&[1.0; 9].iter().copied().chain([-1.0, 0.0]).collect::<Vec<_>>(), true);
        assert_eq!((t.better, t.worse, t.ties), (9, 1, 1));
        assert!((t.p_value - 22.0 / 1024.0).abs() < 1e-12);
        assert_eq!(SignTest::of(&[1.0, -1.0], true).p_value, 1.0);
        assert_eq!(SignTest::of(&[], false).p_value, 1.0);
    }
}

/// The consistency check of normalised estimation errors squared: over `n`
/// independent scalar errors with honest σ, `Σ NEES ~ χ²_n`, so the mean
/// lies within `[χ²_n(0.025), χ²_n(0.975)] / n` with 95 % probability.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeesSummary {
    pub n: u64,
    pub mean_nees: f64,
    /// 95 % bounds of the mean NEES under honest σ.
    pub bounds_95: [f64; 2],
    /// `mean_nees` within the bounds.
    pub consistent: bool,
}

impl NeesSummary {
    /// `None` for no values.
    pub fn of(values: &[f64]) -> Option<Self> {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let n = finite.len();
        let chi2 = statrs::distribution::ChiSquared::new(n as f64).ok()?;
        let mean_nees = finite.iter().sum::<f64>() / n as f64;
        let bounds_95 = [chi2.inverse_cdf(0.025) / n as f64, chi2.inverse_cdf(0.975) / n as f64];
        Some(Self {
            n: n as u64,
            mean_nees,
            bounds_95,
            consistent: (bounds_95[0]..=bounds_95[1]).contains(&mean_nees),
        })
    }
}

#[cfg(test)]
mod nees_tests {
    use super::*;

    #[test]
    fn the_nees_bounds_are_chi_square_quantiles_over_n() {
        // χ²_50: 32.357 and 71.420 (tables).
        let s = NeesSummary::of(&[1.0; 50]).unwrap();
        assert!((s.bounds_95[0] - 32.357 / 50.0).abs() < 1e-3, "{s:?}");
        assert!((s.bounds_95[1] - 71.420 / 50.0).abs() < 1e-3, "{s:?}");
        assert!(s.consistent);
        // Over-confident σ (errors 2σ on average) and over-cautious σ fail.
        assert!(!NeesSummary::of(&[4.0; 50]).unwrap().consistent);
        assert!(!NeesSummary::of(&[0.1; 50]).unwrap().consistent);
        assert_eq!(NeesSummary::of(&[]), None);
    }
}
