//! Ultrasonic sensor identities (thesis §3.2, figure 3.1a): one transducer
//! pair at each corner for position measurement and one at the front for
//! obstacles.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Which side of the vehicle a sensor looks out of (or a WF command uses).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// How a board on this side's range follows the local `y` (to the
    /// right, crate docs): +1 on the left, where the range grows with `y`,
    /// −1 on the right. Also the sign that turns the path-frame θ' into
    /// the board-relative angle.
    pub fn range_sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
}

/// One ultrasonic sensor.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SensorId {
    RearLeft,
    FrontLeft,
    RearRight,
    FrontRight,
    /// The forward-looking obstacle sensor (§6.17).
    Obstacle,
}

impl SensorId {
    pub const ALL: [SensorId; 5] = [
        SensorId::RearLeft,
        SensorId::FrontLeft,
        SensorId::RearRight,
        SensorId::FrontRight,
        SensorId::Obstacle,
    ];

    /// The side a corner sensor looks out of; `None` for the obstacle sensor.
    pub fn side(self) -> Option<Side> {
        match self {
            SensorId::RearLeft | SensorId::FrontLeft => Some(Side::Left),
            SensorId::RearRight | SensorId::FrontRight => Some(Side::Right),
            SensorId::Obstacle => None,
        }
    }

    /// True for the two front corner sensors.
    pub fn is_front_corner(self) -> bool {
        matches!(self, SensorId::FrontLeft | SensorId::FrontRight)
    }

    /// The rear and front corner sensors of one side, in that order.
    pub fn pair(side: Side) -> (SensorId, SensorId) {
        match side {
            Side::Left => (SensorId::RearLeft, SensorId::FrontLeft),
            Side::Right => (SensorId::RearRight, SensorId::FrontRight),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            SensorId::RearLeft => "rear_left",
            SensorId::FrontLeft => "front_left",
            SensorId::RearRight => "rear_right",
            SensorId::FrontRight => "front_right",
            SensorId::Obstacle => "obstacle",
        }
    }
}
