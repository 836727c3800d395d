//! Gates: thresholds on a validation's aggregate metrics that make it a
//! regression check (`agvtool validate --gate FILE.toml`).
//!
//! A gate file is TOML; each table names a variant (`[baseline]`, or a
//! `--variant` name) and maps dotted metric paths of that variant's
//! aggregate (as in the JSON report, e.g. `notch.recall.rate`) to a
//! condition: a string `">= 0.95"` (operators `>=`, `<=`, `>`, `<`, `==`)
//! or a boolean that must equal the metric.
//!
//! Every gate is judged on each scenario's aggregate alone (the logs'
//! `/sim/rig` scenario; issue 24): a pooled figure must not hide a
//! failing experiment, so one verdict is given per (gate, scenario).
//!
//! A gate on a metric that needs ground truth (`notch.…`, `intervals.…`,
//! `bands.…`, …) is *not judged* on a scenario whose logs have no truth
//! (a rig's own logs): it passes with the reason said, so that the
//! truth-free gates (`consistency.…`, `outcomes.lost_events`, …) judge
//! what can be judged and the verdict never fails for want of truth.
//!
//! Invariant: a gate on a metric that is absent or not available (`null`)
//! fails, naming it — except for want of truth, as above; a malformed file
//! or an unknown variant is an error before anything is scored.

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
    /// The scenario whose logs it judged.
    pub scenario: String,
    /// The metric's value (`null` when absent or not available).
    pub value: Value,
    pub passed: bool,
    /// Why the gate was not judged (it passes then): the logs lack the
    /// truth the metric needs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub not_judged: Option<String>,
}

/// Sections of the aggregate whose metrics need ground truth.
const TRUTH_SECTIONS: [&str; 6] = ["notch", "intervals", "spikes", "fixes", "bands", "adaptation"];

/// The metric needs truth the aggregate `doc` does not have.
fn wants_truth(doc: &Value, metric: &str) -> bool {
    let root = metric.split('.').next().unwrap_or_default();
    let needs = TRUTH_SECTIONS.contains(&root) || metric.starts_with("outcomes.final_error");
    needs && doc.get("logs_with_truth").and_then(Value::as_u64) == Some(0)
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

/// Evaluate gates against each (variant, scenario)'s aggregate metrics
/// (as JSON): one verdict per gate and scenario, scenarios in the order
/// given.
pub fn evaluate(
    gates: &[Gate],
    scenarios: &[String],
    aggregate_of: impl Fn(&str, &str) -> Option<Value>,
) -> Vec<GateResult> {
    gates
        .iter()
        .flat_map(|g| scenarios.iter().map(move |s| (g, s)))
        .map(|(g, scenario)| {
            let doc = aggregate_of(&g.variant, scenario).unwrap_or(Value::Null);
            let value = lookup(&doc, &g.metric).clone();
            let not_judged = (value.is_null() && wants_truth(&doc, &g.metric))
                .then(|| "needs ground truth; the logs have none".to_string());
            GateResult {
                passed: not_judged.is_some() || g.condition.holds(&value),
                gate: g.clone(),
                scenario: scenario.clone(),
                value,
                not_judged,
            }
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
        let r = evaluate(&gates, &["s".into()], |_, _| Some(doc.clone()));
        let passed: Vec<bool> = r.iter().map(|r| r.passed).collect();
        // Sorted by key: bands (null → fails), intervals (false ≠ true), notch (passes).
        assert_eq!(passed, vec![false, false, true]);
    }

    /// Without truth a truth gate is not judged, a truth-free one is, and
    /// a misspelt one still fails.
    #[test]
    fn logs_without_truth_are_judged_on_what_they_have() {
        let file = r#"
[baseline]
"notch.recall.rate" = ">= 0.95"
"consistency.raw_scatter_off" = "<= 0.1"
"consistancy.raw_scatter_off" = "<= 0.1"
"#;
        let gates = parse("g", file, &["baseline".into()]).unwrap();
        let doc = json!({"logs_with_truth": 0, "notch": null,
                         "consistency": {"raw_scatter_off": 0.5}});
        let r = evaluate(&gates, &["s".into()], |_, _| Some(doc.clone()));
        let got: Vec<(&str, bool, bool)> =
            r.iter().map(|r| (r.gate.metric.as_str(), r.passed, r.not_judged.is_some())).collect();
        assert_eq!(
            got,
            vec![
                ("consistancy.raw_scatter_off", false, false),
                ("consistency.raw_scatter_off", false, false),
                ("notch.recall.rate", true, true),
            ]
        );
    }

    /// One scenario failing is a failing verdict of its own, whatever the
    /// other's figures (the pooled recall here would be 0.96).
    #[test]
    fn each_scenario_gets_its_own_verdict() {
        let gates =
            parse("g", "[baseline]\n\"notch.recall.rate\" = \">= 0.95\"", &["baseline".into()])
                .unwrap();
        let scenarios = ["a".to_string(), "b".to_string()];
        let r = evaluate(&gates, &scenarios, |_, s| {
            Some(json!({"notch": {"recall": {"rate": if s == "a" { 1.0 } else { 0.80 }}}}))
        });
        let verdicts: Vec<(&str, bool)> =
            r.iter().map(|r| (r.scenario.as_str(), r.passed)).collect();
        assert_eq!(verdicts, vec![("a", true), ("b", false)]);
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
