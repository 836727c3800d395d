//! Variants: named sets of configuration assignments a validation replays
//! every log with (`NAME:KEY=VALUE[,KEY=VALUE...]`, the keys of
//! `agvtool replay --set`). The logs' own configuration is the variant
//! [`BASELINE`].
//!
//! Invariant: a parsed variant has a unique, non-empty name of letters,
//! digits, `-`, `_`, `.` or `=` (a sweep's `KEY=VALUE`), and at least one assignment of the form
//! `key=value`; whether the keys exist is checked against a log's
//! configuration by [`Variant::check`] before any replay runs.

use agv_replay::{OverrideError, apply_set};
use agv_types::VehicleConfig;
use serde::{Deserialize, Serialize};

/// Name of the logs' own configuration.
pub const BASELINE: &str = "baseline";

/// A named set of `--set` assignments.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Variant {
    pub name: String,
    pub set: Vec<String>,
}

/// A `--variant` that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum VariantError {
    #[error("--variant {text:?}: expected NAME:KEY=VALUE[,KEY=VALUE...]")]
    Syntax { text: String },
    #[error("--variant {text:?}: the name must be letters, digits, '-', '_', '.' or '='")]
    BadName { text: String },
    #[error("--variant {name:?} is given twice (or is the reserved name {BASELINE:?})")]
    Duplicate { name: String },
    #[error("--variant {name}: {source}")]
    Override {
        name: String,
        #[source]
        source: OverrideError,
    },
}

impl Variant {
    /// The logs' own configuration.
    pub fn baseline() -> Self {
        Self { name: BASELINE.into(), set: Vec::new() }
    }

    /// Parse `NAME:KEY=VALUE[,KEY=VALUE...]`. Commas inside `[...]` (TOML
    /// arrays) do not split assignments.
    pub fn parse(text: &str) -> Result<Self, VariantError> {
        let syntax = || VariantError::Syntax { text: text.to_string() };
        let (name, rest) = text.split_once(':').ok_or_else(syntax)?;
        let name = name.trim();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.' | '='))
        {
            return Err(VariantError::BadName { text: text.to_string() });
        }
        let mut set = Vec::new();
        let mut depth = 0i32;
        let mut current = String::new();
        for c in rest.chars() {
            match c {
                '[' => depth += 1,
                ']' => depth -= 1,
                ',' if depth == 0 => {
                    set.push(std::mem::take(&mut current));
                    continue;
                }
                _ => {}
            }
            current.push(c);
        }
        set.push(current);
        let set: Vec<String> = set.into_iter().map(|s| s.trim().to_string()).collect();
        if set.iter().any(|s| !s.contains('=') || s.starts_with('=')) {
            return Err(syntax());
        }
        Ok(Self { name: name.to_string(), set })
    }

    /// Check that every assignment applies to `config` (keys exist,
    /// values are valid).
    pub fn check(&self, config: &VehicleConfig) -> Result<(), VariantError> {
        apply_set(config, &self.set)
            .map(|_| ())
            .map_err(|source| VariantError::Override { name: self.name.clone(), source })
    }
}

/// One key swept over values (`--sweep KEY=V1,V2,...`): one variant per
/// value, named `KEY=VALUE`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sweep {
    pub key: String,
    pub values: Vec<String>,
}

impl Sweep {
    pub fn parse(text: &str) -> Result<Self, VariantError> {
        let syntax = || VariantError::Syntax { text: text.to_string() };
        let (key, values) = text.split_once('=').ok_or_else(syntax)?;
        let values: Vec<String> =
            values.split(',').map(|v| v.trim().to_string()).filter(|v| !v.is_empty()).collect();
        if key.trim().is_empty() || values.is_empty() {
            return Err(syntax());
        }
        Ok(Self { key: key.trim().to_string(), values })
    }

    /// The variant names, in value order.
    pub fn names(&self) -> Vec<String> {
        self.values.iter().map(|v| format!("{}={v}", self.key)).collect()
    }

    pub fn variants(&self) -> Vec<Variant> {
        self.names().into_iter().map(|name| Variant { set: vec![name.clone()], name }).collect()
    }
}

/// The baseline followed by `variants`, with names checked unique.
pub fn with_baseline(variants: Vec<Variant>) -> Result<Vec<Variant>, VariantError> {
    let mut all = vec![Variant::baseline()];
    for v in variants {
        if all.iter().any(|a| a.name == v.name) {
            return Err(VariantError::Duplicate { name: v.name });
        }
        all.push(v);
    }
    Ok(all)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_parse_and_keep_arrays_whole() {
        let v = Variant::parse("slow:sonar.filter_alpha=0.1, bands.alpha=1.02").unwrap();
        assert_eq!(v.name, "slow");
        assert_eq!(v.set, vec!["sonar.filter_alpha=0.1", "bands.alpha=1.02"]);
        let v = Variant::parse("a:x.y=[1, 2],z=3").unwrap();
        assert_eq!(v.set, vec!["x.y=[1, 2]", "z=3"]);
        for bad in ["noname", ":a=1", "a b:x=1", "n:", "n:x", "n:=1"] {
            assert!(Variant::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_sweep_makes_one_variant_per_value() {
        let s = Sweep::parse("sonar.notch_threshold_scale=0.5, 1,2").unwrap();
        let v = s.variants();
        assert_eq!(v.len(), 3);
        assert_eq!(v[1].name, "sonar.notch_threshold_scale=1");
        assert_eq!(v[1].set, vec!["sonar.notch_threshold_scale=1"]);
        assert!(Sweep::parse("novalues=").is_err() && Sweep::parse("x").is_err());
    }

    #[test]
    fn unknown_keys_and_duplicates_are_refused() {
        let cfg = VehicleConfig::default();
        Variant::parse("ok:sonar.filter_alpha=0.3").unwrap().check(&cfg).unwrap();
        let e = Variant::parse("bad:sonar.no_such=1").unwrap().check(&cfg).unwrap_err();
        assert!(e.to_string().contains("no_such"), "{e}");
        let e = Variant::parse("range:sonar.filter_alpha=7").unwrap().check(&cfg).unwrap_err();
        assert!(e.to_string().contains("range"), "{e}");
        let a = Variant::parse("a:x=1").unwrap();
        assert!(with_baseline(vec![a.clone(), a]).is_err());
        assert!(with_baseline(vec![Variant::parse("baseline:x=1").unwrap()]).is_err());
    }
}
