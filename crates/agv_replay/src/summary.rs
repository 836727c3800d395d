//! The replay summary (stdout and `--json`): counts of what happened and
//! how the run ended.
//!
//! Invariant: built only from the frames replayed, so `--out` rows and
//! the summary agree (tested).

use agv_guidance::guidance::{CorrectionKind, CorrectionRefusal, GuidanceEvent, StepOutput};
use agv_guidance::sonar::notch::events::SonarEvent;
use agv_types::Pose;
use agv_types::angle::angle_diff;
use agv_types::state::Status;
use serde::{Deserialize, Serialize};

/// Pose difference `a − b`, heading wrapped.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseError {
    pub dx_m: f64,
    pub dy_m: f64,
    pub dheading_rad: f64,
}

impl PoseError {
    pub fn between(a: Pose, b: Pose) -> Self {
        Self {
            dx_m: a.x_m - b.x_m,
            dy_m: a.y_m - b.y_m,
            dheading_rad: angle_diff(a.heading_rad, b.heading_rad),
        }
    }

    pub fn distance_m(&self) -> f64 {
        self.dx_m.hypot(self.dy_m)
    }
}

/// Counts of corrections by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CorrectionCounts {
    pub heading: usize,
    pub heading_and_lateral: usize,
    pub full: usize,
    pub refused: usize,
    /// `refused` by reason (`CorrectionRefusal::name`); sums to `refused`.
    #[serde(default)]
    pub refused_by: RefusalCounts,
}

/// Refused measurements by reason (§6.12, §8.8, §8.9), one field per
/// [`CorrectionRefusal`] variant, named as its JSON tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct RefusalCounts {
    pub in_notch: usize,
    pub missing_line: usize,
    pub bad_fit: usize,
    pub geometry: usize,
    /// Ranges outside Table 4.1's measured region (§8.8 refuses rather
    /// than extrapolates): board-search matches beyond 1 m end here.
    pub outside_table: usize,
    pub not_converged: usize,
    pub confidence: usize,
    pub outside_bands: usize,
    pub disabled: usize,
    /// Valid measurements skipped by `correction.use_every` (§8.10.2).
    pub decimated: usize,
}

impl RefusalCounts {
    pub fn add(&mut self, refusal: &CorrectionRefusal) {
        *self.count_mut(refusal) += 1;
    }

    fn count_mut(&mut self, refusal: &CorrectionRefusal) -> &mut usize {
        match refusal {
            CorrectionRefusal::InNotch => &mut self.in_notch,
            CorrectionRefusal::MissingLine => &mut self.missing_line,
            CorrectionRefusal::BadFit => &mut self.bad_fit,
            CorrectionRefusal::Geometry { .. } => &mut self.geometry,
            CorrectionRefusal::OutsideTable => &mut self.outside_table,
            CorrectionRefusal::NotConverged { .. } => &mut self.not_converged,
            CorrectionRefusal::Confidence { .. } => &mut self.confidence,
            CorrectionRefusal::OutsideBands { .. } => &mut self.outside_bands,
            CorrectionRefusal::Disabled => &mut self.disabled,
            CorrectionRefusal::Decimated { .. } => &mut self.decimated,
        }
    }

    /// (reason name, count) of the non-zero counts, in declaration order.
    pub fn nonzero(&self) -> Vec<(&'static str, usize)> {
        let counts = [
            self.in_notch,
            self.missing_line,
            self.bad_fit,
            self.geometry,
            self.outside_table,
            self.not_converged,
            self.confidence,
            self.outside_bands,
            self.disabled,
            self.decimated,
        ];
        CorrectionRefusal::NAMES.into_iter().zip(counts).filter(|(_, n)| *n > 0).collect()
    }

    pub fn total(&self) -> usize {
        self.nonzero().iter().map(|(_, n)| n).sum()
    }
}

/// Counts of notch outcomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct NotchCounts {
    /// Accepted by a sensor's detector (§8.6).
    pub accepted: usize,
    /// Rejected by a detector (travel, depth, length).
    pub rejected: usize,
    /// Matched to a board notch (§8.7).
    pub identified: usize,
    pub spurious: usize,
    pub ambiguous: usize,
}

/// The first place where replay differs from the log's on-board state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mismatch {
    pub frame: usize,
    pub stamp_ns: u64,
    /// JSON path of the field, e.g. `pose.x_m`.
    pub field: String,
    pub logged: String,
    pub replayed: String,
}

/// The determinism check against the log's on-board state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum Determinism {
    /// The log holds no on-board state.
    NotChecked,
    /// Every compared frame is bit-identical.
    Identical { frames_compared: usize },
    /// The first difference.
    Differs { frames_compared: usize, first: Mismatch },
}

/// The replay summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub source: String,
    pub frames: usize,
    pub duration_s: f64,
    pub corrections: CorrectionCounts,
    pub notches: NotchCounts,
    pub lost_events: usize,
    pub aborts: usize,
    pub final_status: Status,
    pub final_estimate: Pose,
    /// The queue's goal (end of the last moving command).
    pub goal: Pose,
    pub estimate_minus_goal: PoseError,
    /// Ground truth at the last frame, when the log has it.
    pub final_truth: Option<Pose>,
    pub estimate_minus_truth: Option<PoseError>,
    pub truth_minus_goal: Option<PoseError>,
    pub determinism: Determinism,
    /// Log reading problems that were recovered from.
    pub read_issues: Vec<String>,
    /// The odometric factors at the last frame, when the core estimated
    /// them on line (`adaptation.enabled`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_adaptation: Option<agv_types::state::AdaptationState>,
}

/// Accumulates counts over the replayed frames.
#[derive(Debug, Clone, Default)]
pub struct Tally {
    pub frames: usize,
    pub first_ns: Option<u64>,
    pub last_ns: u64,
    pub corrections: CorrectionCounts,
    pub notches: NotchCounts,
    pub lost_events: usize,
    pub aborts: usize,
}

impl Tally {
    pub fn add(&mut self, out: &StepOutput) {
        self.frames += 1;
        self.first_ns.get_or_insert(out.state.stamp_ns);
        self.last_ns = out.state.stamp_ns;
        for e in &out.events {
            match e {
                GuidanceEvent::Corrected { kind, .. } => match kind {
                    CorrectionKind::Heading => self.corrections.heading += 1,
                    CorrectionKind::HeadingAndLateral => self.corrections.heading_and_lateral += 1,
                    CorrectionKind::Full => self.corrections.full += 1,
                },
                GuidanceEvent::CorrectionRefused { refusal } => {
                    self.corrections.refused += 1;
                    self.corrections.refused_by.add(refusal);
                }
                GuidanceEvent::NotchIdentified { .. } => self.notches.identified += 1,
                GuidanceEvent::SpuriousNotch { .. } => self.notches.spurious += 1,
                GuidanceEvent::AmbiguousNotch { .. } => self.notches.ambiguous += 1,
                GuidanceEvent::Lost { .. } => self.lost_events += 1,
                GuidanceEvent::Aborted { .. } => self.aborts += 1,
                _ => {}
            }
        }
        for s in out.datproc.iter().flat_map(|d| d.sensors()) {
            for e in &s.events {
                match e {
                    SonarEvent::NotchAccepted { .. } => self.notches.accepted += 1,
                    SonarEvent::NotchRejected { .. } => self.notches.rejected += 1,
                    _ => {}
                }
            }
        }
    }

    pub fn duration_s(&self) -> f64 {
        self.first_ns.map_or(0.0, |f| (self.last_ns.saturating_sub(f)) as f64 * 1e-9)
    }
}
