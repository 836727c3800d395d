//! Seeded, portable random streams.
//!
//! Invariants:
//! * A stream is a pure function of `(seed, stream id)`: PCG-64 (MCG
//!   variant, `rand_pcg::Pcg64Mcg`) seeded through `rand_core`'s
//!   documented, platform-independent `seed_from_u64`, after mixing the
//!   stream id into the seed with SplitMix64.
//! * Every model draws from its own stream, so enabling a sensor or a
//!   fault never changes the numbers another model sees.
//! * Gaussians use the Box–Muller transform evaluated with the `libm`
//!   crate (a pure-Rust port of musl's libm), not the platform's maths
//!   library, so the same seed gives bit-identical output on any platform.

use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Stream identifiers: one per model that draws random numbers.
pub(crate) mod stream {
    pub const ODOMETRY_LEFT: u64 = 1;
    pub const ODOMETRY_RIGHT: u64 = 2;
    pub const UNEVENNESS: u64 = 3;
    pub const ENCODER_PHASE: u64 = 4;
    /// Sonar sensor `k` (index in `SensorId::ALL`) uses `SONAR_BASE + k`.
    pub const SONAR_BASE: u64 = 16;
    /// The heavy-tail draws of sensor `k` (`SonarNoise::student_t_nu`)
    /// use `SONAR_TAIL_BASE + k`, so that the main stream keeps its four
    /// draws per transmit and a Gaussian rig's readings stay as they were.
    pub const SONAR_TAIL_BASE: u64 = 32;
}

/// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective mixer.
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One seeded random stream.
#[derive(Debug, Clone)]
pub struct SimRng {
    inner: Pcg64Mcg,
    spare_gaussian: Option<f64>,
}

impl SimRng {
    /// The stream `stream_id` of the run seeded with `seed`.
    pub fn stream(seed: u64, stream_id: u64) -> Self {
        let mixed = splitmix64(seed ^ splitmix64(stream_id));
        Self { inner: Pcg64Mcg::seed_from_u64(mixed), spare_gaussian: None }
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.inner.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// True with probability `p` (`p` ≤ 0 never, ≥ 1 always).
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform() < p
    }

    /// Standard normal deviate (Box–Muller, both values used in turn).
    pub fn gaussian(&mut self) -> f64 {
        if let Some(z) = self.spare_gaussian.take() {
            return z;
        }
        // u1 in (0, 1] so that ln(u1) is finite.
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let radius = (-2.0 * libm::log(u1)).sqrt();
        let phase = std::f64::consts::TAU * u2;
        self.spare_gaussian = Some(radius * libm::sin(phase));
        radius * libm::cos(phase)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<f64> = (0..8)
            .map({
                let mut r = SimRng::stream(7, 1);
                move |_| r.uniform()
            })
            .collect();
        let b: Vec<f64> = (0..8)
            .map({
                let mut r = SimRng::stream(7, 1);
                move |_| r.uniform()
            })
            .collect();
        let c: Vec<f64> = (0..8)
            .map({
                let mut r = SimRng::stream(7, 2);
                move |_| r.uniform()
            })
            .collect();
        let d: Vec<f64> = (0..8)
            .map({
                let mut r = SimRng::stream(8, 1);
                move |_| r.uniform()
            })
            .collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }

    #[test]
    fn gaussian_moments() {
        let mut r = SimRng::stream(1, 99);
        let n = 40_000;
        let xs: Vec<f64> = (0..n).map(|_| r.gaussian()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        // Standard errors: 1/√n = 0.005 for the mean, √(2/n) = 0.007 for the variance.
        assert!(mean.abs() < 0.025, "mean {mean}");
        assert!((var - 1.0).abs() < 0.035, "variance {var}");
    }

    #[test]
    fn uniform_in_unit_interval() {
        let mut r = SimRng::stream(3, 3);
        for _ in 0..10_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
        }
    }
}
