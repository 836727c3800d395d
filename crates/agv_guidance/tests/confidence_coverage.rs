//! Coverage of the §8.9 intervals on synthetic Gaussian lines: a seeded
//! generator (SplitMix64 + Box–Muller, written here) draws noisy sensor
//! readings along straight lines; least squares (eqs. 8.14, 8.15) fits them;
//! the fraction of trials whose interval holds the true value must be
//! within one percentage point of nominal.

use agv_guidance::sonar::confidence::{LineStats, position_interval};
use agv_guidance::sonar::offset::position_from_ranges;
use agv_types::config::Geometry;

struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in (0, 1).
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn gaussian(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Fit y = b0 + b1 x to `n` readings of the line `a + b x` at
/// x_i = i·dx with noise σ; return the end-point prediction and stats.
fn fit(rng: &mut Rng, n: usize, dx: f64, a: f64, b: f64, sigma: f64) -> (f64, LineStats) {
    let xs: Vec<f64> = (0..n).map(|i| i as f64 * dx).collect();
    let ys: Vec<f64> = xs.iter().map(|x| a + b * x + sigma * rng.gaussian()).collect();
    let nf = n as f64;
    let x_mean = xs.iter().sum::<f64>() / nf;
    let y_mean = ys.iter().sum::<f64>() / nf;
    let sxx: f64 = xs.iter().map(|x| (x - x_mean).powi(2)).sum();
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - x_mean) * (y - y_mean)).sum();
    let b1 = sxy / sxx; // eq. 8.14
    let b0 = y_mean - b1 * x_mean; // eq. 8.15
    let rss: f64 = xs.iter().zip(&ys).map(|(x, y)| (y - b0 - b1 * x).powi(2)).sum();
    let x_end = xs[n - 1];
    (
        b0 + b1 * x_end,
        LineStats { n, x_end_m: x_end, x_mean_m: x_mean, sxx_m2: sxx, residual_ss_m2: rss },
    )
}

const TRIALS: usize = 20_000;

/// Per-sensor coverage of the 97.5 % end-point interval.
fn sensor_coverage(n: usize, seed: u64) -> f64 {
    let mut rng = Rng(seed);
    // About ten readings per 100 ms at 100 Hz, 2 mm apart at 0.2 m/s;
    // σ = 1 mm (table 4.2); a line approaching the board at 3°.
    let (dx, a, b, sigma) = (0.002, 0.5, 3f64.to_radians().tan(), 0.001);
    let mut hits = 0;
    for _ in 0..TRIALS {
        let (y_hat, stats) = fit(&mut rng, n, dx, a, b, sigma);
        let half = stats.end_point_half_width_m(0.975).unwrap();
        if (y_hat - (a + b * stats.x_end_m)).abs() <= half {
            hits += 1;
        }
    }
    hits as f64 / TRIALS as f64
}

#[test]
fn sensor_end_point_coverage_is_97_5_percent() {
    for (n, seed) in [(3, 1), (5, 2), (10, 3), (19, 4)] {
        let c = sensor_coverage(n, seed);
        println!("n = {n}: coverage {:.4}", c);
        assert!((c - 0.975).abs() < 0.01, "n = {n}: {c}");
    }
}

#[test]
fn normal_quantile_would_undercover_small_n() {
    // The test can tell t from z: with z = 2.2414 (two-sided 97.5 %) and
    // n = 5 (3 dof) the coverage falls well short of 97.5 %.
    let mut rng = Rng(11);
    let mut hits = 0;
    for _ in 0..TRIALS {
        let (y_hat, s) = fit(&mut rng, 5, 0.002, 0.5, 0.0, 0.001);
        let half = 2.2414 * s.end_point_sd_m().unwrap();
        if (y_hat - 0.5).abs() <= half {
            hits += 1;
        }
    }
    let c = hits as f64 / TRIALS as f64;
    println!("z with n = 5: coverage {c:.4}");
    assert!(c < 0.965, "{c}");
}

#[test]
fn combined_position_coverage_is_95_percent() {
    let g = Geometry::default();
    let l = g.sensor_baseline_m();
    let mut rng = Rng(7);
    let (n, dx, sigma) = (10, 0.002, 0.001);
    let theta = 4f64.to_radians();
    let (rear0, slope) = (0.45, theta.tan());
    let front0 = rear0 + l * theta.sin();
    let mut both = 0;
    let (mut y_in, mut angle_in, mut angle_8_25_in) = (0, 0, 0);
    for _ in 0..TRIALS {
        let (r_hat, rs) = fit(&mut rng, n, dx, rear0, slope, sigma);
        let (f_hat, fs) = fit(&mut rng, n, dx, front0, slope, sigma);
        let (dr, df) =
            (rs.end_point_half_width_m(0.975).unwrap(), fs.end_point_half_width_m(0.975).unwrap());
        let x_end = rs.x_end_m;
        let (r_true, f_true) = (rear0 + slope * x_end, front0 + slope * x_end);
        let truth = position_from_ranges(&g, r_true, f_true).unwrap();
        let centre = position_from_ranges(&g, r_hat, f_hat).unwrap();
        let p = position_interval(&g, r_hat, f_hat, dr, df).unwrap();
        if (r_hat - r_true).abs() <= dr && (f_hat - f_true).abs() <= df {
            both += 1;
        }
        let inside = |v: f64, (lo, hi): (f64, f64)| lo <= v && v <= hi;
        if inside(truth.distance_m, p.distance_range_m)
            && (truth.distance_m - centre.distance_m).abs() <= p.distance_half_width_m
        {
            y_in += 1;
        }
        if inside(truth.angle_rad, p.angle_range_rad) {
            angle_in += 1;
        }
        if (truth.angle_rad - centre.angle_rad).abs() <= p.angle_half_width_rad {
            angle_8_25_in += 1;
        }
    }
    let f = |k: usize| k as f64 / TRIALS as f64;
    println!(
        "both sensors {:.4} (nominal 0.975² = 0.9506), y {:.4}, θ' (corners) {:.4}, θ' (8.25) {:.4}",
        f(both),
        f(y_in),
        f(angle_in),
        f(angle_8_25_in)
    );
    assert!((f(both) - 0.975 * 0.975).abs() < 0.01, "{}", f(both));
    // Both sensors inside ⇒ y and θ' inside: each at least the joint rate.
    assert!(f(y_in) >= f(both) && f(angle_in) >= f(both));
    assert!(f(y_in) >= 0.95 - 0.01 && f(angle_8_25_in) >= 0.95 - 0.01);
}
