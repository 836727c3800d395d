//! Paired comparison of a variant with the baseline: per log, the change
//! in each headline metric, and over logs the mean change with an exact
//! sign test (a paired test that assumes nothing about the distribution
//! of the changes).
//!
//! Invariant: a log enters a metric's comparison only when the metric is
//! available for it under both variants.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::metrics::Metrics;
use crate::stats::SignTest;

/// The headline metrics of one log (what paired comparisons use).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Headline {
    pub notch_precision: Option<f64>,
    pub notch_recall: Option<f64>,
    pub notch_f1: Option<f64>,
    pub notch_error_mean_abs_m: Option<f64>,
    pub fix_error_rms_m: Option<f64>,
    pub interval_coverage: Option<f64>,
    pub band_coverage: Option<f64>,
    pub final_error_m: Option<f64>,
}

impl Headline {
    pub fn of(m: &Metrics) -> Self {
        let notch = m.notch.as_ref();
        let fixes = m.fixes.as_ref();
        let fix_rms = fixes.and_then(|f| match (f.error_x_m, f.error_y_m) {
            (Some(x), Some(y)) => Some((x.rms * x.rms + y.rms * y.rms).sqrt()),
            _ => None,
        });
        let o = &m.outcomes;
        let final_error_m = match (o.final_error_x_m, o.final_error_y_m) {
            (Some(x), Some(y)) => Some((x.rms * x.rms + y.rms * y.rms).sqrt()),
            _ => None,
        };
        Self {
            notch_precision: notch.and_then(|n| n.precision.rate),
            notch_recall: notch.and_then(|n| n.recall.rate),
            notch_f1: notch.and_then(|n| n.f1),
            notch_error_mean_abs_m: notch.and_then(|n| n.position_error_m).map(|e| e.mean_abs),
            fix_error_rms_m: fix_rms,
            interval_coverage: m.intervals.as_ref().and_then(|i| i.joint.rate),
            band_coverage: m.bands.as_ref().and_then(|b| b.inside.rate),
            final_error_m,
        }
    }

    /// `(name, value, higher is better)` of every headline metric.
    pub fn fields(&self) -> [(&'static str, Option<f64>, bool); 8] {
        [
            ("notch_precision", self.notch_precision, true),
            ("notch_recall", self.notch_recall, true),
            ("notch_f1", self.notch_f1, true),
            ("notch_error_mean_abs_m", self.notch_error_mean_abs_m, false),
            ("fix_error_rms_m", self.fix_error_rms_m, false),
            ("interval_coverage", self.interval_coverage, true),
            ("band_coverage", self.band_coverage, true),
            ("final_error_m", self.final_error_m, false),
        ]
    }
}

/// One headline metric, variant against baseline over the logs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Delta {
    pub logs: usize,
    /// Mean of variant − baseline.
    pub mean_delta: f64,
    pub sign_test: SignTest,
}

/// Per metric, the paired deltas of `variant` against `baseline` (one
/// headline per log, the same logs in the same order).
pub fn paired(baseline: &[Headline], variant: &[Headline]) -> BTreeMap<String, Delta> {
    let mut out = BTreeMap::new();
    let Some(first) = baseline.first() else { return out };
    for (k, (name, _, higher_is_better)) in first.fields().into_iter().enumerate() {
        let deltas: Vec<f64> = baseline
            .iter()
            .zip(variant)
            .filter_map(|(b, v)| Some(v.fields()[k].1? - b.fields()[k].1?))
            .collect();
        if deltas.is_empty() {
            continue;
        }
        out.insert(
            name.to_string(),
            Delta {
                logs: deltas.len(),
                mean_delta: deltas.iter().sum::<f64>() / deltas.len() as f64,
                sign_test: SignTest::of(&deltas, higher_is_better),
            },
        );
    }
    out
}

/// A headline metric of a variant that got worse than in a previous
/// report (`agvtool validate --baseline PREVIOUS.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Regression {
    pub variant: String,
    pub metric: String,
    pub previous: f64,
    pub now: f64,
    /// How much worse is tolerated: rates by `rate_tolerance` (absolute),
    /// errors by `error_tolerance` (relative).
    pub tolerance: f64,
}

impl std::fmt::Display for Regression {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "[{}] {} regressed from {:.6} to {:.6} (tolerance {})",
            self.variant, self.metric, self.previous, self.now, self.tolerance
        )
    }
}

/// Tolerances of [`regressions`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RegressionTolerance {
    /// Rates (precision, recall, F1, coverage) may drop by this much.
    pub rate_abs: f64,
    /// Errors may grow by this fraction of the previous value.
    pub error_rel: f64,
}

impl Default for RegressionTolerance {
    fn default() -> Self {
        Self { rate_abs: 0.01, error_rel: 0.10 }
    }
}

/// The headline metrics of each variant's aggregate, now against a
/// previous report's (variants matched by name; a metric missing from
/// either side is not compared).
pub fn regressions(
    previous: &[(String, Headline)],
    now: &[(String, Headline)],
    tolerance: RegressionTolerance,
) -> Vec<Regression> {
    let mut out = Vec::new();
    for (name, head) in now {
        let Some((_, before)) = previous.iter().find(|(n, _)| n == name) else { continue };
        for (k, (metric, value, higher_is_better)) in head.fields().into_iter().enumerate() {
            let (Some(now_v), Some(prev_v)) = (value, before.fields()[k].1) else { continue };
            let (worse, tol) = if higher_is_better {
                (prev_v - now_v > tolerance.rate_abs, tolerance.rate_abs)
            } else {
                (now_v - prev_v > tolerance.error_rel * prev_v.abs(), tolerance.error_rel)
            };
            if worse {
                out.push(Regression {
                    variant: name.clone(),
                    metric: metric.to_string(),
                    previous: prev_v,
                    now: now_v,
                    tolerance: tol,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head(recall: f64, fix_m: f64) -> Headline {
        Headline {
            notch_precision: Some(1.0),
            notch_recall: Some(recall),
            notch_f1: None,
            notch_error_mean_abs_m: None,
            fix_error_rms_m: Some(fix_m),
            interval_coverage: None,
            band_coverage: None,
            final_error_m: None,
        }
    }

    #[test]
    fn a_drop_beyond_tolerance_is_a_regression_and_within_is_not() {
        let prev = vec![("baseline".to_string(), head(0.90, 0.010))];
        let ok = vec![("baseline".to_string(), head(0.895, 0.0105))];
        assert!(regressions(&prev, &ok, RegressionTolerance::default()).is_empty());
        let bad = vec![("baseline".to_string(), head(0.85, 0.012))];
        let r = regressions(&prev, &bad, RegressionTolerance::default());
        let names: Vec<&str> = r.iter().map(|r| r.metric.as_str()).collect();
        assert_eq!(names, vec!["notch_recall", "fix_error_rms_m"]);
        assert!(r[0].to_string().contains("notch_recall regressed from 0.9"));
        // Variants only in one report are not compared.
        let other = vec![("x".to_string(), head(0.0, 1.0))];
        assert!(regressions(&prev, &other, RegressionTolerance::default()).is_empty());
    }
}
