//! The statistics of one sequence of readings: moments, robust spike
//! detection, the recursive filter of eq. 4.5 / 8.1, the integrated
//! autocorrelation time (for the effective sample size of a mean), and a
//! chi-square test of normality that respects the 0.8 MHz timer's
//! quantisation (§4.6.2).
//!
//! Invariant: functions return `None` (never NaN) when the data cannot
//! support the statistic.

use statrs::distribution::{ChiSquared, Continuous, ContinuousCDF, Normal};

/// Mean and sample standard deviation (n − 1), two-pass.
pub fn mean_std(x: &[f64]) -> Option<(f64, f64)> {
    if x.len() < 2 {
        return None;
    }
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let ss: f64 = x.iter().map(|v| (v - m) * (v - m)).sum();
    Some((m, (ss / (n - 1.0)).sqrt()))
}

/// Median of `x` (copied and sorted; NaN-free input).
pub fn median(x: &[f64]) -> Option<f64> {
    if x.is_empty() {
        return None;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    let hi = *v.get(k)?;
    Some(if v.len() % 2 == 1 { hi } else { 0.5 * (v.get(k - 1)? + hi) })
}

/// Spikes: readings further than `k` robust standard deviations
/// (1.4826 × the median absolute deviation) from the median. The thesis'
/// spurious readings (§8.3) are singular and far out; on Gaussian noise
/// `k = 5` flags 6 in 10⁷. A zero MAD (constant data) flags nothing.
pub fn spike_mask(x: &[f64], k: f64) -> Vec<bool> {
    let Some(med) = median(x) else { return Vec::new() };
    let dev: Vec<f64> = x.iter().map(|v| (v - med).abs()).collect();
    let mad = median(&dev).unwrap_or(0.0) * 1.4826;
    if mad <= 0.0 {
        return vec![false; x.len()];
    }
    dev.iter().map(|d| *d > k * mad).collect()
}

/// The recursive filter `y_i = (1 − α) y_{i−1} + α γ_i` (eq. 4.5 / 8.1),
/// started at `y_0 = γ_0`.
pub fn ewma(x: &[f64], alpha: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len());
    let mut y: Option<f64> = None;
    for &g in x {
        let next = match y {
            None => g,
            Some(p) => (1.0 - alpha) * p + alpha * g,
        };
        y = Some(next);
        out.push(next);
    }
    out
}

/// The white-noise ratio σ_filtered/σ_raw of eq. 4.5 in steady state:
/// `Var y = α² Σ (1−α)^{2k} σ² = α/(2 − α) σ²`.
pub fn white_noise_filter_ratio(alpha: f64) -> f64 {
    (alpha / (2.0 - alpha)).sqrt()
}

/// The thesis' ratio (eq. 8.2): `σ_f / σ = α / (1 − α)`.
pub fn thesis_filter_ratio(alpha: f64) -> f64 {
    alpha / (1.0 - alpha)
}

/// Integrated autocorrelation time `τ = 1 + 2 Σ_k ρ_k` by Geyer's initial
/// positive sequence (sum the pairs `ρ_{2m} + ρ_{2m+1}` while positive),
/// at most `max_lag` lags. `n / τ` is the effective sample size of the
/// mean. `None` for fewer than 20 readings or constant data.
pub fn autocorrelation_time(x: &[f64], max_lag: usize) -> Option<f64> {
    let n = x.len();
    if n < 20 {
        return None;
    }
    let m = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - m).collect();
    let c0: f64 = d.iter().map(|v| v * v).sum();
    if c0 <= 0.0 {
        return None;
    }
    let rho = |k: usize| -> f64 {
        d.iter().zip(d.get(k..).unwrap_or(&[])).map(|(a, b)| a * b).sum::<f64>() / c0
    };
    let mut tau = -1.0;
    let mut k = 0;
    let limit = max_lag.min(n / 2);
    while k < limit {
        let pair = rho(k) + rho(k + 1);
        if pair <= 0.0 {
            break;
        }
        tau += 2.0 * pair;
        k += 2;
    }
    Some(tau.max(f64::MIN_POSITIVE))
}

/// Sample skewness and excess kurtosis (moment estimators).
pub fn skew_kurtosis(x: &[f64]) -> Option<(f64, f64)> {
    let (m, _) = mean_std(x)?;
    let n = x.len() as f64;
    let (m2, m3, m4) = x.iter().fold((0.0, 0.0, 0.0), |(a, b, c), v| {
        let d = v - m;
        (a + d * d, b + d * d * d, c + d * d * d * d)
    });
    let (m2, m3, m4) = (m2 / n, m3 / n, m4 / n);
    if m2 <= 0.0 {
        return None;
    }
    Some((m3 / m2.powf(1.5), m4 / (m2 * m2) - 3.0))
}

/// A chi-square goodness-of-fit test of normality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChiSquare {
    pub statistic: f64,
    pub dof: usize,
    pub bins: usize,
}

impl ChiSquare {
    /// Upper-tail p-value.
    pub fn p_value(&self) -> Option<f64> {
        let d = ChiSquared::new(self.dof as f64).ok()?;
        Some(d.sf(self.statistic))
    }

    /// The sum of independent tests (statistics and degrees of freedom add).
    pub fn combine(tests: impl IntoIterator<Item = ChiSquare>) -> Option<ChiSquare> {
        tests.into_iter().reduce(|a, b| ChiSquare {
            statistic: a.statistic + b.statistic,
            dof: a.dof + b.dof,
            bins: a.bins + b.bins,
        })
    }
}

/// Chi-square test that integer timer counts `ticks` come from a normal
/// time of flight counted by a timer of random phase (§4.6.2: the start and
/// stop pulses fall anywhere within a clock cycle; the simulator does the
/// same): `n = ⌊x + u⌋`, `u ~ U(0, 1)`, `x ~ N(μ, σ²)` in ticks. Then
/// `P(n ≤ k) = ∫_k^{k+1} Φ((t − μ)/σ) dt = J(k+1) − J(k)` with
/// `J(t) = (t − μ) Φ(z) + σ φ(z)`, `z = (t − μ)/σ`; `n` is unbiased for x
/// and adds variance 1/6, so `μ` is the mean count and `σ² = s² − 1/6`.
///
/// Bins are whole ticks, `max(1, round(σ/3))` wide, spanning ±4σ; tail
/// bins are merged until each expects at least 5 counts. The two
/// estimated parameters cost two degrees of freedom: dof = bins − 3.
/// `None` when fewer than 4 bins remain or the data have no spread.
pub fn quantised_normal_chi_square(ticks: &[f64]) -> Option<ChiSquare> {
    let (mu, s) = mean_std(ticks)?;
    let var = s * s - 1.0 / 6.0;
    if var <= 0.0 {
        return None;
    }
    let sigma = var.sqrt();
    let normal = Normal::new(0.0, 1.0).ok()?;
    let j = |t: f64| {
        let z = (t - mu) / sigma;
        (t - mu) * normal.cdf(z) + sigma * normal.pdf(z)
    };
    let cum = |k: f64| (j(k + 1.0) - j(k)).clamp(0.0, 1.0); // P(n ≤ k)
    let width = (sigma / 3.0).round().max(1.0);
    let lo = (mu - 4.0 * sigma).floor();
    let hi = (mu + 4.0 * sigma).ceil();
    // Upper edges (inclusive, in ticks) of the bins; the last bin is open.
    let mut edges = Vec::new();
    let mut e = lo + width - 1.0;
    while e < hi {
        edges.push(e);
        e += width;
    }
    let n = ticks.len() as f64;
    let mut expected = Vec::with_capacity(edges.len() + 1);
    let mut prev = 0.0;
    for &e in &edges {
        let c = cum(e);
        expected.push((c - prev).max(0.0) * n);
        prev = c;
    }
    expected.push((1.0 - prev).max(0.0) * n);
    let mut observed = vec![0.0; expected.len()];
    for &t in ticks {
        let bin = edges.partition_point(|&e| e < t);
        if let Some(o) = observed.get_mut(bin) {
            *o += 1.0;
        }
    }
    // Merge from both tails until every bin expects ≥ 5.
    let mut bins: Vec<(f64, f64)> = expected.into_iter().zip(observed).collect();
    let merge_front = |b: &mut Vec<(f64, f64)>| {
        while b.len() > 1 && b.first().is_some_and(|f| f.0 < 5.0) {
            let f = b.remove(0);
            if let Some(next) = b.first_mut() {
                next.0 += f.0;
                next.1 += f.1;
            }
        }
    };
    merge_front(&mut bins);
    bins.reverse();
    merge_front(&mut bins);
    bins.reverse();
    if bins.iter().any(|b| b.0 < 5.0) {
        // A low interior bin: merge it into its neighbour.
        let mut merged: Vec<(f64, f64)> = Vec::with_capacity(bins.len());
        for b in bins {
            match merged.last_mut() {
                Some(last) if last.0 < 5.0 || b.0 < 5.0 => {
                    last.0 += b.0;
                    last.1 += b.1;
                }
                _ => merged.push(b),
            }
        }
        bins = merged;
    }
    if bins.len() < 4 {
        return None;
    }
    let statistic = bins.iter().map(|(e, o)| (o - e) * (o - e) / e).sum();
    Some(ChiSquare { statistic, dof: bins.len() - 3, bins: bins.len() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_sim::rng::SimRng;

    #[test]
    fn filter_ratio_of_white_noise_matches_theory_not_eq_8_2() {
        let mut g = SimRng::stream(1, 0);
        let x: Vec<f64> = (0..200_000).map(|_| g.gaussian()).collect();
        let y = ewma(&x, 0.2);
        let (_, s) = mean_std(&y[50..]).unwrap();
        let theory = white_noise_filter_ratio(0.2);
        assert!((theory - 1.0 / 3.0).abs() < 1e-12);
        assert!((s - theory).abs() < 0.005, "{s}");
        assert!((s - thesis_filter_ratio(0.2)).abs() > 0.07);
    }

    #[test]
    fn autocorrelation_time_of_white_and_filtered_noise() {
        let mut g = SimRng::stream(2, 0);
        let x: Vec<f64> = (0..50_000).map(|_| g.gaussian()).collect();
        let t = autocorrelation_time(&x, 1000).unwrap();
        assert!((t - 1.0).abs() < 0.1, "{t}");
        // AR(1) with φ = 0.8 (the filter): τ = (1 + φ)/(1 − φ) = 9.
        let y = ewma(&x, 0.2);
        let t = autocorrelation_time(&y, 1000).unwrap();
        assert!((t - 9.0).abs() < 1.0, "{t}");
        assert!(autocorrelation_time(&[1.0; 100], 10).is_none());
    }

    #[test]
    fn chi_square_accepts_quantised_gaussian_and_rejects_uniform() {
        let mut g = SimRng::stream(3, 0);
        let mut ps = Vec::new();
        for sigma in [1.5, 4.4, 20.0] {
            let ticks: Vec<f64> =
                (0..6000).map(|_| (1000.3 + sigma * g.gaussian() + g.uniform()).floor()).collect();
            let c = quantised_normal_chi_square(&ticks).unwrap();
            ps.push(c.p_value().unwrap());
            // Plain rounding to the nearest tick, without the random phase,
            // is not what the model assumes, but the mean is unbiased.
            let (m, _) = mean_std(&ticks).unwrap();
            assert!((m - 1000.3).abs() < 4.0 * sigma / 6000f64.sqrt() + 0.02);
        }
        assert!(ps.iter().all(|p| *p > 0.001), "{ps:?}");
        let flat: Vec<f64> = (0..6000).map(|_| (1000.0 + 40.0 * g.uniform()).floor()).collect();
        let c = quantised_normal_chi_square(&flat).unwrap();
        assert!(c.p_value().unwrap() < 1e-6, "{c:?}");
    }

    #[test]
    fn spikes_and_moments() {
        let mut x: Vec<f64> = (0..1000).map(|i| (i % 7) as f64 * 0.01).collect();
        x[500] = -5.0;
        let m = spike_mask(&x, 5.0);
        assert_eq!(m.iter().filter(|b| **b).count(), 1);
        assert!(m[500]);
        let mut g = SimRng::stream(4, 0);
        let z: Vec<f64> = (0..100_000).map(|_| g.gaussian()).collect();
        let (s, k) = skew_kurtosis(&z).unwrap();
        assert!(s.abs() < 0.03 && k.abs() < 0.06, "{s} {k}");
        assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), Some(2.5));
        assert!(mean_std(&[1.0]).is_none());
    }
}
