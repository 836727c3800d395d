//! Offset compensation (§8.8) on ranges generated through table 4.1
//! (measured = true + offset).

use agv_guidance::sonar::offset::{
    BoardRelativePose, OffsetCompensation, PairSensor, compensate_offsets, ranges_at,
};
use agv_types::calibration::SonarCharacterisation;
use agv_types::config::{CorrectionConfig, Geometry};

fn table() -> SonarCharacterisation {
    SonarCharacterisation::pears1989().unwrap()
}

/// Measured ranges of a true pose: each sensor's true distance plus the
/// table offset at the common incidence angle. `None` when a sensor is
/// outside the measured region.
fn measured(
    t: &SonarCharacterisation,
    g: &Geometry,
    pose: BoardRelativePose,
) -> Option<(f64, f64)> {
    let (rear, front) = ranges_at(g, pose);
    Some((rear + t.offset_m(rear, pose.angle_rad)?, front + t.offset_m(front, pose.angle_rad)?))
}

/// Result of the sweep over true poses inside the measured region.
#[derive(Debug, Default)]
struct Sweep {
    cases: usize,
    /// Converged cases by iteration count.
    iterations: [usize; 6],
    refused: Vec<(BoardRelativePose, OffsetCompensation)>,
    worst_y_m: f64,
    worst_angle_rad: f64,
}

/// Sweep true poses whose two sensor distances lie in `[d_lo, d_hi]` and
/// whose angle is at most `max_deg`; check every converged result.
fn sweep(d_lo: f64, d_hi: f64, max_deg: f64) -> Sweep {
    let (t, g, cfg) = (table(), Geometry::default(), CorrectionConfig::default());
    let mut out = Sweep::default();
    let steps = (max_deg * 2.0).round() as i32;
    for angle_step in -steps..=steps {
        let angle = f64::to_radians(angle_step as f64 * 0.5);
        for y_step in 0..=120 {
            let pose =
                BoardRelativePose { distance_m: 0.40 + y_step as f64 * 0.01, angle_rad: angle };
            let (rear_true, front_true) = ranges_at(&g, pose);
            if rear_true.min(front_true) < d_lo || rear_true.max(front_true) > d_hi {
                continue;
            }
            let Some((rear, front)) = measured(&t, &g, pose) else { continue };
            out.cases += 1;
            let result = compensate_offsets(&t, &g, &cfg, rear, front).unwrap();
            let OffsetCompensation::Converged { iterations, position } = result else {
                out.refused.push((pose, result));
                continue;
            };
            out.iterations[iterations as usize] += 1;
            let dy = (position.pose.distance_m - pose.distance_m).abs();
            let da = (position.pose.angle_rad - pose.angle_rad).abs();
            out.worst_y_m = out.worst_y_m.max(dy);
            out.worst_angle_rad = out.worst_angle_rad.max(da);
            // §4.6.5 / §8.8 envelope: ±0.5 cm; θ' within the 0.1° tolerance.
            assert!(dy <= 0.005, "{pose:?}: y off by {dy}");
            assert!(da <= 0.1f64.to_radians(), "{pose:?}: θ' off by {da}");
        }
    }
    println!(
        "[{d_lo}, {d_hi}] m, |θ'| ≤ {max_deg}°: {} cases, converged by iterations {:?}, \
         refused {} (outside table {}), worst |Δy| {:.4} mm, worst |Δθ'| {:.5}°",
        out.cases,
        out.iterations,
        out.refused.len(),
        out.refused
            .iter()
            .filter(|(_, r)| matches!(r, OffsetCompensation::OutsideTable { .. }))
            .count(),
        out.worst_y_m * 1e3,
        out.worst_angle_rad.to_degrees()
    );
    out
}

#[test]
fn recovers_true_pose_within_the_thesis_envelope() {
    // §4.6.5: ±0.5 cm "for ranges below 60cm and angles within 20 degrees"
    // and for 1 m within 10°. Every such pose must converge.
    for (lo, hi, deg) in [(0.21, 0.60, 20.0), (0.21, 1.00, 10.0)] {
        let s = sweep(lo, hi, deg);
        assert!(s.cases > 500, "{s:?}");
        assert!(s.refused.is_empty(), "{:?}", s.refused.first());
    }
}

#[test]
fn whole_measured_region_up_to_20_degrees() {
    // Over the whole table up to 20° the iteration may leave the measured
    // region on its way near the visibility edge (the raw θ' estimate is
    // steeper than the truth); those are refused, never wrong.
    let s = sweep(0.20, 1.00, 20.0);
    assert!(s.cases > 3000, "{s:?}");
    assert!(s.refused.len() * 20 < s.cases, "{} of {} refused", s.refused.len(), s.cases);
}

#[test]
fn printed_nodes_both_sensors() {
    // Choose s_f so that at 20° both sensors sit on printed rows:
    // (s_r + s_f) sin 20° = 0.30 m → rear 30 cm, front 60 cm, measured
    // 35.8 and 67.5 cm (table 4.1).
    let baseline = 0.30 / f64::to_radians(20.0).sin();
    let g = Geometry { front_sensor_offset_m: baseline - 0.10, ..Geometry::default() };
    let cfg = CorrectionConfig::default();
    let out = compensate_offsets(&table(), &g, &cfg, 0.358, 0.675).unwrap();
    let p = out.converged().unwrap();
    assert!((p.pose.angle_rad.to_degrees() - 20.0).abs() < 0.1, "{p:?}");
    assert!((p.rear_m - 0.30).abs() < 0.005 && (p.front_m - 0.60).abs() < 0.005, "{p:?}");
    let want = BoardRelativePose { distance_m: 0.0, angle_rad: f64::to_radians(20.0) };
    let (s, c) = want.angle_rad.sin_cos();
    let want_y = 0.30 + 0.4 * c + 0.1 * s;
    assert!((p.pose.distance_m - want_y).abs() < 0.005, "{p:?} vs {want_y}");
    // Uncompensated, the same readings would put the vehicle 5.8 cm out
    // and about 1° off.
    let raw = agv_guidance::sonar::offset::position_from_ranges(&g, 0.358, 0.675).unwrap();
    assert!((raw.distance_m - p.pose.distance_m).abs() > 0.05);
}

#[test]
fn parallel_at_printed_row_converges_in_one_pass() {
    // θ' = 0, both sensors read 55.0 cm: 50 cm true, offset 5 cm.
    let (g, cfg) = (Geometry::default(), CorrectionConfig::default());
    let out = compensate_offsets(&table(), &g, &cfg, 0.55, 0.55).unwrap();
    let OffsetCompensation::Converged { iterations: 1, position } = out else { panic!("{out:?}") };
    assert!((position.pose.distance_m - 0.90).abs() < 1e-12);
    assert!((position.rear_offset_m - 0.05).abs() < 1e-12);
}

#[test]
fn refuses_outside_the_measured_region() {
    let (t, g, cfg) = (table(), Geometry::default(), CorrectionConfig::default());
    // Too close: 23 cm measured at 0° is below the 20 cm row's 24.0.
    let out = compensate_offsets(&t, &g, &cfg, 0.23, 0.23).unwrap();
    assert!(matches!(out, OffsetCompensation::OutsideTable { sensor: PairSensor::Rear, .. }));
    // Too far: 1.10 m at 0° is beyond 108.5 cm.
    let out = compensate_offsets(&t, &g, &cfg, 0.60, 1.10).unwrap();
    assert!(matches!(out, OffsetCompensation::OutsideTable { .. }), "{out:?}");
    // Front sensor at 90 cm true, 25°: beyond the 90 cm row's last angle.
    let pose = BoardRelativePose { distance_m: 0.9, angle_rad: f64::to_radians(25.0) };
    let (rear, front) = ranges_at(&g, pose);
    assert!(t.offset_m(front, pose.angle_rad).is_none());
    let out = compensate_offsets(&t, &g, &cfg, rear + 0.06, front + 0.15).unwrap();
    assert!(matches!(out, OffsetCompensation::OutsideTable { .. }), "{out:?}");
    // Steeper than any measured angle.
    let out = compensate_offsets(&t, &g, &cfg, 0.30, 0.30 + 0.9 * 0.7).unwrap();
    assert!(matches!(out, OffsetCompensation::OutsideTable { .. }), "{out:?}");
    assert!(compensate_offsets(&t, &g, &cfg, f64::NAN, 0.5).is_err());
}

#[test]
fn fail_safe_exit_after_the_iteration_limit() {
    let (t, g) = (table(), Geometry::default());
    let pose = BoardRelativePose { distance_m: 0.75, angle_rad: f64::to_radians(15.0) };
    let (rear, front) = measured(&t, &g, pose).unwrap();
    let one = CorrectionConfig { max_offset_iterations: 1, ..CorrectionConfig::default() };
    let out = compensate_offsets(&t, &g, &one, rear, front).unwrap();
    let OffsetCompensation::NotConverged { last_change_rad, .. } = out else { panic!("{out:?}") };
    assert!(last_change_rad >= 0.1f64.to_radians());
    let five = CorrectionConfig::default();
    assert!(compensate_offsets(&t, &g, &five, rear, front).unwrap().converged().is_some());
}
