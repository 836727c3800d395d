//! Board search (thesis §6.9): match every linear command (LF, WF) of a
//! prepared queue against the correction board map and fill in where a
//! board lies in the command's local frame ([`BoardView`]: `y_lw`, `x0`,
//! `x1` of figure 6.2 and the notch array).
//!
//! A board is observable from a line segment when (§6.9):
//! 1. it is parallel to the segment (within [`BoardSearchParams::
//!    parallel_tolerance_rad`], running either way);
//! 2. the perpendicular separation is within the observable distance,
//!    1.5 m. We add that it must exceed half the sensor spacing `w/2`: a
//!    board between the vehicle's centre line and its sensors cannot be
//!    seen (and would be hit);
//! 3. segment and board overlap along the segment by at least `s_r`
//!    (10 cm, the distance from the reference point to a rear sensor);
//!
//! and, a consequence of needing both sensors for a correction (eq. 4.1), the
//! window of reference-point positions where *both* sensors face the
//! board is not empty.
//!
//! Frame: the segment's local frame of eq. 5.25 (origin at its start, x along
//! the vehicle's demand heading θ₀, y to the right). The rear corner
//! sensors sit `s_r` *behind* the reference point and the front ones `s_f`
//! ahead of it along the vehicle's heading (eqs. 4.1, 4.2: the sensor
//! baseline is `s_r + s_f`), whatever the direction of travel, so with the
//! reference point at local x the sensors are at `x − s_r` and `x + s_f`
//! (θ' ≈ 0). With the segment covering `[a, b]` (`[0, L]` forward,
//! `[−L, 0]` in reverse) and the board `[b₀, b₁]`:
//! * `x0 = max(a, b₀ + s_r)`, `x1 = min(b, b₁ − s_f)`: both sensors see
//!   the board (the overlap "shrunk slightly", §6.9);
//! * observable notches: centres within the segment expanded by the
//!   sensor positions, `[a − s_r, b + s_f]`.
//!
//! When several boards qualify, the one with the longest both-sensor
//! window is kept (the thesis' array row holds one board; it does not say
//! which wins); ties go to the earlier board in the map.
//!
//! A WF command needs its board (its feedback is ultrasonic, §5.2): board
//! search fails when a WF finds none, when the board is on the other side
//! than its `L`/`R`, or when the printed `y_lw` differs from the board's
//! by more than [`BoardSearchParams::wall_follow_y_lw_tolerance_m`].

use std::f64::consts::PI;
use std::fmt;

use agv_types::angle::angle_diff;
use agv_types::config::Geometry;
use agv_types::frame::LocalFrame;
use agv_types::{Board, BoardMap, Command, Direction, Pose, Side};
use serde::{Deserialize, Serialize};

use crate::queue::{BoardView, PreparedQueue, SegmentGeometry};

/// Tolerances of board search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoardSearchParams {
    /// Largest angle between a board and a segment still "parallel"
    /// (our choice: 0.5°, the validation's heading tolerance).
    pub parallel_tolerance_rad: f64,
    /// Observable perpendicular separation (§6.9: 1.5 m).
    pub max_separation_m: f64,
    /// Agreement of a WF's printed `y_lw` (whole cm) with its board.
    pub wall_follow_y_lw_tolerance_m: f64,
}

impl Default for BoardSearchParams {
    fn default() -> Self {
        Self {
            parallel_tolerance_rad: 0.5f64.to_radians(),
            max_separation_m: 1.5,
            wall_follow_y_lw_tolerance_m: 0.01,
        }
    }
}

/// Which commands found a board.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct BoardSearchReport {
    /// `(command index, board index)` for every command that can correct.
    pub matches: Vec<(usize, usize)>,
}

/// A WF command whose board is missing or disagrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoardSearchIssue {
    pub index: usize,
    pub line: Option<usize>,
    pub text: String,
    pub problem: String,
}

impl fmt::Display for BoardSearchIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "command {}", self.index + 1)?;
        if let Some(line) = self.line {
            write!(f, " (line {line})")?;
        }
        write!(f, " `{}`: {}", self.text, self.problem)
    }
}

/// Board search failed; the queue is left unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: board search failed:{}", list(.issues))]
pub struct BoardSearchError {
    pub source_name: String,
    pub issues: Vec<BoardSearchIssue>,
}

fn list(issues: &[BoardSearchIssue]) -> String {
    issues.iter().map(|i| format!("\n  {i}")).collect()
}

/// Board search with the default tolerances (§6.9). Replaces the board
/// information of every row; on error the queue is unchanged.
pub fn board_search(
    queue: &mut PreparedQueue,
    boards: &BoardMap,
    geometry: &Geometry,
) -> Result<BoardSearchReport, BoardSearchError> {
    board_search_with(queue, boards, geometry, &BoardSearchParams::default())
}

/// [`board_search`] with explicit tolerances.
pub fn board_search_with(
    queue: &mut PreparedQueue,
    boards: &BoardMap,
    geometry: &Geometry,
    params: &BoardSearchParams,
) -> Result<BoardSearchReport, BoardSearchError> {
    let mut found: Vec<Option<BoardView>> = Vec::with_capacity(queue.commands.len());
    let mut issues = Vec::new();
    for row in &queue.commands {
        let view = match row.geometry {
            Some(SegmentGeometry::Line { start_x_m, start_y_m, heading_rad, length_m }) => {
                let start = Pose::new(start_x_m, start_y_m, heading_rad);
                best_view(start, length_m, row.direction, boards, geometry, params)
            }
            _ => None,
        };
        if let Command::WallFollow { side, y_lw_m, .. } = &row.command {
            let problem = match &view {
                None => Some("no correction board to follow".to_string()),
                Some(v) if v.side != *side => Some(format!(
                    "board `{}` is on the {:?}, the command uses the {side:?} sensors",
                    v.board_name, v.side
                )),
                Some(v) if (v.y_lw_m - y_lw_m).abs() > params.wall_follow_y_lw_tolerance_m => {
                    Some(format!(
                        "printed y_lw {:.1} cm but board `{}` gives {:.1} cm",
                        y_lw_m * 100.0,
                        v.board_name,
                        v.y_lw_m * 100.0
                    ))
                }
                Some(_) => None,
            };
            if let Some(problem) = problem {
                issues.push(BoardSearchIssue {
                    index: row.index,
                    line: row.line,
                    text: row.text(),
                    problem,
                });
            }
        }
        found.push(view);
    }
    if !issues.is_empty() {
        return Err(BoardSearchError { source_name: queue.source_name.clone(), issues });
    }
    let mut report = BoardSearchReport::default();
    for (row, view) in queue.commands.iter_mut().zip(found) {
        if let Some(v) = &view {
            report.matches.push((row.index, v.board_index));
        }
        row.board = view;
    }
    Ok(report)
}

/// The board with the longest both-sensor window, if any is observable.
fn best_view(
    start: Pose,
    length_m: f64,
    direction: Direction,
    boards: &BoardMap,
    geometry: &Geometry,
    params: &BoardSearchParams,
) -> Option<BoardView> {
    let mut best: Option<BoardView> = None;
    for (index, board) in boards.boards.iter().enumerate() {
        if let Some(v) = observe(start, length_m, direction, index, board, geometry, params) {
            let longer = best.as_ref().is_none_or(|b| v.x1_m - v.x0_m > b.x1_m - b.x0_m);
            if longer {
                best = Some(v);
            }
        }
    }
    best
}

/// Where `board` lies in the frame of the line segment starting at
/// `start` (its heading θ₀) of `length_m`, travelled in `direction`;
/// `None` if it is not observable (module docs). `board_index` is copied
/// into the view.
pub fn observe(
    start: Pose,
    length_m: f64,
    direction: Direction,
    board_index: usize,
    board: &Board,
    geometry: &Geometry,
    params: &BoardSearchParams,
) -> Option<BoardView> {
    let finite = start.is_finite()
        && length_m.is_finite()
        && board.start_x_m.is_finite()
        && board.start_y_m.is_finite()
        && board.heading_rad.is_finite()
        && board.length_m.is_finite();
    if !finite {
        return None;
    }
    // (1) parallel, either way round.
    let skew = angle_diff(board.heading_rad, start.heading_rad).abs();
    if skew.min(PI - skew) > params.parallel_tolerance_rad {
        return None;
    }
    let frame =
        LocalFrame { origin_x_m: start.x_m, origin_y_m: start.y_m, heading_rad: start.heading_rad };
    let local = |(x, y): (f64, f64)| frame.to_local(Pose::new(x, y, start.heading_rad));
    let b_start = local((board.start_x_m, board.start_y_m));
    let b_end = local(board.end_point_m());
    // (2) separation: y_lw is minus the board's local y (+ = board on the left).
    let y_lw_m = -0.5 * (b_start.y_m + b_end.y_m);
    if y_lw_m.abs() > params.max_separation_m || y_lw_m.abs() <= geometry.width_m / 2.0 {
        return None;
    }
    // (3) overlap along the segment of at least s_r.
    let (seg_lo, seg_hi) = match direction {
        Direction::Forward => (0.0, length_m),
        Direction::Reverse => (-length_m, 0.0),
    };
    let (b_lo, b_hi) = (b_start.x_m.min(b_end.x_m), b_start.x_m.max(b_end.x_m));
    let overlap_m = seg_hi.min(b_hi) - seg_lo.max(b_lo);
    let s_r = geometry.rear_sensor_offset_m;
    let s_f = geometry.front_sensor_offset_m;
    if overlap_m < s_r {
        return None;
    }
    // Both sensors on the board.
    let x0_m = seg_lo.max(b_lo + s_r);
    let x1_m = seg_hi.min(b_hi - s_f);
    if x1_m <= x0_m {
        return None;
    }
    // Notches within the segment expanded by the sensor positions.
    let (w_lo, w_hi) = (seg_lo - s_r, seg_hi + s_f);
    let mut notch_x_m: Vec<f64> = board
        .notch_centres_m
        .iter()
        .map(|&c| local(board.point_at_m(c)).x_m)
        .filter(|x| (w_lo..=w_hi).contains(x))
        .collect();
    notch_x_m.sort_by(f64::total_cmp);
    Some(BoardView {
        board_index,
        board_name: board.name.clone(),
        side: if y_lw_m > 0.0 { Side::Left } else { Side::Right },
        y_lw_m,
        x0_m,
        x1_m,
        notch_x_m,
    })
}
