//! Vehicle geometry and odometric constants (thesis §3.2, §4.4.1, §5.6, §7.3.2,
//! figure 3.1a).
//!
//! # Odometric calibration (Borenstein & Feng 1996)
//!
//! The two systematic odometric errors of a differential drive are
//! expressed as factors on the nominal constants, so that a calibration
//! has somewhere to go and the thesis values stay the defaults:
//!
//! * `diameter_ratio` `E_d = D_right / D_left`. The mean distance per
//!   count `metres_per_count` (`k`) is kept: the left wheel travels
//!   `k · 2/(E_d + 1)` per count, the right `k · 2E_d/(E_d + 1)`
//!   ([`Geometry::left_metres_per_count`], [`Geometry::right_metres_per_count`]);
//! * `wheelbase_scale` `E_b`: the effective wheelbase is `W_b · E_b`
//!   ([`Geometry::effective_wheelbase_m`]).
//!
//! Invariant: with the defaults `E_d = E_b = 1` the three methods return
//! `metres_per_count` and `wheelbase_m` bit for bit (`k·2/2 = k` and
//! `W·1 = W` are exact in IEEE arithmetic), so every consumer that uses
//! them computes what it computed before the factors existed, and old logs
//! and configuration files (which lack the keys) load with the defaults.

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
    /// `E_d = D_right / D_left`, Borenstein & Feng's (1996) wheel-diameter
    /// ratio; the mean distance per count stays `metres_per_count`
    /// (default 1: the thesis' equal wheels).
    pub diameter_ratio: f64,
    /// `E_b`, true effective wheelbase over `wheelbase_m` (Borenstein &
    /// Feng 1996; default 1).
    pub wheelbase_scale: f64,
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
            diameter_ratio: 1.0,
            wheelbase_scale: 1.0,
        }
    }
}

impl Geometry {
    /// Wheel diameter implied by `k_dr` (§5.3).
    pub fn wheel_diameter_m(&self) -> f64 {
        self.metres_per_count * f64::from(self.counts_per_rev) / std::f64::consts::PI
    }

    /// Travel of the left wheel per encoder count, `k · 2/(E_d + 1)` (eq.
    /// 5.2 with the calibrated diameter; `k` exactly when `E_d = 1`).
    pub fn left_metres_per_count(&self) -> f64 {
        self.metres_per_count * 2.0 / (self.diameter_ratio + 1.0)
    }

    /// Travel of the right wheel per encoder count, `k · 2E_d/(E_d + 1)`
    /// (`k` exactly when `E_d = 1`).
    pub fn right_metres_per_count(&self) -> f64 {
        self.metres_per_count * 2.0 * self.diameter_ratio / (self.diameter_ratio + 1.0)
    }

    /// The wheelbase the kinematics use, `W_b · E_b` (eq. 5.4; `W_b`
    /// exactly when `E_b = 1`).
    pub fn effective_wheelbase_m(&self) -> f64 {
        self.wheelbase_m * self.wheelbase_scale
    }

    /// Left wheel diameter implied by [`Geometry::left_metres_per_count`].
    pub fn left_wheel_diameter_m(&self) -> f64 {
        self.left_metres_per_count() * f64::from(self.counts_per_rev) / std::f64::consts::PI
    }

    /// Right wheel diameter implied by [`Geometry::right_metres_per_count`].
    pub fn right_wheel_diameter_m(&self) -> f64 {
        self.right_metres_per_count() * f64::from(self.counts_per_rev) / std::f64::consts::PI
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
        // A calibration factor beyond these is a wrong wheel or a typo, not
        // a systematic error (Borenstein & Feng 1996 measured E_d, E_b
        // within about 1 %).
        i.in_range("diameter_ratio", self.diameter_ratio, 0.8, 1.25);
        i.in_range("wheelbase_scale", self.wheelbase_scale, 0.5, 2.0);
        if self.metres_per_count.is_finite() && self.metres_per_count > 0.1 {
            i.push("metres_per_count", "is over 10 cm per count: is the unit mm?");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::VehicleConfig;

    #[test]
    fn defaults_give_the_nominal_constants_bit_for_bit() {
        for k in [0.00631, 0.1 / 3.0, 1e-5, 0.0123456789] {
            let g =
                Geometry { metres_per_count: k, wheelbase_m: k / 0.00872, ..Geometry::default() };
            assert_eq!(g.left_metres_per_count().to_bits(), k.to_bits());
            assert_eq!(g.right_metres_per_count().to_bits(), k.to_bits());
            assert_eq!(g.effective_wheelbase_m().to_bits(), g.wheelbase_m.to_bits());
            assert_eq!(g.left_wheel_diameter_m().to_bits(), g.wheel_diameter_m().to_bits());
            assert_eq!(g.right_wheel_diameter_m().to_bits(), g.wheel_diameter_m().to_bits());
        }
    }

    #[test]
    fn the_factors_keep_the_mean_and_set_the_ratio() {
        let g = Geometry { diameter_ratio: 1.004, wheelbase_scale: 0.99, ..Geometry::default() };
        let (l, r) = (g.left_metres_per_count(), g.right_metres_per_count());
        assert!((r / l - 1.004).abs() < 1e-15);
        assert!((0.5 * (l + r) - g.metres_per_count).abs() < 1e-18);
        assert!((g.effective_wheelbase_m() - 0.99 * g.wheelbase_m).abs() < 1e-15);
        assert!((g.right_wheel_diameter_m() / g.left_wheel_diameter_m() - 1.004).abs() < 1e-15);
    }

    #[test]
    fn old_files_without_the_keys_load_with_the_defaults() {
        let text = "[geometry]\nmetres_per_count = 0.00631\nwheelbase_m = 0.72\n";
        let cfg = VehicleConfig::from_toml_str(text, "old.toml").unwrap();
        assert_eq!(cfg.geometry.diameter_ratio, 1.0);
        assert_eq!(cfg.geometry.wheelbase_scale, 1.0);
    }

    #[test]
    fn the_factors_round_trip_and_are_range_checked() {
        let mut cfg = VehicleConfig::default();
        cfg.geometry.diameter_ratio = 1.0025;
        cfg.geometry.wheelbase_scale = 1.013;
        let back = VehicleConfig::from_toml_str(&cfg.to_toml_string(), "rt").unwrap();
        assert_eq!(back, cfg);
        for (key, value) in
            [("diameter_ratio", "1.5"), ("diameter_ratio", "nan"), ("wheelbase_scale", "0.0")]
        {
            let text = format!("[geometry]\n{key} = {value}\n");
            let err = VehicleConfig::from_toml_str(&text, "v.toml").unwrap_err().to_string();
            assert!(err.contains(&format!("geometry.{key}")), "{err}");
        }
    }
}
