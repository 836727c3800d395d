//! The corner planner of thesis §6.8 / appendix 3, checked independently:
//! the planned commands are driven by a simple kinematic integrator and
//! the body rectangle is swept past walls built from the request alone.

use agv_guidance::planner::{
    Body, CornerPlan, CornerRequest, NewtonLimits, PlannerError, Turn, corner_function_derivative,
    corner_function_m, corner_radius_m, plan_corner,
};
use agv_types::Command;
use agv_types::config::Geometry;
use approx::assert_abs_diff_eq;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

type P = (f64, f64);

fn body() -> Body {
    Body::from(&Geometry::default())
}

fn request(heading: f64, turn: Turn, corner: P) -> CornerRequest {
    CornerRequest {
        corner_x_m: corner.0,
        corner_y_m: corner.1,
        approach_heading_rad: heading,
        turn,
        aisle_m: 2.0,
        clearance_m: 0.1,
        speed_m_s: 0.2,
        exit_length_m: 1.5,
    }
}

#[test]
fn radius_is_a_root_of_f() {
    let b = body();
    for (a, c) in [(2.0, 0.1), (1.8, 0.05), (3.0, 0.2), (1.6, 0.1)] {
        let sol = corner_radius_m(a, c, &b, &NewtonLimits::default()).unwrap();
        assert!(corner_function_m(sol.radius_m, a, c, &b).abs() < 1e-12, "{a} {c}");
        assert!(sol.iterations < 20);
        // Largest root: f > 0 for every larger radius.
        for dr in [1e-6, 0.1, 1.0, 10.0] {
            assert!(corner_function_m(sol.radius_m + dr, a, c, &b) > 0.0);
        }
    }
}

#[test]
fn f_prime_matches_a_numerical_derivative() {
    let b = body();
    let h = 1e-6;
    for r in [0.3, 0.5, 0.8, 1.2, 2.5, 6.0] {
        let numeric = (corner_function_m(r + h, 2.0, 0.1, &b)
            - corner_function_m(r - h, 2.0, 0.1, &b))
            / (2.0 * h);
        assert_abs_diff_eq!(corner_function_derivative(r, &b), numeric, epsilon = 1e-8);
    }
}

#[test]
fn no_root_is_a_clear_error() {
    let b = body();
    let e = corner_radius_m(0.9, 0.1, &b, &NewtonLimits::default()).unwrap_err();
    assert!(matches!(e, PlannerError::NoRadius { .. }), "{e:?}");
    assert!(e.to_string().contains("too narrow"));
    assert!(matches!(
        corner_radius_m(f64::NAN, 0.1, &b, &NewtonLimits::default()),
        Err(PlannerError::InvalidInput { .. })
    ));
    assert!(corner_radius_m(2.0, -0.1, &b, &NewtonLimits::default()).is_err());
    let strict = NewtonLimits { max_iterations: 1, tolerance_m: 1e-12 };
    assert!(matches!(
        corner_radius_m(2.0, 0.1, &b, &strict),
        Err(PlannerError::NotConverged { .. })
    ));
}

#[test]
fn radius_below_the_inside_corner_limit_is_rejected() {
    // A short body (s_f = 0.2 m, w = 0.8 m) fits a 0.95 m aisle only with
    // r < w/2 + c = 0.5 m: f(0.5) = c + √((w + c)² + s_f²) − a > 0 while
    // f(s_f − w/2) < 0, so the largest root lies below 0.5 m.
    let b = Body { front_m: 0.2, width_m: 0.8 };
    let e = corner_radius_m(0.95, 0.1, &b, &NewtonLimits::default()).unwrap_err();
    match e {
        PlannerError::RadiusTooSmall { radius_m, minimum_m } => {
            assert!(radius_m < minimum_m);
            assert_abs_diff_eq!(minimum_m, 0.5, epsilon = 1e-12);
            assert!(corner_function_m(radius_m, 0.95, 0.1, &b).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
}

// ---- independent sweep -------------------------------------------------

/// Poses (x, y, θ) along the planned commands, from 1 m before the curve
/// start, by integrating straight lines and arcs of curvature 1/radius.
fn drive(plan: &CornerPlan, heading: f64) -> Vec<(f64, f64, f64)> {
    let ds = 1e-3;
    let (mut x, mut y, mut th) =
        (plan.start_m.0 - heading.cos(), plan.start_m.1 - heading.sin(), heading);
    let mut poses = vec![(x, y, th)];
    for cmd in &plan.commands {
        match *cmd {
            Command::LineFollow { heading_rad, end_x_m, end_y_m, .. } => {
                assert_abs_diff_eq!(
                    (th - heading_rad).rem_euclid(TAU).min((heading_rad - th).rem_euclid(TAU)),
                    0.0,
                    epsilon = 1e-6
                );
                let len = (end_x_m - x).hypot(end_y_m - y);
                let n = (len / ds).ceil() as usize;
                for _ in 0..n {
                    x += len / n as f64 * th.cos();
                    y += len / n as f64 * th.sin();
                    poses.push((x, y, th));
                }
                assert_abs_diff_eq!(x, end_x_m, epsilon = 1e-9);
                assert_abs_diff_eq!(y, end_y_m, epsilon = 1e-9);
            }
            Command::CurveFollow { radius_m, angle_rad, end_xy_m, .. } => {
                let (end_x_m, end_y_m) = end_xy_m.expect("planner gives curve end points");
                let len = radius_m.abs() * angle_rad;
                let n = (len / ds).ceil() as usize;
                let step = len / n as f64;
                for _ in 0..n {
                    // Exact arc step: chord at the mid heading.
                    let dth = step / radius_m;
                    let chord = 2.0 * radius_m * (dth / 2.0).sin();
                    x += chord * (th + dth / 2.0).cos();
                    y += chord * (th + dth / 2.0).sin();
                    th += dth;
                    poses.push((x, y, th));
                }
                assert_abs_diff_eq!(x, end_x_m, epsilon = 1e-9);
                assert_abs_diff_eq!(y, end_y_m, epsilon = 1e-9);
            }
            _ => panic!("unexpected command {cmd:?}"),
        }
    }
    poses
}

fn body_corners(b: &Body, (x, y, th): (f64, f64, f64)) -> [P; 4] {
    let (c, s) = (th.cos(), th.sin());
    let at = |fwd: f64, right: f64| (x + fwd * c - right * s, y + fwd * s + right * c);
    let w2 = b.width_m / 2.0;
    [at(0.0, -w2), at(0.0, w2), at(b.front_m, w2), at(b.front_m, -w2)]
}

fn point_segment(p: P, a: P, b: P) -> f64 {
    let (vx, vy) = (b.0 - a.0, b.1 - a.1);
    let t = (((p.0 - a.0) * vx + (p.1 - a.1) * vy) / (vx * vx + vy * vy)).clamp(0.0, 1.0);
    (p.0 - a.0 - t * vx).hypot(p.1 - a.1 - t * vy)
}

fn cross(o: P, a: P, b: P) -> f64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

fn segment_segment(a: P, b: P, c: P, d: P) -> f64 {
    let crosses = cross(a, b, c) * cross(a, b, d) < 0.0 && cross(c, d, a) * cross(c, d, b) < 0.0;
    if crosses {
        return 0.0;
    }
    point_segment(a, c, d)
        .min(point_segment(b, c, d))
        .min(point_segment(c, a, b))
        .min(point_segment(d, a, b))
}

fn body_to_segment(corners: &[P; 4], a: P, b: P) -> f64 {
    (0..4)
        .map(|i| segment_segment(corners[i], corners[(i + 1) % 4], a, b))
        .fold(f64::INFINITY, f64::min)
}

/// Walls from the request only: the inside wall of the approach (up to the
/// corner), the near wall of the aisle entered (from the corner) and its
/// far wall `a` beyond the corner.
fn walls(req: &CornerRequest) -> [(P, P); 3] {
    let th = req.approach_heading_rad;
    let side = req.turn.sign();
    let fwd = (th.cos(), th.sin());
    let inward = (-side * th.sin(), side * th.cos());
    let p = (req.corner_x_m, req.corner_y_m);
    let at = |f: f64, i: f64| (p.0 + f * fwd.0 + i * inward.0, p.1 + f * fwd.1 + i * inward.1);
    let long = 10.0;
    [(at(-long, 0.0), p), (p, at(0.0, long)), (at(req.aisle_m, -long), at(req.aisle_m, long))]
}

fn sweep_clearances(req: &CornerRequest) -> [f64; 3] {
    let b = body();
    let plan = plan_corner(req, &b, &NewtonLimits::default()).unwrap();
    let ws = walls(req);
    let mut min = [f64::INFINITY; 3];
    for pose in drive(&plan, req.approach_heading_rad) {
        let corners = body_corners(&b, pose);
        for (m, (a, z)) in min.iter_mut().zip(ws.iter()) {
            *m = m.min(body_to_segment(&corners, *a, *z));
        }
    }
    min
}

#[test]
fn swept_body_clears_the_corner_and_far_wall_by_exactly_c() {
    for turn in [Turn::Right, Turn::Left] {
        for heading in [0.0, FRAC_PI_2, PI, 3.0 * FRAC_PI_2, 0.3] {
            let req = request(heading, turn, (3.0, -1.0));
            let [inside_wall, near_wall, far_wall] = sweep_clearances(&req);
            let c = req.clearance_m;
            // The inside corner (shared end of the first two walls) and the
            // far wall are the critical positions: clearance c, touched.
            let corner = inside_wall.min(near_wall);
            assert!((corner - c).abs() < 1e-5, "{turn:?} {heading}: corner {corner}");
            assert!((far_wall - c).abs() < 1e-5, "{turn:?} {heading}: far {far_wall}");
            assert!(inside_wall >= c - 1e-9 && near_wall >= c - 1e-9);
        }
    }
}

#[test]
fn curve_ends_turned_through_90_degrees_in_the_right_sense() {
    let b = body();
    let right =
        plan_corner(&request(0.0, Turn::Right, (3.0, 1.0)), &b, &NewtonLimits::default()).unwrap();
    let Command::CurveFollow { radius_m, .. } = right.commands[1] else { panic!() };
    assert!(radius_m > 0.0);
    let Command::LineFollow { heading_rad, .. } = right.commands[2] else { panic!() };
    assert_abs_diff_eq!(heading_rad, FRAC_PI_2, epsilon = 1e-12);
    // The start is X_s before the corner and Y_s from the inside wall.
    assert_abs_diff_eq!(right.start_m.0, 3.0 - right.start_before_corner_m, epsilon = 1e-12);
    assert_abs_diff_eq!(right.start_m.1, 1.0 - right.lane_from_inside_wall_m, epsilon = 1e-12);
    assert_abs_diff_eq!(right.centre_m.1 - right.start_m.1, right.radius_m, epsilon = 1e-12);
}

#[test]
fn left_and_right_plans_are_mirror_images() {
    let b = body();
    let lim = NewtonLimits::default();
    let right = plan_corner(&request(0.0, Turn::Right, (3.0, 1.0)), &b, &lim).unwrap();
    let left = plan_corner(&request(0.0, Turn::Left, (3.0, -1.0)), &b, &lim).unwrap();
    let mirror = |p: P| (p.0, -p.1);
    for (l, r) in
        [(left.start_m, right.start_m), (left.end_m, right.end_m), (left.centre_m, right.centre_m)]
    {
        assert_abs_diff_eq!(l.0, mirror(r).0, epsilon = 1e-12);
        assert_abs_diff_eq!(l.1, mirror(r).1, epsilon = 1e-12);
    }
    assert_eq!(left.radius_m, right.radius_m);
    match (&left.commands[1], &right.commands[1]) {
        (Command::CurveFollow { radius_m: rl, .. }, Command::CurveFollow { radius_m: rr, .. }) => {
            assert_eq!(*rl, -*rr)
        }
        _ => panic!("second command is the curve"),
    }
    match (&left.commands[2], &right.commands[2]) {
        (
            Command::LineFollow { heading_rad: hl, .. },
            Command::LineFollow { heading_rad: hr, .. },
        ) => assert_abs_diff_eq!(*hl, TAU - *hr, epsilon = 1e-12),
        _ => panic!("third command is a line"),
    }
}

#[test]
fn bad_requests_are_errors() {
    let b = body();
    let lim = NewtonLimits::default();
    let mut req = request(0.0, Turn::Right, (3.0, 1.0));
    req.approach_heading_rad = f64::NAN;
    assert!(plan_corner(&req, &b, &lim).is_err());
    let mut req = request(0.0, Turn::Right, (3.0, 1.0));
    req.speed_m_s = 0.0;
    assert!(plan_corner(&req, &b, &lim).is_err());
    let mut req = request(0.0, Turn::Right, (3.0, 1.0));
    req.aisle_m = 0.5;
    assert!(plan_corner(&req, &b, &lim).is_err());
}

#[test]
fn exit_heading_wraps_into_0_2pi() {
    let b = body();
    let lim = NewtonLimits::default();
    for (heading, turn, exit) in [
        (3.0 * FRAC_PI_2, Turn::Right, 0.0),
        (0.0, Turn::Left, 3.0 * FRAC_PI_2),
        (PI, Turn::Right, 3.0 * FRAC_PI_2),
        (FRAC_PI_2, Turn::Left, 0.0),
    ] {
        let plan = plan_corner(&request(heading, turn, (0.0, 0.0)), &b, &lim).unwrap();
        let Command::LineFollow { heading_rad, .. } = plan.commands[2] else {
            panic!("third command is a line")
        };
        assert!((0.0..TAU).contains(&heading_rad), "{heading_rad}");
        assert_abs_diff_eq!(heading_rad, exit, epsilon = 1e-12);
    }
}

mod property {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn any_feasible_corner_clears_by_c(
            aisle in 1.5f64..4.0,
            clearance in 0.02f64..0.3,
            heading in 0.0f64..TAU,
            right in any::<bool>(),
        ) {
            let mut req = request(heading, if right { Turn::Right } else { Turn::Left }, (1.0, 2.0));
            req.aisle_m = aisle;
            req.clearance_m = clearance;
            // Narrow aisles with a large clearance have no radius at all
            // (the planner says NoRadius, tested above): not feasible.
            prop_assume!(plan_corner(&req, &body(), &NewtonLimits::default()).is_ok());
            let [inside_wall, near_wall, far_wall] = sweep_clearances(&req);
            prop_assert!((inside_wall.min(near_wall) - clearance).abs() < 1e-5);
            prop_assert!((far_wall - clearance).abs() < 1e-5);
        }
    }
}
