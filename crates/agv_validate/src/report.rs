//! The validation report: every variant's aggregate and per-log metrics,
//! the paired comparisons against the baseline and the gate verdicts, as
//! one serde document (`--json`) and as a text summary (stdout).
//!
//! Invariant: the report is a pure function of its inputs (logs in the
//! order given, variants in the order given); its JSON is byte-identical
//! for the same inputs (maps are ordered, no times or paths of the
//! machine are stored beyond the log names given).

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::collect::Observations;
use crate::compare::{Delta, Headline, paired};
use crate::gate::GateResult;
use crate::metrics::{Metrics, Scoring, aggregate, log_metrics};
use crate::stats::{ErrorSummary, Proportion};
use crate::variant::Variant;

/// One log under one variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogResult {
    pub source: String,
    pub headline: Headline,
    pub metrics: Metrics,
}

/// One variant over all logs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantReport {
    pub name: String,
    pub set: Vec<String>,
    pub aggregate: Metrics,
    /// The aggregate of each scenario's logs ([`scenario_of`]): gates
    /// judge each scenario alone, so that a pooled figure cannot hide a
    /// failing experiment.
    pub by_scenario: std::collections::BTreeMap<String, Metrics>,
    pub logs: Vec<LogResult>,
}

/// A variant against the baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub variant: String,
    pub against: String,
    pub deltas: std::collections::BTreeMap<String, Delta>,
}

/// The name logs without a rig record are grouped under.
pub const NO_SCENARIO: &str = "(no /sim/rig)";

/// The scenario a log belongs to, for per-scenario verdicts.
pub fn scenario_of(obs: &Observations) -> &str {
    obs.scenario.as_deref().unwrap_or(NO_SCENARIO)
}

/// The distinct scenarios of `logs`, sorted.
fn scenarios(logs: &[Observations]) -> Vec<String> {
    let set: std::collections::BTreeSet<&str> = logs.iter().map(scenario_of).collect();
    set.into_iter().map(str::to_string).collect()
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub scoring: Scoring,
    pub logs: Vec<String>,
    pub variants: Vec<VariantReport>,
    pub comparisons: Vec<Comparison>,
    pub gates: Vec<GateResult>,
    /// Keys swept over values (their variants are among `variants`).
    pub sweeps: Vec<crate::variant::Sweep>,
    /// Headline metrics worse than in `--baseline PREVIOUS.json`.
    pub regressions: Vec<crate::compare::Regression>,
}

impl Report {
    /// `observations[v][l]`: variant `v` (baseline first) on log `l`.
    pub fn build(
        scoring: Scoring,
        variants: &[Variant],
        observations: &[Vec<Observations>],
    ) -> Self {
        let reports: Vec<VariantReport> = variants
            .iter()
            .zip(observations)
            .map(|(v, logs)| VariantReport {
                name: v.name.clone(),
                set: v.set.clone(),
                aggregate: aggregate(logs, &scoring),
                by_scenario: scenarios(logs)
                    .into_iter()
                    .map(|name| {
                        let of = logs.iter().filter(|o| scenario_of(o) == name);
                        let metrics = aggregate(of, &scoring);
                        (name, metrics)
                    })
                    .collect(),
                logs: logs
                    .iter()
                    .map(|o| {
                        let metrics = log_metrics(o, &scoring);
                        LogResult {
                            source: o.source.clone(),
                            headline: Headline::of(&metrics),
                            metrics,
                        }
                    })
                    .collect(),
            })
            .collect();
        let heads = |r: &VariantReport| r.logs.iter().map(|l| l.headline).collect::<Vec<_>>();
        let comparisons = match reports.split_first() {
            Some((base, rest)) => rest
                .iter()
                .map(|r| Comparison {
                    variant: r.name.clone(),
                    against: base.name.clone(),
                    deltas: paired(&heads(base), &heads(r)),
                })
                .collect(),
            None => Vec::new(),
        };
        Self {
            scoring,
            logs: observations
                .first()
                .map(|l| l.iter().map(|o| o.source.clone()).collect())
                .unwrap_or_default(),
            variants: reports,
            comparisons,
            gates: Vec::new(),
            sweeps: Vec::new(),
            regressions: Vec::new(),
        }
    }

    /// Each variant's aggregate headline metrics (what `--baseline`
    /// compares).
    pub fn headlines(&self) -> Vec<(String, Headline)> {
        self.variants.iter().map(|v| (v.name.clone(), Headline::of(&v.aggregate))).collect()
    }

    /// A variant's aggregate as JSON.
    pub fn aggregate_json(&self, variant: &str) -> Option<serde_json::Value> {
        self.variants
            .iter()
            .find(|v| v.name == variant)
            .and_then(|v| serde_json::to_value(&v.aggregate).ok())
    }

    /// The scenarios of the logs, sorted ([`scenario_of`]).
    pub fn scenarios(&self) -> Vec<String> {
        self.variants.first().map(|v| v.by_scenario.keys().cloned().collect()).unwrap_or_default()
    }

    /// A variant's aggregate over one scenario's logs as JSON (what gates
    /// read).
    pub fn scenario_json(&self, variant: &str, scenario: &str) -> Option<serde_json::Value> {
        self.variants
            .iter()
            .find(|v| v.name == variant)
            .and_then(|v| v.by_scenario.get(scenario))
            .and_then(|m| serde_json::to_value(m).ok())
    }

    /// The text summary: one column per variant.
    pub fn summary_text(&self) -> String {
        let mut rows: Vec<(String, Vec<String>)> = Vec::new();
        let na = || "n/a".to_string();
        let pct = |p: &Proportion| match p.rate {
            Some(r) => format!(
                "{:.1}% [{:.1}, {:.1}] n={}",
                100.0 * r,
                100.0 * p.ci_low,
                100.0 * p.ci_high,
                p.trials
            ),
            None => "n/a (n=0)".into(),
        };
        let err = |e: Option<ErrorSummary>, scale: f64, unit: &str| match e {
            Some(e) => format!(
                "{:+.1} ± {:.1} {unit} (|max| {:.1}, n={})",
                e.mean * scale,
                e.sd * scale,
                e.worst.abs() * scale,
                e.n
            ),
            None => na(),
        };
        let mut row = |name: &str, f: &dyn Fn(&Metrics) -> String| {
            rows.push((name.to_string(), self.variants.iter().map(|v| f(&v.aggregate)).collect()));
        };
        row("logs (with truth)", &|m| format!("{} ({})", m.outcomes.logs, m.logs_with_truth));
        row("notch precision", &|m| m.notch.as_ref().map_or_else(na, |n| pct(&n.precision)));
        row("notch recall", &|m| m.notch.as_ref().map_or_else(na, |n| pct(&n.recall)));
        row("  passages → eligible", &|m| {
            m.notch.as_ref().map_or_else(na, |n| {
                let e = &n.eligibility;
                format!(
                    "{} → visible {} → watched {} → history {}",
                    e.passages, e.visible, e.watched, e.with_history
                )
            })
        });
        row("  worst situation", &|m| {
            let worst = m.notch.as_ref().and_then(|n| {
                n.recall_by_notch
                    .iter()
                    .filter_map(|(k, p)| p.rate.map(|r| (k, p, r)))
                    .min_by(|a, b| a.2.total_cmp(&b.2))
            });
            worst.map_or_else(na, |(k, p, _)| format!("{k}: {}", pct(p)))
        });
        row("notch F1", &|m| {
            m.notch.as_ref().and_then(|n| n.f1).map_or_else(na, |f| format!("{f:.3}"))
        });
        row("notch position error", &|m| {
            err(m.notch.as_ref().and_then(|n| n.position_error_m), 1000.0, "mm")
        });
        row("notch front edges / rejected", &|m| {
            let o = &m.outcomes;
            let why: Vec<String> =
                o.notch_rejections.iter().map(|(k, v)| format!("{k} {v}")).collect();
            format!(
                "{} / {}",
                o.notch_front_edges,
                if why.is_empty() { "none".into() } else { why.join(", ") }
            )
        });
        row("lateral fix error across", &|m| {
            err(m.fixes.as_ref().and_then(|f| f.lateral_error_across_m), 1000.0, "mm")
        });
        row("full fix error along", &|m| {
            err(m.fixes.as_ref().and_then(|f| f.full_error_along_m), 1000.0, "mm")
        });
        row("end-point interval coverage", &|m| {
            m.intervals.as_ref().map_or_else(na, |i| match i.nominal {
                Some(n) => format!("{} vs nominal {:.1}%", pct(&i.end_points), 100.0 * n),
                None => format!("{} (logs claim different nominals)", pct(&i.end_points)),
            })
        });
        row("  median half-width rear/front", &|m| {
            m.intervals.as_ref().map_or_else(na, |i| {
                let mm = |x: Option<f64>| x.map_or_else(na, |x| format!("{:.2}", x * 1000.0));
                format!(
                    "{} / {} mm",
                    mm(i.median_half_width_rear_m),
                    mm(i.median_half_width_front_m)
                )
            })
        });
        row("(y, θ') coverage", &|m| {
            m.intervals.as_ref().map_or_else(na, |i| {
                format!(
                    "{} (claims ≥ {:.1}%)",
                    pct(&i.joint),
                    100.0 * i.nominal.map_or(f64::NAN, |n| n * n)
                )
            })
        });
        row("  y alone", &|m| m.intervals.as_ref().map_or_else(na, |i| pct(&i.y)));
        row("  θ' alone", &|m| m.intervals.as_ref().map_or_else(na, |i| pct(&i.heading)));
        row("  median half-width y", &|m| {
            m.intervals
                .as_ref()
                .and_then(|i| i.median_half_y_m)
                .map_or_else(na, |h| format!("{:.2} mm", h * 1000.0))
        });
        row("raw σ / claimed σ (no truth)", &|m| {
            m.consistency.as_ref().map_or_else(na, |c| {
                format!(
                    "× {:.2} [{:.2}, {:.2}] ({} intervals)",
                    c.raw_scatter_ratio,
                    c.raw_scatter_ratio_ci95[0],
                    c.raw_scatter_ratio_ci95[1],
                    c.intervals
                )
            })
        });
        row("  beyond 3σ (Gaussian 0.27%)", &|m| {
            m.consistency.as_ref().map_or_else(na, |c| pct(&c.raw_tail))
        });
        row("wheel error from corrections", &|m| {
            m.consistency.as_ref().and_then(|c| c.implied_wheel_error.map(|e| (c, e))).map_or_else(
                na,
                |(c, e)| {
                    let se =
                        c.implied_wheel_error_se.map_or_else(na, |s| format!("{:.2}", 100.0 * s));
                    let band = c
                        .wheel_error_over_band
                        .map_or_else(na, |r| format!("{r:.2}× the bands' α − 1"));
                    format!("{:+.2} ± {se} % ({} logs; {band})", 100.0 * e, c.drift_logs)
                },
            )
        });
        row("spikes let through", &|m| {
            m.spikes.as_ref().map_or_else(na, |s| pct(&s.spikes_accepted))
        });
        row("genuine echoes rejected", &|m| {
            m.spikes.as_ref().map_or_else(na, |s| pct(&s.genuine_rejected))
        });
        row("measured y error", &|m| {
            err(m.intervals.as_ref().and_then(|i| i.error_y_m), 1000.0, "mm")
        });
        row("truth inside bands", &|m| m.bands.as_ref().map_or_else(na, |b| pct(&b.inside)));
        row("stretches inside bands", &|m| m.bands.as_ref().map_or_else(na, |b| pct(&b.segments)));
        row("band tightness x / y", &|m| {
            m.bands.as_ref().map_or_else(na, |b| {
                let t = |x: Option<f64>| x.map_or_else(na, |x| format!("{x:.1}"));
                format!("{} / {}", t(b.tightness_x), t(b.tightness_y))
            })
        });
        // Only when some variant adapted (the on-line calibration).
        if self.variants.iter().any(|v| v.aggregate.adaptation.is_some()) {
            let nees = |n: Option<crate::stats::NeesSummary>| {
                n.map_or_else(na, |n| {
                    format!(
                        "{:.2} in [{:.2}, {:.2}]{} (n {})",
                        n.mean_nees,
                        n.bounds_95[0],
                        n.bounds_95[1],
                        if n.consistent { "" } else { " ✗" },
                        n.n
                    )
                })
            };
            row("E_d NEES (on line)", &|m| {
                nees(m.adaptation.as_ref().and_then(|a| a.diameter_ratio_nees))
            });
            row("E_b NEES (on line)", &|m| {
                nees(m.adaptation.as_ref().and_then(|a| a.wheelbase_scale_nees))
            });
        }
        row("corrections", &|m| {
            m.outcomes
                .corrections
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        });
        row("lost / aborts", &|m| format!("{} / {}", m.outcomes.lost_events, m.outcomes.aborts));
        row("final error", &|m| {
            err(m.outcomes.final_error_x_m, 1000.0, "mm x")
                + "; "
                + &err(m.outcomes.final_error_y_m, 1000.0, "mm y")
        });

        let names: Vec<&str> = self.variants.iter().map(|v| v.name.as_str()).collect();
        let w0 = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "validation of {} log(s), notch tolerance {} mm",
            self.logs.len(),
            self.scoring.tolerance_m * 1000.0
        );
        for (k, name) in names.iter().enumerate() {
            let set = &self.variants[k].set;
            let _ = writeln!(
                out,
                "\n[{name}]{}",
                if set.is_empty() {
                    " the logs' own configuration".to_string()
                } else {
                    format!(" {}", set.join(", "))
                }
            );
            for (label, values) in &rows {
                let _ = writeln!(out, "  {label:<w0$}  {}", values[k]);
            }
        }
        for c in &self.comparisons {
            let _ = writeln!(
                out,
                "\n{} against {} (paired over logs; sign test):",
                c.variant, c.against
            );
            for (metric, d) in &c.deltas {
                let _ = writeln!(
                    out,
                    "  {metric:<24} mean Δ {:+.4}  better {} worse {} ties {}  p = {:.3}",
                    d.mean_delta,
                    d.sign_test.better,
                    d.sign_test.worse,
                    d.sign_test.ties,
                    d.sign_test.p_value
                );
            }
        }
        if !self.regressions.is_empty() {
            let _ = writeln!(out, "\nregressions against the previous report:");
            for r in &self.regressions {
                let _ = writeln!(out, "  {r}");
            }
        }
        if !self.gates.is_empty() {
            let _ = writeln!(out, "\ngates:");
            for g in &self.gates {
                let verdict = match (&g.not_judged, g.passed) {
                    (Some(_), _) => "n/a ",
                    (None, true) => "pass",
                    (None, false) => "FAIL",
                };
                let _ = write!(
                    out,
                    "  {verdict} [{}] {}: {} {} (is {})",
                    g.gate.variant, g.scenario, g.gate.metric, g.gate.condition, g.value
                );
                let _ = match &g.not_judged {
                    Some(why) => writeln!(out, ": not judged, {why}"),
                    None => writeln!(out),
                };
            }
        }
        out
    }
}
