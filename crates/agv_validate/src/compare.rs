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
