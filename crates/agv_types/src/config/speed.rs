//! Base speed control (thesis 6.10.1, 6.13, 6.17).

use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedConfig {
    /// `r_0`, standard acceleration / deceleration (6.13).
    pub ramp_m_s2: f64,
    /// Lower and upper limits of the dynamic deceleration `r_d` (6.7).
    pub min_decel_m_s2: f64,
    pub max_decel_m_s2: f64,
    /// Obstacle stop distance of the front sensor (6.17: 0.5 m).
    pub obstacle_stop_m: f64,
}

impl Default for SpeedConfig {
    fn default() -> Self {
        Self { ramp_m_s2: 0.1, min_decel_m_s2: 0.02, max_decel_m_s2: 0.5, obstacle_stop_m: 0.5 }
    }
}

impl Validate for SpeedConfig {
    fn validate(&self, i: &mut Issues) {
        i.positive("ramp_m_s2", self.ramp_m_s2);
        i.positive("min_decel_m_s2", self.min_decel_m_s2);
        i.positive("max_decel_m_s2", self.max_decel_m_s2);
        if self.min_decel_m_s2 > self.max_decel_m_s2 {
            i.push("min_decel_m_s2", "must not exceed max_decel_m_s2");
        }
        i.positive("obstacle_stop_m", self.obstacle_stop_m);
    }
}
