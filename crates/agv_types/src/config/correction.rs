//! Position correction settings (thesis §4.3, §6.12, §8.8, §8.9).

use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CorrectionConfig {
    /// Make position corrections at all (off reproduces the uncorrected
    /// runs of §8.10.1).
    pub enabled: bool,
    /// Remove the characterised range offsets before measuring (y, θ')
    /// (§8.8). Off uses the fitted end points as they are.
    pub compensate_offsets: bool,
    /// Offset-compensation iteration limit, the fail-safe exit of §8.8 (5).
    pub max_offset_iterations: u32,
    /// Offset compensation has converged when θ' changes by less than
    /// this over an iteration (§8.8: 0.1°).
    pub offset_convergence_rad: f64,
    /// Confidence of the interval on each sensor's fitted end point ŷ_kn
    /// (§8.9: 97.5 %, so that both sensors together give 95 % on (y, θ')).
    pub sensor_confidence: f64,
    /// A correction larger than this means the vehicle is lost (1 m).
    pub max_correction_m: f64,
    /// Where the σ of the end-point intervals (eqs. 8.21, 8.22) comes
    /// from; see [`IntervalSigma`].
    pub interval_sigma: IntervalSigma,
    /// Remove the recursive filter's steady-state lag (§8.2, eq. 8.10) from
    /// the fitted end points before measuring, and refer them to the end
    /// of the control interval (§8.5); see `agv_guidance::sonar::lag`. Off
    /// measures with the end points as fitted (format-version-1 logs).
    pub compensate_filter_lag: bool,
    /// Use only every N-th valid lateral measurement (one inside the bands)
    /// to correct, counted within a segment; the others are refused as
    /// `decimated`. §8.10.2 ran with 20 ("position was corrected using
    /// every twentieth set of valid position correction data", to let the
    /// odometric error build up between corrections). Notch fixes (§8.7)
    /// are not decimated. Default 1: every valid measurement.
    pub use_every: u32,
    /// Where a sensor counts as possibly opposite a listed notch, so that
    /// no angle correction uses it (§8.6); see [`NotchGuard`].
    pub notch_guard: NotchGuard,
    /// Refuse a measurement whose two lines disagree in gradient by more
    /// than the §8.6 notch threshold at their range, once the vehicle's
    /// turn is taken out (`front − rear` should be the turn's
    /// `(s_f + s_r) cos θ' ω`, `sonar::lag::range_rates`): one sensor is on
    /// a feature (a notch edge the estimate's x does not place there), not
    /// on the flat board both are taken to see (*choice*; off by default,
    /// measured in docs/validation.md). Refused as `bad_fit`.
    pub pair_gradient_check: bool,
}

/// Where *datproc* judges whether a sensor may face a listed notch
/// (`correction.notch_guard`, `agv_guidance::guidance::datproc`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum NotchGuard {
    /// At the estimated x (± half a notch and 2 cm): the thesis' reading.
    #[default]
    Estimate,
    /// Anywhere the error bands allow along the path: the reach widened
    /// by the bands' half-width, so that after a long stretch without a
    /// notch fix no measurement is taken where a sensor may truly be at a
    /// notch edge (*choice*, measured in docs/validation.md).
    Bands,
}

/// The σ of eq. 8.21 behind the confidence intervals of §8.9.
///
/// §8.9 is inconsistent: eq. 8.22's `t(n − 2)` implies σ estimated from
/// the line's own residuals, while the text requires the residual
/// variance to be "roughly equal to that of measurements made by a static
/// sensor", i.e. the static characterisation's σ (§4.6.3, Table 4.2). The
/// residual estimate is also biased low: the readings behind the line are
/// outputs of the recursive filter of §8.2, serially correlated with
/// coefficient 1 − α, so the scatter about a ten-point line says little
/// about how far the whole line is off (`agvtool validate` measures ~45 %
/// coverage for a claimed 95 %).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum IntervalSigma {
    /// σ from the residuals of the fitted line, `t(n − 2)` quantile
    /// (eqs. 8.21, 8.22 as printed).
    Residual,
    /// σ of a filtered static reading from the characterisation (Table
    /// 4.2) at the compensated distance and |θ'|, with eq. 8.21's factor
    /// inflated by `(2 − α)/α`, the long-run variance of the AR(1)
    /// sequence the filter of §8.2 makes, and the normal quantile (σ is
    /// known, not estimated).
    #[default]
    Characterisation,
}

impl Default for CorrectionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            compensate_offsets: true,
            max_offset_iterations: 5,
            offset_convergence_rad: 0.1f64.to_radians(),
            sensor_confidence: 0.975,
            max_correction_m: 1.0,
            interval_sigma: IntervalSigma::default(),
            compensate_filter_lag: true,
            use_every: 1,
            notch_guard: NotchGuard::Estimate,
            pair_gradient_check: false,
        }
    }
}

impl Validate for CorrectionConfig {
    fn validate(&self, i: &mut Issues) {
        if !(1..=100).contains(&self.max_offset_iterations) {
            i.push(
                "max_offset_iterations",
                format!("must lie in 1..=100, got {}", self.max_offset_iterations),
            );
        }
        i.positive("offset_convergence_rad", self.offset_convergence_rad);
        if self.offset_convergence_rad.is_finite() && self.offset_convergence_rad > 0.1 {
            i.push("offset_convergence_rad", "is over 5.7°: is the unit degrees?");
        }
        if i.finite("sensor_confidence", self.sensor_confidence)
            && !(self.sensor_confidence > 0.5 && self.sensor_confidence < 1.0)
        {
            i.push(
                "sensor_confidence",
                format!(
                    "must lie in (0.5, 1), got {} (a fraction, not a percentage)",
                    self.sensor_confidence
                ),
            );
        }
        i.positive("max_correction_m", self.max_correction_m);
        if !(1..=1000).contains(&self.use_every) {
            i.push("use_every", format!("must lie in 1..=1000, got {}", self.use_every));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn issues(c: &CorrectionConfig) -> Vec<String> {
        let mut i = Issues::default();
        c.validate(&mut i);
        i.issues().iter().map(|x| x.key.clone()).collect()
    }

    #[test]
    fn defaults_are_the_thesis_values_and_valid() {
        let c = CorrectionConfig::default();
        assert_eq!(c.max_offset_iterations, 5);
        assert!((c.offset_convergence_rad.to_degrees() - 0.1).abs() < 1e-12);
        assert_eq!(c.sensor_confidence, 0.975);
        assert!(issues(&c).is_empty());
    }

    #[test]
    fn bad_values_are_named() {
        let c = CorrectionConfig {
            max_offset_iterations: 0,
            offset_convergence_rad: 0.1f64.to_degrees(),
            sensor_confidence: 97.5,
            use_every: 0,
            ..CorrectionConfig::default()
        };
        assert_eq!(
            issues(&c),
            ["max_offset_iterations", "offset_convergence_rad", "sensor_confidence", "use_every"]
        );
        let c = CorrectionConfig { sensor_confidence: f64::NAN, ..CorrectionConfig::default() };
        assert_eq!(issues(&c), ["sensor_confidence"]);
    }
}
