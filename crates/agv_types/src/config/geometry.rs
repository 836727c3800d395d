//! Vehicle geometry and odometric constants (thesis §3.2, §4.4.1, §5.6, §7.3.2,
//! figure 3.1a).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Geometry {
    /// Encoder pulses per drive-wheel revolution (§3.2: one hundred).
    pub counts_per_rev: u32,
    /// `k_dr`, wheel travel per encoder count (§4.4.1: ±1 count = ±6.31 mm;
    /// eq. 5.3: k_dr = π d_wheel / 100).
    pub metres_per_count: f64,
    /// `W_b`, effective wheelbase. §7.3.2: one count of difference turns
    /// the heading by 0.5° (0.00872 rad), so W_b = 6.31 mm / 0.00872.
    pub wheelbase_m: f64,
    /// `s_r`, distance of the rear corner sensors *behind* the reference
    /// point (the drive axle centre): §6.9 gives 10 cm; eqs. 4.1 and 4.2 put
    /// the rear and front sensors on opposite sides of it (baseline
    /// `s_r + s_f`).
    pub rear_sensor_offset_m: f64,
    /// `s_f`, front sensor ahead of the reference point. Not printed in
    /// the thesis; 0.80 m is our documented choice (figure 3.1a scale).
    pub front_sensor_offset_m: f64,
    /// `w`, vehicle width, i.e. the lateral spacing of the left and right
    /// sensors (eq. 4.2). Not printed; 0.80 m is our documented choice.
    pub width_m: f64,
    /// Width of the hardware encoder counters; the cumulative values in a
    /// log wrap at 2^bits.
    pub counter_bits: u32,
}

impl Default for Geometry {
    fn default() -> Self {
        Self {
            counts_per_rev: 100,
            metres_per_count: 0.00631,
            wheelbase_m: 0.00631 / 0.00872,
            rear_sensor_offset_m: 0.10,
            front_sensor_offset_m: 0.80,
            width_m: 0.80,
            counter_bits: 16,
        }
    }
}

impl Geometry {
    /// Wheel diameter implied by `k_dr` (§5.3).
    pub fn wheel_diameter_m(&self) -> f64 {
        self.metres_per_count * f64::from(self.counts_per_rev) / std::f64::consts::PI
    }

    /// `s_r + s_f`, the sensor baseline of equation 4.1.
    pub fn sensor_baseline_m(&self) -> f64 {
        self.rear_sensor_offset_m + self.front_sensor_offset_m
    }
}

impl Validate for Geometry {
    fn validate(&self, i: &mut Issues) {
        if self.counts_per_rev == 0 {
            i.push("counts_per_rev", "must be greater than zero");
        }
        i.positive("metres_per_count", self.metres_per_count);
        i.positive("wheelbase_m", self.wheelbase_m);
        i.non_negative("rear_sensor_offset_m", self.rear_sensor_offset_m);
        i.positive("front_sensor_offset_m", self.front_sensor_offset_m);
        i.positive("width_m", self.width_m);
        if !(8..=32).contains(&self.counter_bits) {
            i.push("counter_bits", format!("must lie in 8..=32, got {}", self.counter_bits));
        }
        if self.metres_per_count.is_finite() && self.metres_per_count > 0.1 {
            i.push("metres_per_count", "is over 10 cm per count: is the unit mm?");
        }
    }
}
