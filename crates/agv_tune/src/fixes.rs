//! E_d and E_b from the position fixes alone (issue 11: rig logs without
//! ground truth): each log is replayed with the core's on-line estimator
//! (`agv_guidance::guidance::adapt`, in batch form: no random walk, a wide
//! prior), whose posterior per log is combined here.
//!
//! Per log and factor, the posterior `N(μ, σ²)` of a prior `N(base, σ₀²)`
//! carries the data's information `I = 1/σ² − 1/σ₀²` and mean
//! `m = (μ/σ² − base/σ₀²)/I`; the logs combine as `Σ I m / Σ I` with
//! variance `1/Σ I` (the factors' correlation within a log is left out:
//! the estimator reports only the marginal σ). A factor whose combined
//! information is too small is reported not identifiable, with what would
//! settle it, never as a number.
//!
//! Invariant (tests below): a log that saw nothing (σ = σ₀) contributes
//! nothing; combining a log with itself halves the variance.

use agv_types::state::AdaptationState;
use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};

use crate::TuneError;
use crate::params::Estimate;

/// One log's posterior, with the prior it started from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixRun {
    pub state: AdaptationState,
    /// Configured E_d and E_b (the prior means).
    pub base: [f64; 2],
    pub prior_sigma: f64,
}

/// What the fixes determine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FixEstimate {
    pub diameter_ratio: Estimate,
    /// `None` when not identifiable (see `wheelbase_note`).
    pub wheelbase_scale: Option<Estimate>,
    /// Why E_b is not given, and what would settle it.
    pub wheelbase_note: Option<String>,
    /// Estimator updates (windows between two measured headings).
    pub updates: u64,
    pub logs: usize,
}

/// Largest σ of a factor reported as identified (0.2 %: a tenth of the
/// errors UMBmark finds on a rig).
pub const MAX_SIGMA: f64 = 0.002;

fn combine(runs: &[FixRun], k: usize) -> Option<(f64, f64)> {
    let (mut info, mut weighted) = (0.0, 0.0);
    for r in runs {
        let (mu, sigma) = match k {
            0 => (r.state.diameter_ratio, r.state.diameter_ratio_sigma),
            _ => (r.state.wheelbase_scale, r.state.wheelbase_scale_sigma),
        };
        let i_post = 1.0 / (sigma * sigma);
        let i_prior = 1.0 / (r.prior_sigma * r.prior_sigma);
        let i = i_post - i_prior;
        if !(i.is_finite() && i > 1e-9 * i_prior) {
            continue;
        }
        let m = (mu * i_post - r.base[k] * i_prior) / i;
        info += i;
        weighted += i * m;
    }
    (info > 0.0).then(|| (weighted / info, (1.0 / info).sqrt()))
}

fn estimate(value: f64, sd: f64, confidence: f64) -> Option<Estimate> {
    let q = Normal::new(0.0, 1.0).ok()?.inverse_cdf(1.0 - 0.5 * (1.0 - confidence));
    (value.is_finite() && sd.is_finite()).then_some(Estimate {
        value,
        sd,
        lo: value - q * sd,
        hi: value + q * sd,
    })
}

/// Combine the logs' posteriors; `confidence` for the intervals (normal:
/// the estimator's σ are model σ, not residual estimates).
pub fn from_fixes(runs: &[FixRun], confidence: f64) -> Result<FixEstimate, TuneError> {
    if runs.is_empty() {
        return Err(TuneError::NoRuns);
    }
    let updates: u64 = runs.iter().map(|r| r.state.fixes).sum();
    let Some((d, d_sd)) = combine(runs, 0).filter(|(_, sd)| *sd <= MAX_SIGMA) else {
        return Err(TuneError::TooFewFixes {
            updates,
            detail: "no pair of lateral corrections 0.5 m or more apart determines the \
                     diameter ratio to 0.2 %: drive beside a correction board for a few metres"
                .into(),
        });
    };
    let diameter_ratio = estimate(d, d_sd, confidence).ok_or(TuneError::IllConditioned {
        what: "diameter ratio from fixes",
        detail: format!("{d} ± {d_sd}"),
    })?;
    let (wheelbase_scale, wheelbase_note) = match combine(runs, 1) {
        Some((b, sd)) if sd <= MAX_SIGMA => (estimate(b, sd, confidence), None),
        other => (
            None,
            Some(format!(
                "the wheelbase is not identifiable from the fixes (σ of E_b {}): the heading \
                 was measured only on straight runs; turn between two boards (a curve with a \
                 correction board before and after it)",
                other.map_or("unchanged from the prior".to_string(), |(_, sd)| format!("{sd:.2e}"))
            )),
        ),
    };
    Ok(FixEstimate { diameter_ratio, wheelbase_scale, wheelbase_note, updates, logs: runs.len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(d: f64, d_sd: f64, b_sd: f64) -> FixRun {
        FixRun {
            state: AdaptationState {
                diameter_ratio: d,
                wheelbase_scale: 1.0,
                diameter_ratio_sigma: d_sd,
                wheelbase_scale_sigma: b_sd,
                fixes: 10,
                band_epsilon: None,
            },
            base: [1.0, 1.0],
            prior_sigma: 0.05,
        }
    }

    #[test]
    fn logs_combine_by_information_and_unseen_factors_are_not_reported() {
        let one = from_fixes(&[run(1.003, 0.001, 0.05)], 0.95).unwrap();
        let two = from_fixes(&[run(1.003, 0.001, 0.05), run(1.003, 0.001, 0.05)], 0.95).unwrap();
        // The prior's share is removed: the data's mean, a little past μ.
        assert!((one.diameter_ratio.value - 1.003).abs() < 1e-5, "{one:?}");
        let ratio = two.diameter_ratio.sd / one.diameter_ratio.sd;
        assert!((ratio - 0.5f64.sqrt()).abs() < 1e-9, "{ratio}");
        assert!(
            one.diameter_ratio.contains(1.003)
                && (one.diameter_ratio.hi - 1.003 - 1.96 * one.diameter_ratio.sd).abs() < 1e-4
        );
        // E_b never measured (σ = prior): no number, a note.
        assert!(one.wheelbase_scale.is_none());
        assert!(one.wheelbase_note.as_deref().unwrap().contains("turn between two boards"));
        // Nothing determined: refused with what is missing.
        let e = from_fixes(&[run(1.0, 0.05, 0.05)], 0.95).unwrap_err();
        assert!(e.to_string().contains("beside a correction board"), "{e}");
    }
}
