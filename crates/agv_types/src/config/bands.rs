//! Odometric error-band constants (thesis 4.4.2).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

/// Which band-expansion rule to run (`agv_guidance::bands`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BandRule {
    /// The thesis' heuristic of 4.4.2 (with documented sign care in
    /// reverse). The default, so that rig logs replay faithfully. It does
    /// not always contain the truth (see `agv_guidance::bands`).
    #[default]
    Thesis,
    /// An interval-arithmetic enclosure of every reachable pose, for which
    /// the claim of 4.4.3 provably holds; somewhat wider than `Thesis`.
    Sound,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BandConfig {
    /// α ≥ 1: upper factor on measured wheel travel (4.4.2: 1.01).
    pub alpha: f64,
    /// β ≤ 1: lower factor on measured wheel travel (4.4.2: 0.99).
    pub beta: f64,
    pub rule: BandRule,
    /// Band half-width at which the vehicle is lost (4.4.2: ±0.5 m, half
    /// the 1 m notch spacing).
    pub lost_half_width_m: f64,
}

impl Default for BandConfig {
    fn default() -> Self {
        Self { alpha: 1.01, beta: 0.99, rule: BandRule::Thesis, lost_half_width_m: 0.5 }
    }
}

impl Validate for BandConfig {
    fn validate(&self, i: &mut Issues) {
        i.in_range("alpha", self.alpha, 1.0, 2.0);
        i.in_range("beta", self.beta, 0.0, 1.0);
        i.positive("lost_half_width_m", self.lost_half_width_m);
    }
}
