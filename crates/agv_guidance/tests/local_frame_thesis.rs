//! Local-frame transforms against the thesis (§5.7.1, §5.7.2): the projection
//! form eqs. 5.20–5.24, the headings 0/90/180/270°, the 0/2π wrap, right and
//! left curves, reverse travel and round trips.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use agv_guidance::local_frame::{CurvePath, LinePath, LocalFrameError, PathSegment, dmon_reached};
use agv_types::{Direction, LocalPose, Pose};
use proptest::prelude::*;

const EPS: f64 = 1e-9;

fn line(x: f64, y: f64, heading_deg: f64, length: f64, direction: Direction) -> LinePath {
    LinePath {
        start_x_m: x,
        start_y_m: y,
        heading_rad: heading_deg.to_radians(),
        length_m: length,
        direction,
    }
}

/// The thesis' projection form: eqs. 5.20/5.21 (project along Y) or eqs. 5.23/5.24
/// (project along X), and L from eq. 5.22. The thesis switches by quadrant of
/// its figure 5.4 to keep the projection well conditioned; here the switch
/// is |cos θ₀| ≥ |sin θ₀|, which covers 0° and 90° as the text requires.
fn thesis_line_y_and_l(p: &LinePath, x: f64, y: f64) -> (f64, f64) {
    let (x1, y1) = (p.start_x_m, p.start_y_m);
    let (x2, y2) = p.end();
    let t0 = p.heading_rad;
    let yy = if t0.cos().abs() >= t0.sin().abs() {
        let y_line = (x - x1) / (x2 - x1) * (y2 - y1) + y1; // eq. 5.20
        (y - y_line) * t0.cos() // eq. 5.21
    } else {
        let x_line = (y - y1) / (y2 - y1) * (x2 - x1) + x1; // eq. 5.23
        (x_line - x) * t0.sin() // eq. 5.24
    };
    let l = ((x2 - x).powi(2) + (y2 - y).powi(2) - yy * yy).sqrt(); // eq. 5.22
    (yy, l)
}

#[test]
fn line_matches_projection_form_in_all_quadrants() {
    for heading_deg in [10.0, 60.0, 135.0, 200.0, 260.0, 300.0, 345.0, 0.0, 180.0] {
        let p = line(1.0, -2.0, heading_deg, 4.0, Direction::Forward);
        for (along, side) in [(0.5, 0.3), (2.0, -0.4), (3.9, 0.05)] {
            let t = p.heading_rad;
            let x = p.start_x_m + along * t.cos() - side * t.sin();
            let y = p.start_y_m + along * t.sin() + side * t.cos();
            let got = p.to_local(Pose::new(x, y, t + 0.1)).unwrap();
            let (y_thesis, l_thesis) = thesis_line_y_and_l(&p, x, y);
            assert!((got.local.y_m - y_thesis).abs() < EPS, "{heading_deg}: {got:?} vs {y_thesis}");
            assert!((got.local.y_m - side).abs() < EPS);
            assert!((got.remaining_magnitude_m() - l_thesis).abs() < 1e-7);
            assert!((got.local.heading_rad - 0.1).abs() < EPS);
        }
    }
}

#[test]
fn right_is_positive_at_the_four_axis_headings() {
    // A point one metre to the vehicle's right, two metres along.
    let cases = [
        (0.0, (2.0, 1.0)),     // +X: right is +Y
        (90.0, (-1.0, 2.0)),   // +Y: right is −X
        (180.0, (-2.0, -1.0)), // −X: right is −Y
        (270.0, (1.0, -2.0)),  // −Y: right is +X
    ];
    for (deg, (x, y)) in cases {
        let p = line(0.0, 0.0, deg, 5.0, Direction::Forward);
        let l = p.to_local(Pose::new(x, y, f64::to_radians(deg))).unwrap();
        assert!((l.local.x_m - 2.0).abs() < EPS, "{deg}: {l:?}");
        assert!((l.local.y_m - 1.0).abs() < EPS, "{deg}: {l:?}");
        assert!(l.local.heading_rad.abs() < EPS);
        assert!((l.remaining_m - 3.0).abs() < EPS);
    }
}

#[test]
fn heading_error_across_the_wrap() {
    let p = line(0.0, 0.0, 359.0, 5.0, Direction::Forward);
    let l = p.to_local(Pose::new(1.0, 0.0, 1f64.to_radians())).unwrap();
    assert!((l.local.heading_rad - 2f64.to_radians()).abs() < EPS);
    let p = line(0.0, 0.0, 1.0, 5.0, Direction::Forward);
    let l = p.to_local(Pose::new(1.0, 0.0, 359f64.to_radians())).unwrap();
    assert!((l.local.heading_rad + 2f64.to_radians()).abs() < EPS);
}

#[test]
fn remaining_is_signed_and_the_magnitude_is_5_22() {
    let p = line(0.0, 0.0, 0.0, 2.0, Direction::Forward);
    let before = p.to_local(Pose::new(1.9, 0.1, 0.0)).unwrap();
    let after = p.to_local(Pose::new(2.1, 0.1, 0.0)).unwrap();
    assert!((before.remaining_m - 0.1).abs() < EPS);
    assert!((after.remaining_m + 0.1).abs() < EPS);
    // The thesis' magnitude cannot tell the two apart (§6.10.2).
    assert!((before.remaining_magnitude_m() - after.remaining_magnitude_m()).abs() < EPS);
}

#[test]
fn dmon_catches_the_end_by_the_first_increase() {
    // 0.15 m/s steps along a 1 m line: L = 0.1, 0.05 (never 0), then 0.2.
    let p = line(0.0, 0.0, 0.0, 1.0, Direction::Forward);
    let mut prev = None;
    let mut stopped_at = None;
    for i in 0..12 {
        let x = 0.15 * f64::from(i) + 0.05;
        let l = p.to_local(Pose::new(x, 0.01, 0.0)).unwrap().remaining_magnitude_m();
        if dmon_reached(prev, l, 0.0) {
            stopped_at = Some(x);
            break;
        }
        prev = Some(l);
    }
    // 0.95 m → L 0.05; 1.10 m → L 0.10 > 0.05: the end, one interval late.
    assert!((stopped_at.unwrap() - 1.1).abs() < 1e-9);
    assert!(dmon_reached(Some(0.5), 0.2, 0.25));
    assert!(!dmon_reached(Some(0.5), 0.3, 0.25));
}

#[test]
fn reverse_line_progresses_with_decreasing_x() {
    // Backing along −X with the nose pointing +X (heading 0).
    let p = line(5.0, 0.0, 0.0, 3.0, Direction::Reverse);
    assert!((p.end().0 - 2.0).abs() < EPS);
    let l = p.to_local(Pose::new(4.0, 0.2, 0.0)).unwrap();
    assert!((l.local.x_m + 1.0).abs() < EPS);
    assert!((l.remaining_m - 2.0).abs() < EPS);
    // y is still to the right of the vehicle's orientation.
    assert!((l.local.y_m - 0.2).abs() < EPS);
}

fn curve(x: f64, y: f64, h_deg: f64, r: f64, angle_deg: f64, direction: Direction) -> CurvePath {
    CurvePath {
        start_x_m: x,
        start_y_m: y,
        start_heading_rad: h_deg.to_radians(),
        radius_m: r,
        angle_rad: angle_deg.to_radians(),
        direction,
    }
}

#[test]
fn thesis_curve_example_ends_at_2_9_0_9() {
    // CF,F,0.1,0.9,90.0,2.9,0.9 from (2, 0) on heading 0 (DESIGN.md).
    let c = curve(2.0, 0.0, 0.0, 0.9, 90.0, Direction::Forward);
    let (xc, yc) = c.centre();
    assert!((xc - 2.0).abs() < EPS && (yc - 0.9).abs() < EPS);
    assert!((c.end_heading_rad() - FRAC_PI_2).abs() < EPS);
    let end = c.to_local(Pose::new(2.9, 0.9, FRAC_PI_2), 1.5).unwrap();
    assert!(end.remaining_m.abs() < EPS, "{end:?}");
    assert!(end.local.y_m.abs() < EPS && end.local.heading_rad.abs() < EPS);
    let start = c.to_local(Pose::new(2.0, 0.0, 0.0), 0.0).unwrap();
    assert!((start.remaining_m - 0.9 * FRAC_PI_2).abs() < EPS);
    assert!(start.local.x_m.abs() < EPS);
    // A point 10 cm inside the curve (towards the centre) is to the right.
    let inside = c.to_local(Pose::new(2.0, 0.1, 0.0), 0.0).unwrap();
    assert!((inside.local.y_m - 0.1).abs() < EPS);
}

#[test]
fn left_curve_has_centre_on_the_left_and_y_right_positive() {
    // Heading 90° (+Y), left turn radius 1: the right of +Y is −X, so the
    // centre is at +X.
    let c = curve(0.0, 0.0, 90.0, -1.0, 90.0, Direction::Forward);
    let (xc, yc) = c.centre();
    assert!((xc - 1.0).abs() < EPS && yc.abs() < EPS);
    // After a 90° left turn the heading is 0 and the point is (1, 1).
    assert!(c.end_heading_rad().abs() < EPS);
    let end = c.to_local(Pose::new(1.0, 1.0, 0.0), -FRAC_PI_2).unwrap();
    assert!(end.remaining_m.abs() < EPS, "{end:?}");
    assert!((end.swept_rad + FRAC_PI_2).abs() < EPS);
    // Outside a left curve (farther from the centre) is the right.
    let out = c.to_local(Pose::new(-0.1, 0.0, FRAC_PI_2), 0.0).unwrap();
    assert!((out.local.y_m - 0.1).abs() < EPS);
}

#[test]
fn curve_across_the_heading_wrap() {
    // Start heading 350°, right turn through 30°: frame heading passes 0.
    let c = curve(0.0, 0.0, 350.0, 2.0, 30.0, Direction::Forward);
    let mut hint = 0.0;
    let mut last_remaining = f64::INFINITY;
    for i in 0..=30 {
        let theta0 = (350.0 + f64::from(i)).to_radians();
        let local =
            LocalPose { x_m: 2.0 * f64::from(i).to_radians(), y_m: 0.05, heading_rad: 0.01 };
        let pose = c.to_global(local);
        assert!((pose.heading_rad - (theta0 + 0.01).rem_euclid(TAU)).abs() < 1e-9);
        let back = c.to_local(pose, hint).unwrap();
        assert!((back.local.x_m - local.x_m).abs() < 1e-9, "{i}: {back:?}");
        assert!((back.local.y_m - 0.05).abs() < 1e-9);
        assert!((back.local.heading_rad - 0.01).abs() < 1e-9);
        assert!(back.remaining_m < last_remaining);
        last_remaining = back.remaining_m;
        hint = back.swept_rad;
    }
    assert!(last_remaining.abs() < 1e-9);
}

#[test]
fn full_circle_is_tracked_with_the_hint() {
    // §7.4's CF,F,0.08,0.9,360.0: start and end coincide.
    let c = curve(1.0, 0.0, 0.0, 0.9, 360.0, Direction::Forward);
    let mut hint = 0.0;
    for i in 0..=72 {
        let s = 0.9 * f64::from(i * 5).to_radians();
        let pose = c.to_global(LocalPose { x_m: s, y_m: 0.0, heading_rad: 0.0 });
        let l = c.to_local(pose, hint).unwrap();
        assert!((l.local.x_m - s).abs() < 1e-9, "{i}");
        hint = l.swept_rad;
    }
    assert!((hint - TAU).abs() < 1e-9);
    // Without the hint the end point reads as the start.
    let end = c.to_local(Pose::new(1.0, 0.0, 0.0), 0.0).unwrap();
    assert!((end.remaining_m - 0.9 * TAU).abs() < 1e-9);
}

#[test]
fn reverse_curve_sweeps_the_other_way() {
    // Backing with the centre on the right: θ decreases (κ = 1/r with
    // signed arc length) and x is negative.
    let c = curve(0.0, 0.0, 0.0, 1.0, 90.0, Direction::Reverse);
    assert!((c.end_heading_rad() - 3.0 * FRAC_PI_2).abs() < EPS);
    // Centre (0, 1); after 90° backwards the vehicle is at (−1, 1), nose −Y.
    let end = c.to_local(Pose::new(-1.0, 1.0, 3.0 * FRAC_PI_2), -1.5).unwrap();
    assert!(end.remaining_m.abs() < EPS, "{end:?}");
    assert!((end.local.x_m + FRAC_PI_2).abs() < EPS);
}

#[test]
fn invalid_input_is_an_error() {
    let c = curve(0.0, 0.0, 0.0, 1.0, 90.0, Direction::Forward);
    assert_eq!(c.to_local(Pose::new(0.0, 1.0, 0.0), 0.0), Err(LocalFrameError::AtCurveCentre));
    assert_eq!(c.to_local(Pose::new(f64::NAN, 0.0, 0.0), 0.0), Err(LocalFrameError::NonFinitePose));
    let z = CurvePath { radius_m: 0.0, ..c };
    assert_eq!(z.to_local(Pose::new(1.0, 0.0, 0.0), 0.0), Err(LocalFrameError::InvalidSegment));
    let l = line(0.0, 0.0, 0.0, -1.0, Direction::Forward);
    assert_eq!(l.to_local(Pose::default()), Err(LocalFrameError::InvalidSegment));
    let l = line(0.0, 0.0, f64::INFINITY, 1.0, Direction::Forward);
    assert_eq!(l.to_local(Pose::default()), Err(LocalFrameError::InvalidSegment));
    // A NaN hint is treated as 0, not propagated.
    let ok = c.to_local(Pose::new(0.1, 0.0, 0.0), f64::NAN).unwrap();
    assert!(ok.remaining_m.is_finite());
}

fn direction() -> impl Strategy<Value = Direction> {
    prop_oneof![Just(Direction::Forward), Just(Direction::Reverse)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn line_local_global_local(x0 in -50.0..50.0f64, y0 in -50.0..50.0f64, h in 0.0..TAU,
                               len in 0.0..20.0f64, d in direction(),
                               x in -10.0..10.0f64, y in -2.0..2.0f64, t in -3.1..3.1f64) {
        let p = LinePath { start_x_m: x0, start_y_m: y0, heading_rad: h, length_m: len, direction: d };
        let l = LocalPose { x_m: x, y_m: y, heading_rad: t };
        let back = p.to_local(p.to_global(l)).unwrap();
        prop_assert!((back.local.x_m - x).abs() < 1e-9);
        prop_assert!((back.local.y_m - y).abs() < 1e-9);
        prop_assert!((back.local.heading_rad - t).abs() < 1e-9);
        prop_assert!((back.remaining_m - (len - d.sign() * x)).abs() < 1e-9);
    }

    #[test]
    fn curve_local_global_local(x0 in -50.0..50.0f64, y0 in -50.0..50.0f64, h in 0.0..TAU,
                                r_abs in 0.3..5.0f64, right in any::<bool>(), d in direction(),
                                frac in 0.0..1.0f64, y_frac in -0.8..0.8f64, t in -1.5..1.5f64) {
        let r = if right { r_abs } else { -r_abs };
        let c = CurvePath { start_x_m: x0, start_y_m: y0, start_heading_rad: h, radius_m: r,
                            angle_rad: 1.5 * PI, direction: d };
        // Local x for a progress `frac` of the curve, in the direction of travel.
        let x = d.sign() * frac * r_abs * c.angle_rad;
        let l = LocalPose { x_m: x, y_m: y_frac * r_abs, heading_rad: t };
        let hint = x / r;
        let back = PathSegment::Curve(c).to_local(c.to_global(l), hint).unwrap();
        prop_assert!((back.local.x_m - x).abs() < 1e-8, "{back:?} vs {l:?}");
        prop_assert!((back.local.y_m - l.y_m).abs() < 1e-8);
        prop_assert!((back.local.heading_rad - t).abs() < 1e-8);
        prop_assert!((back.remaining_m - r_abs * c.angle_rad * (1.0 - frac)).abs() < 1e-8);
    }

    #[test]
    fn curve_global_local_global(h in 0.0..TAU, r in prop_oneof![-3.0..-0.5f64, 0.5..3.0f64],
                                 px in -5.0..5.0f64, py in -5.0..5.0f64, th in 0.0..TAU) {
        let c = CurvePath { start_x_m: 0.0, start_y_m: 0.0, start_heading_rad: h, radius_m: r,
                            angle_rad: TAU, direction: Direction::Forward };
        let pose = Pose::new(px, py, th);
        if let Ok(l) = c.to_local(pose, 0.0) {
            let back = c.to_global(l.local);
            prop_assert!((back.x_m - px).abs() < 1e-8 && (back.y_m - py).abs() < 1e-8);
            let dh = (back.heading_rad - th).rem_euclid(TAU);
            prop_assert!(dh < 1e-8 || TAU - dh < 1e-8);
        }
    }
}
