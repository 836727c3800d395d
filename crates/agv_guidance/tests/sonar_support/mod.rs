//! Synthetic sonar traces shaped like thesis figures 8.1–8.9, with a
//! deterministic generator (no randomness crate: the core's tests must be
//! reproducible bit for bit).
#![allow(dead_code)]

/// xorshift64* with Box–Muller normals.
pub struct Rng(u64, Option<f64>);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1, None)
    }
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.1.take() {
            return z;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        let r = (-2.0 * u1.ln()).sqrt();
        let t = 2.0 * std::f64::consts::PI * u2;
        self.1 = Some(r * t.sin());
        r * t.cos()
    }
}

/// A board parallel to the path with protruding notches (§4.2, §8.4).
#[derive(Clone, Debug)]
pub struct BoardModel {
    /// Range to the board face at sensor x = 0.
    pub distance_m: f64,
    /// d(range)/dx (heading), 0 for a parallel course.
    pub gradient: f64,
    pub notch_centres_m: Vec<f64>,
    pub notch_length_m: f64,
    pub notch_depth_m: f64,
    /// Height of the edge spikes (§8.4: range increase where the beam splits).
    pub spike_height_m: f64,
    /// Width of each spike on either side of an edge.
    pub spike_width_m: f64,
}

impl BoardModel {
    /// Defaults growing with range (§8.4, §8.5: spikes and fluctuation grow
    /// with distance).
    pub fn at(distance_m: f64, notch_centres_m: Vec<f64>) -> Self {
        Self {
            distance_m,
            gradient: 0.0,
            notch_centres_m,
            notch_length_m: 0.10,
            notch_depth_m: 0.04,
            spike_height_m: 0.01 + 0.02 * distance_m,
            spike_width_m: 0.015,
        }
    }

    /// Noise-free range at sensor x: the notch shape of figure 8.4a,
    /// mirror-symmetric about the notch centre (§8.7).
    pub fn range_m(&self, x_m: f64) -> f64 {
        let base = self.distance_m + self.gradient * x_m;
        let half = self.notch_length_m / 2.0;
        let (w, h, dd) = (self.spike_width_m, self.spike_height_m, self.notch_depth_m);
        for &c in &self.notch_centres_m {
            let a = (x_m - c).abs();
            if a <= half + w {
                return if a > half {
                    base + h * (1.0 - (a - half) / w)
                } else if a >= half - w {
                    base - dd + h * (1.0 - (half - a) / w)
                } else {
                    base - dd
                };
            }
        }
        base
    }
}

/// Raw σ three times the filtered σ of table 4.2 (§4.6.3), 0°: the factor
/// √((2 − α)/α) of the recursive filter with α = 0.2 on white noise, as the
/// simulator uses (`agv_sim::sonar::white_noise_raw_to_filtered`; §4.6.3's
/// "factor of four" would leave 4/3 of the table after the filter).
pub fn raw_sigma_m(distance_m: f64) -> f64 {
    let table = [(0.2, 0.023), (0.3, 0.05), (0.5, 0.06), (0.8, 0.1), (1.0, 0.17)];
    let mut prev = table[0];
    for &(d, s) in &table {
        if distance_m <= d {
            let f = if d > prev.0 { (distance_m - prev.0) / (d - prev.0) } else { 0.0 };
            return RAW_TO_FILTERED * (prev.1 + (s - prev.1) * f.clamp(0.0, 1.0)) / 100.0;
        }
        prev = (d, s);
    }
    RAW_TO_FILTERED * 0.17 / 100.0
}

/// √((2 − α)/α) for α = 0.2.
const RAW_TO_FILTERED: f64 = 3.0;

/// A pass along the board: per control interval, the readings
/// `(vehicle_x, range)`; the sensor sits `sensor_ahead_m` ahead of the
/// reference point. 100 Hz readings, 100 ms intervals.
pub fn board_pass(
    board: &BoardModel,
    speed_m_s: f64,
    x_start_m: f64,
    x_end_m: f64,
    sensor_ahead_m: f64,
    sigma_m: f64,
    rng: &mut Rng,
) -> Vec<Vec<(f64, f64)>> {
    let step = speed_m_s * 0.01;
    let n = ((x_end_m - x_start_m) / step).round() as usize;
    let mut out = Vec::new();
    let mut interval = Vec::new();
    for i in 0..n {
        let x = x_start_m + step * i as f64;
        let r = board.range_m(x + sensor_ahead_m) + sigma_m * rng.normal();
        interval.push((x, r));
        if interval.len() == 10 {
            out.push(std::mem::take(&mut interval));
        }
    }
    if !interval.is_empty() {
        out.push(interval);
    }
    out
}
