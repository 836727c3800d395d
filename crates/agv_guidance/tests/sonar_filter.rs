//! Filter properties of thesis §8.2 and §8.3 (figures 8.1–8.3).
use crate::sonar_support;
use agv_guidance::sonar::filter::{FilterVerdict, SpikeFilter};
use sonar_support::Rng;

fn run(f: &mut SpikeFilter, ys: &[f64]) -> Vec<f64> {
    let pts: Vec<_> = ys.iter().enumerate().map(|(i, &y)| (i as f64 * 0.002, y)).collect();
    f.filter_batch(&pts).iter().map(|r| r.filtered_m).collect()
}

/// eq. 8.2: σ_f/σ on stationary white Gaussian noise. The EWMA's variance
/// ratio is α/(2−α), so σ_f/σ = √(α/(2−α)) = 1/3 for α = 0.2; the thesis'
/// eq. 8.2 states α/(1−α) = 1/4 (its measured "factor of four", §4.6.3).
#[test]
fn noise_reduction_matches_ewma_theory_not_eq_8_2() {
    let alpha = 0.2;
    let sigma = 0.002;
    let mut rng = Rng::new(42);
    let mut f = SpikeFilter::new(alpha, 0.03);
    let raw: Vec<f64> = (0..200_000).map(|_| 0.5 + sigma * rng.normal()).collect();
    let mut out = Vec::new();
    for chunk in raw.chunks(10) {
        out.extend(run(&mut f, chunk));
    }
    let tail = &out[1000..];
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    let sf = (tail.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / tail.len() as f64).sqrt();
    let ratio = sf / sigma;
    let theory = (alpha / (2.0 - alpha)).sqrt();
    println!(
        "sigma_f/sigma = {ratio:.4}; sqrt(a/(2-a)) = {theory:.4}; thesis a/(1-a) = {:.4}",
        alpha / (1.0 - alpha)
    );
    assert!((ratio - theory).abs() < 0.01, "{ratio}");
    assert!((ratio - alpha / (1.0 - alpha)).abs() > 0.05, "eq. 8.2 would be met: {ratio}");
}

/// Eq. 8.10: steady ramp lag (1−α) V T_s sin θ' / α = 2.7 mm at 0.2 m/s, 20°.
#[test]
fn ramp_lag_of_eq_8_10() {
    let (alpha, v, ts, th) = (0.2, 0.2, 0.01, 20f64.to_radians());
    let step = v * ts * th.sin();
    let analytic = (1.0 - alpha) * step / alpha;
    assert!((analytic - 0.002736).abs() < 1e-6, "{analytic}");
    let mut f = SpikeFilter::new(alpha, 0.03);
    let ys: Vec<f64> = (0..200).map(|i| 0.4 + step * i as f64).collect();
    let out = run(&mut f, &ys);
    let lag = ys[199] - out[199];
    println!("ramp lag {lag:.6} m (analytic {analytic:.6})");
    assert!((lag - analytic).abs() < 1e-9, "{lag}");
}

/// Figure 8.2: single low spikes vanish completely (α = 0).
#[test]
fn single_spikes_vanish() {
    let mut f = SpikeFilter::new(0.2, 0.03);
    let mut ys = vec![0.45; 60];
    for &i in &[7, 19, 33, 48] {
        ys[i] = 0.30; // transmit-coupling lows of figure 8.2
    }
    ys[25] = 0.55; // and a high one (figure 8.3a)
    let pts: Vec<_> = ys.iter().enumerate().map(|(i, &y)| (i as f64 * 0.002, y)).collect();
    let out = f.filter_batch(&pts);
    assert!(out.iter().all(|r| (r.filtered_m - 0.45).abs() < 1e-12));
    assert_eq!(out.iter().filter(|r| r.verdict == FilterVerdict::Spike).count(), 5);
}

/// Figures 8.1, 8.3: a notch's 4 cm level change survives; the filter
/// settles on the new level as a plain EWMA would.
#[test]
fn level_change_survives() {
    let mut f = SpikeFilter::new(0.2, 0.03);
    let mut ys = vec![0.50; 20];
    ys.extend(vec![0.46; 40]);
    let pts: Vec<_> = ys.iter().enumerate().map(|(i, &y)| (i as f64 * 0.002, y)).collect();
    let out = f.filter_batch(&pts);
    assert_eq!(out[20].verdict, FilterVerdict::LevelChange);
    assert!((out[20].filtered_m - (0.8 * 0.50 + 0.2 * 0.46)).abs() < 1e-12);
    assert!((out[59].filtered_m - 0.46).abs() < 1e-5);
}

/// A suspect reading whose successor lies in the middle third gets α/2 at
/// the midpoint (figure 8.3, our linear choice).
#[test]
fn middle_third_is_cautious() {
    let mut f = SpikeFilter::new(0.2, 0.03);
    let out = f.filter_batch(&[(0.0, 0.50), (0.002, 0.56), (0.004, 0.53)]);
    assert_eq!(out[1].verdict, FilterVerdict::Cautious);
    assert!((out[1].alpha - 0.1).abs() < 1e-12);
}
