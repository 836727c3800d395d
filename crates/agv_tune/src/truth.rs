//! Batch estimation of the odometric constants against ground truth,
//! after Antonelli, Chiaverini & Fusco (2005), "A calibration method for
//! odometry of mobile robots based on the least-squares technique"
//! (IEEE Trans. Robotics 21(5)), in the odometry of thesis §5.6.
//!
//! # Model
//!
//! Each wheel travels `Δd₁ = c₁ n₁` (left) and `Δd₂ = c₂ n₂` (right) for
//! `n` counts (eq. 5.2; `c₁ = k·2/(E_d+1)`, `c₂ = k·2E_d/(E_d+1)`) and the
//! heading changes by `(Δd₁ − Δd₂)/W` (eq. 5.4, θ clockwise: more travel
//! on the left turns right). Over a window between two truth samples the
//! true heading change is therefore exactly linear in `x₁ = c₁/W`,
//! `x₂ = c₂/W`:
//!
//! ```text
//! Δθ_j = N₁ⱼ x₁ − N₂ⱼ x₂ + ε_j              (step 1, heading)
//! ```
//!
//! whatever the path in between. Given `E_d = x₂/x₁`, each frame `f` of a
//! window moves the reference point by `d̄_f sinc(δθ_f/2) u(θ_f + δθ_f/2)`
//! (eqs. 5.5–5.16 in closed form, `u(φ) = (cos φ, sin φ)`), with the true
//! headings; its mean travel `d̄_f = k (c₁' n₁f + c₂' n₂f)/2`
//! (`c' = c/k`) is linear in `k`, so the window's true displacement,
//! projected on the direction the counts predict, is
//!
//! ```text
//! |D_j|_along = k |T_j| + η_j,   T_j = Σ_f (c₁' n₁f + c₂' n₂f)/2 · sinc(δθ_f/2) u(θ_f + δθ_f/2)
//! ```
//!
//! (step 2, translation). Then `W = 2k/(x₁ + x₂)`, `E_b = W / W_b`.
//!
//! # Noise and windows
//!
//! The counts are quantised: a window's count is off by the difference of
//! the fractional counts at its two end samples. Windows are chosen
//! between truth samples with at least `window_travel_m` of wheel travel,
//! measured on the *true* path (ending a window when a count ticks over
//! would bias its end point's quantisation), and follow each other
//! without gaps, so consecutive windows share an end sample. The noise
//! model of each fit is therefore tridiagonal: per end sample a
//! quantisation variance known from the model (a uniform fractional count
//! on each wheel: `(x₁² + x₂²)/12` for the heading, `k²(c₁'² + c₂'²)/48`
//! along the track, times the projections), shared with the neighbouring
//! window with the opposite sign, plus an independent random part
//! `σ_w² × travel` from the wheel noise (below). Each step is solved by
//! generalised least squares (Aitken; the tridiagonal `Σ` factored as
//! `LDLᵀ` by the Thomas algorithm), which uses the long-range information
//! that the telescoping quantisation leaves (a window's error does not
//! grow with its length). The parameter covariance is `(AᵀΣ⁻¹A)⁻¹`,
//! propagated to (k, E_d, E_b) to first order (the small dependence of
//! step 2 on step 1's `E_d` is neglected). Intervals are Student-t with
//! each fit's residual degrees of freedom.
//!
//! # Wheel noise
//!
//! Each wheel's ground travel departs from its rotation by a random walk
//! of variance `σ_d²` per metre, independently of the other (slip, tyre;
//! the simulator's `random_travel_sigma`), plus travel that both wheels
//! share, `σ_c²` per metre (floor texture and tiles, §4.4.1 item 1: it
//! moves the vehicle along and does not turn it). The wheels' travels sum
//! to twice the centre's, so per metre of centre travel the heading fit's
//! random variance is `σ_w² = 2σ_d²/W²` and the translation fit's
//! `σ_d²/2 + σ_c²` (the mean of the two wheels). `σ_d` is taken as given
//! ([`TruthOptions::wheel_noise_m_per_sqrt_m`]) or estimated by restricted
//! maximum likelihood (REML: Patterson & Thompson 1971) of both fits
//! jointly, pooled over all the runs of the call, on a grid of 0.05
//! decade, with its profile-likelihood interval; `σ_c` always from the
//! translation fit, as the part of its noise beyond `σ_d²/2`. (One shared
//! parameter without `σ_c` let the tiles of §8.10.3's floor, seen in the
//! translation, inflate the heading fit's σ: three runs there no longer
//! determined E_d.)
//!
//! The quantisation dominates every window (6.3 mm counts) and the random
//! walk shows only over many windows, so **one run hardly determines
//! σ_d²** (its interval usually reaches 0), yet the σ of the long-range
//! fit rests on it. Measured on the simulator's `tune-laps` runs
//! (`scripts/tune-experiment.sh`, 2026-12-22), the intervals cover the
//! truth (E_d / E_b / k) in
//!
//! * 83.5 / 95 / 87 % of 200 runs each estimated alone (mean squared
//!   normalised errors 1.92 / 1.20 / 1.78: σ of E_d and k too small by
//!   ~1.4; with `σ_d` shared by both fits and no `σ_c`, 90.5 / 96 /
//!   85.5 %);
//! * 95.5 / 96.5 / 97.5 % of the same runs each with the wheel noise of
//!   50 held-out runs pooled (0.133 mm/√m, 95 % [0.106, 0.159]; mean
//!   squares 0.90 / 0.97 / 0.76),
//!
//! so the way to trustworthy intervals from one run is `--wheel-noise`
//! from a calibration set of the same vehicle; the CLI warns when the
//! logs hardly determine the noise. (Before, σ_w² came from each fit's
//! ordinary residuals and the covariance was scaled up by `χ²/(m − p)`:
//! 82 / 92.5 / 81.5 %. Rejected earlier, each measured: choosing σ_w² so
//! that `χ² = m − p`; REML on each fit separately; the upper end of its
//! likelihood interval (σ twice too large); a posterior mean under a flat
//! prior; a delete-a-group jackknife, which breaks the telescoping chain;
//! Newey–West on the window scores. And the 200 seeds had shared one
//! quantisation draw until the scenario drew each wheel's encoder phase:
//! a common offset of −0.36 / +0.57 σ in the mean errors.)
//!
//! # Identifiability
//!
//! Straight lines give `N₁x₁ ≈ N₂x₂` in every window: the scale `x₁ + x₂`,
//! i.e. the wheelbase, is not determined ([`TuneError::NoTurn`]). The
//! estimator refuses (never returns a number that means nothing) when the
//! heading fit's information matrix is ill-conditioned, when there are
//! too few windows, or when a parameter's relative σ exceeds its limit in
//! [`TruthOptions`].
//! With [`TruthOptions::hold_wheelbase`] the wheelbase is held at the
//! logs' value and straight runs determine `k` and `E_d` (the ratio of the
//! counts at zero turn): a route that never turns needs no `E_b`.
//!
//! Invariants: pure; the runs must share one vehicle (the nominal
//! geometry keys are compared exactly); headings are unwrapped sample to
//! sample (a true turn of less than π per sample interval).

use agv_types::Pose;
use agv_types::angle::wrap_pi;
use agv_types::config::Geometry;

use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::TuneError;
use crate::linalg::{inverse_2x2, rcond_2x2, sandwich};
use crate::params::{Estimate, OdometricEstimate, WheelNoise};

/// One truth sample of a run: cumulative encoder counts since the run's
/// first sample (unwrapped) and the true pose at the same stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CountedPose {
    pub stamp_ns: u64,
    pub left_counts: i64,
    pub right_counts: i64,
    pub true_pose: Pose,
}

/// One log's samples, with the vehicle configuration it was recorded
/// with.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthRun {
    /// Names the log in errors.
    pub source: String,
    pub geometry: Geometry,
    pub samples: Vec<CountedPose>,
}

/// Settings of the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthOptions {
    /// Least mean wheel travel of a window.
    pub window_travel_m: f64,
    /// Fewest windows of each fit.
    pub min_windows: usize,
    /// Largest accepted relative σ of `k`, `E_d` and `E_b`.
    pub max_relative_sd_metres_per_count: f64,
    pub max_relative_sd_diameter_ratio: f64,
    pub max_relative_sd_wheelbase: f64,
    /// Confidence of the intervals.
    pub confidence: f64,
    /// Hold `E_b` at the logs' `geometry.wheelbase_scale` and estimate `k`
    /// and `E_d` alone: what straight runs determine (module docs,
    /// "Identifiability").
    pub hold_wheelbase: bool,
    /// The wheels' random travel noise, σ of each wheel's ground travel
    /// against its rotation per √metre (module docs, "Wheel noise"); `None`
    /// estimates it from the runs (restricted maximum likelihood, pooled
    /// over all of them). The travel both wheels share is estimated from
    /// the runs either way.
    pub wheel_noise_m_per_sqrt_m: Option<f64>,
}

impl Default for TruthOptions {
    fn default() -> Self {
        Self {
            window_travel_m: 1.0,
            min_windows: 8,
            max_relative_sd_metres_per_count: 1e-3,
            max_relative_sd_diameter_ratio: 1e-3,
            max_relative_sd_wheelbase: 5e-3,
            confidence: 0.95,
            hold_wheelbase: false,
            wheel_noise_m_per_sqrt_m: None,
        }
    }
}

/// Below this total turn the logs are "straight lines only".
const MIN_TURN_DEG: f64 = 10.0;

/// Reciprocal condition below which the heading fit is singular.
const MIN_RCOND: f64 = 1e-10;

/// One estimation window (samples `start..=end` of one run).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Window {
    left_counts: f64,
    right_counts: f64,
    turn_rad: f64,
    /// Translation regressors of each wheel (per unit `c'`), world frame.
    left_travel: [f64; 2],
    right_travel: [f64; 2],
    displacement_m: [f64; 2],
    mean_counts: f64,
    /// True travel (m), and the true headings at the two end samples.
    travel_m: f64,
    start_heading_rad: f64,
    end_heading_rad: f64,
    /// Run index and window index within the run: windows `j`, `j + 1`
    /// of one run share an end sample.
    run: usize,
    index: usize,
}

/// The nominal geometry keys two runs must share.
fn geometry_keys(g: &Geometry) -> [(&'static str, f64); 5] {
    [
        ("counts_per_rev", f64::from(g.counts_per_rev)),
        ("metres_per_count", g.metres_per_count),
        ("wheelbase_m", g.wheelbase_m),
        ("diameter_ratio", g.diameter_ratio),
        ("wheelbase_scale", g.wheelbase_scale),
    ]
}

/// Check that all runs share one vehicle; its geometry.
pub fn common_geometry(runs: &[TruthRun]) -> Result<Geometry, TuneError> {
    let first = runs.first().ok_or(TuneError::NoRuns)?;
    for run in &runs[1..] {
        for ((key, a), (_, b)) in
            geometry_keys(&first.geometry).into_iter().zip(geometry_keys(&run.geometry))
        {
            if a.to_bits() != b.to_bits() {
                return Err(TuneError::MixedVehicles {
                    first: first.source.clone(),
                    second: run.source.clone(),
                    key,
                    first_value: a,
                    second_value: b,
                });
            }
        }
    }
    Ok(first.geometry.clone())
}

fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 { 1.0 - x * x / 6.0 } else { x.sin() / x }
}

/// The windows of one run (see the module docs).
fn windows(
    run: &TruthRun,
    run_index: usize,
    window_travel_m: f64,
) -> Result<Vec<Window>, TuneError> {
    let wheelbase_m = run.geometry.wheelbase_m;
    let s = &run.samples;
    let bad = |detail: String| TuneError::NoTruth { source_name: run.source.clone(), detail };
    if s.len() < 2 {
        return Err(bad(format!("{} sample(s), at least 2 needed", s.len())));
    }
    if let Some(p) = s.iter().find(|p| !p.true_pose.is_finite()) {
        return Err(bad(format!("a non-finite true pose at {} ns", p.stamp_ns)));
    }
    // Unwrapped true headings.
    let mut heading = Vec::with_capacity(s.len());
    heading.push(s[0].true_pose.heading_rad);
    for w in s.windows(2) {
        let last = heading.last().copied().unwrap_or(0.0);
        heading.push(last + wrap_pi(w[1].true_pose.heading_rad - w[0].true_pose.heading_rad));
    }
    let mut out = Vec::new();
    let mut start = 0;
    while start + 1 < s.len() {
        let mut end = start + 1;
        let mut left_travel = [0.0; 2];
        let mut right_travel = [0.0; 2];
        let mut done = false;
        let mut travelled_m = 0.0;
        while end < s.len() {
            let f = end - 1;
            let n1 = (s[end].left_counts - s[f].left_counts) as f64;
            let n2 = (s[end].right_counts - s[f].right_counts) as f64;
            let dth = heading[end] - heading[f];
            let (sin, cos) = (heading[f] + 0.5 * dth).sin_cos();
            let chord = sinc(0.5 * dth);
            left_travel[0] += 0.5 * n1 * chord * cos;
            left_travel[1] += 0.5 * n1 * chord * sin;
            right_travel[0] += 0.5 * n2 * chord * cos;
            right_travel[1] += 0.5 * n2 * chord * sin;
            // The window's length by the *true* wheel travel (nominal
            // wheelbase), not by the counts: ending a window when a count
            // ticks over would bias its end point's quantisation.
            let ds = (s[end].true_pose.x_m - s[f].true_pose.x_m)
                .hypot(s[end].true_pose.y_m - s[f].true_pose.y_m);
            let spin = 0.5 * wheelbase_m * dth.abs();
            travelled_m += ds.max(spin);
            if travelled_m >= window_travel_m {
                done = true;
                break;
            }
            end += 1;
        }
        if !done {
            break;
        }
        let (a, b) = (&s[start], &s[end]);
        let left_counts = (b.left_counts - a.left_counts) as f64;
        let right_counts = (b.right_counts - a.right_counts) as f64;
        out.push(Window {
            left_counts,
            right_counts,
            turn_rad: heading[end] - heading[start],
            left_travel,
            right_travel,
            displacement_m: [b.true_pose.x_m - a.true_pose.x_m, b.true_pose.y_m - a.true_pose.y_m],
            mean_counts: 0.5 * (left_counts.abs() + right_counts.abs()),
            travel_m: travelled_m,
            start_heading_rad: heading[start],
            end_heading_rad: heading[end],
            run: run_index,
            index: out.len(),
        });
        // Contiguous: the next window starts at this one's end sample (the
        // shared quantisation is in the noise model, see `gls`).
        start = end;
    }
    Ok(out)
}

/// Windows `a`, `b` share an end sample.
fn adjacent(a: &Window, b: &Window) -> bool {
    a.run == b.run && a.index + 1 == b.index
}

/// One equation `y = a·β + ε` of a fit (`β` of 1 or 2 unknowns; `a[1]`
/// unused for 1), with its error's quantisation part: variance
/// `quantisation_own`, covariance `quantisation_next` with the next row
/// (a shared end sample; 0 when not adjacent); the random part has
/// variance `σ_w² travel_m` (module docs, "Wheel noise").
#[derive(Debug, Clone, Copy)]
struct GlsRow {
    a: [f64; 2],
    y: f64,
    travel_m: f64,
    quantisation_own: f64,
    quantisation_next: f64,
}

/// A GLS fit: estimate, its covariance and the fit's restricted
/// likelihood.
#[derive(Debug, Clone, Copy)]
struct GlsFit {
    beta: [f64; 2],
    cov: [[f64; 2]; 2],
    /// The random variance per metre the fit was made at.
    sigma_w2: f64,
    /// `rᵀΣ⁻¹r` of the residuals, and the residual degrees of freedom.
    chi2: f64,
    dof: usize,
    /// The restricted (REML) log-likelihood of `sigma_w2`, up to a
    /// constant: `−½(log|Σ| + log|AᵀΣ⁻¹A| + χ²)` (Patterson & Thompson
    /// 1971; Harville 1977).
    restricted_log_likelihood: f64,
}

/// A symmetric positive definite tridiagonal matrix factored as `LDLᵀ`
/// (the Thomas algorithm): `Σ` of one fit's rows.
struct Tridiagonal {
    /// `D` (the pivots) and `o[j]/D[j]` (the multipliers), per row.
    pivot: Vec<f64>,
    multiplier: Vec<f64>,
    /// The off-diagonal, `o[j]` between rows `j` and `j + 1`.
    off: Vec<f64>,
}

impl Tridiagonal {
    /// Factor the matrix of diagonal `d` and off-diagonal `o`; `None` when
    /// a pivot is not positive (not positive definite).
    fn factor(d: &[f64], o: Vec<f64>) -> Option<Self> {
        let n = d.len();
        let (mut pivot, mut multiplier) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut prev_m = 0.0;
        for j in 0..n {
            let sub = if j > 0 { o[j - 1] } else { 0.0 };
            let p = d[j] - sub * prev_m;
            if p.is_nan() || p <= 0.0 {
                return None;
            }
            prev_m = o.get(j).copied().unwrap_or(0.0) / p;
            pivot.push(p);
            multiplier.push(prev_m);
        }
        Some(Self { pivot, multiplier, off: o })
    }

    /// `Σ⁻¹ r`.
    fn solve(&self, r: &[f64]) -> Vec<f64> {
        let n = self.pivot.len();
        let mut z = vec![0.0; n];
        let mut prev_z = 0.0;
        for j in 0..n {
            let sub = if j > 0 { self.off[j - 1] } else { 0.0 };
            z[j] = (r[j] - sub * prev_z) / self.pivot[j];
            prev_z = z[j];
        }
        for j in (0..n.saturating_sub(1)).rev() {
            z[j] -= self.multiplier[j] * z[j + 1];
        }
        z
    }

    /// `log |Σ|`, the sum of the pivots' logarithms.
    fn log_det(&self) -> f64 {
        self.pivot.iter().map(|p| p.ln()).sum()
    }
}

/// The GLS fit of `rows` (`p` = 1 or 2 unknowns) for a random variance
/// per metre `sigma_w2`: Aitken's estimator, its covariance `(AᵀΣ⁻¹A)⁻¹`
/// and the restricted likelihood of `sigma_w2`. `None` when the noise
/// model or the information matrix is singular or a number not finite.
fn gls(rows: &[GlsRow], p: usize, sigma_w2: f64) -> Option<GlsFit> {
    let m = rows.len();
    if m <= p {
        return None;
    }
    let predict =
        |r: &GlsRow, b: [f64; 2]| r.a[0] * b[0] + if p == 2 { r.a[1] * b[1] } else { 0.0 };
    let d: Vec<f64> = rows.iter().map(|r| r.quantisation_own + sigma_w2 * r.travel_m).collect();
    let o: Vec<f64> = rows.iter().map(|r| r.quantisation_next).collect();
    let sigma = Tridiagonal::factor(&d, o)?;
    let col = |i: usize| -> Vec<f64> { rows.iter().map(|r| r.a[i]).collect() };
    let y: Vec<f64> = rows.iter().map(|r| r.y).collect();
    let z0 = sigma.solve(&col(0));
    let zy = sigma.solve(&y);
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let (beta, cov, log_det_information) = if p == 2 {
        let z1 = sigma.solve(&col(1));
        let (a0, a1) = (col(0), col(1));
        let (m00, m01, m11) = (dot(&a0, &z0), dot(&a0, &z1), dot(&a1, &z1));
        let inv = inverse_2x2(m00, m01, m11, MIN_RCOND)?;
        let (v0, v1) = (dot(&a0, &zy), dot(&a1, &zy));
        let beta = [inv[0][0] * v0 + inv[0][1] * v1, inv[1][0] * v0 + inv[1][1] * v1];
        (beta, inv, (m00 * m11 - m01 * m01).ln())
    } else {
        let m00 = dot(&col(0), &z0);
        if m00.is_nan() || m00 <= 0.0 {
            return None;
        }
        ([dot(&col(0), &zy) / m00, 0.0], [[1.0 / m00, 0.0], [0.0, 0.0]], m00.ln())
    };
    let resid: Vec<f64> = rows.iter().map(|r| r.y - predict(r, beta)).collect();
    let chi2 = dot(&resid, &sigma.solve(&resid));
    let restricted_log_likelihood = -0.5 * (sigma.log_det() + log_det_information + chi2);
    let fit = GlsFit { beta, cov, sigma_w2, chi2, dof: m - p, restricted_log_likelihood };
    let finite = fit.beta.iter().chain(fit.cov.iter().flatten()).all(|v| v.is_finite());
    (finite && restricted_log_likelihood.is_finite()).then_some(fit)
}

/// The random travel noise chosen for the fits (module docs, "Wheel
/// noise"): variances per metre travelled.
#[derive(Debug, Clone, Copy, PartialEq)]
struct NoiseChoice {
    /// `σ_d²` of each wheel, independently (m²/m).
    wheel_m2_per_m: f64,
    /// `σ_d²`'s profile-likelihood interval from the runs themselves
    /// (also when `σ_d²` is given: the check of the given value).
    wheel_interval_m2_per_m: [f64; 2],
    /// `σ_d²` was given, not the runs' own estimate.
    given: bool,
    /// `σ_c²` of the travel both wheels share (m²/m; the translation only).
    common_m2_per_m: f64,
}

impl NoiseChoice {
    /// The heading fit's `σ_w²` (rad²/m): both wheels' independent travel
    /// noise over the wheelbase, `Var(δd₁ − δd₂)/W² = 2σ_d²/W²` per metre
    /// of centre travel (the wheels' travels sum to twice the centre's);
    /// common travel does not turn.
    fn heading_sigma_w2(&self, wheelbase_m: f64) -> f64 {
        heading_sigma_w2(self.wheel_m2_per_m, wheelbase_m)
    }

    /// The translation fit's `σ_w²` (m²/m): the mean of the two wheels,
    /// `σ_d²/2 + σ_c²` per metre.
    fn translation_sigma_w2(&self) -> f64 {
        0.5 * self.wheel_m2_per_m + self.common_m2_per_m
    }
}

/// [`NoiseChoice::heading_sigma_w2`] of a wheel noise `σ_d²` (m²/m).
fn heading_sigma_w2(wheel_m2_per_m: f64, wheelbase_m: f64) -> f64 {
    2.0 * wheel_m2_per_m / (wheelbase_m * wheelbase_m)
}

/// Grid of `σ²/k²` (per metre) the restricted likelihood is searched
/// on: 0, then 10⁻¹⁰ to 10² in steps of 0.05 decade; ascending.
fn noise_grid() -> Vec<f64> {
    std::iter::once(0.0).chain((-200..=40).map(|e| 10f64.powf(f64::from(e) / 20.0))).collect()
}

/// The noise given ([`TruthOptions::wheel_noise_m_per_sqrt_m`]; then
/// checked against the runs) or by maximum restricted likelihood over the heading rows (`p_h` unknowns)
/// and the translation rows jointly, on [`noise_grid`]: the heading fit
/// sees `σ_d²` alone, the translation fit `σ_t² = σ_d²/2 + σ_c²`, so for
/// each `σ_d²` the translation's best `σ_t² ≥ σ_d²/2` is taken (its
/// likelihood on the grid, maximised over the grid's upper part: `σ_t²`
/// is rounded up to the grid, by at most 0.05 decade), and
/// `σ_d²`'s interval is where that profile is within `½χ²₁(confidence)`
/// of its maximum.
fn wheel_noise(
    heading: &[GlsRow],
    p_h: usize,
    translation: &[GlsRow],
    wheelbase_m: f64,
    k_m: f64,
    options: &TruthOptions,
) -> Result<NoiseChoice, TuneError> {
    let ill = |detail: String| TuneError::IllConditioned { what: "wheel noise", detail };
    let given = match options.wheel_noise_m_per_sqrt_m {
        Some(sd) if !(sd.is_finite() && sd >= 0.0) => {
            return Err(ill(format!("{sd} m/√m given: a finite σ ≥ 0 is needed")));
        }
        other => other.map(|sd| sd * sd),
    };
    let grid: Vec<f64> = noise_grid().into_iter().map(|r| r * k_m * k_m).collect();
    // The translation's restricted likelihood at each σ_t² of the grid,
    // and its best at or above each grid point (suffix maxima).
    let translation_ll: Vec<f64> = grid
        .iter()
        .map(|&t| gls(translation, 1, t).map_or(f64::NEG_INFINITY, |f| f.restricted_log_likelihood))
        .collect();
    let mut best_above = vec![(f64::NEG_INFINITY, 0usize); grid.len()];
    for j in (0..grid.len()).rev() {
        let next = best_above.get(j + 1).copied().unwrap_or((f64::NEG_INFINITY, j));
        best_above[j] = if translation_ll[j] >= next.0 { (translation_ll[j], j) } else { next };
    }
    // The translation's best σ_t² ≥ σ_d²/2: (log-likelihood, σ_c²).
    let translation_best = |wheel: f64| {
        let j0 = grid.partition_point(|&t| t < 0.5 * wheel).min(grid.len() - 1);
        let (ll, j) = best_above[j0];
        (ll, (grid[j] - 0.5 * wheel).max(0.0))
    };
    // The profile over σ_d²: (σ_d², σ_c², log-likelihood).
    let profile: Vec<(f64, f64, f64)> = grid
        .iter()
        .filter_map(|&wheel| {
            let h = gls(heading, p_h, heading_sigma_w2(wheel, wheelbase_m))?;
            let (t_ll, common) = translation_best(wheel);
            let ll = h.restricted_log_likelihood + t_ll;
            ll.is_finite().then_some((wheel, common, ll))
        })
        .collect();
    let Some(&(best, best_common, best_ll)) = profile.iter().max_by(|a, b| a.2.total_cmp(&b.2))
    else {
        return Err(ill("no noise level gives a regular fit".into()));
    };
    // −2 log Λ ≤ χ²₁(confidence): the likelihood-ratio interval.
    let drop = 0.5
        * ChiSquared::new(1.0)
            .map(|c| c.inverse_cdf(options.confidence))
            .unwrap_or(3.841_458_820_694_124);
    let inside = profile.iter().filter(|p| p.2 >= best_ll - drop).map(|p| p.0);
    let lo = inside.clone().fold(f64::INFINITY, f64::min);
    let hi = inside.fold(0.0, f64::max);
    let (wheel, common) = match given {
        Some(wheel) => {
            let (ll, common) = translation_best(wheel);
            if !ll.is_finite() {
                return Err(ill("no common travel noise gives a regular translation fit".into()));
            }
            (wheel, common)
        }
        None => (best, best_common),
    };
    Ok(NoiseChoice {
        wheel_m2_per_m: wheel,
        wheel_interval_m2_per_m: [lo, hi],
        given: given.is_some(),
        common_m2_per_m: common,
    })
}

/// The fewest windows a fit takes.
fn min_windows(options: &TruthOptions) -> usize {
    options.min_windows.max(3)
}

/// [`TuneError::TooFewWindows`] for a fit with `windows`, with the travel
/// that would bring it to [`min_windows`].
fn too_few_windows(windows: usize, options: &TruthOptions) -> TuneError {
    let needed = min_windows(options);
    TuneError::TooFewWindows {
        windows,
        needed,
        window_travel_m: options.window_travel_m,
        more_m: needed.saturating_sub(windows) as f64 * options.window_travel_m * 1.05,
    }
}

/// The ordinary least-squares estimate of a one-unknown fit (the held
/// fit's first scale).
fn ols_one(rows: &[GlsRow]) -> f64 {
    let saa: f64 = rows.iter().map(|r| r.a[0] * r.a[0]).sum();
    rows.iter().map(|r| r.a[0] * r.y).sum::<f64>() / saa
}

/// Step 2's rows (module docs): the along-track travel `= k |T|` of the
/// windows given `E_d`, with their quantisation; refused when too few
/// windows translate.
fn translation_rows(
    all: &[Window],
    e_d: f64,
    k_nominal: f64,
    options: &TruthOptions,
) -> Result<Vec<GlsRow>, TuneError> {
    let needed = min_windows(options);
    let (c1, c2) = (2.0 / (1.0 + e_d), 2.0 * e_d / (1.0 + e_d));
    // Windows that hardly translate (turns on the spot) carry no
    // information on k; left in, their zero residuals would shrink s².
    let min_t = 0.25 * options.window_travel_m / k_nominal;
    // Per end sample and unit projection: k (c₁'e₁ + c₂'e₂)/2, variance
    // k²(c₁'² + c₂'²)/48.
    let q2 = k_nominal * k_nominal * (c1 * c1 + c2 * c2) / 48.0;
    let direction = |w: &Window| {
        let t = [
            c1 * w.left_travel[0] + c2 * w.right_travel[0],
            c1 * w.left_travel[1] + c2 * w.right_travel[1],
        ];
        let norm = t[0].hypot(t[1]);
        (norm, [t[0] / norm, t[1] / norm])
    };
    let along = |heading: f64, u: [f64; 2]| heading.cos() * u[0] + heading.sin() * u[1];
    let mut rows: Vec<GlsRow> = Vec::new();
    for (j, w) in all.iter().enumerate() {
        let (norm, u) = direction(w);
        if norm.is_nan() || norm < min_t {
            continue;
        }
        let (ps, pe) = (along(w.start_heading_rad, u), along(w.end_heading_rad, u));
        let next = match all.get(j + 1) {
            Some(n) if adjacent(w, n) => {
                let (nn, un) = direction(n);
                if nn >= min_t { -q2 * pe * along(w.end_heading_rad, un) } else { 0.0 }
            }
            _ => 0.0,
        };
        rows.push(GlsRow {
            a: [norm, 0.0],
            y: u[0] * w.displacement_m[0] + u[1] * w.displacement_m[1],
            travel_m: w.travel_m,
            quantisation_own: q2 * (ps * ps + pe * pe),
            quantisation_next: next,
        });
    }
    if rows.len() < needed {
        return Err(too_few_windows(rows.len(), options));
    }
    Ok(rows)
}

/// Step 2's fit of `rows` at the translation noise of `noise`.
fn translation_fit(rows: &[GlsRow], noise: &NoiseChoice) -> Result<GlsFit, TuneError> {
    gls(rows, 1, noise.translation_sigma_w2()).ok_or_else(|| TuneError::IllConditioned {
        what: "translation fit",
        detail: format!("{} windows", rows.len()),
    })
}

/// The point estimate of one set of windows.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Point {
    metres_per_count: f64,
    diameter_ratio: f64,
    wheelbase_scale: f64,
    /// Covariance of (k, E_d, E_b), first order.
    covariance: [[f64; 3]; 3],
    /// Residual degrees of freedom of the heading fit.
    heading_dof: usize,
    /// Windows of the translation fit (one unknown).
    translation_windows: usize,
    /// The wheel noise the fits were made at.
    noise: NoiseChoice,
    /// `χ²/dof` of the heading and the translation fit at that noise.
    heading_chi2_per_dof: f64,
    translation_chi2_per_dof: f64,
}

fn chi2_per_dof(fit: &GlsFit) -> f64 {
    fit.chi2 / fit.dof as f64
}

/// Steps 1 and 2 (module docs) on `all`, with the identifiability checks
/// that the fits themselves give (the heading fit's scale, the signs).
fn point(
    all: &[Window],
    geometry: &Geometry,
    options: &TruthOptions,
    turned_deg: f64,
) -> Result<Point, TuneError> {
    if options.hold_wheelbase {
        return point_held(all, geometry, options);
    }
    let k_nominal = geometry.metres_per_count;
    let w_eff = geometry.wheelbase_m * geometry.wheelbase_scale;
    let no_turn = || TuneError::NoTurn { turned_deg, relative_sd: f64::INFINITY, needed_deg: 90.0 };
    // Step 1: Δθ = N₁ x₁ − N₂ x₂ (eq. 5.4), ordinary least squares.
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for w in all {
        let (r1, r2) = (w.left_counts, -w.right_counts);
        a11 += r1 * r1;
        a12 += r1 * r2;
        a22 += r2 * r2;
        b1 += r1 * w.turn_rad;
        b2 += r2 * w.turn_rad;
    }
    let inv = inverse_2x2(a11, a12, a22, MIN_RCOND).ok_or_else(no_turn)?;
    let ols = [inv[0][0] * b1 + inv[0][1] * b2, inv[1][0] * b1 + inv[1][1] * b2];
    // Generalised least squares with the quantisation of the shared end
    // samples (module docs): per end sample the heading error is
    // x₁e₁ − x₂e₂, e uniform on a count, variance (x₁² + x₂²)/12.
    let q1 = (ols[0] * ols[0] + ols[1] * ols[1]) / 12.0;
    let heading_rows = heading_rows(all, q1, |w| ([w.left_counts, -w.right_counts], w.turn_rad));
    // The wheel noise, jointly from both fits (the translation rows at the
    // ordinary estimate's E_d; they hardly depend on it).
    let e_d_start = if ols[0] > 0.0 && ols[1] > 0.0 { ols[1] / ols[0] } else { 1.0 };
    let rows_start = translation_rows(all, e_d_start, k_nominal, options)?;
    let noise = wheel_noise(&heading_rows, 2, &rows_start, w_eff, k_nominal, options)?;
    let fit1 = gls(&heading_rows, 2, noise.heading_sigma_w2(w_eff)).ok_or_else(no_turn)?;
    let [x1, x2] = fit1.beta;
    let cov_x = fit1.cov;
    // The scale x₁ + x₂ = 2k/W is what turning determines: its relative σ
    // is the wheelbase's to first order.
    let sum = x1 + x2;
    let sd_sum = (cov_x[0][0] + 2.0 * cov_x[0][1] + cov_x[1][1]).max(0.0).sqrt();
    let rel_sum = sd_sum / sum;
    if !(sum > 0.0 && rel_sum <= options.max_relative_sd_wheelbase) {
        return Err(no_turn_needing(turned_deg, rel_sum, options));
    }
    if !(x1 > 0.0 && x2 > 0.0) {
        return Err(TuneError::IllConditioned {
            what: "heading fit",
            detail: format!("c₁/W = {x1:e}, c₂/W = {x2:e}, rcond {:e}", rcond_2x2(a11, a12, a22)),
        });
    }
    let e_d = x2 / x1;
    // Step 2: along-track travel = k |T| given E_d.
    let rows2 = translation_rows(all, e_d, k_nominal, options)?;
    let fit2 = translation_fit(&rows2, &noise)?;
    let k = fit2.beta[0];
    // (k, E_d, E_b) and their covariance, first order (the small
    // dependence of step 2 on step 1's E_d neglected).
    let w_b = geometry.wheelbase_m;
    let cov_in = [
        [fit2.cov[0][0], 0.0, 0.0],
        [0.0, cov_x[0][0], cov_x[0][1]],
        [0.0, cov_x[1][0], cov_x[1][1]],
    ];
    let db = -2.0 * k / (sum * sum) / w_b;
    let jac = [[1.0, 0.0, 0.0], [0.0, -x2 / (x1 * x1), 1.0 / x1], [2.0 / sum / w_b, db, db]];
    Ok(Point {
        metres_per_count: k,
        diameter_ratio: e_d,
        wheelbase_scale: 2.0 * k / sum / w_b,
        covariance: sandwich(&jac, &cov_in),
        heading_dof: fit1.dof,
        translation_windows: rows2.len(),
        noise,
        heading_chi2_per_dof: chi2_per_dof(&fit1),
        translation_chi2_per_dof: chi2_per_dof(&fit2),
    })
}

/// Step 1's rows over `all`: each window's regressors and observation
/// from `row`, with the quantisation of the end samples (variance `q1`
/// per end sample, shared with the adjacent window with the opposite
/// sign; module docs).
fn heading_rows(all: &[Window], q1: f64, row: impl Fn(&Window) -> ([f64; 2], f64)) -> Vec<GlsRow> {
    all.iter()
        .enumerate()
        .map(|(j, w)| {
            let (a, y) = row(w);
            GlsRow {
                a,
                y,
                travel_m: w.travel_m,
                quantisation_own: 2.0 * q1,
                quantisation_next: match all.get(j + 1) {
                    Some(n) if adjacent(w, n) => -q1,
                    _ => 0.0,
                },
            }
        })
        .collect()
}

/// [`TuneError::NoTurn`] with the turn that would bring E_b's relative σ
/// to its limit.
fn no_turn_needing(turned_deg: f64, relative_sd: f64, options: &TruthOptions) -> TuneError {
    let needed_deg = if relative_sd.is_finite() && turned_deg > 1.0 {
        (turned_deg * relative_sd / options.max_relative_sd_wheelbase).max(90.0)
    } else {
        90.0
    };
    TuneError::NoTurn { turned_deg, relative_sd, needed_deg: needed_deg.ceil() }
}

/// `E_b` held at the logs' value ([`TruthOptions::hold_wheelbase`]): `k`
/// from the translation fit (step 2), then, with the heading scale
/// `s = x₁ + x₂ = 2k/(W_b E_b)` fixed, `x₁` from the heading windows
/// `Δθ + N₂ s = (N₁ + N₂) x₁` (eq. 5.4 with `x₂ = s − x₁`) and
/// `E_d = (s − x₁)/x₁`; three rounds, since step 2 takes `E_d`. On a
/// straight, `E_d ≈ N₁/N₂` whatever `s`. The wheel noise is chosen once,
/// on the first round's rows.
fn point_held(
    all: &[Window],
    geometry: &Geometry,
    options: &TruthOptions,
) -> Result<Point, TuneError> {
    let k_nominal = geometry.metres_per_count;
    let w_eff = geometry.wheelbase_m * geometry.wheelbase_scale;
    let ill = |detail: String| TuneError::IllConditioned { what: "heading fit", detail };
    let held_rows = |s: f64, e_d: f64| {
        let x1_prior = s / (1.0 + e_d);
        let q1 = (x1_prior * x1_prior + (s - x1_prior) * (s - x1_prior)) / 12.0;
        heading_rows(all, q1, |w| {
            ([w.left_counts + w.right_counts, 0.0], w.turn_rad + w.right_counts * s)
        })
    };
    let mut e_d = geometry.diameter_ratio;
    let rows_start = translation_rows(all, e_d, k_nominal, options)?;
    let s_start = 2.0 * ols_one(&rows_start) / w_eff;
    let noise = wheel_noise(&held_rows(s_start, e_d), 1, &rows_start, w_eff, k_nominal, options)?;
    // Three rounds: step 2 takes E_d, E_d takes step 2's k.
    let mut round = None;
    for _ in 0..3 {
        let rows2 = translation_rows(all, e_d, k_nominal, options)?;
        let fit2 = translation_fit(&rows2, &noise)?;
        let s = 2.0 * fit2.beta[0] / w_eff;
        let rows = held_rows(s, e_d);
        let fit1 = gls(&rows, 1, noise.heading_sigma_w2(w_eff))
            .ok_or_else(|| ill(format!("{} windows, E_b held", all.len())))?;
        let x1 = fit1.beta[0];
        if !(x1 > 0.0 && x1 < s) {
            return Err(ill(format!("c₁/W = {x1:e} outside (0, {s:e})")));
        }
        e_d = (s - x1) / x1;
        round = Some((fit1, fit2, rows2.len(), rows));
    }
    let Some((fit1, fit2, m2, rows)) = round else {
        return Err(ill("no round".into()));
    };
    let (k, x1) = (fit2.beta[0], fit1.beta[0]);
    let s = 2.0 * k / w_eff;
    // E_d = s/x₁ − 1 with x₁ = x₁(s): dx₁/ds is the same linear estimator
    // applied to y = N₂, at the same weights.
    let sens: Vec<GlsRow> =
        rows.iter().zip(all).map(|(r, w)| GlsRow { y: w.right_counts, ..*r }).collect();
    let g = gls(&sens, 1, fit1.sigma_w2)
        .ok_or_else(|| ill("the sensitivity to the scale".into()))?
        .beta[0];
    let var_k = fit2.cov[0][0];
    let var_s = (2.0 / w_eff).powi(2) * var_k;
    let (ded_dx1, ded_ds) = (-s / (x1 * x1), 1.0 / x1 - s * g / (x1 * x1));
    let var_ed = ded_dx1 * ded_dx1 * fit1.cov[0][0] + ded_ds * ded_ds * var_s;
    let cov_k_ed = ded_ds * (2.0 / w_eff) * var_k;
    Ok(Point {
        metres_per_count: k,
        diameter_ratio: e_d,
        wheelbase_scale: geometry.wheelbase_scale,
        covariance: [[var_k, cov_k_ed, 0.0], [cov_k_ed, var_ed, 0.0], [0.0, 0.0, 0.0]],
        heading_dof: fit1.dof,
        translation_windows: m2,
        noise,
        heading_chi2_per_dof: chi2_per_dof(&fit1),
        translation_chi2_per_dof: chi2_per_dof(&fit2),
    })
}

/// Estimate `k`, `E_d`, `E_b` from runs with ground truth (module docs).
///
/// [`point`] on all windows, with its first-order covariance.
pub fn estimate(runs: &[TruthRun], options: &TruthOptions) -> Result<OdometricEstimate, TuneError> {
    let geometry = common_geometry(runs)?;
    let k_nominal = geometry.metres_per_count;
    if !(k_nominal.is_finite() && k_nominal > 0.0 && geometry.wheelbase_m > 0.0) {
        return Err(TuneError::IllConditioned {
            what: "geometry",
            detail: format!("metres_per_count {k_nominal}, wheelbase_m {}", geometry.wheelbase_m),
        });
    }
    let mut all = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        all.extend(windows(run, i, options.window_travel_m)?);
    }
    let m = all.len();
    let travel_m: f64 = all.iter().map(|w| w.mean_counts * k_nominal).sum();
    let turned_rad: f64 = all.iter().map(|w| w.turn_rad.abs()).sum();
    let turned_deg = turned_rad.to_degrees();
    let needed = min_windows(options);
    // Straight lines only: say so first, whatever else is short.
    if !options.hold_wheelbase && turned_deg < MIN_TURN_DEG {
        return Err(TuneError::NoTurn { turned_deg, relative_sd: f64::INFINITY, needed_deg: 90.0 });
    }
    if m < needed {
        return Err(too_few_windows(m, options));
    }
    let full = point(&all, &geometry, options, turned_deg)?;

    let cov = full.covariance;
    let sd = |i: usize| cov[i][i].max(0.0).sqrt();
    let conf = options.confidence;
    let ill = |what: &'static str| TuneError::IllConditioned {
        what,
        detail: "estimate or σ not finite".into(),
    };
    let (k, e_d, e_b) = (full.metres_per_count, full.diameter_ratio, full.wheelbase_scale);
    let (dof1, dof2) = (full.heading_dof, full.translation_windows - 1);
    let metres_per_count =
        Estimate::with_interval(k, sd(0), dof2, conf).ok_or_else(|| ill("metres_per_count"))?;
    let diameter_ratio =
        Estimate::with_interval(e_d, sd(1), dof1, conf).ok_or_else(|| ill("diameter_ratio"))?;
    let held = options.hold_wheelbase;
    let wheelbase_scale = if held {
        Estimate { value: e_b, sd: 0.0, lo: e_b, hi: e_b }
    } else {
        Estimate::with_interval(e_b, sd(2), dof1.min(dof2), conf)
            .ok_or_else(|| ill("wheelbase_scale"))?
    };
    let w_b = geometry.wheelbase_m;
    let effective_wheelbase_m = Estimate {
        value: wheelbase_scale.value * w_b,
        sd: wheelbase_scale.sd * w_b,
        lo: wheelbase_scale.lo * w_b,
        hi: wheelbase_scale.hi * w_b,
    };

    // Identifiability: refuse what the data does not determine.
    if !held {
        let rel_b = wheelbase_scale.relative_sd();
        if rel_b.is_nan() || rel_b > options.max_relative_sd_wheelbase {
            return Err(no_turn_needing(turned_deg, rel_b, options));
        }
    }
    for (parameter, est, limit) in [
        ("diameter_ratio (E_d)", &diameter_ratio, options.max_relative_sd_diameter_ratio),
        ("metres_per_count (k)", &metres_per_count, options.max_relative_sd_metres_per_count),
    ] {
        let rel = est.relative_sd();
        if rel.is_nan() || rel > limit {
            // σ falls as 1/√travel with independent windows.
            let more_m = travel_m * ((rel / limit).powi(2) - 1.0);
            return Err(TuneError::TooUncertain { parameter, relative_sd: rel, limit, more_m });
        }
    }
    Ok(OdometricEstimate {
        metres_per_count,
        diameter_ratio,
        wheelbase_scale,
        effective_wheelbase_m,
        covariance: cov,
        confidence: conf,
        heading_windows: m,
        translation_windows: full.translation_windows,
        travel_m,
        turned_rad,
        wheelbase_held: held,
        wheel_noise: WheelNoise {
            sd_m_per_sqrt_m: full.noise.wheel_m2_per_m.sqrt(),
            interval_m_per_sqrt_m: full.noise.wheel_interval_m2_per_m.map(f64::sqrt),
            given: full.noise.given,
            common_sd_m_per_sqrt_m: full.noise.common_m2_per_m.sqrt(),
        },
        heading_chi2_per_dof: full.heading_chi2_per_dof,
        translation_chi2_per_dof: full.translation_chi2_per_dof,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny deterministic generator for test noise (xorshift64*).
    struct Noise(u64);
    impl Noise {
        fn uniform(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
        fn gaussian(&mut self) -> f64 {
            let (u, v) = (self.uniform().max(1e-300), self.uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// Drive `legs` of (speed m/s, curvature 1/m, seconds) in 0.1 s frames
    /// with true per-count distances `c1`, `c2` and wheelbase `w`;
    /// encoder counts are the floor of the wheels' rotation, and the
    /// ground travel departs from the rotation by a random per-frame
    /// fraction of σ `sigma` on each wheel (the simulator's
    /// `random_travel_sigma`).
    fn drive(
        legs: &[(f64, f64, f64)],
        c1: f64,
        c2: f64,
        w: f64,
        sigma: f64,
        seed: u64,
    ) -> Vec<CountedPose> {
        drive_with_common(legs, c1, c2, w, sigma, 0.0, seed)
    }

    /// [`drive`], and both wheels travel the same extra `common` σ of the
    /// frame's centre travel (a floor's texture: it moves the vehicle
    /// along and does not turn it).
    fn drive_with_common(
        legs: &[(f64, f64, f64)],
        c1: f64,
        c2: f64,
        w: f64,
        sigma: f64,
        common: f64,
        seed: u64,
    ) -> Vec<CountedPose> {
        let mut noise = Noise(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        let mut pose = Pose::new(0.0, 0.0, 0.0);
        // The wheels' fractional counts at the start.
        let (mut r1, mut r2) = (noise.uniform(), noise.uniform());
        let mut out =
            vec![CountedPose { stamp_ns: 0, left_counts: 0, right_counts: 0, true_pose: pose }];
        let mut t = 0u64;
        for &(v, k, secs) in legs {
            for _ in 0..(secs / 0.1).round() as usize {
                let roll1 = v * 0.1 * (1.0 + 0.5 * w * k);
                let roll2 = v * 0.1 * (1.0 - 0.5 * w * k);
                let shared = if common > 0.0 { common * v * 0.1 * noise.gaussian() } else { 0.0 };
                let d1 = roll1 * (1.0 + sigma * noise.gaussian()) + shared;
                let d2 = roll2 * (1.0 + sigma * noise.gaussian()) + shared;
                let dth = (d1 - d2) / w;
                let chord = 0.5 * (d1 + d2) * sinc(0.5 * dth);
                let mid = pose.heading_rad + 0.5 * dth;
                pose = Pose {
                    x_m: pose.x_m + chord * mid.cos(),
                    y_m: pose.y_m + chord * mid.sin(),
                    heading_rad: agv_types::angle::wrap_two_pi(pose.heading_rad + dth),
                };
                r1 += roll1 / c1;
                r2 += roll2 / c2;
                t += 100_000_000;
                out.push(CountedPose {
                    stamp_ns: t,
                    left_counts: r1.floor() as i64,
                    right_counts: r2.floor() as i64,
                    true_pose: pose,
                });
            }
        }
        out
    }

    /// A path with straights and curves both ways.
    const TOUR: [(f64, f64, f64); 6] = [
        (0.2, 0.0, 20.0),
        (0.1, 2.0, 8.0),
        (0.2, 0.0, 20.0),
        (0.1, -2.0, 16.0),
        (0.2, 0.0, 20.0),
        (0.1, 1.0, 10.0),
    ];

    fn run(name: &str, samples: Vec<CountedPose>) -> TruthRun {
        TruthRun { source: name.into(), geometry: Geometry::default(), samples }
    }

    #[test]
    fn recovers_known_wheel_errors_with_intervals_that_cover_them() {
        let g = Geometry::default();
        let (e_d, e_b, k) = (1.004, 1.01, g.metres_per_count * 1.002);
        let (c1, c2) = (k * 2.0 / (1.0 + e_d), k * 2.0 * e_d / (1.0 + e_d));
        let w = g.wheelbase_m * e_b;
        let mut covered = [0usize; 3];
        let seeds = 40;
        for seed in 0..seeds {
            let tour = [TOUR, TOUR].concat();
            let est = estimate(
                &[run("a", drive(&tour, c1, c2, w, 0.001, seed))],
                &TruthOptions::default(),
            )
            .unwrap();
            for (e, truth) in
                [(est.diameter_ratio, e_d), (est.wheelbase_scale, e_b), (est.metres_per_count, k)]
            {
                assert!((e.value - truth).abs() < 5.0 * e.sd, "{e:?} vs {truth}");
                assert!(e.relative_sd() < 2e-3, "{e:?}");
            }
            covered[0] += usize::from(est.diameter_ratio.contains(e_d));
            covered[1] += usize::from(est.wheelbase_scale.contains(e_b));
            covered[2] += usize::from(est.metres_per_count.contains(k));
        }
        // 95 % intervals: at least 32 of 40 (a loose check; the issue's
        // measurement is the seeded experiment in scripts/).
        assert!(covered.iter().all(|&c| c >= 32), "{covered:?}");
    }

    /// [`drive`]'s wheel noise as a density (m²/m): per 0.1 s frame each
    /// wheel's travel `r = 0.1 v (1 ± Wκ/2)` gets a variance `(σ r)²`; per
    /// metre of centre travel, `1/(0.1 v)` frames, the mean of the two
    /// wheels is `0.1 v σ² (1 + (Wκ/2)²)`, weighted by each leg's travel.
    fn drive_noise_m2_per_m(legs: &[(f64, f64, f64)], w: f64, sigma: f64) -> f64 {
        let (mut var, mut travel) = (0.0, 0.0);
        for &(v, k, secs) in legs {
            let metres = v * secs;
            var += metres * 0.1 * v * sigma * sigma * (1.0 + (0.5 * w * k).powi(2));
            travel += metres;
        }
        var / travel
    }

    #[test]
    fn the_wheel_noise_is_recovered_by_restricted_likelihood_and_with_it_the_intervals_hold() {
        // Twice the noise of the test above: there the quantisation alone
        // nearly explains the residuals, here it does not (below).
        let g = Geometry::default();
        let (e_d, e_b, k) = (0.997, 0.995, g.metres_per_count * 0.999);
        let (c1, c2) = (k * 2.0 / (1.0 + e_d), k * 2.0 * e_d / (1.0 + e_d));
        let w = g.wheelbase_m * e_b;
        let tour = [TOUR, TOUR].concat();
        let truth = drive_noise_m2_per_m(&tour, w, 0.002).sqrt();
        let runs: Vec<TruthRun> = (0..40)
            .map(|seed| run(&format!("{seed}.mcap"), drive(&tour, c1, c2, w, 0.002, 900 + seed)))
            .collect();
        // Pooled over the 40 runs: the density within a fifth, inside its
        // interval.
        let pooled = estimate(&runs, &TruthOptions::default()).unwrap();
        let n = pooled.wheel_noise;
        let [lo, hi] = n.interval_m_per_sqrt_m;
        assert!(!n.given);
        assert!((n.sd_m_per_sqrt_m / truth - 1.0).abs() < 0.2, "{n:?} vs {truth}");
        assert!(lo <= truth && truth <= hi, "{n:?} vs {truth}");
        // Each run at that noise: the intervals cover.
        let options = TruthOptions {
            wheel_noise_m_per_sqrt_m: Some(n.sd_m_per_sqrt_m),
            ..TruthOptions::default()
        };
        let mut covered = [0usize; 3];
        let mut z = [Vec::new(), Vec::new(), Vec::new()];
        for r in &runs {
            let est = estimate(std::slice::from_ref(r), &options).unwrap();
            assert!(est.wheel_noise.given, "{est:?}");
            // One run's own interval allows the pooled value.
            assert!(!est.given_noise_contradicted(), "{est:?}");
            for (i, (e, t)) in
                [(est.diameter_ratio, e_d), (est.wheelbase_scale, e_b), (est.metres_per_count, k)]
                    .into_iter()
                    .enumerate()
            {
                covered[i] += usize::from(e.contains(t));
                z[i].push((e, t));
            }
        }
        // (With the noise taken as 0 they cover 30, 35 and 27 of 40, with
        // mean squared normalised errors of 2.60, 1.52 and 4.68.)
        assert!(covered.iter().all(|&c| c >= 34), "{covered:?} of 40");
        for (name, z) in ["E_d", "E_b", "k"].iter().zip(&z) {
            let z2 = mean_square_z(z);
            assert!((0.5..=1.6).contains(&z2), "{name}: mean square z {z2}");
        }
        // A noise that is not a σ is refused.
        let bad = TruthOptions { wheel_noise_m_per_sqrt_m: Some(-1.0), ..TruthOptions::default() };
        let e = estimate(&runs[..1], &bad).unwrap_err();
        assert!(e.to_string().contains("wheel noise"), "{e}");
    }

    #[test]
    fn a_given_wheel_noise_far_below_the_runs_is_flagged() {
        let g = Geometry::default();
        let k = g.metres_per_count;
        let tour = [TOUR, TOUR].concat();
        // Ten times the simulator's noise: the random walk dominates.
        let sigma = 0.01;
        let samples = drive(&tour, k, k, g.wheelbase_m, sigma, 7);
        let runs = [run("noisy.mcap", samples)];
        let given = |sd: f64| {
            let options =
                TruthOptions { wheel_noise_m_per_sqrt_m: Some(sd), ..TruthOptions::default() };
            estimate(&runs, &options).unwrap()
        };
        let truth = drive_noise_m2_per_m(&tour, g.wheelbase_m, sigma).sqrt();
        // The run's own interval excludes none and holds the truth.
        let none = given(0.0);
        assert!(
            none.wheel_noise.given && none.given_noise_contradicted(),
            "{:?}",
            none.wheel_noise
        );
        let right = given(truth);
        assert!(!right.given_noise_contradicted(), "{:?}", right.wheel_noise);
        // Twice too large is contradicted too (the run allows 0.56 to 2.11
        // mm/√m about the true 1.37).
        assert!(given(2.0 * truth).given_noise_contradicted());
        // Estimated, never flagged; the same interval either way.
        let estimated = estimate(&runs, &TruthOptions::default()).unwrap();
        assert!(!estimated.given_noise_contradicted());
        assert_eq!(
            estimated.wheel_noise.interval_m_per_sqrt_m,
            none.wheel_noise.interval_m_per_sqrt_m
        );
    }

    #[test]
    fn travel_both_wheels_share_is_told_from_the_wheels_own_and_does_not_widen_the_heading() {
        let g = Geometry::default();
        let (e_d, e_b, k) = (1.002, 1.004, g.metres_per_count);
        let (c1, c2) = (k * 2.0 / (1.0 + e_d), k * 2.0 * e_d / (1.0 + e_d));
        let w = g.wheelbase_m * e_b;
        let tour = [TOUR, TOUR].concat();
        let (sigma, common) = (0.001, 0.01);
        let wheel_truth = drive_noise_m2_per_m(&tour, w, sigma).sqrt();
        // Common travel per metre: 0.1 v σ_c², travel-weighted.
        let metres: f64 = tour.iter().map(|l| l.0 * l.2).sum();
        let common_truth =
            (tour.iter().map(|l| l.0 * l.2 * 0.1 * l.0 * common * common).sum::<f64>() / metres)
                .sqrt();
        let runs = |shared: f64| -> Vec<TruthRun> {
            (0..40)
                .map(|seed| {
                    let s = drive_with_common(&tour, c1, c2, w, sigma, shared, 300 + seed);
                    run(&format!("{seed}.mcap"), s)
                })
                .collect()
        };
        let with = estimate(&runs(common), &TruthOptions::default()).unwrap();
        let n = with.wheel_noise;
        assert!(
            (n.common_sd_m_per_sqrt_m / common_truth - 1.0).abs() < 0.25,
            "{n:?} vs {common_truth}"
        );
        let [lo, hi] = n.interval_m_per_sqrt_m;
        assert!(lo <= wheel_truth && wheel_truth <= hi, "{n:?} vs {wheel_truth}");
        // Without the shared travel: the heading's σ (E_d) about the same,
        // k's far smaller.
        let without = estimate(&runs(0.0), &TruthOptions::default()).unwrap();
        let ratio = with.diameter_ratio.sd / without.diameter_ratio.sd;
        assert!((0.8..1.25).contains(&ratio), "E_d σ {ratio}× with the shared travel");
        assert!(with.metres_per_count.sd > 3.0 * without.metres_per_count.sd, "{with:?}");
        assert!(without.wheel_noise.common_sd_m_per_sqrt_m < 0.2 * common_truth, "{without:?}");
        for e in [&with, &without] {
            assert!(e.diameter_ratio.contains(e_d) && e.metres_per_count.contains(k), "{e:?}");
        }
    }

    /// The mean of `((estimate − truth)/σ)²` over seeds: 1 when σ is right.
    fn mean_square_z(samples: &[(Estimate, f64)]) -> f64 {
        samples.iter().map(|(e, t)| ((e.value - t) / e.sd).powi(2)).sum::<f64>()
            / samples.len() as f64
    }

    #[test]
    fn straight_runs_with_the_wheelbase_held_give_k_and_e_d() {
        let g = Geometry::default();
        let (e_d, k) = (1.003, g.metres_per_count * 0.998);
        let (c1, c2) = (k * 2.0 / (1.0 + e_d), k * 2.0 * e_d / (1.0 + e_d));
        let options = TruthOptions { hold_wheelbase: true, ..TruthOptions::default() };
        let (mut d, mut m) = (Vec::new(), Vec::new());
        for seed in 0..60 {
            // 40 m on one straight, no turn at all.
            let legs = [(0.2, 0.0, 200.0)];
            let samples = drive(&legs, c1, c2, g.wheelbase_m, 0.001, 500 + seed);
            let est = estimate(&[run("straight.mcap", samples)], &options).unwrap();
            assert!(est.wheelbase_held);
            assert_eq!(est.wheelbase_scale.value, g.wheelbase_scale);
            assert_eq!(est.wheelbase_scale.sd, 0.0);
            assert!((est.diameter_ratio.value / e_d - 1.0).abs() < 5e-4, "{est:?}");
            assert!((est.metres_per_count.value / k - 1.0).abs() < 5e-4, "{est:?}");
            d.push((est.diameter_ratio, e_d));
            m.push((est.metres_per_count, k));
        }
        for (name, z2) in [("E_d", mean_square_z(&d)), ("k", mean_square_z(&m))] {
            assert!((0.6..=1.6).contains(&z2), "{name}: mean square z {z2}");
        }
        // Without the hold, the same run is refused, naming the way out.
        let samples = drive(&[(0.2, 0.0, 100.0)], c1, c2, g.wheelbase_m, 0.0, 1);
        let e = estimate(&[run("straight.mcap", samples)], &TruthOptions::default()).unwrap_err();
        assert!(e.to_string().contains("--hold-wheelbase"), "{e}");
    }

    #[test]
    fn the_tridiagonal_factor_inverts_the_noise_model_and_gives_its_determinant() {
        let d = [2.0, 2.5, 3.0, 2.0];
        let o = [-1.0, -0.5, 0.0, 0.0];
        let sigma = Tridiagonal::factor(&d, o.to_vec()).unwrap();
        let z = sigma.solve(&[1.0, 2.0, 3.0, 4.0]);
        let back = [
            d[0] * z[0] + o[0] * z[1],
            o[0] * z[0] + d[1] * z[1] + o[1] * z[2],
            o[1] * z[1] + d[2] * z[2] + o[2] * z[3],
            o[2] * z[2] + d[3] * z[3],
        ];
        for (b, r) in back.iter().zip([1.0, 2.0, 3.0, 4.0]) {
            assert!((b - r).abs() < 1e-12, "{back:?}");
        }
        // The determinant by the continuant recurrence fₙ = dₙfₙ₋₁ − oₙ₋₁²fₙ₋₂.
        let (mut f0, mut f1) = (1.0, d[0]);
        for j in 1..4 {
            (f0, f1) = (f1, d[j] * f1 - o[j - 1] * o[j - 1] * f0);
        }
        assert!((sigma.log_det() - f1.ln()).abs() < 1e-12, "{} vs {}", sigma.log_det(), f1.ln());
        assert!(Tridiagonal::factor(&[1.0, 1.0], vec![-2.0, 0.0]).is_none());
    }

    #[test]
    fn straight_lines_say_nothing_of_the_wheelbase() {
        let g = Geometry::default();
        let samples = drive(
            &[(0.2, 0.0, 100.0)],
            g.metres_per_count,
            g.metres_per_count,
            g.wheelbase_m,
            0.0,
            1,
        );
        let e = estimate(&[run("straight.mcap", samples)], &TruthOptions::default()).unwrap_err();
        assert!(matches!(e, TuneError::NoTurn { .. }), "{e}");
        assert!(e.to_string().contains("drive a curve or turn of at least"), "{e}");
    }

    #[test]
    fn too_little_motion_says_how_much_more() {
        let g = Geometry::default();
        let samples = drive(
            &[(0.2, 0.5, 10.0)],
            g.metres_per_count,
            g.metres_per_count,
            g.wheelbase_m,
            0.0,
            1,
        );
        let e = estimate(&[run("short.mcap", samples)], &TruthOptions::default()).unwrap_err();
        let TuneError::TooFewWindows { windows, needed, .. } = e else { panic!("{e}") };
        assert!(windows < needed);
        assert!(e.to_string().contains("m more"), "{e}");
    }

    #[test]
    fn mixed_vehicles_and_missing_truth_are_refused_naming_the_logs() {
        let g = Geometry::default();
        let s = drive(&TOUR, g.metres_per_count, g.metres_per_count, g.wheelbase_m, 0.0, 1);
        let mut b = run("b.mcap", s.clone());
        b.geometry.wheelbase_m = 0.7;
        let e = estimate(&[run("a.mcap", s.clone()), b], &TruthOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.mcap") && e.contains("b.mcap") && e.contains("wheelbase_m"), "{e}");
        let e = estimate(&[run("a.mcap", s), run("empty.mcap", vec![])], &TruthOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("empty.mcap") && e.contains("no ground truth"), "{e}");
        assert_eq!(estimate(&[], &TruthOptions::default()), Err(TuneError::NoRuns));
    }
}
