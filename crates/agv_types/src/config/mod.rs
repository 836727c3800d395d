//! The vehicle configuration: every constant of the guidance method with
//! the thesis' value as its default and the section it comes from.
//!
//! Loaded from TOML with [`VehicleConfig::from_toml_str`]. Unknown keys
//! are rejected (a key carries its unit, so `wheelbase_mm` is an unknown
//! key, not a silent misreading); every length is finite and positive and
//! every value lies in its documented range, else the load fails with an
//! error that names the source, the key and the problem.

mod adaptation;
mod bands;
mod control;
mod correction;
mod drive;
mod geometry;
mod sonar;
mod speed;
mod timing;
mod validate;

pub use adaptation::AdaptationConfig;
pub use bands::{BandConfig, BandRule};
pub use control::{ControlConfig, CurvatureLimiter, GainSchedule};
pub use correction::{CorrectionConfig, IntervalSigma, NotchGuard};
pub use drive::DriveConfig;
pub use geometry::Geometry;
pub use sonar::{NotchDetectorKind, RangeFilterKind, SonarConfig};
pub use speed::SpeedConfig;
pub use timing::Timing;
pub use validate::{ConfigError, ConfigIssue, Issues, Validate, line_col, line_of, parse_toml};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Complete configuration of the vehicle and its guidance.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    pub geometry: Geometry,
    pub drive: DriveConfig,
    pub timing: Timing,
    pub bands: BandConfig,
    pub control: ControlConfig,
    pub speed: SpeedConfig,
    pub sonar: SonarConfig,
    pub correction: CorrectionConfig,
    /// On-line estimation of E_d and E_b (off by default).
    pub adaptation: AdaptationConfig,
}

impl Validate for VehicleConfig {
    fn validate(&self, issues: &mut Issues) {
        issues.section("geometry", |i| self.geometry.validate(i));
        issues.section("drive", |i| self.drive.validate(i));
        issues.section("timing", |i| self.timing.validate(i));
        issues.section("bands", |i| self.bands.validate(i));
        issues.section("control", |i| self.control.validate(i));
        issues.section("speed", |i| self.speed.validate(i));
        issues.section("sonar", |i| self.sonar.validate(i));
        issues.section("correction", |i| self.correction.validate(i));
        issues.section("adaptation", |i| self.adaptation.validate(i));
    }
}

impl VehicleConfig {
    /// Parse and validate a TOML document. `source` names it in errors
    /// (usually the file path).
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, ConfigError> {
        let cfg: VehicleConfig = parse_toml(text, source)?;
        cfg.check(source)?;
        Ok(cfg)
    }

    /// Validate an already-built configuration.
    pub fn check(&self, source: &str) -> Result<(), ConfigError> {
        let mut issues = Issues::default();
        self.validate(&mut issues);
        issues.into_result(source)
    }

    /// The configuration as TOML (every key, defaults included).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let cfg = VehicleConfig::default();
        cfg.check("default").unwrap();
        let text = cfg.to_toml_string();
        let back = VehicleConfig::from_toml_str(&text, "round-trip").unwrap();
        assert_eq!(cfg, back);
    }

    #[test]
    fn unknown_key_is_named_with_its_place() {
        let err = VehicleConfig::from_toml_str("[geometry]\nwheelbase_mm = 723.6\n", "v.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("v.toml"), "{err}");
        assert!(err.contains("wheelbase_mm"), "{err}");
        assert!(err.contains("line 2"), "{err}");
    }

    #[test]
    fn nan_and_negative_lengths_are_rejected() {
        let err = VehicleConfig::from_toml_str("[geometry]\nwheelbase_m = nan\n", "v.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("geometry.wheelbase_m"), "{err}");
        let err =
            VehicleConfig::from_toml_str("[geometry]\nrear_sensor_offset_m = -0.1\n", "v.toml")
                .unwrap_err()
                .to_string();
        assert!(err.contains("geometry.rear_sensor_offset_m"), "{err}");
    }

    #[test]
    fn notch_detector_is_read_and_checked() {
        let cfg = VehicleConfig::from_toml_str("[sonar]\nnotch_detector = \"thesis\"\n", "v.toml")
            .unwrap();
        assert_eq!(cfg.sonar.notch_detector, NotchDetectorKind::Thesis);
        assert_eq!(VehicleConfig::default().sonar.notch_detector, NotchDetectorKind::MidDepth);
        let err = VehicleConfig::from_toml_str("[sonar]\nnotch_detector = \"edges\"\n", "v.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("v.toml") && err.contains("edges"), "{err}");
    }

    #[test]
    fn wrong_type_is_reported() {
        let err =
            VehicleConfig::from_toml_str("[timing]\ncontrol_interval_s = \"fast\"\n", "v.toml")
                .unwrap_err()
                .to_string();
        assert!(err.contains("v.toml") && err.contains("line 2"), "{err}");
    }
}
