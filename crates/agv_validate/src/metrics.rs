//! The metrics of one replay, computed from its [`Observations`], and
//! their aggregation over logs.
//!
//! * Notches: detections are matched one to one to true passages of the
//!   same sensor and board whose notch centre lies within `tolerance_m` of
//!   the detection's claim (closest pairs first) and that the detection
//!   followed by at most [`MAX_DETECTION_DELAY_S`]. Precision counts every
//!   detection; recall counts the *eligible* passages (visible while
//!   datproc watched the board, see [`crate::collect`]).
//! * Intervals: coverage of each sensor's end-point interval against the
//!   claimed `sensor_confidence` (eq. 8.23: 97.5 %) — a calibration claim,
//!   checked two-sided with the Clopper–Pearson interval — and of (y, θ')
//!   against the `sensor_confidence²` (≈ 95 %) it claims at least (§8.9,
//!   eqs. 8.24–8.26).
//! * Bands: the share of frames whose true pose is inside the bands, and
//!   tightness: median half-width ÷ median |true error| per coordinate, so
//!   that a band cannot pass by being wide.
//!
//! * Consistency (truth-free, issue 24 §3): the raw readings' scatter
//!   about their own lines against the characterisation's σ
//!   ([`crate::collect::ScatterCheck`]): the ratio of observed to claimed
//!   σ, `√(Σ RSS/σ² ÷ Σ dof)`, with its χ² interval, and the rate of
//!   standardised residuals beyond 3 against the Gaussian 0.27 %. Scored
//!   on every log, with or without truth.
//!
//! Invariant: a metric that needs ground truth is `None` for a log without
//! it ("not available", never zero); aggregation adds counts and pools
//! values, so the aggregate of one log equals that log's metrics.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::collect::{DetectionVerdict, Observations};
use crate::stats::{ErrorSummary, Proportion, median};

/// A detection may follow its passage by at most this long (the rear edge
/// must pass and the mid-depth crossing be read, §8.7).
pub const MAX_DETECTION_DELAY_S: f64 = 5.0;
/// ... and precede it by at most this (the passage is interpolated between
/// transmits and the estimate drifts).
pub const MAX_DETECTION_LEAD_S: f64 = 0.5;

/// How a validation scores.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scoring {
    /// A detection within this of a true notch centre matches it.
    pub tolerance_m: f64,
}

impl Default for Scoring {
    fn default() -> Self {
        Self { tolerance_m: 0.02 }
    }
}

/// Passages left after each eligibility rule (`crate::collect::Ineligible`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Eligibility {
    pub passages: u64,
    pub visible: u64,
    pub watched: u64,
    pub with_history: u64,
}

/// Notch detection against truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NotchMetrics {
    pub detections: u64,
    pub eligible_passages: u64,
    /// Passages the detector could not see or datproc did not watch.
    pub ineligible_passages: u64,
    /// The eligibility rules cumulatively: every true passage, then those
    /// left after each rule in turn (visible → watched → history =
    /// eligible); recall's denominator is the last.
    #[serde(default)]
    pub eligibility: Eligibility,
    /// Recall per situation, `"board B notch N SENSOR"` (indices from 0):
    /// seeds vary the noise, not the geometry, so a miss that repeats on
    /// one notch is one situation, not many independent failures.
    #[serde(default)]
    pub recall_by_notch: BTreeMap<String, Proportion>,
    pub matched: u64,
    pub precision: Proportion,
    pub recall: Proportion,
    pub f1: Option<f64>,
    /// Claimed − true notch centre of matched detections, metres.
    pub position_error_m: Option<ErrorSummary>,
    /// The core's verdicts on unmatched (false) detections.
    pub false_identified: u64,
    pub false_spurious: u64,
    pub false_ambiguous: u64,
    /// Matched detections the core called spurious or ambiguous.
    pub true_but_refused: u64,
}

/// (y, θ') measurements against truth (§8.8, §8.9).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntervalMetrics {
    /// The claimed coverage of one end-point interval (eq. 8.23:
    /// `sensor_confidence`, 0.975), `None` when the pooled logs claim
    /// different ones.
    pub nominal: Option<f64>,
    /// End-point intervals of both sensors, pooled: the claim of eq. 8.23.
    pub end_points: Proportion,
    /// The nominal lies inside the end points' Clopper–Pearson interval:
    /// the intervals are calibrated (neither too narrow nor too wide).
    pub nominal_inside: Option<bool>,
    /// `|end-point coverage − nominal|`: the calibration's error as a
    /// tolerance (issue 24: a gate on it does not flip with the number of
    /// logs, as `nominal_inside` does, whose interval narrows with them
    /// and treats correlated end points as independent trials).
    #[serde(default)]
    pub end_points_off: Option<f64>,
    /// Both sensors inside at once (claimed `nominal²`, §8.9).
    pub both_end_points: Proportion,
    /// (y, θ') inside the intervals of eqs. 8.25, 8.26, each and jointly.
    /// These bound the end-point box (eq. 8.26 takes its corners), so they
    /// claim *at least* `nominal²`.
    pub y: Proportion,
    pub heading: Proportion,
    pub joint: Proportion,
    /// The joint coverage is not significantly below `nominal²` (the
    /// Clopper–Pearson upper bound reaches it).
    pub joint_at_least_nominal: Option<bool>,
    /// `max(0, nominal² − joint coverage)`: how far (y, θ') falls short
    /// of its claim, as a tolerance.
    #[serde(default)]
    pub joint_shortfall: Option<f64>,
    pub median_half_width_rear_m: Option<f64>,
    pub median_half_width_front_m: Option<f64>,
    pub error_y_m: Option<ErrorSummary>,
    pub error_heading_rad: Option<ErrorSummary>,
    pub median_half_y_m: Option<f64>,
    pub median_half_heading_rad: Option<f64>,
    /// Line fits: compensated − true perpendicular distance per sensor.
    pub rear_distance_error_m: Option<ErrorSummary>,
    pub front_distance_error_m: Option<ErrorSummary>,
}

/// The spike rule (§8.3) against the echoes' truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpikeMetrics {
    /// Share of true spikes (spurious readings, split echoes beyond the
    /// spike threshold) the rule let through to the regression.
    pub spikes_accepted: Proportion,
    /// Share of genuine echoes it rejected.
    pub genuine_rejected: Proportion,
    /// Rejections no echo of the truth explains (should be 0).
    pub unmatched_rejections: u64,
    /// Readings the ranger dropped before the rule (out of range).
    #[serde(default)]
    pub readings_dropped: u64,
}

/// Position fixes against truth, by the widest correction of the frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FixMetrics {
    pub fixes: u64,
    pub error_x_m: Option<ErrorSummary>,
    pub error_y_m: Option<ErrorSummary>,
    pub error_heading_rad: Option<ErrorSummary>,
    /// After full (notch) fixes: the error along the path.
    pub full_error_along_m: Option<ErrorSummary>,
    /// After lateral fixes: the error across the path.
    pub lateral_error_across_m: Option<ErrorSummary>,
}

/// Odometric error bands against truth (§4.4.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BandMetrics {
    pub frames: u64,
    /// Truth inside all three bands.
    pub inside: Proportion,
    pub inside_x: Proportion,
    pub inside_y: Proportion,
    pub inside_heading: Proportion,
    /// Stretches between full corrections (a notch fix resets all three
    /// bands, so stretches are nearly independent checks, unlike
    /// consecutive frames) with the truth inside all three bands at every
    /// frame: the coverage α/β tuning quotes (see [`band_segments`]).
    pub segments: Proportion,
    /// Median half-width ÷ median |true error|, per coordinate.
    pub tightness_x: Option<f64>,
    pub tightness_y: Option<f64>,
    pub tightness_heading: Option<f64>,
    /// Estimate − truth over the run.
    pub error_x_m: Option<ErrorSummary>,
    pub error_y_m: Option<ErrorSummary>,
    pub error_heading_rad: Option<ErrorSummary>,
    /// NEES needs a covariance; the core's estimate carries bands only.
    pub nees: Option<f64>,
}

/// Truth-free outcomes: what any log (a rig's too) can be scored on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutcomeMetrics {
    pub logs: u64,
    pub frames: u64,
    pub distance_m: Option<f64>,
    pub corrections: BTreeMap<String, u64>,
    pub refusals: BTreeMap<String, u64>,
    pub lost_events: u64,
    pub aborts: u64,
    /// Final statuses, counted.
    pub final_status: BTreeMap<String, u64>,
    pub notch_identified: u64,
    pub notch_spurious: u64,
    pub notch_ambiguous: u64,
    /// Notch detector front edges and rejections by reason (§8.6, §8.7).
    pub notch_front_edges: u64,
    pub notch_rejections: BTreeMap<String, u64>,
    /// Share of detections matched to a board notch by the core.
    pub identified_share: Proportion,
    /// Corrections' changes to the estimate (innovations).
    pub innovation_dx_m: Option<ErrorSummary>,
    pub innovation_dy_m: Option<ErrorSummary>,
    pub innovation_dheading_rad: Option<ErrorSummary>,
    /// Final estimate − truth, pooled over logs.
    pub final_error_x_m: Option<ErrorSummary>,
    pub final_error_y_m: Option<ErrorSummary>,
    pub final_error_heading_rad: Option<ErrorSummary>,
}

/// All metrics of one log, or of many pooled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Logs with ground truth among those scored.
    pub logs_with_truth: u64,
    pub outcomes: OutcomeMetrics,
    /// `None`: no log had truth (not available, not zero).
    pub notch: Option<NotchMetrics>,
    pub intervals: Option<IntervalMetrics>,
    /// `None` also for logs without `/sim/echoes`.
    pub spikes: Option<SpikeMetrics>,
    pub fixes: Option<FixMetrics>,
    pub bands: Option<BandMetrics>,
    /// The on-line odometric calibration against truth (`None` unless the
    /// core adapted and the truth has wheel travel).
    #[serde(default)]
    pub adaptation: Option<AdaptationMetrics>,
    /// Truth-free checks (`None` when no quiet interval was seen).
    #[serde(default)]
    pub consistency: Option<ConsistencyMetrics>,
}

/// The truth-free consistency of the sonar with its characterisation and
/// of the odometry with the bands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConsistencyMetrics {
    /// The relative wheel error the heading corrections imply
    /// (`crate::collect::DriftCheck`): the travel-weighted mean over the
    /// logs, its standard error over logs (the logs are the independent
    /// units), and |mean| over the bands' allowance `α − 1`.
    pub implied_wheel_error: Option<f64>,
    pub implied_wheel_error_se: Option<f64>,
    pub wheel_error_over_band: Option<f64>,
    pub drift_logs: u64,
    /// Quiet sensor intervals and their raw readings.
    pub intervals: u64,
    pub readings: u64,
    /// Observed raw σ ÷ the characterisation's, and its 95 % interval
    /// (χ² with the pooled degrees of freedom).
    pub raw_scatter_ratio: f64,
    pub raw_scatter_ratio_ci95: [f64; 2],
    /// `|ratio − 1|`: how far the observed σ is from the claim, as a
    /// fraction (what the gate bounds: a tolerance whose verdict does not
    /// flip with the number of logs).
    pub raw_scatter_off: f64,
    /// Standardised residuals beyond 3, against [`GAUSSIAN_TAIL_RATE`].
    pub raw_tail: Proportion,
    pub raw_tail_over_gaussian: Option<f64>,
}

/// P(|z| > 3) for a standard normal z.
pub const GAUSSIAN_TAIL_RATE: f64 = 0.002_699_796;

/// The on-line calibration's σ against truth, one value per log at its
/// last frame (`crate::adaptation`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptationMetrics {
    pub logs: u64,
    /// E_d: estimate − truth, and the NEES check of its σ.
    pub diameter_ratio_error: Option<ErrorSummary>,
    pub diameter_ratio_nees: Option<crate::stats::NeesSummary>,
    pub median_diameter_ratio_sigma: Option<f64>,
    /// E_b, over the logs whose truth determines it (they turned).
    pub wheelbase_scale_error: Option<ErrorSummary>,
    pub wheelbase_scale_nees: Option<crate::stats::NeesSummary>,
    pub median_wheelbase_scale_sigma: Option<f64>,
}

/// The matched pairs of one log: `(detection index, passage index, error)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NotchMatch {
    pub detection: usize,
    pub passage: usize,
    /// Claimed − true notch centre, metres.
    pub error_m: f64,
}

/// One-to-one matching of detections to passages, closest pairs first.
pub fn match_notches(obs: &Observations, scoring: &Scoring) -> Vec<NotchMatch> {
    let mut candidates = Vec::new();
    for (di, d) in obs.detections.iter().enumerate() {
        let Some(claim) = d.claimed_true_x_m else { continue };
        for (pi, p) in obs.passages.iter().enumerate() {
            let Some(notch_x) = p.notch_x_m else { continue };
            let lag_s = (d.stamp_ns as f64 - p.passage.stamp_ns as f64) * 1e-9;
            if p.passage.sensor != d.sensor
                || p.passage.board != d.board
                || !(-MAX_DETECTION_LEAD_S..=MAX_DETECTION_DELAY_S).contains(&lag_s)
            {
                continue;
            }
            let error_m = claim - notch_x;
            if error_m.abs() <= scoring.tolerance_m {
                candidates.push(NotchMatch { detection: di, passage: pi, error_m });
            }
        }
    }
    candidates.sort_by(|a, b| {
        a.error_m.abs().total_cmp(&b.error_m.abs()).then(a.detection.cmp(&b.detection))
    });
    let mut used_d = vec![false; obs.detections.len()];
    let mut used_p = vec![false; obs.passages.len()];
    let mut out = Vec::new();
    for c in candidates {
        if !used_d[c.detection] && !used_p[c.passage] {
            used_d[c.detection] = true;
            used_p[c.passage] = true;
            out.push(c);
        }
    }
    out.sort_by_key(|m| m.detection);
    out
}

/// Pooled raw material of the metrics (what aggregation adds up).
#[derive(Debug, Clone, Default)]
struct Pool {
    logs: u64,
    logs_with_truth: u64,
    logs_with_sonar_truth: u64,
    frames: u64,
    distance_m: f64,
    corrections: BTreeMap<String, u64>,
    refusals: BTreeMap<String, u64>,
    lost: u64,
    aborts: u64,
    front_edges: u64,
    rejections: BTreeMap<String, u64>,
    final_status: BTreeMap<String, u64>,
    verdicts: [u64; 3],
    innov: [Vec<f64>; 3],
    final_err: [Vec<f64>; 3],
    // notch
    detections: u64,
    eligible: u64,
    ineligible: u64,
    eligibility: Eligibility,
    /// Per (board, notch, sensor): eligible passages found, and all.
    recall_by_notch: BTreeMap<String, (u64, u64)>,
    matched: u64,
    matched_eligible: u64,
    notch_err: Vec<f64>,
    false_verdicts: [u64; 3],
    true_refused: u64,
    // intervals
    nominals: Vec<f64>,
    iv_ends: u64,
    iv_both: u64,
    iv_end_half: [Vec<f64>; 2],
    iv_n: u64,
    /// Measurements whose end points could be scored (a rig record).
    iv_end_n: u64,
    iv_y: u64,
    iv_h: u64,
    iv_joint: u64,
    iv_err: [Vec<f64>; 2],
    iv_half: [Vec<f64>; 2],
    iv_dist: [Vec<f64>; 2],
    // spikes: rejected, accepted, genuine rejected, genuine accepted
    spikes: [u64; 4],
    unmatched_rejections: u64,
    readings_dropped: u64,
    // fixes
    fix_err: [Vec<f64>; 3],
    fix_along: Vec<f64>,
    fix_across: Vec<f64>,
    // bands
    b_n: u64,
    b_in: [u64; 4],
    b_segments: u64,
    b_segments_inside: u64,
    b_half: [Vec<f64>; 3],
    b_err: [Vec<f64>; 3],
    // adaptation: E_d, E_b errors, NEES, σ
    a_err: [Vec<f64>; 2],
    a_nees: [Vec<f64>; 2],
    a_sigma: [Vec<f64>; 2],
    // the truth-free scatter check
    scatter: crate::collect::ScatterCheck,
    // the drift check: per log (implied wheel error, travel, allowance)
    drift: Vec<(f64, f64, f64)>,
}

fn verdict_index(v: DetectionVerdict) -> usize {
    match v {
        DetectionVerdict::Identified => 0,
        DetectionVerdict::Spurious => 1,
        DetectionVerdict::Ambiguous => 2,
    }
}

impl Pool {
    /// The notch detections against the passages' truth (logs with sonar
    /// truth only).
    fn add_notches(&mut self, obs: &Observations, scoring: &Scoring) {
        let matches = match_notches(obs, scoring);
        let mut matched_d = vec![false; obs.detections.len()];
        let mut matched_p = vec![false; obs.passages.len()];
        for m in &matches {
            if let Some(hit) = matched_p.get_mut(m.passage) {
                *hit = true;
            }
            matched_d[m.detection] = true;
            self.notch_err.push(m.error_m);
            if obs.passages[m.passage].eligible {
                self.matched_eligible += 1;
            }
            if obs.detections[m.detection].verdict != DetectionVerdict::Identified {
                self.true_refused += 1;
            }
        }
        for (d, matched) in obs.detections.iter().zip(&matched_d) {
            if d.claimed_true_x_m.is_none() {
                continue;
            }
            self.detections += 1;
            if !matched {
                self.false_verdicts[verdict_index(d.verdict)] += 1;
            }
        }
        self.matched += matches.len() as u64;
        for (p, hit) in obs.passages.iter().zip(&matched_p) {
            if p.eligible {
                let key = format!(
                    "board {} notch {} {}",
                    p.passage.board,
                    p.passage.notch,
                    p.passage.sensor.name()
                );
                let counts = self.recall_by_notch.entry(key).or_default();
                counts.0 += u64::from(*hit);
                counts.1 += 1;
            }
        }
        for p in &obs.passages {
            use crate::collect::Ineligible;
            let e = &mut self.eligibility;
            let left = match p.ineligible {
                Some(Ineligible::NotVisible) => 0,
                Some(Ineligible::NotWatched) => 1,
                Some(Ineligible::NoHistory) => 2,
                None => 3,
            };
            e.passages += 1;
            e.visible += u64::from(left >= 1);
            e.watched += u64::from(left >= 2);
            e.with_history += u64::from(left >= 3);
        }
        let eligible = obs.passages.iter().filter(|p| p.eligible).count() as u64;
        self.eligible += eligible;
        self.ineligible += obs.passages.len() as u64 - eligible;
    }
}

impl Pool {
    fn add(&mut self, obs: &Observations, scoring: &Scoring) {
        self.logs += 1;
        self.frames += obs.frames;
        for (k, v) in &obs.corrections {
            *self.corrections.entry(k.clone()).or_default() += v;
        }
        for (k, v) in &obs.refusals {
            *self.refusals.entry(k.clone()).or_default() += v;
        }
        self.lost += obs.lost_events;
        self.front_edges += obs.notch_front_edges;
        for (k, v) in &obs.notch_rejections {
            *self.rejections.entry(k.clone()).or_default() += v;
        }
        self.aborts += obs.aborts;
        *self.final_status.entry(obs.final_status.clone()).or_default() += 1;
        for d in &obs.detections {
            self.verdicts[verdict_index(d.verdict)] += 1;
        }
        for i in &obs.innovations {
            self.innov[0].push(i.dx_m);
            self.innov[1].push(i.dy_m);
            self.innov[2].push(i.dheading_rad);
        }
        if let Some(e) = obs.drift.implied_wheel_error() {
            self.drift.push((e, obs.drift.travel_m, obs.drift.band_allowance));
        }
        let s = &obs.scatter;
        self.scatter.intervals += s.intervals;
        self.scatter.chi2 += s.chi2;
        self.scatter.dof += s.dof;
        self.scatter.residuals += s.residuals;
        self.scatter.beyond_tail += s.beyond_tail;
        if !obs.has_truth {
            return;
        }
        self.logs_with_truth += 1;
        self.distance_m += obs.distance_m;
        for (v, e) in self.final_err.iter_mut().zip([
            obs.final_error_x_m,
            obs.final_error_y_m,
            obs.final_error_heading_rad,
        ]) {
            v.extend(e);
        }

        if obs.has_sonar_truth {
            self.logs_with_sonar_truth += 1;
            self.add_notches(obs, scoring);
        }

        if !obs.intervals.is_empty() && !self.nominals.contains(&obs.sensor_confidence) {
            self.nominals.push(obs.sensor_confidence);
        }
        for iv in &obs.intervals {
            self.iv_n += 1;
            if let (Some(rear), Some(front)) = (iv.rear_inside, iv.front_inside) {
                self.iv_end_n += 1;
                self.iv_ends += u64::from(rear) + u64::from(front);
                self.iv_both += u64::from(rear && front);
            }
            self.iv_end_half[0].push(iv.rear_half_width_m);
            self.iv_end_half[1].push(iv.front_half_width_m);
            self.iv_y += u64::from(iv.y_inside);
            self.iv_h += u64::from(iv.heading_inside);
            self.iv_joint += u64::from(iv.y_inside && iv.heading_inside);
            self.iv_err[0].push(iv.error_y_m);
            self.iv_err[1].push(iv.error_heading_rad);
            self.iv_half[0].push(iv.half_y_m);
            self.iv_half[1].push(iv.half_heading_rad);
            self.iv_dist[0].extend(iv.rear_distance_error_m);
            self.iv_dist[1].extend(iv.front_distance_error_m);
        }
        self.unmatched_rejections += obs.unmatched_rejections;
        self.readings_dropped += obs.readings_dropped;
        for (k, v) in
            [obs.spikes_rejected, obs.spikes_accepted, obs.genuine_rejected, obs.genuine_accepted]
                .into_iter()
                .enumerate()
        {
            self.spikes[k] += v;
        }
        for f in &obs.fixes {
            self.fix_err[0].push(f.error_x_m);
            self.fix_err[1].push(f.error_y_m);
            self.fix_err[2].push(f.error_heading_rad);
            match f.kind {
                agv_guidance::guidance::CorrectionKind::Full => {
                    self.fix_along.extend(f.error_along_m)
                }
                agv_guidance::guidance::CorrectionKind::HeadingAndLateral => {
                    self.fix_across.extend(f.error_across_m)
                }
                agv_guidance::guidance::CorrectionKind::Heading => {}
            }
        }
        for segment in band_segments(obs) {
            self.b_segments += 1;
            self.b_segments_inside += u64::from(segment.inside);
        }
        if let Some(a) = &obs.adaptation {
            self.a_err[0].push(a.claimed.diameter_ratio - a.true_diameter_ratio);
            self.a_nees[0].extend(a.nees_diameter_ratio());
            self.a_sigma[0].push(a.claimed.diameter_ratio_sigma);
            if let Some(t) = a.true_wheelbase_scale {
                self.a_err[1].push(a.claimed.wheelbase_scale - t);
                self.a_nees[1].extend(a.nees_wheelbase_scale());
                self.a_sigma[1].push(a.claimed.wheelbase_scale_sigma);
            }
        }
        for b in &obs.bands {
            self.b_n += 1;
            let all = b.inside_x && b.inside_y && b.inside_heading;
            for (k, inside) in
                [all, b.inside_x, b.inside_y, b.inside_heading].into_iter().enumerate()
            {
                self.b_in[k] += u64::from(inside);
            }
            self.b_half[0].push(b.half_x_m);
            self.b_half[1].push(b.half_y_m);
            self.b_half[2].push(b.half_heading_rad);
            self.b_err[0].push(b.error_x_m);
            self.b_err[1].push(b.error_y_m);
            self.b_err[2].push(b.error_heading_rad);
        }
    }

    fn consistency(&self) -> Option<ConsistencyMetrics> {
        let s = &self.scatter;
        if s.dof == 0 && self.drift.is_empty() {
            return None;
        }
        let dof = s.dof as f64;
        let ratio = if s.dof > 0 { (s.chi2 / dof).sqrt() } else { f64::NAN };
        let ci = statrs::distribution::ChiSquared::new(dof).ok().map_or([f64::NAN; 2], |c| {
            use statrs::distribution::ContinuousCDF;
            // σ²_obs/σ²_claim · dof ~ χ²_dof: the ratio's interval.
            [(s.chi2 / c.inverse_cdf(0.975)).sqrt(), (s.chi2 / c.inverse_cdf(0.025)).sqrt()]
        });
        let tail = Proportion::new(s.beyond_tail, s.residuals);
        let travel: f64 = self.drift.iter().map(|d| d.1).sum();
        let mean =
            (travel > 0.0).then(|| self.drift.iter().map(|d| d.0 * d.1).sum::<f64>() / travel);
        let n = self.drift.len() as f64;
        let se = mean.filter(|_| n >= 2.0).map(|m| {
            let var = self.drift.iter().map(|d| (d.0 - m).powi(2)).sum::<f64>() / (n - 1.0);
            (var / n).sqrt()
        });
        let allowance = self.drift.first().map(|d| d.2).filter(|a| *a > 0.0);
        Some(ConsistencyMetrics {
            implied_wheel_error: mean,
            implied_wheel_error_se: se,
            wheel_error_over_band: mean.zip(allowance).map(|(m, a)| m.abs() / a),
            drift_logs: self.drift.len() as u64,
            intervals: s.intervals,
            readings: s.residuals,
            raw_scatter_ratio: ratio,
            raw_scatter_off: (ratio - 1.0).abs(),
            raw_scatter_ratio_ci95: ci,
            raw_tail_over_gaussian: tail.rate.map(|r| r / GAUSSIAN_TAIL_RATE),
            raw_tail: tail,
        })
    }

    fn metrics(&self) -> Metrics {
        let outcomes = OutcomeMetrics {
            logs: self.logs,
            frames: self.frames,
            distance_m: (self.logs_with_truth > 0).then_some(self.distance_m),
            corrections: self.corrections.clone(),
            refusals: self.refusals.clone(),
            lost_events: self.lost,
            aborts: self.aborts,
            final_status: self.final_status.clone(),
            notch_identified: self.verdicts[0],
            notch_spurious: self.verdicts[1],
            notch_ambiguous: self.verdicts[2],
            notch_front_edges: self.front_edges,
            notch_rejections: self.rejections.clone(),
            identified_share: Proportion::new(self.verdicts[0], self.verdicts.iter().sum()),
            innovation_dx_m: ErrorSummary::of(&self.innov[0]),
            innovation_dy_m: ErrorSummary::of(&self.innov[1]),
            innovation_dheading_rad: ErrorSummary::of(&self.innov[2]),
            final_error_x_m: ErrorSummary::of(&self.final_err[0]),
            final_error_y_m: ErrorSummary::of(&self.final_err[1]),
            final_error_heading_rad: ErrorSummary::of(&self.final_err[2]),
        };
        if self.logs_with_truth == 0 {
            return Metrics {
                logs_with_truth: 0,
                outcomes,
                notch: None,
                intervals: None,
                spikes: None,
                fixes: None,
                bands: None,
                adaptation: None,
                consistency: self.consistency(),
            };
        }
        let precision = Proportion::new(self.matched, self.detections);
        let recall = Proportion::new(self.matched_eligible, self.eligible);
        let f1 = match (precision.rate, recall.rate) {
            (Some(p), Some(r)) if p + r > 0.0 => Some(2.0 * p * r / (p + r)),
            (Some(_), Some(_)) => Some(0.0),
            _ => None,
        };
        let joint = Proportion::new(self.iv_joint, self.iv_n);
        let end_points = Proportion::new(self.iv_ends, 2 * self.iv_end_n);
        let nominal = match self.nominals.as_slice() {
            [one] => Some(*one),
            _ => None,
        };
        let abs = |v: &[f64]| v.iter().map(|x| x.abs()).collect::<Vec<f64>>();
        let tight = |k: usize| match (median(&self.b_half[k]), median(&abs(&self.b_err[k]))) {
            (Some(h), Some(e)) if e > 0.0 => Some(h / e),
            _ => None,
        };
        Metrics {
            logs_with_truth: self.logs_with_truth,
            outcomes,
            notch: (self.logs_with_sonar_truth > 0).then(|| NotchMetrics {
                detections: self.detections,
                eligible_passages: self.eligible,
                ineligible_passages: self.ineligible,
                eligibility: self.eligibility,
                recall_by_notch: self
                    .recall_by_notch
                    .iter()
                    .map(|(k, &(hit, n))| (k.clone(), Proportion::new(hit, n)))
                    .collect(),
                matched: self.matched,
                precision,
                recall,
                f1,
                position_error_m: ErrorSummary::of(&self.notch_err),
                false_identified: self.false_verdicts[0],
                false_spurious: self.false_verdicts[1],
                false_ambiguous: self.false_verdicts[2],
                true_but_refused: self.true_refused,
            }),
            intervals: Some(IntervalMetrics {
                nominal,
                nominal_inside: nominal.and_then(|n| end_points.contains(n)),
                end_points_off: nominal.zip(end_points.rate).map(|(n, r)| (r - n).abs()),
                joint_shortfall: nominal.zip(joint.rate).map(|(n, r)| (n * n - r).max(0.0)),
                end_points,
                both_end_points: Proportion::new(self.iv_both, self.iv_end_n),
                y: Proportion::new(self.iv_y, self.iv_n),
                heading: Proportion::new(self.iv_h, self.iv_n),
                joint_at_least_nominal: nominal
                    .and_then(|n| (joint.trials > 0).then_some(joint.ci_high >= n * n)),
                joint,
                median_half_width_rear_m: median(&self.iv_end_half[0]),
                median_half_width_front_m: median(&self.iv_end_half[1]),
                error_y_m: ErrorSummary::of(&self.iv_err[0]),
                error_heading_rad: ErrorSummary::of(&self.iv_err[1]),
                median_half_y_m: median(&self.iv_half[0]),
                median_half_heading_rad: median(&self.iv_half[1]),
                rear_distance_error_m: ErrorSummary::of(&self.iv_dist[0]),
                front_distance_error_m: ErrorSummary::of(&self.iv_dist[1]),
            }),
            spikes: {
                let [sr, sa, gr, ga] = self.spikes;
                (sr + sa + gr + ga > 0).then(|| SpikeMetrics {
                    spikes_accepted: Proportion::new(sa, sr + sa),
                    genuine_rejected: Proportion::new(gr, gr + ga),
                    unmatched_rejections: self.unmatched_rejections,
                    readings_dropped: self.readings_dropped,
                })
            },
            fixes: Some(FixMetrics {
                fixes: self.fix_err[0].len() as u64,
                error_x_m: ErrorSummary::of(&self.fix_err[0]),
                error_y_m: ErrorSummary::of(&self.fix_err[1]),
                error_heading_rad: ErrorSummary::of(&self.fix_err[2]),
                full_error_along_m: ErrorSummary::of(&self.fix_along),
                lateral_error_across_m: ErrorSummary::of(&self.fix_across),
            }),
            bands: Some(BandMetrics {
                frames: self.b_n,
                inside: Proportion::new(self.b_in[0], self.b_n),
                inside_x: Proportion::new(self.b_in[1], self.b_n),
                inside_y: Proportion::new(self.b_in[2], self.b_n),
                inside_heading: Proportion::new(self.b_in[3], self.b_n),
                segments: Proportion::new(self.b_segments_inside, self.b_segments),
                tightness_x: tight(0),
                tightness_y: tight(1),
                tightness_heading: tight(2),
                error_x_m: ErrorSummary::of(&self.b_err[0]),
                error_y_m: ErrorSummary::of(&self.b_err[1]),
                error_heading_rad: ErrorSummary::of(&self.b_err[2]),
                nees: None,
            }),
            consistency: self.consistency(),
            adaptation: (!self.a_err[0].is_empty()).then(|| AdaptationMetrics {
                logs: self.a_err[0].len() as u64,
                diameter_ratio_error: ErrorSummary::of(&self.a_err[0]),
                diameter_ratio_nees: crate::stats::NeesSummary::of(&self.a_nees[0]),
                median_diameter_ratio_sigma: crate::stats::median(&self.a_sigma[0]),
                wheelbase_scale_error: ErrorSummary::of(&self.a_err[1]),
                wheelbase_scale_nees: crate::stats::NeesSummary::of(&self.a_nees[1]),
                median_wheelbase_scale_sigma: crate::stats::median(&self.a_sigma[1]),
            }),
        }
    }
}

/// A stretch of frames from one full correction (or the start of the run)
/// to the frame before the next.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandSegment {
    pub start_stamp_ns: u64,
    /// Frames with truth in the stretch (≥ 1).
    pub frames: u64,
    /// Truth inside all three bands at every one of them.
    pub inside: bool,
}

/// The log's band records cut at its full corrections (§8.7: a notch fix
/// resets x, y and θ; a lateral correction only θ and one coordinate): a
/// frame with a full correction starts a stretch (its bands are the reset
/// ones). Records and corrections are in stamp order, as the collector
/// writes them.
pub fn band_segments(obs: &Observations) -> Vec<BandSegment> {
    let mut fixes = obs
        .innovations
        .iter()
        .filter(|i| i.kind == agv_guidance::guidance::CorrectionKind::Full)
        .map(|i| i.stamp_ns)
        .peekable();
    let mut out: Vec<BandSegment> = Vec::new();
    for b in &obs.bands {
        let mut starts = out.is_empty();
        while fixes.peek().is_some_and(|&f| f <= b.stamp_ns) {
            fixes.next();
            starts = true;
        }
        let inside = b.inside_x && b.inside_y && b.inside_heading;
        match out.last_mut() {
            Some(last) if !starts => {
                last.frames += 1;
                last.inside &= inside;
            }
            _ => out.push(BandSegment { start_stamp_ns: b.stamp_ns, frames: 1, inside }),
        }
    }
    out
}

/// The metrics of one log.
pub fn log_metrics(obs: &Observations, scoring: &Scoring) -> Metrics {
    aggregate([obs], scoring)
}

/// The metrics of many logs pooled (counts added, values pooled).
pub fn aggregate<'a>(
    logs: impl IntoIterator<Item = &'a Observations>,
    scoring: &Scoring,
) -> Metrics {
    let mut pool = Pool::default();
    for obs in logs {
        pool.add(obs, scoring);
    }
    pool.metrics()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collect::{Detection, PassageRecord};
    use agv_types::{NotchPassage, SensorId};

    fn passage(stamp_s: f64, notch: usize, notch_x_m: f64, eligible: bool) -> PassageRecord {
        PassageRecord {
            passage: NotchPassage {
                stamp_ns: (stamp_s * 1e9) as u64,
                sensor: SensorId::RearRight,
                board: 0,
                notch,
                along_m: notch_x_m,
                true_range_m: 0.5,
                incidence_rad: 0.0,
                visible: true,
            },
            eligible,
            ineligible: (!eligible).then_some(crate::collect::Ineligible::NotWatched),
            notch_x_m: Some(notch_x_m),
        }
    }

    fn detection(stamp_s: f64, claim_m: f64, sensor: SensorId) -> Detection {
        Detection {
            stamp_ns: (stamp_s * 1e9) as u64,
            sensor,
            board: 0,
            verdict: DetectionVerdict::Identified,
            measured_x_m: claim_m,
            claimed_true_x_m: Some(claim_m),
        }
    }

    /// `unmatched_rejections` is summed over logs (it was counted per log
    /// and the aggregate always read 0).
    #[test]
    fn unmatched_rejections_reach_the_aggregate() {
        let log = |unmatched| Observations {
            has_truth: true,
            spikes_rejected: 1,
            genuine_accepted: 10,
            unmatched_rejections: unmatched,
            ..Observations::default()
        };
        let m = aggregate(&[log(2), log(3)], &Scoring::default());
        assert_eq!(m.spikes.unwrap().unmatched_rejections, 5);
    }

    /// The truth-free checks: the scatter ratio, the tail rate and the
    /// implied wheel error are pooled over logs (the wheel error weighted
    /// by travel, its standard error over logs) and judged without truth.
    #[test]
    fn consistency_pools_the_truth_free_checks_without_truth() {
        let log = |chi2: f64, e: f64| Observations {
            scatter: crate::collect::ScatterCheck {
                intervals: 100,
                chi2,
                dof: 800,
                residuals: 1000,
                beyond_tail: 3,
            },
            drift: crate::collect::DriftCheck {
                heading_corrected_rad: -e * 5.0 / 0.72,
                travel_m: 5.0,
                corrections: 100,
                wheelbase_m: 0.72,
                band_allowance: 0.01,
            },
            ..Observations::default()
        };
        let m =
            aggregate(&[log(800.0 * 2.25, 0.014), log(800.0 * 2.25, 0.016)], &Scoring::default());
        assert_eq!(m.logs_with_truth, 0);
        let c = m.consistency.unwrap();
        assert!((c.raw_scatter_ratio - 1.5).abs() < 1e-12);
        assert!(c.raw_scatter_ratio_ci95[0] < 1.5 && 1.5 < c.raw_scatter_ratio_ci95[1]);
        assert!((c.raw_scatter_off - 0.5).abs() < 1e-12);
        assert!((c.implied_wheel_error.unwrap() - 0.015).abs() < 1e-12);
        assert!((c.implied_wheel_error_se.unwrap() - 0.001).abs() < 1e-12);
        assert!((c.wheel_error_over_band.unwrap() - 1.5).abs() < 1e-9);
        assert_eq!(c.raw_tail.hits, 6);
    }

    fn obs() -> Observations {
        Observations {
            has_truth: true,
            has_sonar_truth: true,
            passages: vec![
                passage(1.0, 0, 1.0, true),
                passage(6.0, 1, 2.0, true),
                passage(11.0, 2, 3.0, true),
                passage(16.0, 3, 4.0, false),
            ],
            detections: vec![
                // Matches notch 0 (5 mm off); a second claim on the same
                // passage is a false detection (one-to-one).
                detection(1.3, 1.005, SensorId::RearRight),
                detection(1.4, 1.012, SensorId::RearRight),
                // 3 cm off notch 1: outside the 2 cm tolerance.
                detection(6.3, 2.03, SensorId::RearRight),
                // Right place, wrong sensor.
                detection(11.3, 3.0, SensorId::FrontRight),
                // Matches the ineligible passage: a true detection, but it
                // does not count for recall.
                detection(16.3, 4.001, SensorId::RearRight),
            ],
            ..Observations::default()
        }
    }

    #[test]
    fn band_segments_cut_at_corrections_and_fail_on_any_frame_outside() {
        use crate::collect::{BandRecord, Innovation};
        let band = |stamp_ns: u64, inside: bool| BandRecord {
            stamp_ns,
            distance_m: 0.0,
            inside_x: true,
            inside_y: inside,
            inside_heading: true,
            half_x_m: 0.01,
            half_y_m: 0.01,
            half_heading_rad: 0.01,
            error_x_m: 0.0,
            error_y_m: 0.0,
            error_heading_rad: 0.0,
        };
        let fix = |stamp_ns: u64| Innovation {
            stamp_ns,
            kind: agv_guidance::guidance::CorrectionKind::Full,
            dx_m: 0.0,
            dy_m: 0.0,
            dheading_rad: 0.0,
        };
        let o = Observations {
            has_truth: true,
            // Two full corrections in frame 3 and one in frame 6 (none
            // recorded at 9, which has no band record); a lateral one at 5
            // does not cut.
            bands: [(1, true), (2, true), (3, true), (4, false), (5, true), (6, true), (7, true)]
                .map(|(t, inside)| band(t, inside))
                .to_vec(),
            innovations: vec![
                fix(3),
                fix(3),
                Innovation { kind: agv_guidance::guidance::CorrectionKind::Heading, ..fix(5) },
                fix(6),
                fix(9),
            ],
            ..Observations::default()
        };
        let segments = band_segments(&o);
        let summary: Vec<(u64, u64, bool)> =
            segments.iter().map(|s| (s.start_stamp_ns, s.frames, s.inside)).collect();
        assert_eq!(summary, vec![(1, 2, true), (3, 3, false), (6, 2, true)]);
        let m = log_metrics(&o, &Scoring::default());
        let bands = m.bands.unwrap();
        assert_eq!((bands.segments.hits, bands.segments.trials), (2, 3));
        assert_eq!((bands.inside.hits, bands.inside.trials), (6, 7));
    }

    #[test]
    fn matching_is_one_to_one_within_tolerance_and_same_sensor() {
        let o = obs();
        let m = match_notches(&o, &Scoring::default());
        let pairs: Vec<(usize, usize)> = m.iter().map(|m| (m.detection, m.passage)).collect();
        assert_eq!(pairs, vec![(0, 0), (4, 3)]);
        assert!((m[0].error_m - 0.005).abs() < 1e-12);
        // A looser tolerance picks up the 3 cm claim.
        let loose = match_notches(&o, &Scoring { tolerance_m: 0.05 });
        assert_eq!(loose.len(), 3);
    }

    #[test]
    fn precision_counts_detections_and_recall_eligible_passages() {
        let m = log_metrics(&obs(), &Scoring::default());
        let n = m.notch.unwrap();
        assert_eq!((n.precision.hits, n.precision.trials), (2, 5));
        assert_eq!((n.recall.hits, n.recall.trials), (1, 3));
        assert_eq!((n.eligible_passages, n.ineligible_passages), (3, 1));
        let f1 = n.f1.unwrap();
        assert!((f1 - 2.0 * 0.4 * (1.0 / 3.0) / (0.4 + 1.0 / 3.0)).abs() < 1e-12);
        assert_eq!(n.false_identified, 3);
    }

    #[test]
    fn without_sonar_truth_notches_are_not_scored_but_the_rest_is() {
        let imported = Observations { has_sonar_truth: false, ..obs() };
        let m = log_metrics(&imported, &Scoring::default());
        assert!(m.notch.is_none() && m.intervals.is_some() && m.bands.is_some());
        let both = aggregate([&obs(), &imported], &Scoring::default());
        let n = both.notch.unwrap();
        assert_eq!((n.precision.hits, n.precision.trials), (2, 5));
    }

    #[test]
    fn without_truth_the_truth_metrics_are_absent_and_pooling_adds() {
        let rig = Observations { has_truth: false, ..obs() };
        let m = log_metrics(&rig, &Scoring::default());
        assert!(m.notch.is_none() && m.intervals.is_none() && m.bands.is_none());
        assert_eq!(m.outcomes.notch_identified, 5);
        let both = aggregate([&obs(), &obs()], &Scoring::default());
        let n = both.notch.unwrap();
        assert_eq!((n.recall.hits, n.recall.trials), (2, 6));
    }
}
