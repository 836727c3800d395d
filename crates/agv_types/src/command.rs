//! AGV commands (thesis 5.2, 6.2, 6.7).
//!
//! The four command types and their parameters as the thesis prints them:
//!
//! ```text
//! WF,F,L,0.2,2.0,0.0,100      wall follow: dir, side, speed m/s, end X, end Y, y_lw cm
//! CF,F,0.1,1.0,90.0,3.0,1.0   curve follow: dir, speed m/s, radius m, angle deg, end X, end Y
//! LF,F,0.2,90.0,3.0,3.0       line follow: dir, speed m/s, heading deg, end X, end Y
//! ST,0                        stop: wait s
//! ```
//!
//! Angles are stored in radians; the text format (module `text`) converts.
//! A positive curve radius is a right turn (θ increasing), see the crate
//! docs.

use serde::{Deserialize, Serialize};

use crate::sensor::Side;

/// Direction of travel, `d_n` in 5.17–5.19 (+1 forward, −1 reverse).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Command {
    /// WF: follow a wall or correction board using ultrasonic feedback.
    WallFollow {
        direction: Direction,
        side: Side,
        speed_m_s: f64,
        end_x_m: f64,
        end_y_m: f64,
        /// Separation of path and board; printed in whole centimetres.
        y_lw_m: f64,
    },
    /// LF: follow a straight line on a global heading using odometry.
    LineFollow {
        direction: Direction,
        speed_m_s: f64,
        heading_rad: f64,
        end_x_m: f64,
        end_y_m: f64,
    },
    /// CF: follow a curve of constant radius through an angle.
    CurveFollow {
        direction: Direction,
        speed_m_s: f64,
        /// Signed: positive is a right turn.
        radius_m: f64,
        /// Angle turned through, positive.
        angle_rad: f64,
        end_x_m: f64,
        end_y_m: f64,
    },
    /// ST: stop and wait.
    Stop { wait_s: f64 },
}
