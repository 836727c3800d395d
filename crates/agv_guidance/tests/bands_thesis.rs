//! Error bands of §4.4.2 (Thesis rule) and their bookkeeping: heading band,
//! figure 4.2, sign care in reverse, reset, wrap, lost tests, bad input.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use agv_guidance::bands::{
    BandError, ErrorBands, expand_bands, half_width_along_m, heading_closest_to,
};
use agv_types::Pose;
use agv_types::config::{BandConfig, BandRule, Geometry};
use agv_types::state::PoseBands;
use proptest::prelude::*;

fn thesis_cfg() -> BandConfig {
    BandConfig::default()
}

#[test]
fn heading_band_uses_the_mixed_combinations_forward_and_reverse() {
    let g = Geometry::default();
    let cfg = thesis_cfg();
    let (a, b, k, w) = (cfg.alpha, cfg.beta, g.metres_per_count, g.wheelbase_m);
    for sign in [1, -1] {
        let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 1.0)).unwrap();
        eb.expand(9 * sign, 7 * sign, &g, &cfg).unwrap();
        let bands = eb.bands();
        let (d1, d2) = (9.0 * k * sign as f64, 7.0 * k * sign as f64);
        // hi = Δθ(upper d1, lower d2), lo = Δθ(lower d1, upper d2), with
        // "upper" the larger of αΔd, βΔd (reverse: βΔd).
        let (u1, l1) = ((a * d1).max(b * d1), (a * d1).min(b * d1));
        let (u2, l2) = ((a * d2).max(b * d2), (a * d2).min(b * d2));
        assert!((bands.heading_hi_rad - (1.0 + (u1 - l2) / w)).abs() < 1e-15);
        assert!((bands.heading_lo_rad - (1.0 + (l1 - u2) / w)).abs() < 1e-15);
        // Width 2(α−β)d̄/W_b·... is the same forward and reverse.
        assert!((bands.width_heading_rad() - (a - b) * 16.0 * k / w).abs() < 1e-15);
        assert!((bands.heading_lo_rad..=bands.heading_hi_rad).contains(&eb.pose().heading_rad));
    }
}

#[test]
fn heading_choice_closest_to_targets() {
    assert_eq!(heading_closest_to(3.0, 3.3, PI), PI);
    assert_eq!(heading_closest_to(6.2, 6.4, 0.0), TAU);
    assert_eq!(heading_closest_to(-0.1, 0.1, 3.0 * FRAC_PI_2), -0.1);
    assert_eq!(heading_closest_to(-0.1, 0.1, FRAC_PI_2), 0.1);
    assert_eq!(heading_closest_to(0.2, 0.3, 0.0), 0.2);
    assert_eq!(heading_closest_to(4.0, 4.5, 0.0), 4.5);
}

/// Figure 4.2: travelling along X with equal measured counts, the Y band
/// expands faster than the X band. The figure starts from the bands of a
/// correction; we take ±1 cm, ±1° (table 8.3 accuracy).
#[test]
fn figure_4_2_y_expands_faster_than_x_after_a_correction() {
    let g = Geometry::default();
    let cfg = thesis_cfg();
    let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 0.0)).unwrap();
    eb.reset_around(Pose::new(1.0, 2.0, 0.0), 0.01, 0.01, 1f64.to_radians()).unwrap();
    let mut prev = eb.bands();
    for interval in 1..=3 {
        eb.expand(8, 8, &g, &cfg).unwrap();
        let b = eb.bands();
        let (gx, gy) = (b.width_x_m() - prev.width_x_m(), b.width_y_m() - prev.width_y_m());
        assert!(gx > 0.0 && gy > gx, "interval {interval}: X grew {gx}, Y grew {gy}");
        assert!(
            (b.width_heading_rad()
                - (prev.width_heading_rad() + 0.02 * 16.0 * g.metres_per_count / g.wheelbase_m))
                .abs()
                < 1e-15
        );
        assert!(b.x_lo_m < prev.x_lo_m + 8.0 * g.metres_per_count && b.y_lo_m < prev.y_lo_m);
        prev = b;
    }
}

/// From zero-width bands the X band first grows faster: Y grows by
/// 2αd sin((k−1)c) at interval k (c the heading growth per interval), X by
/// αd − βd cos((k−1)c); Y overtakes at the first k where the former wins.
#[test]
fn from_zero_width_y_overtakes_x_where_the_formula_says() {
    let g = Geometry::default();
    let cfg = thesis_cfg();
    let (a, b) = (cfg.alpha, cfg.beta);
    let d = 8.0 * g.metres_per_count;
    let c = (a - b) * d / g.wheelbase_m;
    let predicted = (1..100)
        .find(|&k| {
            2.0 * a * d * ((k - 1) as f64 * c).sin() > a * d - b * d * ((k - 1) as f64 * c).cos()
        })
        .unwrap();
    let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 0.0)).unwrap();
    let mut prev = eb.bands();
    let mut overtaken = None;
    for k in 1..100 {
        eb.expand(8, 8, &g, &cfg).unwrap();
        let now = eb.bands();
        if overtaken.is_none()
            && now.width_y_m() - prev.width_y_m() > now.width_x_m() - prev.width_x_m()
        {
            overtaken = Some(k);
        }
        prev = now;
    }
    assert_eq!(overtaken, Some(predicted));
    assert!(predicted > 3, "predicted {predicted}");
}

#[test]
fn reset_contracts_checks_and_unwraps() {
    let g = Geometry::default();
    let cfg = thesis_cfg();
    let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 0.0)).unwrap();
    for _ in 0..50 {
        eb.expand(8, 8, &g, &cfg).unwrap();
    }
    let wide = eb.bands();
    let fix = Pose::new(2.5, 0.01, 0.005);
    // Bands given around 2π − 0.01 … 2π + 0.02: re-unwrapped around 0.005.
    let given = PoseBands {
        x_lo_m: 2.49,
        x_hi_m: 2.52,
        y_lo_m: 0.0,
        y_hi_m: 0.02,
        heading_lo_rad: TAU - 0.01,
        heading_hi_rad: TAU + 0.02,
    };
    eb.reset(fix, given).unwrap();
    let b = eb.bands();
    assert!((b.heading_lo_rad + 0.01).abs() < 1e-12 && (b.heading_hi_rad - 0.02).abs() < 1e-12);
    assert!(b.width_x_m() < wide.width_x_m() && eb.pose() == fix);
    // Rejected: outside, NaN, unordered; state unchanged.
    let before = eb;
    assert_eq!(eb.reset(Pose::new(3.0, 0.01, 0.005), given), Err(BandError::BadBands));
    assert_eq!(eb.reset(Pose::new(f64::NAN, 0.0, 0.0), given), Err(BandError::BadBands));
    assert_eq!(eb.reset(fix, PoseBands { x_lo_m: 3.0, ..given }), Err(BandError::BadBands));
    assert_eq!(eb.reset_around(fix, f64::NAN, 0.1, 0.1), Err(BandError::BadBands));
    assert_eq!(eb, before);
}

#[test]
fn heading_bands_follow_the_estimate_across_zero() {
    let g = Geometry::default();
    for cfg in [thesis_cfg(), BandConfig { rule: BandRule::Sound, ..thesis_cfg() }] {
        let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 0.004)).unwrap();
        eb.expand(7, 9, &g, &cfg).unwrap(); // left turn through 0
        let (p, b) = (eb.pose(), eb.bands());
        assert!(p.heading_rad > TAU - 0.02, "{p:?}");
        assert!(b.heading_lo_rad <= p.heading_rad && p.heading_rad <= b.heading_hi_rad, "{b:?}");
        eb.expand(9, 7, &g, &cfg).unwrap(); // and back
        let (p, b) = (eb.pose(), eb.bands());
        assert!(
            p.heading_rad < 0.01
                && b.heading_lo_rad <= p.heading_rad
                && p.heading_rad <= b.heading_hi_rad,
            "{p:?} {b:?}"
        );
    }
}

#[test]
fn lost_along_a_board_and_in_general() {
    let cfg = thesis_cfg();
    let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 0.0)).unwrap();
    eb.reset_around(Pose::new(0.0, 0.0, 0.0), 0.5, 0.1, 0.01).unwrap();
    assert!(eb.is_lost_along(0.0, &cfg) && eb.is_lost_along(PI, &cfg));
    assert!(!eb.is_lost_along(FRAC_PI_2, &cfg));
    assert!((half_width_along_m(&eb.bands(), PI / 4.0) - 0.6 * (PI / 4.0).cos()).abs() < 1e-12);
    assert!(eb.is_lost(&cfg));
    eb.reset_around(Pose::new(0.0, 0.0, 0.0), 0.49, 0.3, 0.01).unwrap();
    assert!(!eb.is_lost(&cfg) && !eb.is_lost_along(0.0, &cfg));
    // A diagonal board sees both widths: 0.49 cos 45° + 0.3 sin 45° ≥ 0.5.
    assert!(eb.is_lost_along(PI / 4.0, &cfg));
    // Driving uncorrected eventually gets lost (§4.4.2 (2)).
    let g = Geometry::default();
    let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 0.0)).unwrap();
    let steps = (0..10_000).take_while(|_| {
        eb.expand(8, 8, &g, &cfg).unwrap();
        !eb.is_lost(&cfg)
    });
    let lost_at = steps.count() + 1;
    // Thesis straight run: Y_hi(n) = αd Σ_{k<n} sin(k c), c = (α−β)d/W_b;
    // 120 intervals ≈ 6.06 m at 8 counts per interval.
    let (a, b) = (cfg.alpha, cfg.beta);
    let d = 8.0 * g.metres_per_count;
    let c = (a - b) * d / g.wheelbase_m;
    let predicted = (1..10_000)
        .find(|&n| {
            a * d * (0..n).map(|k| (k as f64 * c).sin()).sum::<f64>() >= cfg.lost_half_width_m
        })
        .unwrap();
    assert_eq!(lost_at, predicted);
}

#[test]
fn bad_input_leaves_state_unchanged() {
    let cfg = thesis_cfg();
    let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, 0.0)).unwrap();
    let before = eb;
    assert!(eb.expand_by_distances(f64::NAN, 0.1, 0.7, &cfg).is_err());
    assert!(eb.expand_by_distances(0.1, 0.1, 0.0, &cfg).is_err());
    assert!(matches!(
        eb.expand_by_distances(0.1, 0.1, 0.7, &BandConfig { alpha: 0.9, ..cfg.clone() }),
        Err(BandError::BadFactors { .. })
    ));
    assert!(
        eb.expand_by_distances(0.1, 0.1, 0.7, &BandConfig { beta: f64::NAN, ..cfg.clone() })
            .is_err()
    );
    assert!(
        eb.expand(1, 1, &Geometry { metres_per_count: -1.0, ..Geometry::default() }, &cfg).is_err()
    );
    assert!(ErrorBands::new(Pose::new(0.0, f64::INFINITY, 0.0)).is_err());
    let bad = PoseBands { x_lo_m: 1.0, x_hi_m: 0.0, ..PoseBands::default() };
    assert!(expand_bands(&bad, 0.1, 0.1, 0.7, &cfg).is_err());
    assert_eq!(eb, before);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Bands stay ordered under both rules; under the Sound rule the
    /// odometric estimate itself stays inside (measured ∈ [β, α]·measured).
    #[test]
    fn bands_stay_ordered(h in 0.0..TAU, steps in prop::collection::vec((-90..90i32, -90..90i32), 1..60)) {
        let g = Geometry::default();
        for rule in [BandRule::Thesis, BandRule::Sound] {
            let cfg = BandConfig { rule, ..BandConfig::default() };
            let mut eb = ErrorBands::new(Pose::new(0.0, 0.0, h)).unwrap();
            for &(n1, n2) in &steps {
                eb.expand(n1, n2, &g, &cfg).unwrap();
                let b = eb.bands();
                prop_assert!(b.x_lo_m <= b.x_hi_m && b.y_lo_m <= b.y_hi_m && b.heading_lo_rad <= b.heading_hi_rad, "{rule:?} {b:?}");
                prop_assert!((0.0..TAU).contains(&eb.pose().heading_rad));
                if rule == BandRule::Sound {
                    prop_assert!(eb.contains(eb.pose()));
                }
            }
        }
    }
}
