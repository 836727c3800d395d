//! Boards in the vehicle's way: a queue whose path would take the vehicle
//! body into a correction board is refused before it runs (the rig would
//! hit the board; §6.7's validation is about the queue alone, this is about
//! the queue in its environment).
//!
//! The path of every moving command is sampled every centimetre
//! ([`agv_types::geometry::PathSegment::point_at`], §5.7); a board
//! obstructs it where the board face comes within `w/2` of the reference
//! point's track (the vehicle's half width, §4.2). Invariant: pure and
//! total; a non-finite board or path yields no obstruction rather than a
//! panic (board maps and queues are validated on load).

use agv_types::BoardMap;
use agv_types::config::Geometry;
use serde::{Deserialize, Serialize};

use crate::queue::PreparedQueue;

/// Sampling step along the path.
const STEP_M: f64 = 0.01;

/// A board the vehicle would run into.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstruction {
    /// 0-based command index and its line in the queue text.
    pub command_index: usize,
    pub line: Option<usize>,
    pub board_name: String,
    /// First point of the reference point's track within `w/2` of the board.
    pub at_x_m: f64,
    pub at_y_m: f64,
    /// Distance from that point to the board face.
    pub distance_m: f64,
}

impl std::fmt::Display for Obstruction {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let line = self.line.map_or(String::new(), |l| format!(" (line {l})"));
        write!(
            f,
            "board `{}` lies across the path of command {}{line}: at ({:.3}, {:.3}) the vehicle's \
             centre passes {:.3} m from it, inside half the vehicle width",
            self.board_name,
            self.command_index + 1,
            self.at_x_m,
            self.at_y_m,
            self.distance_m
        )
    }
}

/// Distance from point `p` to the segment `a`–`b`.
fn point_segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

/// Every (command, board) pair where the board obstructs the path; the
/// first point of each.
pub fn obstructions(
    queue: &PreparedQueue,
    boards: &BoardMap,
    geometry: &Geometry,
) -> Vec<Obstruction> {
    let half_width_m = 0.5 * geometry.width_m;
    let mut found = Vec::new();
    for cmd in &queue.commands {
        let Some(path) = cmd.path() else { continue };
        let length_m = cmd.length_m();
        if !(length_m.is_finite() && length_m >= 0.0) {
            continue;
        }
        let steps = (length_m / STEP_M).ceil().min(1e7) as usize;
        for board in &boards.boards {
            let (a, b) = ((board.start_x_m, board.start_y_m), board.end_point_m());
            let hit = (0..=steps).find_map(|k| {
                let p = path.point_at((k as f64 * STEP_M).min(length_m));
                let d = point_segment_distance((p.x_m, p.y_m), a, b);
                (d < half_width_m).then_some((p, d))
            });
            if let Some((p, d)) = hit {
                found.push(Obstruction {
                    command_index: cmd.index,
                    line: cmd.line,
                    board_name: board.name.clone(),
                    at_x_m: p.x_m,
                    at_y_m: p.y_m,
                    distance_m: d,
                });
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::command::parse_queue;
    use agv_types::{Board, Pose, VehicleConfig};

    fn prepared(text: &str) -> PreparedQueue {
        let q = parse_queue(text, "q").unwrap();
        crate::queue::validate(&q, Pose::new(0.0, 0.0, 0.0), &VehicleConfig::default()).unwrap()
    }

    fn board(x: f64, y: f64, heading_deg: f64, length_m: f64) -> Board {
        Board {
            name: "b".into(),
            start_x_m: x,
            start_y_m: y,
            heading_rad: heading_deg.to_radians(),
            length_m,
            notch_centres_m: vec![],
            notch_length_m: 0.1,
            notch_depth_m: 0.04,
        }
    }

    #[test]
    fn boards_across_or_on_the_path_obstruct_it_beside_it_do_not() {
        let q = prepared("LF,F,0.2,0.0,5.0,0.0\nST,0\n");
        let g = VehicleConfig::default().geometry;
        let across = BoardMap { boards: vec![board(2.0, -1.0, 90.0, 2.0)] };
        let o = obstructions(&q, &across, &g);
        assert_eq!(o.len(), 1);
        assert!((o[0].at_x_m - (2.0 - 0.4)).abs() < 0.011, "{:?}", o[0]);
        assert!(o[0].to_string().contains("across the path of command 1 (line 1)"));
        let on = BoardMap { boards: vec![board(1.0, 0.0, 0.0, 3.0)] };
        assert_eq!(obstructions(&q, &on, &g).len(), 1);
        let beside = BoardMap { boards: vec![board(0.0, -0.85, 0.0, 5.0)] };
        assert!(obstructions(&q, &beside, &g).is_empty());
    }

    #[test]
    fn curves_are_checked_along_their_arc() {
        // §8.10.3's curve: centre (2, 0.9), r = 0.9. A board through the arc's
        // midpoint obstructs it; one at the centre does not.
        let q = prepared("LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,0.9,90.0,2.9,0.9\nST,0\n");
        let g = VehicleConfig::default().geometry;
        let mid = (2.0 + 0.9 * 45f64.to_radians().sin(), 0.9 - 0.9 * 45f64.to_radians().cos());
        let on_arc = BoardMap { boards: vec![board(mid.0 - 0.05, mid.1 + 0.05, -45.0, 0.14)] };
        let o = obstructions(&q, &on_arc, &g);
        assert_eq!(o.iter().map(|o| o.command_index).collect::<Vec<_>>(), vec![1]);
        let at_centre = BoardMap { boards: vec![board(1.95, 0.9, 0.0, 0.1)] };
        assert!(obstructions(&q, &at_centre, &g).is_empty());
    }
}
