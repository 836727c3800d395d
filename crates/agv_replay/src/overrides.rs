//! Replay overrides: a whole configuration (`--config`) and single
//! parameters (`--set key=value`, dotted keys of the vehicle TOML, e.g.
//! `sonar.filter_alpha=0.25` or `control.gains.k_p=4`).
//!
//! Invariant: an override yields a configuration that passed the same
//! validation as a file (unknown keys, NaN, ranges), or an error naming
//! the assignment.

use agv_types::VehicleConfig;
use agv_types::config::ConfigError;
use toml::Value;

/// A `--set` that could not be applied.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OverrideError {
    #[error("--set {0:?}: expected key=value")]
    Syntax(String),
    #[error("--set {assignment:?}: unknown key `{key}`{hint}")]
    UnknownKey { assignment: String, key: String, hint: String },
    #[error("--set {assignment:?}: `{key}` is a table; set one of its keys")]
    NotALeaf { assignment: String, key: String },
    #[error("--set: the configuration cannot be written as TOML: {0}")]
    Serialize(#[source] toml::ser::Error),
    #[error("--set: the result is not a valid configuration: {0}")]
    Invalid(#[source] ConfigError),
}

/// Parse the value of an assignment as TOML (number, bool, string,
/// array); a bare word is taken as a string (`rule=sound`).
fn parse_value(text: &str) -> Value {
    toml::from_str::<toml::Table>(&format!("v = {text}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(text.to_string()))
}

fn set_path(
    root: &mut Value,
    key: &str,
    value: Value,
    assignment: &str,
) -> Result<(), OverrideError> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = root;
    for (depth, part) in parts.iter().enumerate() {
        let here = parts.get(..=depth).map(|p| p.join(".")).unwrap_or_default();
        let Value::Table(table) = node else {
            return Err(OverrideError::UnknownKey {
                assignment: assignment.into(),
                key: here,
                hint: String::new(),
            });
        };
        let last = depth + 1 == parts.len();
        // A tagged enum's `mode` may switch variant: allow new keys in a
        // table that has a `mode` tag.
        let tagged = table.contains_key("mode");
        if last && tagged && *part == "mode" {
            // Switching variant: the old variant's keys go; the following
            // assignments give the new variant's.
            table.clear();
            table.insert("mode".to_string(), value);
            return Ok(());
        }
        if !table.contains_key(*part) {
            if last && tagged {
                table.insert((*part).to_string(), value);
                return Ok(());
            }
            let mut known: Vec<&str> = table.keys().map(String::as_str).collect();
            known.sort_unstable();
            return Err(OverrideError::UnknownKey {
                assignment: assignment.into(),
                key: here,
                hint: format!(" (known here: {})", known.join(", ")),
            });
        }
        let Some(child) = table.get_mut(*part) else {
            return Err(OverrideError::Syntax(assignment.into()));
        };
        if last {
            if child.is_table() {
                return Err(OverrideError::NotALeaf { assignment: assignment.into(), key: here });
            }
            *child = value;
            return Ok(());
        }
        node = child;
    }
    Err(OverrideError::Syntax(assignment.into()))
}

/// Apply `key=value` assignments to a configuration.
pub fn apply_set(
    config: &VehicleConfig,
    assignments: &[String],
) -> Result<VehicleConfig, OverrideError> {
    if assignments.is_empty() {
        return Ok(config.clone());
    }
    let mut root = Value::try_from(config).map_err(OverrideError::Serialize)?;
    for a in assignments {
        let (key, value) = a.split_once('=').ok_or_else(|| OverrideError::Syntax(a.clone()))?;
        let key = key.trim();
        if key.is_empty() {
            return Err(OverrideError::Syntax(a.clone()));
        }
        set_path(&mut root, key, parse_value(value.trim()), a)?;
    }
    let text = toml::to_string(&root).map_err(OverrideError::Serialize)?;
    VehicleConfig::from_toml_str(&text, "--set").map_err(OverrideError::Invalid)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(a: &[&str]) -> Result<VehicleConfig, OverrideError> {
        apply_set(&VehicleConfig::default(), &a.iter().map(|s| s.to_string()).collect::<Vec<_>>())
    }

    #[test]
    fn sets_numbers_bools_and_words() {
        let c = set(&["sonar.filter_alpha=0.25", "correction.enabled=false", "bands.rule=sound"])
            .unwrap();
        assert_eq!(c.sonar.filter_alpha, 0.25);
        assert!(!c.correction.enabled);
        assert_eq!(c.bands.rule, agv_types::config::BandRule::Sound);
        let mut want = VehicleConfig::default();
        want.sonar.filter_alpha = 0.25;
        want.correction.enabled = false;
        want.bands.rule = agv_types::config::BandRule::Sound;
        assert_eq!(c, want, "nothing else changed");
    }

    #[test]
    fn switches_a_tagged_variant() {
        let c = set(&["control.gains.mode=fixed", "control.gains.k_p=4", "control.gains.k_pd=1"])
            .unwrap();
        assert_eq!(c.control.gains, agv_types::config::GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 });
        // A variant left without its keys is invalid, and says so.
        let e = set(&["control.gains.mode=fixed"]).unwrap_err().to_string();
        assert!(e.contains("k_p"), "{e}");
    }

    #[test]
    fn errors_name_the_assignment() {
        let e = set(&["sonar.filter_alfa=0.2"]).unwrap_err().to_string();
        assert!(e.contains("sonar.filter_alfa") && e.contains("filter_alpha"), "{e}");
        let e = set(&["sonar=1"]).unwrap_err().to_string();
        assert!(e.contains("is a table"), "{e}");
        let e = set(&["sonar.filter_alpha=nan"]).unwrap_err().to_string();
        assert!(e.contains("sonar.filter_alpha"), "{e}");
        assert!(matches!(set(&["novalue"]), Err(OverrideError::Syntax(_))));
    }
}
