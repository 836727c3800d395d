//! Ultrasonic ranging and data processing settings (thesis 3.4.1, 4.4,
//! 8.1–8.6).

use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SonarConfig {
    /// Ambient temperature for the speed of sound (4.4).
    pub temperature_c: f64,
    /// Recursive filter constant α (8.1, 8.2: 0.2).
    pub filter_alpha: f64,
    /// A reading further than this from the filtered value is suspect
    /// (8.3: 3 cm).
    pub spike_threshold_m: f64,
    /// Readings below this are ignored (8.3: 10 cm).
    pub min_range_m: f64,
    /// A fitted line whose largest residual exceeds this is a bad fit
    /// (8.5: 1 cm).
    pub max_residual_m: f64,
}

impl Default for SonarConfig {
    fn default() -> Self {
        Self {
            temperature_c: 16.0,
            filter_alpha: 0.2,
            spike_threshold_m: 0.03,
            min_range_m: 0.10,
            max_residual_m: 0.01,
        }
    }
}

impl Validate for SonarConfig {
    fn validate(&self, i: &mut Issues) {
        i.in_range("temperature_c", self.temperature_c, -40.0, 60.0);
        i.in_range("filter_alpha", self.filter_alpha, 1e-6, 1.0);
        i.positive("spike_threshold_m", self.spike_threshold_m);
        i.non_negative("min_range_m", self.min_range_m);
        i.positive("max_residual_m", self.max_residual_m);
    }
}
