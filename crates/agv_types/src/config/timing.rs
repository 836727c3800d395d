//! Control and sonar timing (thesis §3.4.1, §4.4.1, §6.2).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Timing {
    /// `T_s`, the control (odometry) interval (§4.4.1: 100 ms).
    pub control_interval_s: f64,
    /// Sonar transmit interval (§3.4.1: typically 10 ms).
    pub sonar_interval_s: f64,
    /// Sonar timer frequency (0.8 MHz).
    pub sonar_timer_hz: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Self { control_interval_s: 0.1, sonar_interval_s: 0.01, sonar_timer_hz: 800_000.0 }
    }
}

impl Timing {
    pub fn control_interval_ns(&self) -> u64 {
        (self.control_interval_s * 1e9).round() as u64
    }
}

impl Validate for Timing {
    fn validate(&self, i: &mut Issues) {
        i.in_range("control_interval_s", self.control_interval_s, 1e-3, 10.0);
        i.in_range("sonar_interval_s", self.sonar_interval_s, 1e-4, 1.0);
        i.positive("sonar_timer_hz", self.sonar_timer_hz);
    }
}
