//! Stepper drives (thesis §3.2, §5.8, equations 5.31–5.32).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct DriveConfig {
    /// Motor steps per motor revolution (Slo-Syn: 200).
    pub steps_per_rev: u32,
    /// Gear ratio motor:wheel numerator and denominator (§3.2: 7:36, i.e.
    /// the wheel turns 7/36 of a motor revolution).
    pub gear_motor_teeth: u32,
    pub gear_wheel_teeth: u32,
    /// Step rate from the latched divisor n: V = clock / n steps/s (eq. 5.32:
    /// 400000 / n).
    pub step_clock_hz: f64,
    /// Largest divisor the 16-bit timer can latch (slowest non-zero speed).
    pub max_divisor: u32,
    /// Maximum vehicle speed (§6.7 sensible limit: 0.5 m/s).
    pub max_speed_m_s: f64,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            steps_per_rev: 200,
            gear_motor_teeth: 7,
            gear_wheel_teeth: 36,
            step_clock_hz: 400_000.0,
            max_divisor: 65_535,
            max_speed_m_s: 0.5,
        }
    }
}

impl Validate for DriveConfig {
    fn validate(&self, i: &mut Issues) {
        if self.steps_per_rev == 0 {
            i.push("steps_per_rev", "must be greater than zero");
        }
        if self.gear_motor_teeth == 0 {
            i.push("gear_motor_teeth", "must be greater than zero");
        }
        if self.gear_wheel_teeth == 0 {
            i.push("gear_wheel_teeth", "must be greater than zero");
        }
        i.positive("step_clock_hz", self.step_clock_hz);
        if self.max_divisor < 2 {
            i.push("max_divisor", "must be at least 2");
        }
        i.in_range("max_speed_m_s", self.max_speed_m_s, 1e-3, 5.0);
    }
}
