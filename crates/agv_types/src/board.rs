//! Correction boards (thesis 4.2, 6.9): straight boards 2–5 m long with
//! 10 cm × 4 cm notches, by default every metre.

use serde::{Deserialize, Serialize};

/// One correction board. Its reflecting face is the segment from
/// `(start_x_m, start_y_m)` along `heading_rad` for `length_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Board {
    pub name: String,
    pub start_x_m: f64,
    pub start_y_m: f64,
    pub heading_rad: f64,
    pub length_m: f64,
    /// Distances of notch centres from the board start, along the board.
    pub notch_centres_m: Vec<f64>,
    /// Notch length along the board (4.2: 10 cm).
    pub notch_length_m: f64,
    /// Notch depth (4.2: 4 cm).
    pub notch_depth_m: f64,
}

/// The environment's correction boards.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BoardMap {
    pub boards: Vec<Board>,
}
