//! What a corner sensor truly sees: its true perpendicular distance and
//! incidence angle to the board it faces (§4.5.2: reflection off a board
//! is specular, so the range is the perpendicular from the sensor to the
//! face whatever the sensor's orientation, and the incidence angle is the
//! angle between the sensor axis and the face normal).
//!
//! The sensor's place (§3.2, figure 3.1a) is [`SensorMount`], the one
//! placement the simulator and the core also use, so the truth here is
//! exactly where the simulator put the sensor.
//!
//! Invariant: every function returns `None` rather than a non-finite
//! value.

use agv_log::TruthSample;
use agv_types::geometry::SensorMount;
use agv_types::{Board, Pose};

/// A sensor's true relation to the board it faces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardView {
    /// Index of the board in the map.
    pub board: usize,
    /// Perpendicular distance from the sensor to the face (m).
    pub true_distance_m: f64,
    /// Angle between the sensor axis and the face normal, in `[0, π/2)`.
    pub incidence_rad: f64,
    /// Foot of the perpendicular, measured along the board from its start (m).
    pub along_m: f64,
    /// Distance from the foot to the nearest notch edge or board end (m).
    pub clearance_m: f64,
}

/// The nearest board the sensor at `pose` faces with the foot of its
/// perpendicular on the face; `None` if it faces none.
pub fn view(mount: &SensorMount, pose: Pose, boards: &[Board]) -> Option<BoardView> {
    let at = mount.placed(pose);
    let ((px, py), (ax, ay)) = ((at.x_m, at.y_m), (at.beam_unit_x, at.beam_unit_y));
    let mut best: Option<BoardView> = None;
    for (index, board) in boards.iter().enumerate() {
        let (tx, ty) = board.direction();
        let (dx, dy) = (px - board.start_x_m, py - board.start_y_m);
        let along_m = dx * tx + dy * ty;
        let v = -dx * ty + dy * tx;
        let side = if v >= 0.0 { 1.0 } else { -1.0 };
        // Unit normal from the face towards the sensor; the sensor faces
        // the board when its axis points against it.
        let facing = -(ax * (-ty * side) + ay * (tx * side));
        let distance_m = v.abs();
        let on_face = (0.0..=board.length_m).contains(&along_m);
        if !(facing > 0.0 && distance_m > 0.0 && on_face && distance_m.is_finite()) {
            continue;
        }
        if best.is_some_and(|b| b.true_distance_m <= distance_m) {
            continue;
        }
        best = Some(BoardView {
            board: index,
            true_distance_m: distance_m,
            incidence_rad: facing.min(1.0).acos(),
            along_m,
            clearance_m: clearance_m(board, along_m),
        });
    }
    best
}

/// Distance along the board from `along_m` to the nearest notch edge or
/// board end (0 inside a notch).
pub fn clearance_m(board: &Board, along_m: f64) -> f64 {
    let half = board.notch_length_m / 2.0;
    let mut c = along_m.min(board.length_m - along_m);
    for &centre in &board.notch_centres_m {
        let d = (along_m - centre).abs() - half;
        c = c.min(d.max(0.0));
    }
    c.max(0.0)
}

/// The notch edges of a board, as distances along it (front edge, rear
/// edge of each notch, in order).
pub fn notch_edges_m(board: &Board) -> Vec<f64> {
    let half = board.notch_length_m / 2.0;
    board.notch_centres_m.iter().flat_map(|&c| [c - half, c + half]).collect()
}

/// The true pose at `t_ns`, linear between the bracketing truth samples
/// (the heading along the shorter arc). `truth` is sorted by stamp;
/// `None` outside its span.
pub fn pose_at(truth: &[TruthSample], t_ns: u64) -> Option<Pose> {
    let i = truth.partition_point(|s| s.stamp_ns <= t_ns);
    let before = truth.get(i.checked_sub(1)?)?;
    if before.stamp_ns == t_ns {
        return Some(before.pose);
    }
    let after = truth.get(i)?;
    let span = (after.stamp_ns - before.stamp_ns) as f64;
    let f = (t_ns - before.stamp_ns) as f64 / span;
    let (a, b) = (before.pose, after.pose);
    let dh = agv_types::angle::wrap_pi(b.heading_rad - a.heading_rad);
    Some(Pose {
        x_m: a.x_m + f * (b.x_m - a.x_m),
        y_m: a.y_m + f * (b.y_m - a.y_m),
        heading_rad: agv_types::angle::wrap_two_pi(a.heading_rad + f * dh),
    })
}

/// True when the truth pose never moves by more than 1 mm or 0.01° from
/// the first sample: a static test.
pub fn is_stationary(truth: &[TruthSample]) -> bool {
    let Some(first) = truth.first() else { return false };
    truth.iter().all(|s| {
        let dx = s.pose.x_m - first.pose.x_m;
        let dy = s.pose.y_m - first.pose.y_m;
        let dh = agv_types::angle::wrap_pi(s.pose.heading_rad - first.pose.heading_rad);
        dx.hypot(dy) <= 1e-3 && dh.abs() <= 0.01_f64.to_radians()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::SensorId;
    use agv_types::config::Geometry;

    fn board() -> Board {
        Board {
            name: "b".into(),
            start_x_m: -1.0,
            start_y_m: 1.0,
            heading_rad: 0.0,
            length_m: 4.0,
            notch_centres_m: vec![1.5, 2.5],
            notch_length_m: 0.1,
            notch_depth_m: 0.04,
        }
    }

    #[test]
    fn right_sensor_sees_a_board_on_the_right_at_its_incidence() {
        // Heading +X, board along +X at y = 1 (right of the path, y down
        // the page as drawn: heading 0 with local y to the right = +Y).
        let g = Geometry::default();
        let m = SensorMount::corner(SensorId::FrontRight, &g).unwrap();
        let v = view(&m, Pose::new(0.0, 0.0, 0.0), &[board()]).unwrap();
        assert!((v.true_distance_m - (1.0 - g.width_m / 2.0)).abs() < 1e-12);
        assert!(v.incidence_rad.abs() < 1e-12);
        assert!((v.along_m - (1.0 + g.front_sensor_offset_m)).abs() < 1e-12);
        // Turned 10° (clockwise, towards the board): incidence 10°.
        let v = view(&m, Pose::new(0.0, 0.0, 10f64.to_radians()), &[board()]).unwrap();
        assert!((v.incidence_rad.to_degrees() - 10.0).abs() < 1e-9);
        // And −10° the same incidence (the sign is not observable).
        let v = view(&m, Pose::new(0.0, 0.0, -10f64.to_radians()), &[board()]).unwrap();
        assert!((v.incidence_rad.to_degrees() - 10.0).abs() < 1e-9);
        // The left sensors face away.
        let l = SensorMount::corner(SensorId::FrontLeft, &g).unwrap();
        assert!(view(&l, Pose::new(0.0, 0.0, 0.0), &[board()]).is_none());
        // Reversed heading: now the left sensors face it.
        assert!(view(&l, Pose::new(0.0, 0.0, std::f64::consts::PI), &[board()]).is_some());
    }

    #[test]
    fn clearance_to_notches_and_ends() {
        let b = board();
        assert!((clearance_m(&b, 1.0) - 0.45).abs() < 1e-12);
        assert_eq!(clearance_m(&b, 1.5), 0.0);
        assert!((clearance_m(&b, 0.1) - 0.1).abs() < 1e-12);
        assert_eq!(notch_edges_m(&b), vec![1.45, 1.55, 2.45, 2.55]);
    }

    #[test]
    fn pose_interpolation_wraps_heading() {
        let s = |t, h: f64| TruthSample {
            stamp_ns: t,
            pose: Pose::new(t as f64 * 1e-9, 0.0, h),
            ..Default::default()
        };
        let truth = [s(0, 6.2), s(100, 0.1)];
        let p = pose_at(&truth, 50).unwrap();
        let mid = agv_types::angle::wrap_two_pi((6.2 + 0.1 + std::f64::consts::TAU) / 2.0);
        assert!((p.heading_rad - mid).abs() < 1e-12);
        assert!(pose_at(&truth, 101).is_none());
        assert_eq!(pose_at(&truth, 100).unwrap().heading_rad, 0.1);
        assert!(is_stationary(&[s(0, 0.0), s(0, 0.0)]));
        assert!(!is_stationary(&truth));
    }
}
