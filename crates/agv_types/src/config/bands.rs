//! Odometric error-band constants (thesis §4.4.2).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

/// Which band-expansion rule to run (`agv_guidance::bands`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BandRule {
    /// The thesis' heuristic of §4.4.2 (with documented sign care in
    /// reverse). The default, so that rig logs replay faithfully. It does
    /// not always contain the truth (see `agv_guidance::bands`).
    #[default]
    Thesis,
    /// An interval-arithmetic enclosure of every reachable pose, for which
    /// the claim of §4.4.3 provably holds; somewhat wider than `Thesis`.
    Sound,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct BandConfig {
    /// α ≥ 1: upper factor on measured wheel travel (§4.4.2: 1.01).
    pub alpha: f64,
    /// β ≤ 1: lower factor on measured wheel travel (§4.4.2: 0.99).
    pub beta: f64,
    pub rule: BandRule,
    /// Band half-width at which the vehicle is lost (§4.4.2: ±0.5 m, half
    /// the 1 m notch spacing).
    pub lost_half_width_m: f64,
    /// Widen every coordinate a correction sets by the encoders'
    /// quantisation (`agv_guidance::bands::quantisation_margin`): the
    /// counts since a correction miss up to one count per wheel, which
    /// §4.4.2's α/β factors on the counted travel do not cover (one count
    /// of difference is 0.5° of heading, §7.3.2).
    pub count_quantisation: bool,
}

impl Default for BandConfig {
    fn default() -> Self {
        Self {
            alpha: 1.01,
            beta: 0.99,
            rule: BandRule::Thesis,
            lost_half_width_m: 0.5,
            count_quantisation: true,
        }
    }
}

impl Validate for BandConfig {
    fn validate(&self, i: &mut Issues) {
        i.in_range("alpha", self.alpha, 1.0, 2.0);
        i.in_range("beta", self.beta, 0.0, 1.0);
        i.positive("lost_half_width_m", self.lost_half_width_m);
    }
}
