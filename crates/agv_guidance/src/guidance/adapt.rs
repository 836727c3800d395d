//! On-line estimation of the odometric factors E_d (`diameter_ratio`) and
//! E_b (`wheelbase_scale`) from the corrections (issue 11; §9.3 proposes
//! adapting the odometry to what the corrections measure).
//!
//! # Model
//!
//! Odometry integrates the heading as the sum of `Δθ = (Δd₁ − Δd₂)/(W_b E_b)`
//! (eq. 5.4) with `Δd₁ = n₁ k·2/(E_d + 1)`, `Δd₂ = n₂ k·2E_d/(E_d + 1)`.
//! With factors `p̂` in use and true ones `p`, the estimate's heading drifts
//! from the truth by `H·(p̂ − p)` to first order, where `H = Σ ∂Δθ/∂p`
//! over the intervals since the heading was last reset:
//!
//! ```text
//! ∂Δθ/∂E_d = −(Δd₁/(E_d + 1) + Δd₂/(E_d (E_d + 1))) / (W_b E_b)   (≈ −d̄/W_b)
//! ∂Δθ/∂E_b = −Δθ / E_b
//! ```
//!
//! A lateral correction (§4.3, §6.12) measures the heading, `θ_k` with σ
//! from its §8.9 interval. Between two measurements `j`, `k` at least
//! `min_travel_m` apart, the heading turned by the truth differs from the
//! odometric one by `z = (θ_k − θ_j) − ΣΔθ = H·(p − p̂) + v_k − v_j`: one
//! scalar observation of the factor error, with noise variance
//! `σ_k² + σ_j² + floor²`. A Kalman update of `p̂` (state: the two factors,
//! covariance `P`, a random walk `Q = q² s` per metre `s` so that a change
//! is tracked) follows; the next window starts at the next measurement, so
//! no measurement serves two windows and the noises are independent. The
//! filter never reads the estimate's heading, so how the corrections move
//! the estimate does not matter. E_d is observable on straight runs (its
//! `H` grows with distance), E_b only after turns (its `H` grows with the
//! angle turned): with no turn in a window the update leaves E_b and its
//! variance as they were.
//!
//! Invariants (tests below): deterministic (no clock, no randomness); the
//! estimates stay within `max_change` of the configured values; `P` stays
//! symmetric and positive definite; a fix with `H = 0` changes nothing
//! but restarting `H`.

use agv_types::config::{AdaptationConfig, BandConfig, Geometry};
use agv_types::state::AdaptationState;

/// The heading a lateral correction measured, for the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingFix {
    /// The measured global heading (rad).
    pub heading_rad: f64,
    /// σ of the measured heading (rad).
    pub sigma_rad: f64,
}

/// The filter's state.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryFilter {
    config: AdaptationConfig,
    /// Configured E_d and E_b (the prior means and the clamp centre).
    base: [f64; 2],
    /// Estimated E_d and E_b.
    estimate: [f64; 2],
    covariance: [[f64; 2]; 2],
    /// The measurement opening the current window.
    anchor: Option<HeadingFix>,
    /// Since the anchor: ∂θ/∂(E_d, E_b), the odometric turn ΣΔθ and the
    /// travel.
    sensitivity: [f64; 2],
    turned_rad: f64,
    travel_m: f64,
    fixes: u64,
}

impl OdometryFilter {
    pub fn new(config: &AdaptationConfig, geometry: &Geometry) -> Self {
        let v = config.prior_sigma * config.prior_sigma;
        let base = [geometry.diameter_ratio, geometry.wheelbase_scale];
        Self {
            config: config.clone(),
            base,
            estimate: base,
            covariance: [[v, 0.0], [0.0, v]],
            anchor: None,
            sensitivity: [0.0; 2],
            turned_rad: 0.0,
            travel_m: 0.0,
            fixes: 0,
        }
    }

    /// `geometry` with the estimated factors.
    pub fn geometry(&self, geometry: &Geometry) -> Geometry {
        Geometry {
            diameter_ratio: self.estimate[0],
            wheelbase_scale: self.estimate[1],
            ..geometry.clone()
        }
    }

    /// One odometric interval with wheel travels `d1_m`, `d2_m` (left,
    /// right) under the estimated factors and `wheelbase_m` (nominal W_b):
    /// grow the sensitivities and the random walk.
    pub fn accumulate(&mut self, d1_m: f64, d2_m: f64, wheelbase_m: f64) {
        let [e_d, e_b] = self.estimate;
        let w = wheelbase_m * e_b;
        if !(d1_m.is_finite() && d2_m.is_finite() && w > 0.0) {
            return;
        }
        let dtheta = (d1_m - d2_m) / w;
        let travel = 0.5 * (d1_m.abs() + d2_m.abs());
        if self.anchor.is_some() {
            self.sensitivity[0] -= (d1_m / (e_d + 1.0) + d2_m / (e_d * (e_d + 1.0))) / w;
            self.sensitivity[1] -= dtheta / e_b;
            self.turned_rad += dtheta;
            self.travel_m += travel;
        }
        let q = self.config.walk_per_sqrt_m.powi(2) * travel;
        self.covariance[0][0] += q;
        self.covariance[1][1] += q;
    }

    /// A lateral correction's measured heading: open a window, or close
    /// one at least `min_travel_m` long with a Kalman update (clamped to
    /// `max_change`); a shorter window waits for a later measurement.
    pub fn fix(&mut self, fix: HeadingFix) {
        if !(fix.heading_rad.is_finite() && fix.sigma_rad.is_finite()) {
            return;
        }
        let Some(anchor) = self.anchor else {
            self.anchor = Some(fix);
            self.sensitivity = [0.0; 2];
            self.turned_rad = 0.0;
            self.travel_m = 0.0;
            return;
        };
        if self.travel_m < self.config.min_travel_m {
            return;
        }
        // The innovation wrapped as a whole: across a half turn between
        // two boards the measured change alone is near ±π, and wrapping it
        // before subtracting the odometric turn would make it 2π off.
        let z = agv_types::angle::angle_diff(fix.heading_rad, anchor.heading_rad + self.turned_rad);
        let r = fix.sigma_rad.powi(2)
            + anchor.sigma_rad.powi(2)
            + self.config.heading_sigma_floor_rad.powi(2);
        let h = self.sensitivity;
        self.anchor = None;
        self.update(z, h, r);
    }

    /// Kalman update with the scalar observation `z = h·(p − p̂) + v`,
    /// `var v = r`.
    fn update(&mut self, z: f64, h: [f64; 2], r: f64) {
        let p = self.covariance;
        let ph = [p[0][0] * h[0] + p[0][1] * h[1], p[1][0] * h[0] + p[1][1] * h[1]];
        let s = h[0] * ph[0] + h[1] * ph[1] + r;
        if !(s.is_finite() && s > 0.0 && z.is_finite()) || h == [0.0; 2] {
            return;
        }
        let k = [ph[0] / s, ph[1] / s];
        for (i, ki) in k.iter().enumerate() {
            let lo = self.base[i] - self.config.max_change;
            let hi = self.base[i] + self.config.max_change;
            self.estimate[i] = (self.estimate[i] + ki * z).clamp(lo, hi);
        }
        // P − K (P H)ᵀ, symmetrised.
        let mut next = [[0.0; 2]; 2];
        for (i, row) in next.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell = p[i][j] - k[i] * ph[j];
            }
        }
        let off = 0.5 * (next[0][1] + next[1][0]);
        next[0][1] = off;
        next[1][0] = off;
        self.covariance = next;
        self.fixes += 1;
    }

    /// The band constants for one odometric step with wheel travels
    /// `d1_m`, `d2_m` (`adaptation.bands`): `α = 1 + ε`, `β = 1 − ε`,
    /// `ε = n σ` with `σ² = (σ_Ed/2)² + (σ_Eb τ)²`, `τ = |d₁ − d₂|/(|d₁| + |d₂|)`
    /// the step's share of turning: an error δ in E_d scales the wheels by
    /// `∓δ/2` (eq. 5.2 with `c₁ = 2k/(E_d+1)`), and one in E_b scales the
    /// heading change `(d₁ − d₂)/W` by δ, which the bands' heading spread
    /// `ε (d₁ + d₂)/W` (eq. 5.4 at the α/β extremes) covers when
    /// `ε ≥ δ τ`. Clamped to `[band_floor, configured α − 1]` (and β
    /// alike): never wider than the configuration's bands.
    pub fn band_constants(&self, d1_m: f64, d2_m: f64, bands: &BandConfig) -> BandConfig {
        let c = &self.config;
        let [var_d, var_b] = [self.covariance[0][0].max(0.0), self.covariance[1][1].max(0.0)];
        let sum = d1_m.abs() + d2_m.abs();
        let tau = if sum > 0.0 { (d1_m - d2_m).abs() / sum } else { 0.0 };
        let sigma = (var_d / 4.0 + var_b * tau * tau).sqrt();
        let eps = c.band_sigmas * sigma;
        let alpha = 1.0 + eps.clamp(c.band_floor.min(bands.alpha - 1.0), bands.alpha - 1.0);
        let beta = 1.0 - eps.clamp(c.band_floor.min(1.0 - bands.beta), 1.0 - bands.beta);
        BandConfig { alpha, beta, ..bands.clone() }
    }

    pub fn state(&self) -> AdaptationState {
        AdaptationState {
            diameter_ratio: self.estimate[0],
            wheelbase_scale: self.estimate[1],
            diameter_ratio_sigma: self.covariance[0][0].max(0.0).sqrt(),
            wheelbase_scale_sigma: self.covariance[1][1].max(0.0).sqrt(),
            fixes: self.fixes,
            band_epsilon: self.config.bands.then(|| {
                // ε of a straight step (the turning share adds σ_Eb).
                (self.config.band_sigmas * self.covariance[0][0].max(0.0).sqrt() / 2.0)
                    .max(self.config.band_floor)
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter(walk: f64) -> OdometryFilter {
        let config = AdaptationConfig { walk_per_sqrt_m: walk, ..AdaptationConfig::default() };
        OdometryFilter::new(&config, &Geometry::default())
    }

    /// True factors `truth`; `n` stretches of 1 m (with, when `turn`, a
    /// turn in the first half), a heading measurement (truth + `noise(i)`,
    /// σ `sigma`) after each.
    fn drive(
        f: &mut OdometryFilter,
        truth: [f64; 2],
        n: usize,
        turn: bool,
        sigma: f64,
        noise: impl Fn(usize) -> f64,
    ) {
        let g = Geometry::default();
        let tru = Geometry { diameter_ratio: truth[0], wheelbase_scale: truth[1], ..g.clone() };
        let mut heading = 0.0;
        f.fix(HeadingFix { heading_rad: heading + noise(0), sigma_rad: sigma });
        for i in 0..n {
            for step in 0..50 {
                // 2 cm per interval.
                // Turns to either side in alternate windows (a window
                // is every other stretch): with one direction only, E_d's
                // and E_b's sensitivities stay proportional and only their
                // combination is observable.
                let side = if (i / 2) % 2 == 0 { 0.1 } else { -0.1 };
                let (c1, c2) =
                    if turn && step < 25 { (1.0 + side, 1.0 - side) } else { (1.0, 1.0) };
                let counts = 0.02 / g.metres_per_count;
                let (n1, n2) = (counts * c1, counts * c2);
                let est = f.geometry(&g);
                let (t1, t2) =
                    (n1 * tru.left_metres_per_count(), n2 * tru.right_metres_per_count());
                heading += (t1 - t2) / tru.effective_wheelbase_m();
                let (e1, e2) =
                    (n1 * est.left_metres_per_count(), n2 * est.right_metres_per_count());
                f.accumulate(e1, e2, g.wheelbase_m);
            }
            f.fix(HeadingFix { heading_rad: heading + noise(i + 1), sigma_rad: sigma });
        }
    }

    #[test]
    fn a_diameter_ratio_error_is_learnt_on_straight_runs_and_e_b_is_left_alone() {
        let mut f = filter(0.0);
        drive(&mut f, [1.004, 1.0], 60, false, 0.001, |_| 0.0);
        let s = f.state();
        assert!((s.diameter_ratio - 1.004).abs() < 2e-4, "{s:?}");
        // No turn but E_d's own (odometric) one: E_b is next to
        // unobservable and keeps its prior.
        assert!((s.wheelbase_scale - 1.0).abs() < 1e-4, "{s:?}");
        assert!((s.wheelbase_scale_sigma - 0.005).abs() < 1e-4, "{s:?}");
        // One window per two measurements.
        assert!(s.diameter_ratio_sigma < 0.001 && s.fixes == 30, "{s:?}");
    }

    #[test]
    fn both_factors_are_learnt_with_turns_and_stay_within_the_clamp() {
        let mut f = filter(0.0);
        drive(&mut f, [1.003, 1.008], 200, true, 0.001, |_| 0.0);
        let s = f.state();
        assert!((s.diameter_ratio - 1.003).abs() < 5e-4, "{s:?}");
        assert!((s.wheelbase_scale - 1.008).abs() < 1e-3, "{s:?}");
        // A truth outside the clamp: held at configured ± max_change.
        let mut f = filter(0.0);
        drive(&mut f, [1.2, 1.0], 60, false, 0.001, |_| 0.0);
        assert!((f.state().diameter_ratio - 1.03).abs() < 1e-12, "{:?}", f.state());
    }

    #[test]
    fn normalised_errors_are_consistent_with_the_claimed_sigma() {
        // 200 seeded runs of 40 m with heading noise of the claimed σ (the
        // measurement's 1 mrad; the floor's 2 mrad is then conservative,
        // so it is set to a negligible value here): the squared error of
        // E_d over its variance (NEES, one dof) averages about 1.
        let mut total = 0.0;
        let runs = 200u64;
        for seed in 0..runs {
            let config = AdaptationConfig {
                walk_per_sqrt_m: 0.0,
                heading_sigma_floor_rad: 1e-6,
                ..AdaptationConfig::default()
            };
            let mut f = OdometryFilter::new(&config, &Geometry::default());
            let mut x = 0x9e37_79b9_7f4a_7c15u64 ^ (seed + 1).wrapping_mul(0x2545_f491_4f6c_dd1d);
            let mut uniform = move || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 11) as f64 / (1u64 << 53) as f64
            };
            // Box–Muller.
            let noise: Vec<f64> = (0..41)
                .map(|_| {
                    let (u, v) = (uniform().max(1e-300), uniform());
                    0.001 * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
                })
                .collect();
            drive(&mut f, [1.004, 1.0], 40, false, 0.001, |i| noise[i]);
            let s = f.state();
            total += ((s.diameter_ratio - 1.004) / s.diameter_ratio_sigma).powi(2);
        }
        let nees = total / runs as f64;
        // χ²(200)/200: 99 % within about [0.77, 1.26].
        assert!((0.77..1.26).contains(&nees), "mean NEES {nees}");
    }

    /// Boards on opposite sides of a circuit: the window from one to the
    /// other turns by about π, and the measured headings come wrapped to
    /// (−π, π]. The innovation must be wrapped as a whole (an earlier
    /// version wrapped the measured change alone and was driven 2π off,
    /// into its clamp, found by `validate`'s NEES on
    /// data/scenarios/adaptation-circuit.toml).
    #[test]
    fn half_turns_between_fixes_do_not_wrap_the_innovation_into_the_clamp() {
        let g = Geometry::default();
        let truth = [1.004, 1.0097];
        let tru = Geometry { diameter_ratio: truth[0], wheelbase_scale: truth[1], ..g.clone() };
        let mut f = filter(0.0);
        let mut heading = 0.0f64;
        f.fix(HeadingFix { heading_rad: heading, sigma_rad: 1e-3 });
        // Drive 2 cm intervals (`k`: half the track over the radius, 0
        // straight) until `done(travel, turn)`; the measured heading after.
        let mut drive = |f: &mut OdometryFilter, k: f64, done: &dyn Fn(f64, f64) -> bool| {
            let counts = 0.02 / g.metres_per_count;
            let (start, mut travel) = (heading, 0.0);
            while !done(travel, heading - start) {
                let (n1, n2) = ((counts * (1.0 + k)).round(), (counts * (1.0 - k)).round());
                let est = f.geometry(&g);
                let (t1, t2) =
                    (n1 * tru.left_metres_per_count(), n2 * tru.right_metres_per_count());
                heading += (t1 - t2) / tru.effective_wheelbase_m();
                travel += 0.02;
                let (e1, e2) =
                    (n1 * est.left_metres_per_count(), n2 * est.right_metres_per_count());
                f.accumulate(e1, e2, g.wheelbase_m);
            }
            agv_types::angle::wrap_pi(heading)
        };
        let fix = |f: &mut OdometryFilter, measured: f64| {
            f.fix(HeadingFix { heading_rad: measured, sigma_rad: 1e-3 });
        };
        let metre = |t: f64, _: f64| t >= 1.0 - 1e-9;
        for _ in 0..6 {
            // Along a board: fixes every metre (windows that see E_d
            // alone); then off it through a right-hand half turn of a
            // little over π on the truth (the path's π and the steering's
            // overshoot) to the board opposite: a window that sees both.
            for _ in 0..4 {
                let m = drive(&mut f, 0.0, &metre);
                fix(&mut f, m);
                fix(&mut f, m);
            }
            drive(&mut f, 0.0, &metre);
            drive(&mut f, 0.4, &|_, turn| turn >= std::f64::consts::PI + 0.02);
            let m = drive(&mut f, 0.0, &metre);
            fix(&mut f, m);
            fix(&mut f, m);
        }
        let s = f.state();
        assert!(s.fixes >= 10, "{s:?}");
        assert!((s.diameter_ratio - truth[0]).abs() < 5e-4, "{s:?}");
        assert!((s.wheelbase_scale - truth[1]).abs() < 1e-3, "{s:?}");
    }

    #[test]
    fn band_constants_follow_the_sigma_within_the_floor_and_the_configuration() {
        let bands = BandConfig::default();
        let config = AdaptationConfig { bands: true, ..AdaptationConfig::default() };
        let mut f = OdometryFilter::new(&config, &Geometry::default());
        // The prior σ 0.005: a straight step gets ε = 3 × 0.005 / 2.
        let b = f.band_constants(0.02, 0.02, &bands);
        assert!((b.alpha - 1.0075).abs() < 1e-12 && (b.beta - 0.9925).abs() < 1e-12, "{b:?}");
        // A spin on the spot (τ = 1) adds σ_Eb: capped at the configured 1.01/0.99.
        let b = f.band_constants(0.02, -0.02, &bands);
        assert_eq!((b.alpha, b.beta), (bands.alpha, bands.beta));
        // Converged: the floor.
        f.covariance = [[1e-10, 0.0], [0.0, 1e-10]];
        let b = f.band_constants(0.02, 0.021, &bands);
        assert!((b.alpha - 1.001).abs() < 1e-12 && (b.beta - 0.999).abs() < 1e-12, "{b:?}");
        assert_eq!(f.state().band_epsilon, Some(0.001));
        // Never wider than a configuration tighter than the floor.
        let tight = BandConfig { alpha: 1.0005, beta: 0.9995, ..bands.clone() };
        let b = f.band_constants(0.02, 0.02, &tight);
        assert_eq!((b.alpha, b.beta), (1.0005, 0.9995));
        // Without `adaptation.bands` the state says nothing of bands.
        let off = OdometryFilter::new(&AdaptationConfig::default(), &Geometry::default());
        assert_eq!(off.state().band_epsilon, None);
    }

    #[test]
    fn a_window_without_travel_or_sensitivity_changes_nothing() {
        let mut f = filter(0.0005);
        let before = f.state();
        f.fix(HeadingFix { heading_rad: 0.0, sigma_rad: 0.001 });
        f.fix(HeadingFix { heading_rad: 0.01, sigma_rad: 0.001 });
        assert_eq!(f.state(), before);
        f.fix(HeadingFix { heading_rad: f64::NAN, sigma_rad: 0.001 });
        assert_eq!(f.state(), before);
    }
}
