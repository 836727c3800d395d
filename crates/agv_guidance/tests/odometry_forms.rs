//! Odometry (thesis §5.6, §6.11): the clean arc form against the thesis'
//! sign-variable form eqs. 5.17–5.19, independent geometry, and counters.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use agv_guidance::odometry::{
    OdometryError, advance, advance_by_distances, advance_eq_5_19, counts_delta,
    max_unambiguous_counts,
};
use agv_types::angle::angle_diff;
use agv_types::config::Geometry;
use agv_types::{Direction, EncoderSample, Pose};
use proptest::prelude::*;

const TOL: f64 = 1e-12;

fn assert_close(a: Pose, b: Pose, what: &str) {
    assert!(
        (a.x_m - b.x_m).abs() < TOL
            && (a.y_m - b.y_m).abs() < TOL
            && angle_diff(a.heading_rad, b.heading_rad).abs() < TOL,
        "{what}: {a:?} vs {b:?}"
    );
}

/// Thesis form fed with counts in the direction of travel, `n = d_n N`.
fn thesis(pose: Pose, n1: i32, n2: i32, g: &Geometry) -> [Pose; 2] {
    [Direction::Forward, Direction::Reverse].map(|dir| {
        let d_n = dir.sign() as i32;
        advance_eq_5_19(pose, d_n * n1, d_n * n2, dir, g).unwrap()
    })
}

/// End pose from circle geometry (independent of both forms): the centre
/// lies at distance r on the right, (−sin θ, cos θ); a signed r puts it
/// on the left for left turns.
fn circle_end(pose: Pose, n1: i32, n2: i32, g: &Geometry) -> Pose {
    let (d1, d2) = (g.metres_per_count * n1 as f64, g.metres_per_count * n2 as f64);
    let dtheta = (d1 - d2) / g.wheelbase_m;
    let r = 0.5 * (d1 + d2) / dtheta;
    let (s, c) = pose.heading_rad.sin_cos();
    let (cx, cy) = (pose.x_m - r * s, pose.y_m + r * c);
    let (s1, c1) = (pose.heading_rad + dtheta).sin_cos();
    Pose::new(cx + r * s1, cy - r * c1, (pose.heading_rad + dtheta).rem_euclid(TAU))
}

#[test]
fn four_quadrants_axes_directions_and_turns() {
    let g = Geometry::default();
    let headings = [0.0, FRAC_PI_2, PI, 3.0 * FRAC_PI_2, 0.5, 2.0, 3.7, 5.5];
    // (n1, n2): forward straight/right/left, reverse straight/right/left, spin, one wheel back.
    let counts = [(8, 8), (9, 7), (7, 9), (-8, -8), (-9, -7), (-7, -9), (6, -6), (10, -2), (0, 0)];
    for &h in &headings {
        let pose = Pose::new(1.5, -2.0, h);
        for &(n1, n2) in &counts {
            let clean = advance(pose, n1, n2, &g).unwrap();
            for (i, t) in thesis(pose, n1, n2, &g).into_iter().enumerate() {
                assert_close(clean, t, &format!("h={h} n=({n1},{n2}) dir#{i}"));
            }
            if n1 != n2 {
                assert_close(
                    clean,
                    circle_end(pose, n1, n2, &g),
                    &format!("circle h={h} n=({n1},{n2})"),
                );
            } else {
                let d = g.metres_per_count * n1 as f64;
                // Straight case: exactly d (cos θ, sin θ), heading unchanged.
                assert_eq!(clean.x_m, pose.x_m + d * h.cos());
                assert_eq!(clean.y_m, pose.y_m + d * h.sin());
                assert_eq!(clean.heading_rad, h);
            }
        }
    }
}

#[test]
fn exact_axis_headings_move_along_the_axis() {
    let g = Geometry::default();
    let d = 8.0 * g.metres_per_count;
    for (h, ex, ey) in
        [(0.0, 1.0, 0.0), (FRAC_PI_2, 0.0, 1.0), (PI, -1.0, 0.0), (3.0 * FRAC_PI_2, 0.0, -1.0)]
    {
        for sign in [1, -1] {
            let p = advance(Pose::new(0.0, 0.0, h), 8 * sign, 8 * sign, &g).unwrap();
            assert!(
                (p.x_m - sign as f64 * d * ex).abs() < 1e-15
                    && (p.y_m - sign as f64 * d * ey).abs() < 1e-15
            );
        }
    }
}

#[test]
fn right_turn_raises_heading_and_thesis_curve_example() {
    let g = Geometry::default();
    // More counts on the left: right turn, θ grows (eq. 5.4, clockwise θ).
    let p = advance(Pose::new(0.0, 0.0, 0.0), 9, 7, &g).unwrap();
    assert!((p.heading_rad - 2.0 * g.metres_per_count / g.wheelbase_m).abs() < 1e-15);
    assert!(p.y_m > 0.0, "right of +X is +Y");
    // §7.3.2: one count of difference is 0.5 degrees.
    let one = advance(Pose::new(0.0, 0.0, 0.0), 1, 0, &g).unwrap();
    assert!((one.heading_rad - 0.00872).abs() < 1e-12);
    assert!((one.heading_rad.to_degrees() - 0.5).abs() < 0.001);
    // CF,F,0.1,0.9,90.0,2.9,0.9 from (2, 0): a right quarter circle of
    // radius 0.9 m ends at (2.9, 0.9) heading 90°.
    let (r, w) = (0.9, g.wheelbase_m);
    let end = advance_by_distances(
        Pose::new(2.0, 0.0, 0.0),
        (r + w / 2.0) * FRAC_PI_2,
        (r - w / 2.0) * FRAC_PI_2,
        w,
    )
    .unwrap();
    assert_close(end, Pose::new(2.9, 0.9, FRAC_PI_2), "thesis curve example");
}

#[test]
fn signed_counts_with_reverse_d_n_would_drive_forwards() {
    // Our reading of d_n: the thesis' counts are along the direction of
    // travel. Feeding signed (negative) counts *and* d_n = −1 moves a
    // reversing vehicle forwards, so that reading is wrong.
    let g = Geometry::default();
    let start = Pose::new(0.0, 0.0, 0.0);
    let wrong = advance_eq_5_19(start, -8, -8, Direction::Reverse, &g).unwrap();
    let right = advance(start, -8, -8, &g).unwrap();
    assert!(right.x_m < 0.0 && wrong.x_m > 0.0, "{right:?} {wrong:?}");
}

#[test]
fn heading_wraps_into_zero_two_pi() {
    let g = Geometry::default();
    let p = advance(Pose::new(0.0, 0.0, TAU - 0.001), 9, 7, &g).unwrap();
    assert!((0.0..TAU).contains(&p.heading_rad) && p.heading_rad < 0.1);
    let q = advance(Pose::new(0.0, 0.0, 0.001), 7, 9, &g).unwrap();
    assert!((0.0..TAU).contains(&q.heading_rad) && q.heading_rad > TAU - 0.1);
}

#[test]
fn bad_input_is_an_error() {
    let g = Geometry::default();
    let p = Pose::new(0.0, 0.0, 0.0);
    assert!(matches!(
        advance_by_distances(p, f64::NAN, 0.0, 0.7),
        Err(OdometryError::NonFinite { .. })
    ));
    assert!(matches!(
        advance_by_distances(p, 0.0, f64::INFINITY, 0.7),
        Err(OdometryError::NonFinite { .. })
    ));
    assert!(advance_by_distances(Pose::new(f64::NAN, 0.0, 0.0), 0.1, 0.1, 0.7).is_err());
    assert!(matches!(
        advance_by_distances(p, 0.1, 0.1, 0.0),
        Err(OdometryError::BadConstant { .. })
    ));
    let bad = Geometry { metres_per_count: f64::NAN, ..Geometry::default() };
    assert!(advance(p, 1, 1, &bad).is_err());
    assert!(advance_eq_5_19(p, 1, 1, Direction::Forward, &bad).is_err());
    assert!(advance(p, 1, 1, &g).is_ok());
}

fn pose_strategy() -> impl Strategy<Value = Pose> {
    (-50.0..50.0f64, -50.0..50.0f64, 0.0..TAU).prop_map(|(x, y, h)| Pose::new(x, y, h))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// eqs. 5.17–5.19 (with counts along the direction of travel) equal the
    /// clean arc form in every quadrant, both directions, both turns.
    #[test]
    fn thesis_form_equals_clean_form(pose in pose_strategy(), n1 in -60..60i32, n2 in -60..60i32) {
        let g = Geometry::default();
        let clean = advance(pose, n1, n2, &g).unwrap();
        for t in thesis(pose, n1, n2, &g) {
            prop_assert!((clean.x_m - t.x_m).abs() < TOL && (clean.y_m - t.y_m).abs() < TOL);
            prop_assert!(angle_diff(clean.heading_rad, t.heading_rad).abs() < TOL);
            prop_assert!((0.0..TAU).contains(&clean.heading_rad));
        }
    }

    /// Driving the same counts backwards returns to the start (the arc is
    /// retraced), and splitting an arc into k equal parts ends where the
    /// whole arc ends (constant curvature).
    #[test]
    fn reverse_retraces_and_arcs_compose(pose in pose_strategy(), d1 in -0.3..0.3f64, d2 in -0.3..0.3f64, k in 1..8u32) {
        let w = Geometry::default().wheelbase_m;
        let there = advance_by_distances(pose, d1, d2, w).unwrap();
        let back = advance_by_distances(there, -d1, -d2, w).unwrap();
        prop_assert!((back.x_m - pose.x_m).abs() < 1e-12 && (back.y_m - pose.y_m).abs() < 1e-12);
        prop_assert!(angle_diff(back.heading_rad, pose.heading_rad).abs() < 1e-12);
        let mut p = pose;
        for _ in 0..k {
            p = advance_by_distances(p, d1 / k as f64, d2 / k as f64, w).unwrap();
        }
        prop_assert!((p.x_m - there.x_m).abs() < 1e-12 && (p.y_m - there.y_m).abs() < 1e-12);
        prop_assert!(angle_diff(p.heading_rad, there.heading_rad).abs() < 1e-12);
    }

    /// The wrapped counter difference recovers every count within the
    /// documented limit, for every counter width.
    #[test]
    fn counter_wrap_recovers_counts(bits in 1..=32u32, prev in any::<u32>(), l in any::<i32>(), r in any::<i32>()) {
        let max = i64::from(max_unambiguous_counts(bits).unwrap());
        let modulus = 1i64 << bits;
        let prev = i64::from(prev) % modulus;
        let (l, r) = (i64::from(l) % (max + 1), i64::from(r) % (max + 1));
        let at = |v: i64| ((prev + v).rem_euclid(modulus)) as u32;
        let a = EncoderSample { stamp_ns: 0, left_counter: prev as u32, right_counter: prev as u32 };
        let b = EncoderSample { stamp_ns: 1, left_counter: at(l), right_counter: at(r) };
        prop_assert_eq!(counts_delta(&a, &b, bits).unwrap(), (l as i32, r as i32));
        // One past the limit aliases to the most negative count.
        if bits > 1 {
            let c = EncoderSample { left_counter: at(max + 1), ..b };
            prop_assert_eq!(counts_delta(&a, &c, bits).unwrap().0 as i64, -(max + 1));
        }
    }
}
