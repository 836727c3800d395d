//! `agvtool tune --bands`: the band constants α = 1 + ε, β = 1 − ε
//! (§4.4.2; §9.3 proposes tuning them from the corrections) for each band
//! rule — the smallest ε whose bands hold the truth at the target rate on
//! half the logs (the fit runs), quoted with its Clopper–Pearson interval
//! on the other half (held out), beside the thesis' 1.01/0.99 on the same
//! held-out runs. Scoring and choice are `agv_validate::band_tuning`'s;
//! this module runs the replays (on all cores) and prints the table.

use agv_replay::LogInput;
use agv_types::config::BandRule;
use agv_validate::band_tuning::{
    BandScore, Candidate, RuleOutcome, Scored, Split, THESIS_EPSILON, choose,
};
use agv_validate::metrics::{Scoring, aggregate};
use agv_validate::{Observations, observe};
use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde::Serialize;

use crate::progress;

#[cfg(test)]
mod tests {
    #[test]
    fn zero_miss_trials_match_the_reference_figures() {
        // The two-sided 95 % interval we quote puts 2.5 % in each tail:
        // 368 checks for 99 %, 3 688 for 99.9 %. (The references' 299 and
        // 2 995 are the one-sided bound, 0.05^(1/n).)
        assert_eq!(super::zero_miss_trials(0.99), 368);
        assert_eq!(super::zero_miss_trials(0.999), 3688);
        let p = agv_validate::stats::Proportion::new(368, 368);
        assert!(p.ci_low >= 0.99, "{}", p.ci_low);
        let p = agv_validate::stats::Proportion::new(367, 367);
        assert!(p.ci_low < 0.99, "{}", p.ci_low);
    }
}

/// The band tuning of one log set.
#[derive(Debug, Clone, Serialize)]
pub struct BandTuning {
    /// Assignments every candidate replays with first (the calibrated
    /// odometric parameters, when `tune` estimated them).
    pub base: Vec<String>,
    pub fit_logs: Vec<String>,
    pub held_out_logs: Vec<String>,
    /// Every candidate's score on the fit runs.
    pub candidates: Vec<Scored>,
    pub rules: Vec<RuleOutcome>,
}

/// Why no band tuning can be done.
#[derive(Debug, thiserror::Error)]
pub enum BandTuningError {
    #[error("band tuning needs ground truth (/sim/truth) in every log: {source_name} has none")]
    NoTruth { source_name: String },
    #[error("band tuning needs at least 2 logs with truth (one to fit, one to hold out), got {0}")]
    TooFewLogs(usize),
    #[error("--band-target must lie in (0, 1), got {0}")]
    Target(f64),
    #[error(
        "no band constants up to the thesis' 1.01/0.99 hold the truth at {target} on the fit runs \
         with the logs' band rule: the odometric error is larger than the thesis assumed"
    )]
    NotReached { target: f64 },
}

fn score(
    inputs: &[&LogInput],
    candidate: &Candidate,
    base: &[String],
) -> Result<Option<BandScore>> {
    let variant = candidate.variant(base);
    let observed: Vec<Observations> = inputs
        .iter()
        .map(|input| {
            observe(input, &variant)
                .with_context(|| format!("{} with {}", input.source, variant.name))
        })
        .collect::<Result<_>>()?;
    let metrics = aggregate(&observed, &Scoring::default());
    Ok(metrics.bands.as_ref().map(BandScore::of))
}

/// Run the band tuning over `inputs` (sorted as given).
pub fn tune_bands(
    inputs: &[LogInput],
    base: &[String],
    epsilons: &[f64],
    target: f64,
) -> Result<BandTuning> {
    if !(target > 0.0 && target < 1.0) {
        bail!(BandTuningError::Target(target));
    }
    if let Some(input) = inputs.iter().find(|i| i.truth.is_empty()) {
        bail!(BandTuningError::NoTruth { source_name: input.source.clone() });
    }
    if inputs.len() < 2 {
        bail!(BandTuningError::TooFewLogs(inputs.len()));
    }
    let split = Split::alternate(inputs.len());
    let fit: Vec<&LogInput> = split.fit.iter().map(|&i| &inputs[i]).collect();
    let held: Vec<&LogInput> = split.held_out.iter().map(|&i| &inputs[i]).collect();
    let rules = [BandRule::Thesis, BandRule::Sound];
    let candidates: Vec<Candidate> = rules
        .iter()
        .flat_map(|&rule| epsilons.iter().map(move |&epsilon| Candidate { rule, epsilon }))
        .collect();
    let bar = progress::bar(candidates.len() as u64, "tuning bands");
    let scored: Vec<Option<Scored>> = candidates
        .par_iter()
        .map(|c| {
            let s = score(&fit, c, base).map(|fit| fit.map(|fit| Scored { candidate: *c, fit }));
            bar.inc(1);
            s
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let scored: Vec<Scored> = scored.into_iter().flatten().collect();
    let outcomes = rules
        .par_iter()
        .map(|&rule| -> Result<RuleOutcome> {
            let chosen = choose(&scored, rule, target);
            let chosen_held_out = match &chosen {
                Some(c) => score(&held, &c.candidate, base)?,
                None => None,
            };
            let thesis = Candidate { rule, epsilon: THESIS_EPSILON };
            let thesis_held_out = score(&held, &thesis, base)?;
            Ok(RuleOutcome {
                rule,
                target,
                held_out_reaches_target: chosen_held_out.map(|s| s.reaches(target)),
                chosen,
                chosen_held_out,
                thesis_held_out,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(BandTuning {
        base: base.to_vec(),
        fit_logs: fit.iter().map(|i| i.source.clone()).collect(),
        held_out_logs: held.iter().map(|i| i.source.clone()).collect(),
        candidates: scored,
        rules: outcomes,
    })
}

fn pct(p: &agv_validate::stats::Proportion) -> String {
    match p.rate {
        Some(r) => format!(
            "{:.2} % [{:.2}, {:.2}] n={}",
            100.0 * r,
            100.0 * p.ci_low,
            100.0 * p.ci_high,
            p.trials
        ),
        None => "n/a".into(),
    }
}

fn tight(s: &BandScore) -> String {
    let t = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{v:.2}"));
    format!("{} / {} / {}", t(s.tightness_x), t(s.tightness_y), t(s.tightness_heading))
}

/// Independent checks needed, all passing, for the lower end of the
/// two-sided Clopper–Pearson 95 % interval to reach `target`: the
/// smallest n with `0.025^(1/n) ≥ target` (368 for 99 %).
pub fn zero_miss_trials(target: f64) -> u64 {
    (0.025f64.ln() / target.ln()).ceil() as u64
}

/// The table `tune --bands` prints.
pub fn summary_text(t: &BandTuning) -> String {
    let mut out = format!(
        "band constants α = 1+ε, β = 1−ε: chosen on {} fit logs, quoted on {} held-out logs\n",
        t.fit_logs.len(),
        t.held_out_logs.len()
    );
    if !t.base.is_empty() {
        out.push_str(&format!("  replayed with {}\n", t.base.join(", ")));
    }
    for r in &t.rules {
        let rule = match r.rule {
            BandRule::Thesis => "thesis",
            BandRule::Sound => "sound",
        };
        out.push_str(&format!("  rule {rule}, target {:.1} %:\n", 100.0 * r.target));
        match (&r.chosen, &r.chosen_held_out) {
            (Some(c), Some(h)) => {
                out.push_str(&format!(
                    "    chosen ε = {} (α = {}, β = {}); fit stretches {}\n",
                    c.candidate.epsilon,
                    c.candidate.alpha(),
                    c.candidate.beta(),
                    pct(&c.fit.stretches)
                ));
                out.push_str(&format!(
                    "    held out: stretches {}, frames {}, tightness x/y/θ {}{}\n",
                    pct(&h.stretches),
                    pct(&h.frames),
                    tight(h),
                    if h.reaches(r.target) { "" } else { "  (BELOW the target)" }
                ));
                if h.stretches.ci_low < r.target {
                    out.push_str(&format!(
                        "    (the held-out stretches do not establish {:.1} % at 95 % confidence: \
                         that needs the Clopper–Pearson lower bound above it, e.g. {} stretches \
                         without a miss)\n",
                        100.0 * r.target,
                        zero_miss_trials(r.target)
                    ));
                }
            }
            _ => out.push_str("    no ε tried reaches the target on the fit runs\n"),
        }
        if let Some(h) = &r.thesis_held_out {
            out.push_str(&format!(
                "    thesis 1.01/0.99, held out: stretches {}, frames {}, tightness x/y/θ {}\n",
                pct(&h.stretches),
                pct(&h.frames),
                tight(h)
            ));
        }
    }
    out
}
