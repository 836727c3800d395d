//! Tuning the odometric band constants α and β (§4.4.2; §9.3 proposes
//! setting them from the history of corrections) against ground truth.
//!
//! The bands grow each interval by the counted wheel travel scaled by
//! α ≥ 1 (upper) and β ≤ 1 (lower); the thesis takes 1.01 and 0.99. A
//! candidate here is `α = 1 + ε, β = 1 − ε` for one band rule. It is
//! scored by replaying logs with it (`agvtool tune --bands` runs the
//! replays; this module only scores and chooses) on two measures of
//! [`BandMetrics`]: the truth inside the bands at every frame, and — the
//! independent checks the Clopper–Pearson interval is honest for — the
//! share of stretches between notch fixes with the truth inside at every
//! frame ([`crate::metrics::band_segments`]).
//!
//! Invariants (tests below): the chosen ε is the smallest candidate whose
//! *fit* runs reach the target on both measures, so it never depends on
//! the held-out runs it is then quoted on; candidates are taken in
//! increasing ε whatever order they are given in; the split into fit and
//! held-out runs is a pure function of the number of logs (alternate logs
//! in the caller's sorted order); no choice is made when no candidate
//! reaches the target, and the caller says so.

use agv_types::config::BandRule;
use serde::{Deserialize, Serialize};

use crate::metrics::BandMetrics;
use crate::stats::Proportion;
use crate::variant::Variant;

/// ε of the thesis' constants (α = 1.01, β = 0.99).
pub const THESIS_EPSILON: f64 = 0.01;

/// The candidates tried by default: 0 to the thesis' 0.01.
pub const DEFAULT_EPSILONS: [f64; 12] =
    [0.0, 0.0005, 0.001, 0.0015, 0.002, 0.0025, 0.003, 0.004, 0.005, 0.006, 0.008, 0.01];

/// One (rule, ε) candidate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub rule: BandRule,
    pub epsilon: f64,
}

impl Candidate {
    pub fn alpha(&self) -> f64 {
        1.0 + self.epsilon
    }

    pub fn beta(&self) -> f64 {
        1.0 - self.epsilon
    }

    /// The variant that replays a log with this candidate (and any
    /// assignments `base` makes first, e.g. a calibrated geometry).
    pub fn variant(&self, base: &[String]) -> Variant {
        let rule = match self.rule {
            BandRule::Thesis => "thesis",
            BandRule::Sound => "sound",
        };
        let mut set = base.to_vec();
        set.push(format!("bands.alpha={}", self.alpha()));
        set.push(format!("bands.beta={}", self.beta()));
        set.push(format!("bands.rule=\"{rule}\""));
        Variant { name: format!("{rule}-eps{}", self.epsilon), set }
    }
}

/// What a candidate achieved on a set of runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandScore {
    /// Frames with the truth inside all three bands.
    pub frames: Proportion,
    /// Stretches between notch fixes with the truth inside throughout.
    pub stretches: Proportion,
    /// Median half-width ÷ median |true error| (smaller is tighter).
    pub tightness_x: Option<f64>,
    pub tightness_y: Option<f64>,
    pub tightness_heading: Option<f64>,
}

impl BandScore {
    pub fn of(bands: &BandMetrics) -> Self {
        Self {
            frames: bands.inside,
            stretches: bands.segments,
            tightness_x: bands.tightness_x,
            tightness_y: bands.tightness_y,
            tightness_heading: bands.tightness_heading,
        }
    }

    /// Both measures at least `target` (a rate of runs with no frames or
    /// stretches never does).
    pub fn reaches(&self, target: f64) -> bool {
        let at_least = |p: &Proportion| p.rate.is_some_and(|r| r >= target);
        at_least(&self.frames) && at_least(&self.stretches)
    }
}

/// A candidate and its score on the fit runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scored {
    pub candidate: Candidate,
    pub fit: BandScore,
}

/// The smallest ε of `rule` whose fit score reaches `target`.
pub fn choose(scored: &[Scored], rule: BandRule, target: f64) -> Option<Scored> {
    let mut of_rule: Vec<&Scored> = scored.iter().filter(|s| s.candidate.rule == rule).collect();
    of_rule.sort_by(|a, b| a.candidate.epsilon.total_cmp(&b.candidate.epsilon));
    of_rule.into_iter().find(|s| s.fit.reaches(target)).copied()
}

/// Indices of the fit and the held-out logs: alternate logs of the
/// caller's (sorted) order, the first to the fit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    pub fit: Vec<usize>,
    pub held_out: Vec<usize>,
}

impl Split {
    pub fn alternate(logs: usize) -> Self {
        let (fit, held_out) = (0..logs).partition(|i| i % 2 == 0);
        Self { fit, held_out }
    }
}

/// The outcome for one rule: the choice on the fit runs, and the chosen
/// and the thesis' constants scored on the held-out runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RuleOutcome {
    pub rule: BandRule,
    pub target: f64,
    /// `None`: no candidate reached the target on the fit runs.
    pub chosen: Option<Scored>,
    pub chosen_held_out: Option<BandScore>,
    pub thesis_held_out: Option<BandScore>,
    /// Whether the chosen constants also reach the target on the held-out
    /// runs, with the stretches' Clopper–Pearson lower bound.
    pub held_out_reaches_target: Option<bool>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(frames: (u64, u64), stretches: (u64, u64)) -> BandScore {
        BandScore {
            frames: Proportion::new(frames.0, frames.1),
            stretches: Proportion::new(stretches.0, stretches.1),
            tightness_x: None,
            tightness_y: None,
            tightness_heading: None,
        }
    }

    fn scored(rule: BandRule, epsilon: f64, fit: BandScore) -> Scored {
        Scored { candidate: Candidate { rule, epsilon }, fit }
    }

    #[test]
    fn the_smallest_epsilon_reaching_the_target_on_both_measures_is_chosen() {
        let all = [
            // Given out of order: the choice sorts by ε.
            scored(BandRule::Thesis, 0.004, score((998, 1000), (199, 200))),
            scored(BandRule::Thesis, 0.0, score((800, 1000), (150, 200))),
            // Frames reach the target, stretches do not.
            scored(BandRule::Thesis, 0.002, score((995, 1000), (196, 200))),
            scored(BandRule::Thesis, 0.01, score((1000, 1000), (200, 200))),
            scored(BandRule::Sound, 0.001, score((1000, 1000), (200, 200))),
        ];
        let c = choose(&all, BandRule::Thesis, 0.99).unwrap();
        assert_eq!(c.candidate.epsilon, 0.004);
        assert_eq!(choose(&all, BandRule::Sound, 0.99).unwrap().candidate.epsilon, 0.001);
        assert!(choose(&all, BandRule::Thesis, 0.9999).is_none_or(|c| c.candidate.epsilon == 0.01));
        assert!(choose(&all[..3], BandRule::Thesis, 0.999).is_none());
        // No trials never reach a target.
        assert!(!score((0, 0), (0, 0)).reaches(0.0));
    }

    #[test]
    fn the_split_alternates_and_covers_every_log_once() {
        let s = Split::alternate(5);
        assert_eq!(s.fit, vec![0, 2, 4]);
        assert_eq!(s.held_out, vec![1, 3]);
        assert_eq!(Split::alternate(0), Split { fit: vec![], held_out: vec![] });
    }

    #[test]
    fn a_candidate_is_a_variant_of_its_constants() {
        let c = Candidate { rule: BandRule::Sound, epsilon: 0.004 };
        assert_eq!((c.alpha(), c.beta()), (1.004, 0.996));
        let v = c.variant(&["geometry.wheelbase_m=0.72".into()]);
        assert_eq!(v.name, "sound-eps0.004");
        assert_eq!(
            v.set,
            [
                "geometry.wheelbase_m=0.72",
                "bands.alpha=1.004",
                "bands.beta=0.996",
                "bands.rule=\"sound\""
            ]
        );
    }
}
