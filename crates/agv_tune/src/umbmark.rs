//! UMBmark, Borenstein & Feng (1996), "Measurement and correction of
//! systematic odometry errors in mobile robots" (IEEE Trans. Robotics and
//! Automation 12(6)): the vehicle drives an `L × L` square (4 m) `n`
//! times clockwise and `n` times anticlockwise on its odometry alone; the
//! return errors `ε = true − odometric` end position give the centres of
//! gravity of each direction, `E_max,syst = max(r_cw, r_ccw)`, and the
//! two systematic errors: `E_b` (wheelbase, "type A") and `E_d = D_R/D_L`
//! (diameters, "type B").
//!
//! # The paper's formulas ([`paper_formulas`])
//!
//! In the paper's frame (x along the first leg, y to its left):
//! `α = (x_cw + x_ccw)/(−4L)`, `β = (x_cw − x_ccw)/(−4L)` (radians),
//! `R = (L/2)/sin(β/2)`, `E_d = (R + b/2)/(R − b/2)`,
//! `E_b = (π/2)/(π/2 − α)`. They assume on-the-spot 90° turns at the
//! corners and straight legs of length `L`.
//!
//! # Curved corners ([`estimate`])
//!
//! Our command queue has no on-the-spot turn (thesis §5.2: line, curve,
//! wall follow, stop), so the squares round their corners with curves
//! (`data/scenarios/umbmark-*.toml`). The paper's formulas then misplace
//! the corner rotation (it happens along an arc, not at a point) and the
//! legs are shorter than `L`; the error is of the order of `R_corner/L`.
//! We use instead their first-order generalisation to any path, derived
//! from eq. 5.4: with true wheel distances `(1 + ε₁)`, `(1 + ε₂)` times
//! the believed ones and a true wheelbase `(1 + ε_b)` times the believed
//! one, the true heading runs ahead of the believed by
//! `δθ(s) = e_d s + e_b (θ(s) − θ₀)`, `e_d = (ε₁ − ε₂)/W`,
//! `e_b = (ε₁ + ε₂)/2 − ε_b`, and along a path that returns to its start
//! the return error is, to first order,
//!
//! ```text
//! ε = e_d [∫ s u⊥(θ) ds + (W²/4) ∫ u(θ) dθ] + e_b ∫ (θ − θ₀) u⊥(θ) ds
//! ```
//!
//! (`u(θ) = (cos θ, sin θ)`, `u⊥ = du/dθ`; the mean scale error drops out
//! because `∫ u ds = 0` on a closed path, as in the paper). The integrals
//! are taken along the odometric path each log records, so any corner
//! radius (and the on-the-spot square: a test checks it gives the paper's
//! formulas) is handled; `(e_d, e_b)` follow by least squares over all
//! runs, and `E_d ← E_d (1 − e_d W)`, `E_b ← E_b / (1 + e_b)`.
//!
//! Invariants: pure; both directions are required; a run whose odometric
//! path does not turn by about ±360° is refused.

use agv_types::Pose;
use agv_types::angle::wrap_pi;
use agv_types::config::Geometry;
use serde::Serialize;

use crate::TuneError;
use crate::linalg::inverse_2x2;

/// One UMBmark run: the odometric estimate at each frame (the path the
/// vehicle believed it drove) and the true pose at the first and last.
#[derive(Debug, Clone, PartialEq)]
pub struct SquareRun {
    pub source: String,
    pub odometric_path: Vec<Pose>,
    pub true_start: Pose,
    pub true_end: Pose,
}

/// The direction a square was driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Right turns (θ increasing, clockwise as drawn, see `agv_types`).
    Clockwise,
    Anticlockwise,
}

/// Centre of gravity of one direction's return errors (world frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Centroid {
    pub runs: usize,
    pub x_m: f64,
    pub y_m: f64,
    /// `r_c.g. = √(x² + y²)`.
    pub r_m: f64,
}

/// The paper's closed-form results (on-the-spot corners).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperFormulas {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub radius_m: f64,
    pub diameter_ratio: f64,
    pub wheelbase_scale: f64,
}

/// A UMBmark evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Umbmark {
    pub clockwise: Centroid,
    pub anticlockwise: Centroid,
    /// `E_max,syst = max(r_cw, r_ccw)`.
    pub e_max_syst_m: f64,
    /// The paper's formulas applied to the centroids (side `L` as given).
    pub paper: PaperFormulas,
    /// First-order path-integral estimate (module docs).
    pub e_d_per_m: f64,
    pub e_b: f64,
    /// The corrected configuration factors (absolute, to replace the
    /// logs' `geometry.diameter_ratio` and `geometry.wheelbase_scale`).
    pub diameter_ratio: f64,
    pub wheelbase_scale: f64,
}

/// Return error `ε = (true − odometric)` at the end, less the same at the
/// start.
fn return_error(run: &SquareRun) -> Result<[f64; 2], TuneError> {
    let (Some(first), Some(last)) = (run.odometric_path.first(), run.odometric_path.last()) else {
        return Err(TuneError::NotASquare {
            source_name: run.source.clone(),
            detail: "no odometric path".into(),
        });
    };
    Ok([
        (run.true_end.x_m - last.x_m) - (run.true_start.x_m - first.x_m),
        (run.true_end.y_m - last.y_m) - (run.true_start.y_m - first.y_m),
    ])
}

/// Total signed turn of the odometric path.
fn total_turn_rad(path: &[Pose]) -> f64 {
    path.windows(2).map(|w| wrap_pi(w[1].heading_rad - w[0].heading_rad)).sum()
}

/// The direction of a run: its path turns by about +2π (clockwise) or −2π.
pub fn direction(run: &SquareRun) -> Result<Direction, TuneError> {
    let turn = total_turn_rad(&run.odometric_path);
    let tau = std::f64::consts::TAU;
    if (turn - tau).abs() < 0.5 {
        Ok(Direction::Clockwise)
    } else if (turn + tau).abs() < 0.5 {
        Ok(Direction::Anticlockwise)
    } else {
        Err(TuneError::NotASquare {
            source_name: run.source.clone(),
            detail: format!(
                "its odometric path turns by {:.1}°, not ±360° (a square driven once round)",
                turn.to_degrees()
            ),
        })
    }
}

/// The path integrals `(G_d, G_b)` of the module docs along `path`, with
/// `wheelbase_m` the believed effective wheelbase.
pub fn sensitivities(path: &[Pose], wheelbase_m: f64) -> ([f64; 2], [f64; 2]) {
    let (mut gd, mut gb) = ([0.0; 2], [0.0; 2]);
    let (mut s, mut theta) = (0.0, 0.0); // arc length, turn from θ₀
    for w in path.windows(2) {
        let dth = wrap_pi(w[1].heading_rad - w[0].heading_rad);
        let phi = w[0].heading_rad + 0.5 * dth;
        let (sin, cos) = phi.sin_cos();
        let (dx, dy) = (w[1].x_m - w[0].x_m, w[1].y_m - w[0].y_m);
        let ds = dx * cos + dy * sin;
        let s_mid = s + 0.5 * ds;
        let th_mid = theta + 0.5 * dth;
        let perp = [-sin, cos];
        gd[0] += s_mid * perp[0] * ds + 0.25 * wheelbase_m * wheelbase_m * cos * dth;
        gd[1] += s_mid * perp[1] * ds + 0.25 * wheelbase_m * wheelbase_m * sin * dth;
        gb[0] += th_mid * perp[0] * ds;
        gb[1] += th_mid * perp[1] * ds;
        s += ds;
        theta += dth;
    }
    (gd, gb)
}

/// The paper's formulas from the centroids, in the paper's frame: the
/// world errors are resolved along the first leg's heading `start_rad`
/// (x) and to its left (y; our y is to the right, `agv_types`).
pub fn paper_formulas(
    clockwise: &Centroid,
    anticlockwise: &Centroid,
    start_rad: f64,
    side_m: f64,
    wheelbase_m: f64,
) -> PaperFormulas {
    let (sin, cos) = start_rad.sin_cos();
    let x_bf = |c: &Centroid| c.x_m * cos + c.y_m * sin;
    let (x_cw, x_ccw) = (x_bf(clockwise), x_bf(anticlockwise));
    let alpha_rad = (x_cw + x_ccw) / (-4.0 * side_m);
    let beta_rad = (x_cw - x_ccw) / (-4.0 * side_m);
    let radius_m = (side_m / 2.0) / (beta_rad / 2.0).sin();
    let diameter_ratio = (radius_m + wheelbase_m / 2.0) / (radius_m - wheelbase_m / 2.0);
    let half_pi = std::f64::consts::FRAC_PI_2;
    PaperFormulas {
        alpha_rad,
        beta_rad,
        radius_m,
        diameter_ratio: if diameter_ratio.is_finite() { diameter_ratio } else { 1.0 },
        wheelbase_scale: half_pi / (half_pi - alpha_rad),
    }
}

fn centroid(errors: &[[f64; 2]]) -> Centroid {
    let n = errors.len().max(1) as f64;
    let x_m = errors.iter().map(|e| e[0]).sum::<f64>() / n;
    let y_m = errors.iter().map(|e| e[1]).sum::<f64>() / n;
    Centroid { runs: errors.len(), x_m, y_m, r_m: x_m.hypot(y_m) }
}

/// Evaluate UMBmark runs of one vehicle (`geometry`, as the logs ran it)
/// on squares of side `side_m`.
pub fn estimate(
    runs: &[SquareRun],
    geometry: &Geometry,
    side_m: f64,
) -> Result<Umbmark, TuneError> {
    let w = geometry.effective_wheelbase_m();
    let mut cw = Vec::new();
    let mut ccw = Vec::new();
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut start_rad = None;
    for run in runs {
        let dir = direction(run)?;
        let e = return_error(run)?;
        start_rad.get_or_insert(run.odometric_path.first().map_or(0.0, |p| p.heading_rad));
        match dir {
            Direction::Clockwise => cw.push(e),
            Direction::Anticlockwise => ccw.push(e),
        }
        let (gd, gb) = sensitivities(&run.odometric_path, w);
        for i in 0..2 {
            a11 += gd[i] * gd[i];
            a12 += gd[i] * gb[i];
            a22 += gb[i] * gb[i];
            b1 += gd[i] * e[i];
            b2 += gb[i] * e[i];
        }
    }
    if cw.is_empty() || ccw.is_empty() {
        return Err(TuneError::UmbmarkRuns {
            detail: format!("{} clockwise and {} anticlockwise run(s)", cw.len(), ccw.len()),
        });
    }
    let inv = inverse_2x2(a11, a12, a22, 1e-8).ok_or_else(|| TuneError::IllConditioned {
        what: "UMBmark",
        detail: "the squares' sensitivities to E_d and E_b are collinear".into(),
    })?;
    let e_d_per_m = inv[0][0] * b1 + inv[0][1] * b2;
    let e_b = inv[1][0] * b1 + inv[1][1] * b2;
    let (clockwise, anticlockwise) = (centroid(&cw), centroid(&ccw));
    let paper = paper_formulas(&clockwise, &anticlockwise, start_rad.unwrap_or(0.0), side_m, w);
    Ok(Umbmark {
        clockwise,
        anticlockwise,
        e_max_syst_m: clockwise.r_m.max(anticlockwise.r_m),
        paper,
        e_d_per_m,
        e_b,
        diameter_ratio: geometry.diameter_ratio * (1.0 - e_d_per_m * w),
        wheelbase_scale: geometry.wheelbase_scale / (1.0 + e_b),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// Exact arc of wheel distances (eq. 5.4–5.16 closed form).
    fn arc(p: Pose, d1: f64, d2: f64, w: f64) -> Pose {
        let dth = (d1 - d2) / w;
        let chord =
            0.5 * (d1 + d2) * if dth.abs() < 1e-9 { 1.0 } else { (0.5 * dth).sin() / (0.5 * dth) };
        let mid = p.heading_rad + 0.5 * dth;
        Pose {
            x_m: p.x_m + chord * mid.cos(),
            y_m: p.y_m + chord * mid.sin(),
            heading_rad: p.heading_rad + dth,
        }
    }

    /// A square of side `l` with on-the-spot corners (`corner_m = 0`) or
    /// curves of radius `corner_m`, right turns when `sign = 1`: the
    /// believed path and the true end under per-wheel scale errors.
    fn square(l: f64, corner_m: f64, sign: f64, eps: (f64, f64, f64), w: f64) -> SquareRun {
        let (e1, e2, eb) = eps;
        let mut believed = Pose::new(corner_m, 0.0, 0.0);
        let mut truth = believed;
        let mut path = vec![believed];
        let step = 0.01;
        let mut go = |d1: f64, d2: f64, path: &mut Vec<Pose>| {
            believed = arc(believed, d1, d2, w);
            truth = arc(truth, d1 * (1.0 + e1), d2 * (1.0 + e2), w * (1.0 + eb));
            path.push(believed);
        };
        for _ in 0..4 {
            let straight = l - 2.0 * corner_m;
            let n = (straight / step).round() as usize;
            for _ in 0..n {
                go(straight / n as f64, straight / n as f64, &mut path);
            }
            // A 90° turn in 200 pieces: wheel distances for radius r.
            let turn = FRAC_PI_2 / 200.0;
            for _ in 0..200 {
                let mean = corner_m * turn;
                let half = 0.5 * w * turn * sign;
                go(mean + half, mean - half, &mut path);
            }
        }
        SquareRun {
            source: "sq".into(),
            odometric_path: path,
            true_start: Pose::new(corner_m, 0.0, 0.0),
            true_end: truth,
        }
    }

    #[test]
    fn on_the_spot_squares_agree_with_the_papers_formulas() {
        let g = Geometry::default();
        let w = g.effective_wheelbase_m();
        // Left wheel 0.2 % large, right 0.2 % small (E_d ≈ 0.996), true
        // wheelbase 1 % long.
        let eps = (0.002, -0.002, 0.01);
        let runs = [square(4.0, 0.0, 1.0, eps, w), square(4.0, 0.0, -1.0, eps, w)];
        let u = estimate(&runs, &g, 4.0).unwrap();
        let want_ed = (1.0 + eps.1) / (1.0 + eps.0);
        let want_eb = (1.0 + eps.2) / (1.0 + 0.5 * (eps.0 + eps.1));
        assert!((u.diameter_ratio - want_ed).abs() < 2e-4, "{} vs {want_ed}", u.diameter_ratio);
        assert!((u.wheelbase_scale - want_eb).abs() < 1e-3, "{} vs {want_eb}", u.wheelbase_scale);
        // The paper's formulas are first order too (and approximate the
        // legs' arcs): agreement to the second-order terms.
        assert!((u.paper.diameter_ratio - want_ed).abs() < 5e-4, "paper {:?}", u.paper);
        assert!((u.paper.wheelbase_scale - want_eb).abs() < 1e-3, "paper {:?}", u.paper);
        assert!(u.e_max_syst_m > 0.05, "{}", u.e_max_syst_m);
    }

    #[test]
    fn curved_corners_are_handled_by_the_path_integrals() {
        let g = Geometry::default();
        let w = g.effective_wheelbase_m();
        let eps = (-0.002, 0.002, 0.008);
        let runs = [square(4.0, 0.4, 1.0, eps, w), square(4.0, 0.4, -1.0, eps, w)];
        let u = estimate(&runs, &g, 4.0).unwrap();
        let want_ed = (1.0 + eps.1) / (1.0 + eps.0);
        let want_eb = (1.0 + eps.2) / (1.0 + 0.5 * (eps.0 + eps.1));
        assert!((u.diameter_ratio - want_ed).abs() < 2e-4, "{} vs {want_ed}", u.diameter_ratio);
        assert!((u.wheelbase_scale - want_eb).abs() < 1e-3, "{} vs {want_eb}", u.wheelbase_scale);
        // Corrected, the same squares return within a tenth of the error.
        let g2 = Geometry {
            diameter_ratio: u.diameter_ratio,
            wheelbase_scale: u.wheelbase_scale,
            ..g.clone()
        };
        let k1 = g2.left_metres_per_count() / g.metres_per_count;
        let k2 = g2.right_metres_per_count() / g.metres_per_count;
        let eps2 = (
            (1.0 + eps.0) / k1 - 1.0,
            (1.0 + eps.1) / k2 - 1.0,
            (1.0 + eps.2) / g2.wheelbase_scale - 1.0,
        );
        let w2 = g2.effective_wheelbase_m();
        let after = estimate(
            &[square(4.0, 0.4, 1.0, eps2, w2), square(4.0, 0.4, -1.0, eps2, w2)],
            &g2,
            4.0,
        )
        .unwrap();
        assert!(
            after.e_max_syst_m < 0.1 * u.e_max_syst_m,
            "{} vs {}",
            after.e_max_syst_m,
            u.e_max_syst_m
        );
    }

    #[test]
    fn both_directions_and_whole_squares_are_required() {
        let g = Geometry::default();
        let w = g.effective_wheelbase_m();
        let cw = square(4.0, 0.4, 1.0, (0.0, 0.0, 0.0), w);
        assert!(matches!(
            estimate(std::slice::from_ref(&cw), &g, 4.0),
            Err(TuneError::UmbmarkRuns { .. })
        ));
        let mut half = cw;
        half.odometric_path.truncate(half.odometric_path.len() / 2);
        let e = estimate(&[half], &g, 4.0).unwrap_err().to_string();
        assert!(e.contains("not a UMBmark square") && e.contains("sq"), "{e}");
    }
}
