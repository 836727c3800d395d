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
//! `σ_w² × travel` (wheel travel noise, a random walk), `σ_w²` estimated
//! from the ordinary least-squares residuals. Each step is then solved by
//! generalised least squares (Aitken; the tridiagonal system by the
//! Thomas algorithm), which uses the long-range information that the
//! telescoping quantisation leaves (a window's error does not grow with
//! its length). The parameter covariance is `(AᵀΣ⁻¹A)⁻¹`, scaled up (never
//! down) by `χ²/(m − p)` when the residuals exceed the model, and is
//! propagated to (k, E_d, E_b) to first order (the small dependence of
//! step 2 on step 1's `E_d` is neglected). Intervals are Student-t with
//! each fit's residual degrees of freedom.
//!
//! # Limits of the stated σ (measured; issue 11 left open on this)
//!
//! The quantisation dominates every window (6.3 mm counts) and the random
//! walk shows only over many windows, so one run hardly determines
//! `σ_w²`, and the σ of the long-range fit rests on it. On the unit
//! test's runs (the simulator's noise model, 0.1 % per 0.1 s interval)
//! the intervals cover 95 / 98 / 90.5 % (E_d / E_b / k, 200 runs); with
//! twice that noise the σ of E_d and k are too small (mean squared
//! normalised error about 2). On the simulator's `tune-laps` runs
//! (`scripts/tune-experiment.sh`, 2026-12-21) they cover 82 / 92.5 /
//! 81.5 % with mean squared normalised errors 2.0 / 1.1 / 2.6: σ of E_d
//! and k too small by a factor of about one and a half. (Before the scenario drew a random encoder
//! phase per seed, the 200 seeds shared one quantisation draw, which
//! showed as mean normalised errors of −0.36 and +0.57.)
//! Tried and measured, none good enough: σ_w² by REML (81.5 / 92.5 /
//! 88.5 % on the simulator's runs; its maximum is at 0 in about half the
//! runs), the upper end of its ½-log-likelihood interval (100 % on all
//! three, σ twice too large); on the unit test's runs, its posterior
//! mean under a flat prior, a delete-a-group jackknife (which breaks the
//! telescoping chain) and Newey–West on the window scores (mean squared
//! normalised errors 0.2 to 0.4, or far off).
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

use crate::TuneError;
use crate::linalg::{inverse_2x2, rcond_2x2, sandwich};
use crate::params::{Estimate, OdometricEstimate};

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
/// variance `σ_w² travel_m`, `σ_w²` estimated.
#[derive(Debug, Clone, Copy)]
struct GlsRow {
    a: [f64; 2],
    y: f64,
    travel_m: f64,
    quantisation_own: f64,
    quantisation_next: f64,
}

/// A GLS fit: estimate and its covariance.
#[derive(Debug, Clone, Copy)]
struct GlsFit {
    beta: [f64; 2],
    cov: [[f64; 2]; 2],
    /// The random variance the fit was made at.
    sigma_w2: f64,
}

/// Solve the tridiagonal `Σ z = r` (diagonal `d`, off-diagonal `o`,
/// `o[j]` between `j` and `j + 1`) by the Thomas algorithm; `None` when a
/// pivot is not positive.
fn tridiagonal_solve(d: &[f64], o: &[f64], r: &[f64]) -> Option<Vec<f64>> {
    let n = d.len();
    let mut c = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut prev_c = 0.0;
    let mut prev_z = 0.0;
    for j in 0..n {
        let sub = if j > 0 { o[j - 1] } else { 0.0 };
        let pivot = d[j] - sub * prev_c;
        if pivot.is_nan() || pivot <= 0.0 {
            return None;
        }
        c[j] = o.get(j).copied().unwrap_or(0.0) / pivot;
        z[j] = (r[j] - sub * prev_z) / pivot;
        prev_c = c[j];
        prev_z = z[j];
    }
    for j in (0..n.saturating_sub(1)).rev() {
        z[j] -= c[j] * z[j + 1];
    }
    Some(z)
}

/// The GLS fit of `rows` for a random variance `sigma_w2`, with its χ².
fn gls_at(rows: &[GlsRow], p: usize, sigma_w2: f64) -> Option<(GlsFit, f64)> {
    let predict =
        |r: &GlsRow, b: [f64; 2]| r.a[0] * b[0] + if p == 2 { r.a[1] * b[1] } else { 0.0 };
    let d: Vec<f64> = rows.iter().map(|r| r.quantisation_own + sigma_w2 * r.travel_m).collect();
    let o: Vec<f64> = rows.iter().map(|r| r.quantisation_next).collect();
    let col = |i: usize| -> Vec<f64> { rows.iter().map(|r| r.a[i]).collect() };
    let y: Vec<f64> = rows.iter().map(|r| r.y).collect();
    let z0 = tridiagonal_solve(&d, &o, &col(0))?;
    let zy = tridiagonal_solve(&d, &o, &y)?;
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let (beta, cov) = if p == 2 {
        let z1 = tridiagonal_solve(&d, &o, &col(1))?;
        let (a0, a1) = (col(0), col(1));
        let (m00, m01, m11) = (dot(&a0, &z0), dot(&a0, &z1), dot(&a1, &z1));
        let inv = inverse_2x2(m00, m01, m11, MIN_RCOND)?;
        let (v0, v1) = (dot(&a0, &zy), dot(&a1, &zy));
        ([inv[0][0] * v0 + inv[0][1] * v1, inv[1][0] * v0 + inv[1][1] * v1], inv)
    } else {
        let m00 = dot(&col(0), &z0);
        if m00.is_nan() || m00 <= 0.0 {
            return None;
        }
        ([dot(&col(0), &zy) / m00, 0.0], [[1.0 / m00, 0.0], [0.0, 0.0]])
    };
    let resid: Vec<f64> = rows.iter().map(|r| r.y - predict(r, beta)).collect();
    let zr = tridiagonal_solve(&d, &o, &resid)?;
    Some((GlsFit { beta, cov, sigma_w2 }, dot(&resid, &zr)))
}

/// Generalised least squares of `rows` (`p` = 1 or 2 unknowns), with the
/// random variance from the residuals of the ordinary estimate `start`:
/// `σ_w² = max(0, (RSS·m/(m−p) − Σ quantisation)/Σ travel)`. The
/// covariance `(AᵀΣ⁻¹A)⁻¹` is scaled up (never down) by `χ²/(m − p)` when
/// the residuals exceed the noise model. (Choosing `σ_w²` instead so that
/// `χ² = m − p` covered the truth less often in the seeded experiment:
/// the quantisation swamps the random part in χ².)
fn gls(rows: &[GlsRow], p: usize, start: [f64; 2]) -> Option<GlsFit> {
    let m = rows.len();
    if m <= p {
        return None;
    }
    let dof = (m - p) as f64;
    let predict = |r: &GlsRow| r.a[0] * start[0] + if p == 2 { r.a[1] * start[1] } else { 0.0 };
    let rss: f64 = rows.iter().map(|r| (r.y - predict(r)).powi(2)).sum();
    let quant: f64 = rows.iter().map(|r| r.quantisation_own).sum();
    let travel: f64 = rows.iter().map(|r| r.travel_m).sum::<f64>().max(1e-9);
    let sigma_w2 = ((rss * m as f64 / dof - quant) / travel).max(0.0);
    let (fit, chi2) = gls_at(rows, p, sigma_w2)?;
    let scale = (chi2 / dof).max(1.0);
    let cov = fit.cov.map(|row| row.map(|v| v * scale));
    let fit = GlsFit { cov, ..fit };
    fit.beta.iter().chain(fit.cov.iter().flatten()).all(|v| v.is_finite()).then_some(fit)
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

/// The ordinary least-squares estimate of a one-unknown fit (GLS's start).
fn ols_one(rows: &[GlsRow]) -> f64 {
    let saa: f64 = rows.iter().map(|r| r.a[0] * r.a[0]).sum();
    rows.iter().map(|r| r.a[0] * r.y).sum::<f64>() / saa
}

/// Step 2 (module docs): the along-track travel `= k |T|` of the windows
/// given `E_d`; the fit and its number of windows.
fn translation_fit(
    all: &[Window],
    e_d: f64,
    k_nominal: f64,
    options: &TruthOptions,
) -> Result<(GlsFit, usize), TuneError> {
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
    let m2 = rows.len();
    if m2 < needed {
        return Err(too_few_windows(m2, options));
    }
    let fit2 = gls(&rows, 1, [ols_one(&rows), 0.0]).ok_or_else(|| TuneError::IllConditioned {
        what: "translation fit",
        detail: format!("{m2} windows"),
    })?;
    Ok((fit2, m2))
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
    let fit1 = gls(&heading_rows, 2, ols).ok_or_else(no_turn)?;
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
    let (fit2, m2) = translation_fit(all, e_d, k_nominal, options)?;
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
        heading_dof: all.len() - 2,
        translation_windows: m2,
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
/// straight, `E_d ≈ N₁/N₂` whatever `s`.
fn point_held(
    all: &[Window],
    geometry: &Geometry,
    options: &TruthOptions,
) -> Result<Point, TuneError> {
    let k_nominal = geometry.metres_per_count;
    let w_eff = geometry.wheelbase_m * geometry.wheelbase_scale;
    let ill = |detail: String| TuneError::IllConditioned { what: "heading fit", detail };
    // Three rounds: step 2 takes E_d, E_d takes step 2's k.
    let mut e_d = geometry.diameter_ratio;
    let mut round = None;
    for _ in 0..3 {
        let (fit2, m2) = translation_fit(all, e_d, k_nominal, options)?;
        let s = 2.0 * fit2.beta[0] / w_eff;
        let x1_prior = s / (1.0 + e_d);
        let q1 = (x1_prior * x1_prior + (s - x1_prior) * (s - x1_prior)) / 12.0;
        let rows = heading_rows(all, q1, |w| {
            ([w.left_counts + w.right_counts, 0.0], w.turn_rad + w.right_counts * s)
        });
        let fit1 = gls(&rows, 1, [ols_one(&rows), 0.0])
            .ok_or_else(|| ill(format!("{} windows, E_b held", all.len())))?;
        let x1 = fit1.beta[0];
        if !(x1 > 0.0 && x1 < s) {
            return Err(ill(format!("c₁/W = {x1:e} outside (0, {s:e})")));
        }
        e_d = (s - x1) / x1;
        round = Some((fit1, fit2, m2, rows));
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
    let g = gls_at(&sens, 1, fit1.sigma_w2)
        .ok_or_else(|| ill("the sensitivity to the scale".into()))?
        .0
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
        heading_dof: all.len() - 1,
        translation_windows: m2,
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
                let d1 = roll1 * (1.0 + sigma * noise.gaussian());
                let d2 = roll2 * (1.0 + sigma * noise.gaussian());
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
    fn the_tridiagonal_solve_inverts_the_noise_model() {
        let d = [2.0, 2.5, 3.0, 2.0];
        let o = [-1.0, -0.5, 0.0, 0.0];
        let z = tridiagonal_solve(&d, &o, &[1.0, 2.0, 3.0, 4.0]).unwrap();
        let back = [
            d[0] * z[0] + o[0] * z[1],
            o[0] * z[0] + d[1] * z[1] + o[1] * z[2],
            o[1] * z[1] + d[2] * z[2] + o[2] * z[3],
            o[2] * z[2] + d[3] * z[3],
        ];
        for (b, r) in back.iter().zip([1.0, 2.0, 3.0, 4.0]) {
            assert!((b - r).abs() < 1e-12, "{back:?}");
        }
        assert!(tridiagonal_solve(&[1.0, 1.0], &[-2.0, 0.0], &[1.0, 1.0]).is_none());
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
