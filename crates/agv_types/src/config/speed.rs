//! Base speed control (thesis §6.10.1, §6.13, §6.17).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SpeedConfig {
    /// `r_0`, nominal acceleration, also used for the ramp-down distance
    /// x_r (eq. 6.6). Entered per run on the rig, value not printed; 0.1 m/s²
    /// is our choice (it reaches 0.2 m/s within the 0.5 m run-up of §7.3.1).
    pub ramp_m_s2: f64,
    /// Lower and upper limits of the dynamic deceleration `r_d` (eq. 6.7,
    /// figure 6.10; values not printed, our choice).
    pub min_decel_m_s2: f64,
    pub max_decel_m_s2: f64,
    /// Obstacle flag when the front sensor reads below this (§6.17: 50 cm).
    pub obstacle_stop_m: f64,
    /// Where the obstacle stop aims to halt, short of the obstacle (§6.17:
    /// "approximately 10 cm from the obstacle").
    pub obstacle_standoff_m: f64,
    /// The obstacle flag clears this long after the obstacle has gone
    /// (§6.17: one second).
    pub obstacle_clear_s: f64,
}

impl Default for SpeedConfig {
    fn default() -> Self {
        Self {
            ramp_m_s2: 0.1,
            min_decel_m_s2: 0.02,
            max_decel_m_s2: 0.5,
            obstacle_stop_m: 0.5,
            obstacle_standoff_m: 0.10,
            obstacle_clear_s: 1.0,
        }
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
        i.non_negative("obstacle_standoff_m", self.obstacle_standoff_m);
        if self.obstacle_standoff_m >= self.obstacle_stop_m {
            i.push("obstacle_standoff_m", "must be less than obstacle_stop_m");
        }
        i.non_negative("obstacle_clear_s", self.obstacle_clear_s);
    }
}
