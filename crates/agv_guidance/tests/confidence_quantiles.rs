//! Student's t quantiles (eq. 8.22) and the typed errors of eqs. 8.21–8.26.

use agv_guidance::sonar::confidence::{ConfidenceError, LineStats, position_interval, t_quantile};
use agv_guidance::sonar::offset::PositionError;
use agv_types::config::Geometry;

/// P(T ≤ q) for integer ν by Simpson integration of the density,
/// independent of statrs.
fn t_cdf(q: f64, nu: u32) -> f64 {
    // Γ((ν+1)/2)/Γ(ν/2) by the recursion r(ν+2) = r(ν)(ν+1)/ν.
    let pi = std::f64::consts::PI;
    let mut r = if nu % 2 == 1 { 1.0 / pi.sqrt() } else { pi.sqrt() / 2.0 };
    let mut k = if nu % 2 == 1 { 1 } else { 2 };
    while k < nu {
        r *= (k as f64 + 1.0) / k as f64;
        k += 2;
    }
    let nu = nu as f64;
    let c = r / (nu * pi).sqrt();
    let f = |t: f64| c * (1.0 + t * t / nu).powf(-(nu + 1.0) / 2.0);
    let steps = 20_000;
    let h = q / steps as f64;
    let mut sum = f(0.0) + f(q);
    for i in 1..steps {
        sum += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    0.5 + sum * h / 3.0
}

#[test]
fn printed_table_values() {
    // Standard tables (e.g. Draper and Smith).
    for (p, dof, want) in [
        (0.975, 10.0, 2.228),
        (0.975, 1.0, 12.706),
        (0.975, 5.0, 2.571),
        (0.975, 30.0, 2.042),
        (0.995, 5.0, 4.032),
        (0.95, 20.0, 1.725),
    ] {
        let t = t_quantile(p, dof).unwrap();
        assert!((t - want).abs() < 6e-4, "t({p}, {dof}) = {t}, table {want}");
    }
    // Large dof tends to the normal quantile 1.95996.
    assert!((t_quantile(0.975, 1e7).unwrap() - 1.959964).abs() < 1e-4);
    // Symmetry.
    assert!((t_quantile(0.025, 7.0).unwrap() + t_quantile(0.975, 7.0).unwrap()).abs() < 1e-9);
}

#[test]
fn the_thesis_quantile_0_9875_is_consistent_with_the_density() {
    // eq. 8.22 with α = 0.025: t(n − 2, 0.9875), for the n of a 100 ms
    // interval (about ten readings) and the 2 < n < 20 guard of §6.12.
    for dof in [1u32, 2, 3, 8, 10, 17] {
        let q = t_quantile(0.9875, dof as f64).unwrap();
        let p = t_cdf(q, dof);
        assert!((p - 0.9875).abs() < 1e-6, "dof {dof}: cdf({q}) = {p}");
    }
    let q10 = t_quantile(0.9875, 10.0).unwrap();
    println!("t(10, 0.9875) = {q10:.4}, t(8, 0.9875) = {:.4}", t_quantile(0.9875, 8.0).unwrap());
    assert!((q10 - 2.634).abs() < 1e-3, "{q10}");
}

fn stats() -> LineStats {
    LineStats { n: 10, x_end_m: 0.018, x_mean_m: 0.009, sxx_m2: 3.3e-4, residual_ss_m2: 8e-6 }
}

#[test]
fn end_point_interval_by_hand() {
    // eq. 8.21: s = √(8e-6/8) = 1 mm; s.d. = s √(1/10 + 0.009²/3.3e-4).
    let s = stats();
    let sd = 1e-3 * (0.1f64 + 0.009 * 0.009 / 3.3e-4).sqrt();
    assert!((s.end_point_sd_m().unwrap() - sd).abs() < 1e-15);
    let half = s.end_point_half_width_m(0.975).unwrap();
    assert!((half - t_quantile(0.9875, 8.0).unwrap() * sd).abs() < 1e-15);
    // The end point is less certain than the centre of the line.
    let centre = LineStats { x_end_m: 0.009, ..s };
    assert!(centre.end_point_sd_m().unwrap() < s.end_point_sd_m().unwrap());
    assert!((centre.end_point_sd_m().unwrap() - 1e-3 / 10f64.sqrt()).abs() < 1e-15);
}

#[test]
fn degenerate_inputs_are_typed_errors() {
    let s = stats();
    for n in [0, 1, 2] {
        assert_eq!(LineStats { n, ..s }.end_point_sd_m(), Err(ConfidenceError::TooFewPoints { n }));
    }
    assert!(LineStats { n: 3, ..s }.end_point_half_width_m(0.975).is_ok());
    assert_eq!(
        LineStats { sxx_m2: 0.0, ..s }.end_point_sd_m(),
        Err(ConfidenceError::NoSpread { sxx_m2: 0.0 })
    );
    assert!(matches!(
        LineStats { sxx_m2: -1.0, ..s }.end_point_sd_m(),
        Err(ConfidenceError::NoSpread { .. })
    ));
    for bad in [
        LineStats { x_end_m: f64::NAN, ..s },
        LineStats { x_mean_m: f64::INFINITY, ..s },
        LineStats { sxx_m2: f64::NAN, ..s },
        LineStats { residual_ss_m2: f64::NAN, ..s },
    ] {
        assert!(matches!(bad.end_point_sd_m(), Err(ConfidenceError::NonFinite { .. })), "{bad:?}");
    }
    assert!(matches!(
        LineStats { residual_ss_m2: -1e-9, ..s }.end_point_sd_m(),
        Err(ConfidenceError::Negative { .. })
    ));
    for c in [0.0, 1.0, 97.5, f64::NAN, -0.5] {
        assert!(matches!(s.end_point_half_width_m(c), Err(ConfidenceError::BadConfidence { .. })));
        assert!(t_quantile(c, 5.0).is_err());
    }
    for dof in [0.0, 0.5, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(t_quantile(0.9, dof), Err(ConfidenceError::BadDegreesOfFreedom { .. })));
    }
    // Zero residual: a zero-width interval, not an error.
    assert_eq!(LineStats { residual_ss_m2: 0.0, ..s }.end_point_half_width_m(0.975), Ok(0.0));
}

#[test]
fn position_interval_analytic() {
    let g = Geometry::default();
    let l = g.sensor_baseline_m();
    let d = 0.002;
    // Parallel, equal widths: δθ' = 2δ/L (eq. 8.25), δy ≈ δ.
    let p = position_interval(&g, 0.5, 0.5, d, d).unwrap();
    assert!((p.angle_half_width_rad - 2.0 * d / l).abs() < 1e-15);
    assert!((p.angle_range_rad.1 - (2.0 * d / l).asin()).abs() < 1e-15);
    assert!((p.distance_half_width_m - d).abs() < 1e-5 * d * 100.0, "{p:?}");
    // §8.9: the rear sensor dominates δy (s_r ≪ s_f): ∂y/∂y₁ = 1 − s_r/L,
    // ∂y/∂y₂ = s_r/L at θ' = 0.
    let rear_only = position_interval(&g, 0.5, 0.5, d, 0.0).unwrap();
    let front_only = position_interval(&g, 0.5, 0.5, 0.0, d).unwrap();
    let sr = g.rear_sensor_offset_m;
    assert!((rear_only.distance_half_width_m - d * (1.0 - sr / l)).abs() < 1e-5, "{rear_only:?}");
    assert!((front_only.distance_half_width_m - d * sr / l).abs() < 1e-5, "{front_only:?}");
    assert!(rear_only.distance_half_width_m > 5.0 * front_only.distance_half_width_m);
    // Range contains the centre.
    let q = position_interval(&g, 0.45, 0.60, d, d).unwrap();
    let c = agv_guidance::sonar::offset::position_from_ranges(&g, 0.45, 0.60).unwrap();
    assert!(q.angle_range_rad.0 < c.angle_rad && c.angle_rad < q.angle_range_rad.1);
    assert!(q.distance_range_m.0 < c.distance_m && c.distance_m < q.distance_range_m.1);
}

#[test]
fn position_interval_errors() {
    let g = Geometry::default();
    assert!(matches!(
        position_interval(&g, 0.5, 0.5, f64::NAN, 0.001),
        Err(ConfidenceError::NonFinite { .. })
    ));
    assert!(matches!(
        position_interval(&g, 0.5, 0.5, 0.001, -0.001),
        Err(ConfidenceError::Negative { .. })
    ));
    // A corner beyond the baseline.
    assert!(matches!(
        position_interval(&g, 0.1, 0.999, 0.01, 0.01),
        Err(ConfidenceError::Position(PositionError::DifferenceExceedsBaseline { .. }))
    ));
}
