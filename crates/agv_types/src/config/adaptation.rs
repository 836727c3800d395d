//! On-line estimation of the odometric calibration factors (issue 11):
//! the thesis' bands are a guess at the odometric error and its
//! corrections measure it (§9.3 proposes using them). Off by default, so
//! rig logs replay as they ran.

use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct AdaptationConfig {
    /// Estimate `geometry.diameter_ratio` (E_d) and `geometry.wheelbase_scale`
    /// (E_b) from the headings the lateral corrections measure and use the
    /// estimates in odometry (`agv_guidance::guidance::adapt`).
    pub enabled: bool,
    /// Prior σ of both factors about their configured values.
    pub prior_sigma: f64,
    /// Random walk of both factors, σ per √m of travel, so that a change
    /// (a load, a tyre) is tracked rather than averaged away.
    pub walk_per_sqrt_m: f64,
    /// The estimates stay within this of the configured values.
    pub max_change: f64,
    /// Travel between the two heading measurements of one update (m).
    pub min_travel_m: f64,
    /// Added in quadrature to the σ of a correction's heading (the §8.9
    /// interval's half-width / 1.96): the odometric random heading error
    /// and what the measurement model leaves out.
    pub heading_sigma_floor_rad: f64,
    /// Also set the band constants on line (issue 11, §9.3): `α = 1 + ε`,
    /// `β = 1 − ε` with `ε = band_sigmas × σ` of the wheels' scale that the
    /// estimates leave uncertain (`σ_Ed / 2` on each wheel, and `σ_Eb`
    /// times the step's share of turning), never below `band_floor` and
    /// never beyond the configured `bands.alpha`/`bands.beta`.
    pub bands: bool,
    pub band_sigmas: f64,
    pub band_floor: f64,
}

impl Default for AdaptationConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            prior_sigma: 0.005,
            walk_per_sqrt_m: 0.0005,
            max_change: 0.03,
            min_travel_m: 0.5,
            heading_sigma_floor_rad: 0.002,
            bands: false,
            band_sigmas: 3.0,
            band_floor: 0.001,
        }
    }
}

impl Validate for AdaptationConfig {
    fn validate(&self, i: &mut Issues) {
        i.in_range("prior_sigma", self.prior_sigma, 1e-6, 0.1);
        i.in_range("walk_per_sqrt_m", self.walk_per_sqrt_m, 0.0, 0.01);
        i.in_range("max_change", self.max_change, 1e-6, 0.1);
        i.in_range("min_travel_m", self.min_travel_m, 0.0, 100.0);
        i.in_range("heading_sigma_floor_rad", self.heading_sigma_floor_rad, 1e-6, 0.1);
        i.in_range("band_sigmas", self.band_sigmas, 0.5, 10.0);
        i.in_range("band_floor", self.band_floor, 0.0, 0.1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_off_and_valid_and_bad_values_are_named() {
        let c = AdaptationConfig::default();
        assert!(!c.enabled);
        let mut i = Issues::default();
        c.validate(&mut i);
        assert!(i.issues().is_empty());
        let bad = AdaptationConfig { prior_sigma: 0.0, max_change: f64::NAN, ..c };
        let mut i = Issues::default();
        bad.validate(&mut i);
        let keys: Vec<&str> = i.issues().iter().map(|x| x.key.as_str()).collect();
        assert_eq!(keys, ["prior_sigma", "max_change"]);
    }
}
