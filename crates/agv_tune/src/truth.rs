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
//! its end points' fractional counts. Windows are chosen between truth
//! samples with at least `window_travel_m` of wheel travel (so the
//! quantisation is small against the motion; the length is measured on
//! the *true* path, since ending a window when a count ticks over would
//! bias its end point's quantisation), and consecutive windows
//! share no sample (a one-sample gap), so their quantisation errors are
//! independent; the residual variance then estimates the noise (quantisation
//! and any random wheel travel error), and the parameter covariance is
//! `s² (AᵀA)⁻¹` of each step, propagated to (k, E_d, E_b) to first order
//! (the small dependence of step 2 on step 1's `E_d` is neglected).
//! Intervals are Student-t with each fit's residual degrees of freedom.
//!
//! # Identifiability
//!
//! Straight lines give `N₁x₁ ≈ N₂x₂` in every window: the scale `x₁ + x₂`,
//! i.e. the wheelbase, is not determined ([`TuneError::NoTurn`]). The
//! estimator refuses (never returns a number that means nothing) when the
//! heading fit's information matrix is ill-conditioned, when there are
//! too few windows, or when a parameter's relative σ exceeds its limit in
//! [`TruthOptions`].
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
fn windows(run: &TruthRun, window_travel_m: f64) -> Result<Vec<Window>, TuneError> {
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
        });
        // A one-sample gap: the next window shares no end point.
        start = end + 1;
    }
    Ok(out)
}

/// Estimate `k`, `E_d`, `E_b` from runs with ground truth (module docs).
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
    for run in runs {
        all.extend(windows(run, options.window_travel_m)?);
    }
    let m = all.len();
    let travel_m: f64 = all.iter().map(|w| w.mean_counts * k_nominal).sum();
    let turned_rad: f64 = all.iter().map(|w| w.turn_rad.abs()).sum();
    let needed = options.min_windows.max(3);
    // Straight lines only: say so first, whatever else is short.
    if turned_rad.to_degrees() < MIN_TURN_DEG {
        return Err(TuneError::NoTurn {
            turned_deg: turned_rad.to_degrees(),
            relative_sd: f64::INFINITY,
            needed_deg: 90.0,
        });
    }
    if m < needed {
        return Err(TuneError::TooFewWindows {
            windows: m,
            needed,
            window_travel_m: options.window_travel_m,
            more_m: (needed - m) as f64 * options.window_travel_m * 1.05,
        });
    }

    // Step 1: Δθ = N₁ x₁ − N₂ x₂ (eq. 5.4), ordinary least squares.
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for w in &all {
        let (r1, r2) = (w.left_counts, -w.right_counts);
        a11 += r1 * r1;
        a12 += r1 * r2;
        a22 += r2 * r2;
        b1 += r1 * w.turn_rad;
        b2 += r2 * w.turn_rad;
    }
    let turned_deg = turned_rad.to_degrees();
    let Some(inv) = inverse_2x2(a11, a12, a22, MIN_RCOND) else {
        return Err(TuneError::NoTurn { turned_deg, relative_sd: f64::INFINITY, needed_deg: 90.0 });
    };
    let x1 = inv[0][0] * b1 + inv[0][1] * b2;
    let x2 = inv[1][0] * b1 + inv[1][1] * b2;
    let rss1: f64 =
        all.iter().map(|w| (w.turn_rad - (w.left_counts * x1 - w.right_counts * x2)).powi(2)).sum();
    let dof1 = m - 2;
    let s1 = rss1 / dof1 as f64;
    // The scale x₁ + x₂ = 2k/W is what turning determines: its relative σ
    // is the wheelbase's (to first order).
    let sum = x1 + x2;
    let sd_sum = (s1 * (inv[0][0] + 2.0 * inv[0][1] + inv[1][1])).max(0.0).sqrt();
    let rel_sum = sd_sum / sum;
    if !(sum > 0.0 && rel_sum <= options.max_relative_sd_wheelbase) {
        let needed_deg = if rel_sum.is_finite() && turned_deg > 1.0 {
            (turned_deg * rel_sum / options.max_relative_sd_wheelbase).max(90.0)
        } else {
            90.0
        };
        return Err(TuneError::NoTurn {
            turned_deg,
            relative_sd: rel_sum,
            needed_deg: needed_deg.ceil(),
        });
    }
    if !(x1 > 0.0 && x2 > 0.0 && s1.is_finite()) {
        return Err(TuneError::IllConditioned {
            what: "heading fit",
            detail: format!("c₁/W = {x1:e}, c₂/W = {x2:e}, rcond {:e}", rcond_2x2(a11, a12, a22)),
        });
    }
    let e_d = x2 / x1;

    // Step 2: along-track travel = k |T| given E_d.
    let (c1, c2) = (2.0 / (1.0 + e_d), 2.0 * e_d / (1.0 + e_d));
    // Windows that hardly translate (turns on the spot) carry no
    // information on k; left in, their zero residuals would shrink s².
    let min_t = 0.25 * options.window_travel_m / k_nominal;
    let rows: Vec<(f64, f64)> = all
        .iter()
        .filter_map(|w| {
            let t = [
                c1 * w.left_travel[0] + c2 * w.right_travel[0],
                c1 * w.left_travel[1] + c2 * w.right_travel[1],
            ];
            let norm = t[0].hypot(t[1]);
            (norm >= min_t)
                .then(|| (norm, (t[0] * w.displacement_m[0] + t[1] * w.displacement_m[1]) / norm))
        })
        .collect();
    let m2 = rows.len();
    if m2 < needed {
        return Err(TuneError::TooFewWindows {
            windows: m2,
            needed,
            window_travel_m: options.window_travel_m,
            more_m: (needed - m2) as f64 * options.window_travel_m * 1.05,
        });
    }
    let stt: f64 = rows.iter().map(|(t, _)| t * t).sum();
    let k = rows.iter().map(|(t, z)| t * z).sum::<f64>() / stt;
    let rss2: f64 = rows.iter().map(|(t, z)| (z - k * t).powi(2)).sum();
    let dof2 = m2 - 1;
    let var_k = rss2 / dof2 as f64 / stt;

    // (k, E_d, E_b) and their covariance (first order).
    let w_eff = 2.0 * k / sum;
    let e_b = w_eff / geometry.wheelbase_m;
    let cov_in = [
        [var_k, 0.0, 0.0],
        [0.0, s1 * inv[0][0], s1 * inv[0][1]],
        [0.0, s1 * inv[1][0], s1 * inv[1][1]],
    ];
    let db = -2.0 * k / (sum * sum) / geometry.wheelbase_m;
    let jac = [
        [1.0, 0.0, 0.0],
        [0.0, -x2 / (x1 * x1), 1.0 / x1],
        [2.0 / sum / geometry.wheelbase_m, db, db],
    ];
    let cov = sandwich(&jac, &cov_in);
    let sd = |i: usize| cov[i][i].max(0.0).sqrt();
    let conf = options.confidence;
    let ill = |what: &'static str| TuneError::IllConditioned {
        what,
        detail: format!("estimate or σ not finite (rcond {:e})", rcond_2x2(a11, a12, a22)),
    };
    let metres_per_count =
        Estimate::with_interval(k, sd(0), dof2, conf).ok_or_else(|| ill("metres_per_count"))?;
    let diameter_ratio =
        Estimate::with_interval(e_d, sd(1), dof1, conf).ok_or_else(|| ill("diameter_ratio"))?;
    let dof_b = dof1.min(dof2);
    let wheelbase_scale =
        Estimate::with_interval(e_b, sd(2), dof_b, conf).ok_or_else(|| ill("wheelbase_scale"))?;
    let effective_wheelbase_m =
        Estimate::with_interval(w_eff, sd(2) * geometry.wheelbase_m, dof_b, conf)
            .ok_or_else(|| ill("effective wheelbase"))?;

    // Identifiability: refuse what the data does not determine.
    let rel_b = wheelbase_scale.relative_sd();
    if rel_b.is_nan() || rel_b > options.max_relative_sd_wheelbase {
        let needed_deg = (turned_deg * rel_b / options.max_relative_sd_wheelbase).max(90.0);
        return Err(TuneError::NoTurn {
            turned_deg,
            relative_sd: rel_b,
            needed_deg: needed_deg.ceil(),
        });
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
        translation_windows: m2,
        travel_m,
        turned_rad,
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
    /// encoder counts are the floor of the true rotation, plus a random
    /// per-frame travel error of σ `sigma` on each wheel.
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
        let (mut r1, mut r2) = (0.3, 0.7); // fractional counts at the start
        let mut out =
            vec![CountedPose { stamp_ns: 0, left_counts: 0, right_counts: 0, true_pose: pose }];
        let mut t = 0u64;
        for &(v, k, secs) in legs {
            for _ in 0..(secs / 0.1).round() as usize {
                let d1 = v * 0.1 * (1.0 + 0.5 * w * k) * (1.0 + sigma * noise.gaussian());
                let d2 = v * 0.1 * (1.0 - 0.5 * w * k) * (1.0 + sigma * noise.gaussian());
                let dth = (d1 - d2) / w;
                let chord = 0.5 * (d1 + d2) * sinc(0.5 * dth);
                let mid = pose.heading_rad + 0.5 * dth;
                pose = Pose {
                    x_m: pose.x_m + chord * mid.cos(),
                    y_m: pose.y_m + chord * mid.sin(),
                    heading_rad: agv_types::angle::wrap_two_pi(pose.heading_rad + dth),
                };
                r1 += d1 / c1;
                r2 += d2 / c2;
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
                &[run("a", drive(&tour, c1, c2, w, 0.002, seed))],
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
