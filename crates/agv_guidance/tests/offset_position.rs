//! Eqs. 4.1 and 4.2 against an independent geometric construction, both
//! sides.

use agv_guidance::sonar::offset::{
    BoardRelativePose, PositionError, angle_from_ranges, position_from_ranges, ranges_at,
};
use agv_types::Side;
use agv_types::config::Geometry;

/// Perpendicular distances of the rear and front sensor of `side` from a
/// board along the path at local `board_y`, for the reference point at
/// local `y` heading `theta` (local frame: direction (cos θ, sin θ), right
/// of the path (−sin θ, cos θ)). Rear sensor s_r behind, front s_f ahead.
fn construct(g: &Geometry, side: Side, board_y: f64, y: f64, theta: f64) -> (f64, f64) {
    let (s, c) = theta.sin_cos();
    let out = match side {
        Side::Right => 1.0,
        Side::Left => -1.0,
    };
    // y components of the two sensors.
    let lateral = out * 0.5 * g.width_m * c;
    let rear_y = y - g.rear_sensor_offset_m * s + lateral;
    let front_y = y + g.front_sensor_offset_m * s + lateral;
    match side {
        Side::Right => (board_y - rear_y, board_y - front_y),
        Side::Left => (rear_y - board_y, front_y - board_y),
    }
}

#[test]
fn both_sides_recover_the_constructed_pose() {
    let g = Geometry::default();
    for side in [Side::Right, Side::Left] {
        for theta_deg in [-25.0, -20.0, -7.5, 0.0, 3.0, 12.0, 20.0, 25.0] {
            for y in [-0.3, 0.0, 0.17] {
                let theta = f64::to_radians(theta_deg);
                let board_y = match side {
                    Side::Right => y + 1.2,
                    Side::Left => y - 1.1,
                };
                let (rear, front) = construct(&g, side, board_y, y, theta);
                let pose = position_from_ranges(&g, rear, front).unwrap();
                let local = pose.to_path_frame(side, board_y);
                assert!((local.y_m - y).abs() < 1e-12, "{side:?} {theta_deg} {y}: {local:?}");
                assert!((local.heading_rad - theta).abs() < 1e-12, "{side:?} {theta_deg}");
                // ranges_at is the inverse.
                let (r2, f2) = ranges_at(&g, pose);
                assert!((r2 - rear).abs() < 1e-12 && (f2 - front).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn turning_towards_a_right_board_is_clockwise() {
    // Right board: front closer than rear means heading towards the board,
    // i.e. a right (clockwise, positive) relative heading in the path frame.
    let g = Geometry::default();
    let pose = position_from_ranges(&g, 0.60, 0.50).unwrap();
    assert!(pose.angle_rad < 0.0);
    assert!(pose.to_path_frame(Side::Right, 1.0).heading_rad > 0.0);
    assert!(pose.to_path_frame(Side::Left, -1.0).heading_rad < 0.0);
}

#[test]
fn parallel_vehicle() {
    // θ' = 0: y = y₁ + w/2 exactly.
    let g = Geometry::default();
    let p = position_from_ranges(&g, 0.5, 0.5).unwrap();
    assert_eq!(p, BoardRelativePose { distance_m: 0.5 + 0.4, angle_rad: 0.0 });
}

#[test]
fn bad_input_is_an_error() {
    let g = Geometry::default();
    assert!(matches!(
        position_from_ranges(&g, f64::NAN, 0.5),
        Err(PositionError::NonFiniteRange { .. })
    ));
    assert!(matches!(
        angle_from_ranges(&g, 0.2, 1.2),
        Err(PositionError::DifferenceExceedsBaseline { .. })
    ));
    let zero = Geometry { rear_sensor_offset_m: 0.0, front_sensor_offset_m: 0.0, ..g.clone() };
    assert!(matches!(
        position_from_ranges(&zero, 0.5, 0.5),
        Err(PositionError::BadGeometry { .. })
    ));
    let nan_w = Geometry { width_m: f64::NAN, ..g };
    assert!(matches!(
        position_from_ranges(&nan_w, 0.5, 0.5),
        Err(PositionError::BadGeometry { .. })
    ));
}
