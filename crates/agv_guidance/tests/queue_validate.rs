//! Command-queue validation (thesis §6.7), stpchk (§6.10) and the prepared
//! segment geometry (§5.7, eqs. 5.26–5.27), on the thesis' own queues.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use agv_guidance::queue::{
    PreparedQueue, Rule, SegmentGeometry, Stpchk, arc, stpchk, validate, validate_commands,
};
use agv_types::command::{format_command, parse_queue};
use agv_types::{Command, Direction, Pose, VehicleConfig};
use proptest::prelude::*;

const ORIGIN: Pose = Pose::new(0.0, 0.0, 0.0);

fn thesis_queue(name: &str) -> &'static str {
    match name {
        "5.2" => include_str!("../../../data/queues/section-5.2-example.txt"),
        "7.3.1" => include_str!("../../../data/queues/section-7.3.1-step.txt"),
        "7.4" => include_str!("../../../data/queues/section-7.4-circle.txt"),
        "8.10.1" => include_str!("../../../data/queues/section-8.10.1-five-metres.txt"),
        "8.10.3" => include_str!("../../../data/queues/section-8.10.3-complex.txt"),
        _ => unreachable!(),
    }
}

const THESIS: [&str; 5] = ["5.2", "7.3.1", "7.4", "8.10.1", "8.10.3"];

fn prepare(text: &str, initial: Pose) -> PreparedQueue {
    let q = parse_queue(text, "test").unwrap();
    validate(&q, initial, &VehicleConfig::default()).unwrap()
}

fn rules(text: &str, initial: Pose) -> Vec<Rule> {
    let q = parse_queue(text, "test").unwrap();
    validate(&q, initial, &VehicleConfig::default()).unwrap_err().rules()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

fn assert_pose(p: Pose, x: f64, y: f64, heading_deg: f64) {
    assert!(
        close(p.x_m, x) && close(p.y_m, y) && close(p.heading_rad, heading_deg.to_radians()),
        "{p:?} is not ({x}, {y}, {heading_deg}°)"
    );
}

#[test]
fn thesis_files_round_trip_line_by_line() {
    for name in THESIS {
        let text = thesis_queue(name);
        let commands: Vec<&str> =
            text.lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#')).collect();
        let q = parse_queue(text, name).unwrap();
        assert_eq!(q.len(), commands.len(), "{name}");
        for (entry, line) in q.entries.iter().zip(&commands) {
            assert_eq!(format_command(&entry.command), *line, "{name}");
        }
    }
}

#[test]
fn thesis_queues_validate_and_chain() {
    for name in THESIS {
        let p = prepare(thesis_queue(name), ORIGIN);
        assert!(p.ends_with_stop(), "{name}");
        let mut previous_end = ORIGIN;
        for row in &p.commands {
            assert_eq!(row.start, previous_end, "{name} row {}", row.index);
            previous_end = row.end;
        }
    }
}

#[test]
fn section_8_10_3_geometry() {
    let p = prepare(thesis_queue("8.10.3"), ORIGIN);
    let c = &p.commands;
    assert_eq!(
        c[0].geometry,
        Some(SegmentGeometry::Line {
            start_x_m: 0.0,
            start_y_m: 0.0,
            heading_rad: 0.0,
            length_m: 2.0
        })
    );
    let Some(SegmentGeometry::Curve {
        centre_x_m,
        centre_y_m,
        radius_m,
        angle_rad,
        start_heading_rad,
        ..
    }) = c[1].geometry
    else {
        panic!("not a curve")
    };
    // eq. 5.26-5.27 from (2, 0) on heading 0: centre (2, 0.9), to the right.
    assert!(close(centre_x_m, 2.0) && close(centre_y_m, 0.9));
    assert!(close(radius_m, 0.9) && close(angle_rad, FRAC_PI_2) && start_heading_rad == 0.0);
    assert!(close(c[1].curvature_per_m, 1.0 / 0.9));
    assert!(close(c[1].length_m(), 0.9 * FRAC_PI_2));
    assert_pose(c[1].end, 2.9, 0.9, 90.0);
    assert_pose(c[2].end, 2.9, 2.9, 90.0);
    assert!(close(c[2].length_m(), 2.0));
    assert_eq!(c[3].geometry, None);
    assert_eq!((c[3].speed_m_s, c[3].direction), (0.0, Direction::Forward));
    assert_eq!(c[2].line, Some(8));
}

#[test]
fn section_7_4_full_circle_returns_to_its_start() {
    let p = prepare(thesis_queue("7.4"), ORIGIN);
    let curve = &p.commands[1];
    assert_pose(curve.start, 1.0, 0.0, 0.0);
    assert!((curve.end.x_m - 1.0).abs() < 1e-9 && curve.end.y_m.abs() < 1e-9);
    assert!(curve.end.heading_rad.abs() < 1e-9 || (curve.end.heading_rad - TAU).abs() < 1e-9);
    assert!(close(curve.length_m(), TAU * 0.9));
    assert!(close(curve.speed_m_s, 0.08));
}

#[test]
fn section_5_2_and_7_3_1_derived_fields() {
    let p = prepare(thesis_queue("5.2"), ORIGIN);
    assert_pose(p.commands[0].end, 2.0, 0.0, 0.0);
    assert_pose(p.commands[1].end, 3.0, 1.0, 90.0);
    let p = prepare(thesis_queue("7.3.1"), ORIGIN);
    assert_eq!(p.commands[0].offset_m, 0.0);
    assert!(close(p.commands[1].offset_m, 0.20));
    assert!(close(p.commands[1].length_m(), 4.5));
}

#[test]
fn omitted_curve_end_is_derived_and_printed() {
    let p = prepare("LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,0.9,90.0\n", ORIGIN);
    assert_eq!(p.commands[1].text(), "CF,F,0.1,0.9,90.0,2.9,0.9");
    // Left turn: negative radius, the centre on the left (−Y), heading 270°.
    let p = prepare("LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,-0.9,90.0\nLF,F,0.2,270.0,2.9,-2.9\n", ORIGIN);
    assert_pose(p.commands[1].end, 2.9, -0.9, 270.0);
    let Some(SegmentGeometry::Curve { centre_y_m, .. }) = p.commands[1].geometry else { panic!() };
    assert!(close(centre_y_m, -0.9));
}

/// Integrate dX = d_n cos θ |ds|, dY = d_n sin θ |ds|, dθ = d_n |ds| / r,
/// the continuous form of the odometry equations, along the arc.
fn integrate(start: Pose, direction: Direction, radius_m: f64, angle_rad: f64) -> Pose {
    let n = 20_000;
    let step = radius_m.abs() * angle_rad / n as f64;
    let (mut x, mut y, mut t) = (start.x_m, start.y_m, start.heading_rad);
    for _ in 0..n {
        let ds = direction.sign() * step;
        let tm = t + 0.5 * ds / radius_m;
        x += ds * tm.cos();
        y += ds * tm.sin();
        t += ds / radius_m;
    }
    Pose::new(x, y, t.rem_euclid(TAU))
}

#[test]
fn arc_end_matches_integrated_motion_all_turns_and_directions() {
    for (heading_deg, radius, angle_deg) in [
        (0.0, 0.9, 90.0),
        (350.0, 1.5, 20.0),
        (90.0, -0.5, 180.0),
        (180.0, 2.0, 45.0),
        (270.0, -1.0, 300.0),
    ] {
        for direction in [Direction::Forward, Direction::Reverse] {
            let start = Pose::new(1.0, -2.0, f64::to_radians(heading_deg));
            let (_, end) = arc(start, direction, radius, f64::to_radians(angle_deg));
            let want = integrate(start, direction, radius, f64::to_radians(angle_deg));
            assert!(
                (end.x_m - want.x_m).abs() < 1e-6 && (end.y_m - want.y_m).abs() < 1e-6,
                "{heading_deg} {radius} {angle_deg} {direction:?}: {end:?} vs {want:?}"
            );
            let dh = agv_types::angle::angle_diff(end.heading_rad, want.heading_rad);
            assert!(dh.abs() < 1e-9 && (0.0..TAU).contains(&end.heading_rad));
        }
    }
}

#[test]
fn arc_end_is_equation_5_14_5_15_in_every_quadrant() {
    // Forward, one "interval" covering the whole curve: ΔX = r[sin Δθ cos θ
    // − (1 − cos Δθ) sin θ], ΔY = r[sin Δθ sin θ + (1 − cos Δθ) cos θ],
    // with r and Δθ both negative for a left turn (eq. 5.16).
    for heading_deg in [10.0, 100.0, 190.0, 280.0, 0.0, 90.0, 180.0, 270.0] {
        for (radius, angle_deg) in [(0.9, 90.0), (-0.9, 90.0), (2.5, 30.0), (-1.2, 200.0)] {
            let theta = f64::to_radians(heading_deg);
            let dtheta = f64::signum(radius) * f64::to_radians(angle_deg);
            let dx = radius * (dtheta.sin() * theta.cos() - (1.0 - dtheta.cos()) * theta.sin());
            let dy = radius * (dtheta.sin() * theta.sin() + (1.0 - dtheta.cos()) * theta.cos());
            let start = Pose::new(3.0, 4.0, theta);
            let (_, end) = arc(start, Direction::Forward, radius, f64::to_radians(angle_deg));
            assert!((end.x_m - 3.0 - dx).abs() < 1e-12 && (end.y_m - 4.0 - dy).abs() < 1e-12);
        }
    }
}

#[test]
fn reverse_line_runs_backwards_facing_its_heading() {
    let p = prepare("LF,R,0.2,0.0,-3.0,0.0\nST,0\nLF,F,0.2,0.0,1.0,0.0\n", ORIGIN);
    assert_pose(p.commands[0].end, -3.0, 0.0, 0.0);
    assert!(close(p.commands[0].length_m(), 3.0));
    assert_eq!(p.commands[1].direction, Direction::Reverse);
    assert!(close(p.commands[2].length_m(), 4.0));
    // A reverse WF: heading from the points, plus 180°.
    let p = prepare("WF,R,R,0.2,0.0,-2.0,-90\n", Pose::new(0.0, 0.0, FRAC_PI_2));
    assert_pose(p.commands[0].end, 0.0, -2.0, 90.0);
}

#[test]
fn incongruities_are_caught_with_their_rule() {
    use Rule::*;
    assert_eq!(
        rules("LF,F,0.2,0.0,2.0,0.0\nLF,R,0.2,0.0,1.0,0.0\n", ORIGIN),
        [DirectionChangeWithoutStop]
    );
    assert_eq!(
        rules("LF,F,0.2,0.0,2.0,0.0\nLF,F,0.2,90.0,2.0,2.0\n", ORIGIN),
        [HeadingChangeWithoutCurve]
    );
    // Even across a stop: there is no turn-on-the-spot command.
    assert_eq!(
        rules("LF,F,0.2,0.0,2.0,0.0\nST,0\nLF,F,0.2,90.0,2.0,2.0\n", ORIGIN),
        [HeadingChangeWithoutCurve]
    );
    // The curve's end heading (90°) must be the next line's heading.
    assert_eq!(
        rules("LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,0.9,90.0,2.9,0.9\nLF,F,0.2,0.0,5.0,0.9\n", ORIGIN),
        [HeadingChangeWithoutCurve]
    );
    assert_eq!(rules("LF,F,0.2,0.0,2.0,0.0\nST,0\nST,5\n", ORIGIN), [StopAfterStop]);
    assert_eq!(
        rules("LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,0.9,90.0,3.0,1.0\n", ORIGIN),
        [CurveEndMismatch]
    );
    assert_eq!(rules("LF,F,0.2,0.0,2.0,0.3\n", ORIGIN), [EndNotOnLine]);
    assert_eq!(rules("LF,F,0.2,0.0,-2.0,0.0\n", ORIGIN), [EndBehindStart]);
    assert_eq!(rules("LF,R,0.2,0.0,2.0,0.0\n", ORIGIN), [EndBehindStart]);
    assert_eq!(rules("LF,F,0.2,0.0,0.0,0.0\n", ORIGIN), [ZeroLength]);
    assert_eq!(rules("WF,F,R,0.2,2.0,0.0,100\n", ORIGIN), [WallSideMismatch]);
    // The queue starts at the initial pose: the §8.10.3 queue from (0, 1).
    assert_eq!(
        rules(thesis_queue("8.10.3"), Pose::new(0.0, 1.0, 0.0)),
        [EndNotOnLine, CurveEndMismatch]
    );
    // Facing the other way: only the first line's heading is incongruous
    // (its own heading then defines the rest of the chain).
    assert_eq!(rules(thesis_queue("8.10.3"), Pose::new(0.0, 0.0, PI)), [HeadingChangeWithoutCurve]);
    // A direction change after a stop is fine.
    prepare("LF,F,0.2,0.0,2.0,0.0\nST,0\nLF,R,0.2,0.0,1.0,0.0\n", ORIGIN);
}

#[test]
fn sensible_limits() {
    use Rule::*;
    assert_eq!(rules("LF,F,0.6,0.0,2.0,0.0\n", ORIGIN), [SpeedLimit]);
    assert_eq!(rules("LF,F,0.0,0.0,2.0,0.0\n", ORIGIN), [SpeedLimit]);
    assert_eq!(rules("LF,F,-0.1,0.0,2.0,0.0\n", ORIGIN), [SpeedLimit]);
    prepare("LF,F,0.5,0.0,2.0,0.0\n", ORIGIN);
    assert_eq!(rules("LF,F,0.2,360.0,2.0,0.0\n", ORIGIN), [HeadingRange]);
    assert_eq!(rules("CF,F,0.1,0.05,90.0\n", ORIGIN), [RadiusLimit]);
    assert_eq!(rules("CF,F,0.1,-500.0,90.0\n", ORIGIN), [RadiusLimit]);
    assert_eq!(rules("CF,F,0.1,0.9,0.0\n", ORIGIN), [AngleLimit]);
    assert_eq!(rules("CF,F,0.1,0.9,400.0\n", ORIGIN), [AngleLimit]);
    assert_eq!(rules("LF,F,0.2,0.0,2.0,0.0\nST,-1\n", ORIGIN), [WaitLimit]);
    assert_eq!(rules("LF,F,0.2,0.0,2.0,0.0,100\n", ORIGIN), [OffsetLimit]);
    assert_eq!(rules("WF,F,L,0.2,2.0,0.0,200\n", ORIGIN), [WallSeparationLimit]);
    // A faster queue passes when the configured maximum allows it.
    let mut cfg = VehicleConfig::default();
    cfg.drive.max_speed_m_s = 1.0;
    let q = parse_queue("LF,F,0.6,0.0,2.0,0.0\n", "t").unwrap();
    validate(&q, ORIGIN, &cfg).unwrap();
}

#[test]
fn nan_and_empty_are_errors_not_panics() {
    let cfg = VehicleConfig::default();
    let nan_line = Command::LineFollow {
        direction: Direction::Forward,
        speed_m_s: 0.2,
        heading_rad: 0.0,
        end_x_m: f64::NAN,
        end_y_m: 0.0,
        offset_m: None,
    };
    let err = validate_commands(&[nan_line], ORIGIN, &cfg).unwrap_err();
    assert_eq!(err.rules(), [Rule::NotFinite]);
    let inf_curve = Command::CurveFollow {
        direction: Direction::Forward,
        speed_m_s: 0.1,
        radius_m: f64::INFINITY,
        angle_rad: 1.0,
        end_xy_m: None,
    };
    assert_eq!(
        validate_commands(&[inf_curve], ORIGIN, &cfg).unwrap_err().rules(),
        [Rule::NotFinite]
    );
    assert_eq!(validate_commands(&[], ORIGIN, &cfg).unwrap_err().rules(), [Rule::EmptyQueue]);
    let q = parse_queue("ST,0\n", "t").unwrap();
    assert_eq!(
        validate(&q, Pose::new(f64::NAN, 0.0, 0.0), &cfg).unwrap_err().rules(),
        [Rule::NotFinite]
    );
}

#[test]
fn errors_name_source_line_command_and_rule() {
    let q = parse_queue("# header\nLF,F,0.2,0.0,2.0,0.0\n\nLF,F,0.2,90.0,2.0,2.0\n", "path.txt")
        .unwrap();
    let msg = validate(&q, ORIGIN, &VehicleConfig::default()).unwrap_err().to_string();
    assert!(msg.contains("path.txt"), "{msg}");
    assert!(msg.contains("command 2 (line 4) `LF,F,0.2,90.0,2.0,2.0`"), "{msg}");
    assert!(msg.contains("heading change without a curve"), "{msg}");
}

#[test]
fn stpchk_appends_a_stop_once() {
    let mut q = parse_queue("LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,0.9,90.0,2.9,0.9\n", "t").unwrap();
    assert_eq!(stpchk(&mut q), Stpchk::AppendedStop);
    assert_eq!(q.len(), 3);
    assert_eq!(format_command(&q.entries[2].command), "ST,0");
    assert_eq!(q.entries[2].line, None);
    assert_eq!(stpchk(&mut q), Stpchk::AlreadyStops);
    assert_eq!(q.len(), 3);
    let p = validate(&q, ORIGIN, &VehicleConfig::default()).unwrap();
    assert!(p.ends_with_stop());
    assert_pose(p.commands[2].end, 2.9, 0.9, 90.0);
    let mut empty = parse_queue("", "e").unwrap();
    assert_eq!(stpchk(&mut empty), Stpchk::Empty);
    assert!(empty.is_empty());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Any chain of lines and curves built head to tail validates, and
    /// its rows chain exactly.
    #[test]
    fn consistent_chains_validate(
        start_heading_deg in 0.0..360.0f64,
        steps in prop::collection::vec((0.2..5.0f64, -3.0..3.0f64, 1.0..270.0f64), 1..6),
    ) {
        let mut pose = Pose::new(0.5, -0.5, start_heading_deg.to_radians());
        let mut commands = Vec::new();
        for (length, radius, angle_deg) in steps {
            let (s, c) = pose.heading_rad.sin_cos();
            let end = (pose.x_m + length * c, pose.y_m + length * s);
            commands.push(Command::LineFollow {
                direction: Direction::Forward, speed_m_s: 0.2, heading_rad: pose.heading_rad,
                end_x_m: end.0, end_y_m: end.1, offset_m: None,
            });
            pose = Pose::new(end.0, end.1, pose.heading_rad);
            if radius.abs() > 0.2 {
                let (_, e) = arc(pose, Direction::Forward, radius, angle_deg.to_radians());
                commands.push(Command::CurveFollow {
                    direction: Direction::Forward, speed_m_s: 0.1, radius_m: radius,
                    angle_rad: angle_deg.to_radians(), end_xy_m: None,
                });
                pose = e;
            }
        }
        commands.push(Command::Stop { wait_s: 0.0 });
        let p = validate_commands(&commands, Pose::new(0.5, -0.5, start_heading_deg.to_radians()), &VehicleConfig::default());
        let p = p.map_err(|e| TestCaseError::fail(e.to_string()))?;
        for w in p.commands.windows(2) {
            prop_assert_eq!(w[1].start, w[0].end);
        }
        let last = p.commands.last().map(|c| c.end).unwrap();
        prop_assert!((last.x_m - pose.x_m).abs() < 1e-9 && (last.y_m - pose.y_m).abs() < 1e-9);
    }
}
