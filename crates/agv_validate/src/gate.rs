//! Gates: thresholds on a validation's aggregate metrics that make it a
//! regression check (`agvtool validate --gate FILE.toml`).
//!
//! A gate file is TOML; each table names a variant (`[baseline]`, or a
//! `--variant` name) and maps dotted metric paths of that variant's
//! aggregate (as in the JSON report, e.g. `notch.recall.rate`) to a
//! condition: a string `">= 0.95"` (operators `>=`, `<=`, `>`, `<`, `==`)
//! or a boolean that must equal the metric.
//!
//! Invariant: a gate on a metric that is absent or not available (`null`)
//! fails, naming it; a malformed file or an unknown variant is an error
//! before anything is scored.

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// A gate file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum GateError {
    #[error("{file}: not valid TOML: {source}")]
    Toml {
        file: String,
        #[source]
        source: toml::de::Error,
    },
    #[error("{file}: [{variant}] is not a table of metric = condition")]
    NotATable { file: String, variant: String },
    #[error(
        "{file}: [{variant}] {metric}: condition {condition} is not \">= x\", \"<= x\", \"> x\", \"< x\", \"== x\" or a boolean"
    )]
    Condition { file: String, variant: String, metric: String, condition: String },
    #[error("{file}: [{variant}]: no such variant (have: {have})")]
    UnknownVariant { file: String, variant: String, have: String },
}

/// A comparison a metric must pass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "op", content = "value")]
pub enum Condition {
    AtLeast(f64),
    AtMost(f64),
    Above(f64),
    Below(f64),
    Equals(f64),
    Is(bool),
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Condition::AtLeast(x) => write!(f, ">= {x}"),
            Condition::AtMost(x) => write!(f, "<= {x}"),
            Condition::Above(x) => write!(f, "> {x}"),
            Condition::Below(x) => write!(f, "< {x}"),
            Condition::Equals(x) => write!(f, "== {x}"),
            Condition::Is(b) => write!(f, "== {b}"),
        }
    }
}

impl Condition {
    fn parse(value: &toml::Value) -> Option<Self> {
        match value {
            toml::Value::Boolean(b) => Some(Condition::Is(*b)),
            toml::Value::String(s) => {
                let s = s.trim();
                let (op, rest) = ["==", ">=", "<=", ">", "<"]
                    .iter()
                    .find_map(|op| s.strip_prefix(op).map(|r| (*op, r)))?;
                let x: f64 = rest.trim().parse().ok().filter(|x: &f64| x.is_finite())?;
                Some(match op {
                    ">=" => Condition::AtLeast(x),
                    "<=" => Condition::AtMost(x),
                    ">" => Condition::Above(x),
                    "<" => Condition::Below(x),
                    _ => Condition::Equals(x),
                })
            }
            _ => None,
        }
    }

    fn holds(&self, v: &Value) -> bool {
        match (self, v) {
            (Condition::Is(b), Value::Bool(x)) => b == x,
            (Condition::Is(_), _) => false,
            (c, v) => {
                let Some(x) = v.as_f64() else { return false };
                match c {
                    Condition::AtLeast(t) => x >= *t,
                    Condition::AtMost(t) => x <= *t,
                    Condition::Above(t) => x > *t,
                    Condition::Below(t) => x < *t,
                    Condition::Equals(t) => x == *t,
                    Condition::Is(_) => false,
                }
            }
        }
    }
}

/// One gate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gate {
    pub variant: String,
    pub metric: String,
    pub condition: Condition,
}

/// A gate's verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateResult {
    pub gate: Gate,
    /// The metric's value (`null` when absent or not available).
    pub value: Value,
    pub passed: bool,
}

/// Parse a gate file; `variants` are the names the validation runs.
pub fn parse(file: &str, text: &str, variants: &[String]) -> Result<Vec<Gate>, GateError> {
    let table: toml::Table =
        toml::from_str(text).map_err(|source| GateError::Toml { file: file.into(), source })?;
    let mut gates = Vec::new();
    for (variant, body) in &table {
        if !variants.contains(variant) {
            return Err(GateError::UnknownVariant {
                file: file.into(),
                variant: variant.clone(),
                have: variants.join(", "),
            });
        }
        let toml::Value::Table(body) = body else {
            return Err(GateError::NotATable { file: file.into(), variant: variant.clone() });
        };
        for (metric, condition) in body {
            let condition = Condition::parse(condition).ok_or_else(|| GateError::Condition {
                file: file.into(),
                variant: variant.clone(),
                metric: metric.clone(),
                condition: condition.to_string(),
            })?;
            gates.push(Gate { variant: variant.clone(), metric: metric.clone(), condition });
        }
    }
    Ok(gates)
}

/// The value at a dotted path of a JSON document (`null` if absent).
pub fn lookup<'a>(doc: &'a Value, path: &str) -> &'a Value {
    path.split('.').try_fold(doc, |node, key| node.get(key)).unwrap_or(&Value::Null)
}

/// Evaluate gates against each variant's aggregate metrics (as JSON).
pub fn evaluate(gates: &[Gate], aggregate_of: impl Fn(&str) -> Option<Value>) -> Vec<GateResult> {
    gates
        .iter()
        .map(|g| {
            let doc = aggregate_of(&g.variant).unwrap_or(Value::Null);
            let value = lookup(&doc, &g.metric).clone();
            GateResult { passed: g.condition.holds(&value), gate: g.clone(), value }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn gates_pass_fail_and_fail_when_absent() {
        let file = r#"
[baseline]
"notch.recall.rate" = ">= 0.95"
"intervals.nominal_inside" = true
"bands.tightness_x" = "<= 10"
"#;
        let gates = parse("g.toml", file, &["baseline".into()]).unwrap();
        assert_eq!(gates.len(), 3);
        let doc = json!({"notch": {"recall": {"rate": 0.97}}, "intervals": {"nominal_inside": false},
                         "bands": {"tightness_x": null}});
        let r = evaluate(&gates, |_| Some(doc.clone()));
        let passed: Vec<bool> = r.iter().map(|r| r.passed).collect();
        // Sorted by key: bands (null → fails), intervals (false ≠ true), notch (passes).
        assert_eq!(passed, vec![false, false, true]);
    }

    #[test]
    fn malformed_gates_are_errors() {
        let v = ["baseline".to_string()];
        assert!(matches!(
            parse("g", "[baseline]\nx = \"~ 3\"", &v),
            Err(GateError::Condition { .. })
        ));
        assert!(matches!(
            parse("g", "[other]\nx = true", &v),
            Err(GateError::UnknownVariant { .. })
        ));
        assert!(matches!(parse("g", "x = true", &v), Err(GateError::UnknownVariant { .. })));
        assert!(matches!(parse("g", "[baseline", &v), Err(GateError::Toml { .. })));
        assert!(matches!(
            parse("g", "[baseline]\nx = \">= nan\"", &v),
            Err(GateError::Condition { .. })
        ));
    }
}
