//! Position correction settings (thesis 4.3, 6.12, 8.8, 8.9).

use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CorrectionConfig {
    /// Make position corrections at all (off reproduces the uncorrected
    /// runs of 8.10.1).
    pub enabled: bool,
    /// Offset-compensation iteration limit (8.8: 5).
    pub max_offset_iterations: u32,
    /// Offset-compensation convergence in θ' (8.8: 0.1°).
    pub offset_convergence_rad: f64,
    /// A correction larger than this means the vehicle is lost (1 m).
    pub max_correction_m: f64,
}

impl Default for CorrectionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            max_offset_iterations: 5,
            offset_convergence_rad: 0.1f64.to_radians(),
            max_correction_m: 1.0,
        }
    }
}

impl Validate for CorrectionConfig {
    fn validate(&self, i: &mut Issues) {
        if self.max_offset_iterations == 0 {
            i.push("max_offset_iterations", "must be at least 1");
        }
        i.positive("offset_convergence_rad", self.offset_convergence_rad);
        i.positive("max_correction_m", self.max_correction_m);
    }
}
