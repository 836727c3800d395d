//! AGV commands (thesis §5.2, §6.2, §6.7) and their text format ([`text`]).
//!
//! The four command types and their parameters as the thesis prints them:
//!
//! ```text
//! WF,F,L,0.2,2.0,0.0,100      wall follow: dir, side, speed m/s, end X, end Y, y_lw cm
//! CF,F,0.1,1.0,90.0,3.0,1.0   curve follow: dir, speed m/s, radius m, angle deg, end X, end Y
//! LF,F,0.2,90.0,3.0,3.0       line follow: dir, speed m/s, heading deg, end X, end Y
//! LF,F,0.2,0.0,5.0,0.0,20     ... with the optional distance offset in cm (7.3.1)
//! ST,0                        stop: wait s
//! ```
//!
//! Angles are stored in radians; the text format converts. A positive
//! curve radius is a right turn (θ increasing), see the crate docs: from
//! (2, 0) on heading 0, `CF,F,0.1,0.9,90.0,2.9,0.9` ends at (2.9, 0.9).
//!
//! Invariant: a `Command` is what was written; it is not validated here
//! (the guidance core's `queue::validate` checks limits and the
//! congruity of consecutive commands, thesis §6.7).

pub mod text;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::sensor::Side;

pub use text::{
    ParseIssue, Queue, QueueEntry, QueueError, format_command, format_queue, parse_command,
    parse_queue,
};

/// Direction of travel, `d_n` in eqs. 5.17–5.19 (+1 forward, −1 reverse).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Forward,
    Reverse,
}

impl Direction {
    /// `d_n`: +1 forward, −1 reverse.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Forward => 1.0,
            Direction::Reverse => -1.0,
        }
    }
}

/// One command of the queue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Command {
    /// WF: follow a wall or correction board using ultrasonic feedback.
    /// The demand heading is not printed: it is the direction from the
    /// start (the previous command's end) to the end point.
    WallFollow {
        direction: Direction,
        side: Side,
        speed_m_s: f64,
        end_x_m: f64,
        end_y_m: f64,
        /// `y_lw`, the separation of the path from the board, printed in
        /// centimetres. Signed as the sixth entry of the command queue
        /// array (§6.10): positive when the board is on the vehicle's left
        /// (the path lies to the right of the board), negative on the
        /// right. The thesis' only example, `WF,F,L,…,100`, is a left board.
        y_lw_m: f64,
    },
    /// LF: follow a straight line on a global heading using odometry.
    LineFollow {
        direction: Direction,
        speed_m_s: f64,
        /// Demand heading θ₀ of the vehicle (the direction it faces).
        heading_rad: f64,
        end_x_m: f64,
        end_y_m: f64,
        /// Optional "distance offset" (figure 6.2, column 9), printed in
        /// centimetres as a seventh field: the demand path is displaced by
        /// this much to the right (local +y) of the line, which is how §7.3.1
        /// applies a 20 cm step disturbance (`LF,F,0.2,0.0,5.0,0.0,20`, after
        /// which the vehicle turns right first, figure 7.3d). `None` when
        /// the field is not printed (same as zero).
        offset_m: Option<f64>,
    },
    /// CF: follow a curve of constant radius through an angle.
    CurveFollow {
        direction: Direction,
        speed_m_s: f64,
        /// Signed: positive is a right turn.
        radius_m: f64,
        /// Angle turned through, positive.
        angle_rad: f64,
        /// Terminating point `(X, Y)`. Strictly redundant (§6.2, §6.7): it
        /// follows from the start, radius and angle; `None` when omitted
        /// from the text, to be derived by validation.
        end_xy_m: Option<(f64, f64)>,
    },
    /// ST: stop and wait.
    Stop { wait_s: f64 },
}

impl Command {
    /// The two-letter abbreviation of the thesis (§5.2).
    pub fn mnemonic(&self) -> &'static str {
        match self {
            Command::WallFollow { .. } => "WF",
            Command::LineFollow { .. } => "LF",
            Command::CurveFollow { .. } => "CF",
            Command::Stop { .. } => "ST",
        }
    }

    /// Direction of travel; `None` for a stop.
    pub fn direction(&self) -> Option<Direction> {
        match self {
            Command::WallFollow { direction, .. }
            | Command::LineFollow { direction, .. }
            | Command::CurveFollow { direction, .. } => Some(*direction),
            Command::Stop { .. } => None,
        }
    }

    /// Demand speed (zero for a stop).
    pub fn speed_m_s(&self) -> f64 {
        match self {
            Command::WallFollow { speed_m_s, .. }
            | Command::LineFollow { speed_m_s, .. }
            | Command::CurveFollow { speed_m_s, .. } => *speed_m_s,
            Command::Stop { .. } => 0.0,
        }
    }

    pub fn is_stop(&self) -> bool {
        matches!(self, Command::Stop { .. })
    }
}

impl std::fmt::Display for Command {
    /// The thesis' printed form, e.g. `LF,F,0.2,90.0,3.0,3.0`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&format_command(self))
    }
}
