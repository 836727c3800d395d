//! Pure plane geometry for the top-down map: vehicle outline and sensor
//! rays, the demand path sampled from the queue's segments, and board
//! faces with their notches. No Rerun here, so it is tested on its own.
//!
//! Frames (agv_types, thesis §5.6, §5.7): global `X, Y` with heading `θ`
//! clockwise from `+X` as drawn, direction `(cos θ, sin θ)`. Sensor
//! positions and beams are [`SensorMount::placed`] (§3.2, eq. 4.3) and path
//! points [`PathSegment::point_at_offset`] (§5.7), the shared geometry of
//! `agv_types::geometry`; nothing here re-derives them. Rerun's 2-D views
//! draw `+Y` downwards, so plotting `(X, Y)` unchanged reproduces the
//! thesis' drawings (heading 90° points down the page).

use agv_guidance::queue::PreparedCommand;
use agv_types::config::Geometry;
use agv_types::geometry::{PathSegment, SensorMount};
use agv_types::{Board, Pose, SensorId};

/// A point in the global frame, metres.
pub type Point = [f64; 2];

/// A corner sensor's ray: from the sensor's global position, `range_m`
/// along its beam, perpendicular to the vehicle's heading (the
/// side-looking transducers of §4.3). Returns `(origin, vector)`; `None`
/// for the obstacle sensor, whose range is not a lateral measurement.
pub fn sensor_ray(
    geometry: &Geometry,
    pose: Pose,
    sensor: SensorId,
    range_m: f64,
) -> Option<(Point, Point)> {
    let at = SensorMount::corner(sensor, geometry)?.placed(pose);
    Some(([at.x_m, at.y_m], [at.beam_unit_x * range_m, at.beam_unit_y * range_m]))
}

/// The vehicle outline: the rectangle through the four corner sensors,
/// closed (five points).
pub fn vehicle_outline(geometry: &Geometry, pose: Pose) -> [Point; 5] {
    [
        SensorId::RearLeft,
        SensorId::FrontLeft,
        SensorId::FrontRight,
        SensorId::RearRight,
        SensorId::RearLeft,
    ]
    .map(|sensor| {
        let at = SensorMount::of(sensor, geometry).placed(pose);
        [at.x_m, at.y_m]
    })
}

/// Points along a command's demand path, `max_step_m` apart at most on
/// curves (lines need only their two ends). Empty for a stop. The LF
/// distance offset (§7.3.1) displaces the path to the local right.
pub fn sample_segment(command: &PreparedCommand, max_step_m: f64) -> Vec<Point> {
    let Some(path) = command.path() else { return Vec::new() };
    let length_m = path.length_m();
    let steps = match path {
        PathSegment::Line(_) => 1,
        PathSegment::Curve(_) if max_step_m > 0.0 && length_m.is_finite() => {
            ((length_m / max_step_m).ceil() as usize).clamp(1, 10_000)
        }
        PathSegment::Curve(_) => 1,
    };
    (0..=steps)
        .map(|i| {
            let p = path.point_at_offset(length_m * (i as f64 / steps as f64), command.offset_m);
            [p.x_m, p.y_m]
        })
        .collect()
}

/// The board's face as a line strip with each notch drawn as a
/// rectangular indentation `notch_depth_m` deep (§4.2). The notches are cut
/// *away* from `viewer_side`, a point on the side the vehicle drives (the
/// map does not say which way a board faces; the queue's start pose is a
/// good witness). With no usable witness they are cut to the board's left.
pub fn board_outline(board: &Board, viewer_side: Point) -> Vec<Point> {
    let (c, s) = board.direction();
    // Right-hand normal (the local +y of a path along the board).
    let normal = [-s, c];
    let to_viewer = [viewer_side[0] - board.start_x_m, viewer_side[1] - board.start_y_m];
    let viewer_right = to_viewer[0] * normal[0] + to_viewer[1] * normal[1];
    let into = if viewer_right > 0.0 { -1.0 } else { 1.0 };
    let depth = [normal[0] * into * board.notch_depth_m, normal[1] * into * board.notch_depth_m];
    let half = board.notch_length_m / 2.0;
    let at = |along_m: f64| -> Point {
        let (x, y) = board.point_at_m(along_m);
        [x, y]
    };
    let mut points = vec![at(0.0)];
    for &centre in &board.notch_centres_m {
        let (a, b) = (at(centre - half), at(centre + half));
        points.extend([
            a,
            [a[0] + depth[0], a[1] + depth[1]],
            [b[0] + depth[0], b[1] + depth[1]],
            b,
        ]);
    }
    points.push(at(board.length_m));
    points
}

/// Global positions of a board's notch centres (on the face).
pub fn notch_centres(board: &Board) -> Vec<Point> {
    board.notch_centres_m.iter().map(|&d| board.point_at_m(d)).map(|p| [p.0, p.1]).collect()
}

#[cfg(test)]
mod tests {
    use agv_guidance::queue;
    use agv_types::command::parse_queue;
    use agv_types::{BoardMap, VehicleConfig};
    use approx::assert_abs_diff_eq;

    use super::*;

    fn pose(x: f64, y: f64, deg: f64) -> Pose {
        Pose { x_m: x, y_m: y, heading_rad: deg.to_radians() }
    }

    #[test]
    fn left_rays_reach_a_board_on_the_left_at_the_range() {
        let g = Geometry::default();
        // Heading 0 along +X: left is −Y. A board at Y = −0.85 is
        // 0.85 − w/2 from the left sensors.
        let range = 0.85 - g.width_m / 2.0;
        for sensor in [SensorId::RearLeft, SensorId::FrontLeft] {
            let (o, v) = sensor_ray(&g, pose(1.0, 0.0, 0.0), sensor, range).unwrap();
            assert_abs_diff_eq!(o[1] + v[1], -0.85, epsilon = 1e-12);
            assert_abs_diff_eq!(v[0], 0.0, epsilon = 1e-12);
        }
        let (o, _) = sensor_ray(&g, pose(1.0, 0.0, 0.0), SensorId::RearLeft, 0.1).unwrap();
        assert_abs_diff_eq!(o[0], 1.0 - g.rear_sensor_offset_m, epsilon = 1e-12);
        let (o, _) = sensor_ray(&g, pose(1.0, 0.0, 0.0), SensorId::FrontRight, 0.1).unwrap();
        assert_abs_diff_eq!(o[0], 1.0 + g.front_sensor_offset_m, epsilon = 1e-12);
        assert_abs_diff_eq!(o[1], g.width_m / 2.0, epsilon = 1e-12);
        // Heading 180°: left is +Y.
        let (_, v) = sensor_ray(&g, pose(0.0, 0.0, 180.0), SensorId::FrontLeft, 1.0).unwrap();
        assert_abs_diff_eq!(v[1], 1.0, epsilon = 1e-12);
        assert!(sensor_ray(&g, pose(0.0, 0.0, 0.0), SensorId::Obstacle, 1.0).is_none());
    }

    #[test]
    fn outline_is_closed_and_has_the_sensor_baseline_length() {
        let g = Geometry::default();
        let o = vehicle_outline(&g, pose(3.0, -1.0, 270.0));
        assert_eq!(o[0], o[4]);
        let side = ((o[1][0] - o[0][0]).powi(2) + (o[1][1] - o[0][1]).powi(2)).sqrt();
        assert_abs_diff_eq!(side, g.sensor_baseline_m(), epsilon = 1e-12);
        let width = ((o[2][0] - o[1][0]).powi(2) + (o[2][1] - o[1][1]).powi(2)).sqrt();
        assert_abs_diff_eq!(width, g.width_m, epsilon = 1e-12);
    }

    fn prepared(lines: &str, initial: Pose) -> queue::PreparedQueue {
        let mut q = parse_queue(lines, "test").unwrap();
        queue::stpchk(&mut q);
        queue::validate(&q, initial, &VehicleConfig::default()).unwrap()
    }

    #[test]
    fn sampled_segments_end_at_the_prepared_end_points() {
        // The thesis' example curve (DESIGN.md): from (2, 0) heading 0,
        // a right turn of r = 0.9 through 90° ends at (2.9, 0.9); then a
        // left turn back, and a reverse line.
        let q = prepared(
            "LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,0.9,90.0,2.9,0.9\nCF,F,0.1,-0.9,90.0\nST,0\nLF,R,0.1,0.0,3.0,1.8",
            pose(0.0, 0.0, 0.0),
        );
        let mut moving = 0;
        for cmd in &q.commands {
            let pts = sample_segment(cmd, 0.05);
            if cmd.geometry.is_none() {
                assert!(pts.is_empty());
                continue;
            }
            moving += 1;
            let first = pts.first().unwrap();
            let last = pts.last().unwrap();
            assert_abs_diff_eq!(first[0], cmd.start.x_m, epsilon = 1e-9);
            assert_abs_diff_eq!(first[1], cmd.start.y_m, epsilon = 1e-9);
            assert_abs_diff_eq!(last[0], cmd.end.x_m, epsilon = 1e-9);
            assert_abs_diff_eq!(last[1], cmd.end.y_m, epsilon = 1e-9);
            for w in pts.windows(2) {
                let step = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
                assert!(step <= 0.05 + 1e-9 || pts.len() == 2, "step {step}");
            }
        }
        assert_eq!(moving, 4);
        let curve = sample_segment(&q.commands[1], 0.05);
        assert_abs_diff_eq!(curve.last().unwrap()[0], 2.9, epsilon = 1e-9);
        assert_abs_diff_eq!(curve.last().unwrap()[1], 0.9, epsilon = 1e-9);
        // Every point of the arc is r from the centre.
        for p in &curve {
            assert_abs_diff_eq!(
                ((p[0] - 2.0).powi(2) + (p[1] - 0.9).powi(2)).sqrt(),
                0.9,
                epsilon = 1e-9
            );
        }
    }

    #[test]
    fn lf_offset_displaces_the_line_to_the_right() {
        let q = prepared("LF,F,0.2,0.0,5.0,0.0,10", pose(0.0, 0.0, 0.0));
        let pts = sample_segment(&q.commands[0], 0.05);
        // Heading 0: right is +Y.
        assert_abs_diff_eq!(pts[0][1], 0.1, epsilon = 1e-12);
        assert_abs_diff_eq!(pts[1][1], 0.1, epsilon = 1e-12);
    }

    #[test]
    fn notches_are_cut_away_from_the_vehicle_side() {
        let map = BoardMap::from_toml_str(
            "[[boards]]\nname = \"b\"\nstart_x_m = 0.0\nstart_y_m = -0.85\nheading_deg = 0.0\nlength_m = 5.0\n",
            "test",
        )
        .unwrap();
        let board = &map.boards[0];
        // Vehicle at the origin: +Y of the board (its right), so notches go −Y.
        let strip = board_outline(board, [0.0, 0.0]);
        assert_eq!(strip.len(), 2 + 4 * board.notch_centres_m.len());
        let deepest = strip.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        assert_abs_diff_eq!(deepest, -0.85 - board.notch_depth_m, epsilon = 1e-12);
        assert!(strip.iter().all(|p| p[1] <= -0.85 + 1e-12));
        // From the other side the notches go +Y.
        let strip = board_outline(board, [0.0, -2.0]);
        let highest = strip.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
        assert_abs_diff_eq!(highest, -0.85 + board.notch_depth_m, epsilon = 1e-12);
        let centres = notch_centres(board);
        assert_eq!(centres.len(), 5);
        assert_abs_diff_eq!(centres[0][0], 0.5, epsilon = 1e-12);
    }
}
