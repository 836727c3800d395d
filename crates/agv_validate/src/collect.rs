//! What a validation observes while a log replays: a [`Sink`] that pairs
//! every claim the core makes with the simulator's ground truth at the
//! same frame, and keeps the pairs as named records.
//!
//! * A **notch detection** (`NotchIdentified`, `SpuriousNotch`,
//!   `AmbiguousNotch`, §8.7) claims the notch centre lies at local x
//!   `measured_x_m` in the current segment frame, *as the pre-fix estimate
//!   sees it*. Shifting the claim by that estimate's along-path error
//!   (`x̂ − x_true`, both at the frame) gives the claimed position in the
//!   true frame, which is compared with the true notch centres.
//! * A **passage** (`/sim/notch_passages`) is *eligible* — one a detector
//!   should find — when it was visible, *datproc* was watching that
//!   board with that sensor's pair in the frame that contains it (§6.12),
//!   and had been watching it, without a break, since its first fitted
//!   line with the sensor's beam (on the true pose) at least
//!   [`NOTCH_HISTORY_M`] short of the notch's near end. The detector of §8.6 compares the notch face with
//!   "that recorded outside the notch" and finds the front edge as a
//!   gradient change *between two lines*, so it needs a line fitted on
//!   the board before the notch; a sensor that starts watching on or at
//!   the edge of a notch (at the start of a run the rear sensors may
//!   stand next to the first notch) has no outside level and no front
//!   edge to see, whatever the detector. A passage while the vehicle turns
//!   is eligible, for every variant alike: the steer-out passages of
//!   §8.10.3 are the case that experiment is about, a detector can handle
//!   them (`sonar.notch_turn_compensation`, `agv_guidance::sonar::notch`,
//!   "While turning"), and at §8.7's constant heading their misses are
//!   what that assumption costs.
//! * A **measurement** (§8.8, §8.9) claims the true (y, θ') of the reference
//!   point lies within ± its half-widths of the measured values
//!   (eqs. 8.24–8.26, nominal 95 %).
//! * The **bands** (§4.4.2) claim the true pose lies inside them.
//! * The **spike rule** (§8.3) claims the readings it rejects are spikes:
//!   each `SpikeRejected` is matched to the simulator's echo of the same
//!   sensor with the same reading (within 1 mm, over the frame and the one
//!   before, since a suspect last reading is decided an interval late), and
//!   every echo of a sensor datproc processed is classed a true spike (a
//!   spurious or split echo whose reading is more than
//!   `sonar.spike_threshold_m` from the noise-free reading a full echo of
//!   that surface would give, `EchoTruth::expected_m`: true range *plus
//!   the rig's offset*, which is 4 cm or more in every cell of Table 4.1;
//!   a spurious reading where no surface echoed, always) or genuine (a
//!   full surface echo). Logs
//!   before format version 6 have no expected reading; their split
//!   echoes are not classed.
//!
//! * **Truth is the rig's, never the belief's** (issue 24). Every true
//!   position scored against — where a sensor is and looks, where a board
//!   and its notches stand, a sensor's true distance to its board — comes
//!   from the log's `/sim/rig` record ([`RigRecord`]) and truth channels.
//!   The scene's configuration and board map are what the core *believes*;
//!   the collector reads from them only the core's own claims and
//!   definitions (the queue's segments and board views, the claimed
//!   confidence, the spike rule's threshold, the odometric constants the
//!   on-line calibration is judged in). A log without a rig record (a
//!   rig's own log, or one before format version 6) gets no geometric
//!   truth: its notch passages are not eligible and its end-point
//!   intervals are not scored. The test
//!   `truth_comes_from_the_rig_not_from_the_belief` replays with a scene
//!   whose geometry and boards are wrong and asserts the same scores.
//!
//! * **Truth-free: the raw scatter** (issue 24 §3). A log without truth
//!   still says whether the sonar behaves as the core's characterisation
//!   claims. In a *quiet* interval of a sensor (a fitted line, not in a
//!   notch, no sonar event: no spike, edge or rejection) the raw readings
//!   scatter about their own straight line in the track's x with the raw
//!   σ the characterisation implies: Table 4.2's σ of filtered readings at
//!   the compensated distance and |θ'| times `√((2 − α)/α)` = 3 for the
//!   tables' α = 0.2 (§4.6.3, eq. 4.5: white noise through the recursive
//!   filter). [`ScatterCheck`] keeps Σ RSS/σ² with its degrees of freedom
//!   (n − 2 per interval) and the standardised residuals
//!   `r_i / (σ √(1 − h_ii))` beyond 3 (0.27 % for Gaussian noise): a wrong
//!   σ scales the first, heavy tails raise the second.
//!
//! * **Truth-free: the heading drift** (issue 24 §3). On a line beside a
//!   board the corrections keep removing the heading the odometry
//!   gained: with one wheel's travel per count `e` off the configured, the
//!   odometric heading drifts by `e/W_b` per metre (eq. 5.4), and the
//!   corrections' `dheading` add up to it over the travel between them.
//!   [`DriftCheck`] sums both over chains of corrections on one command
//!   no more than [`DRIFT_CHAIN_M`] apart (the first of a chain, which
//!   also removes an initial misalignment or a curve's drift, only starts
//!   it); `e = −W_b Σ dθ / Σ s` is the wheel error the corrections imply,
//!   judged against the bands' own allowance `α − 1` (§4.4.2).
//!
//! Invariants: the collector does no I/O and never fails on a frame;
//! a claim without truth at its frame is skipped (counted in
//! `frames_without_truth`), never scored; a frame in which a new command
//! started is not scored against a segment frame (the measurement and the
//! state may belong to different segments).

use std::collections::BTreeMap;

use agv_guidance::guidance::{CorrectionKind, GuidanceEvent, StepOutput, line_frame};
use agv_guidance::queue::PreparedQueue;
use agv_guidance::sonar::notch::events::{NotchRejection, SonarEvent};
use agv_replay::{FrameRecord, Scene, Sink, SinkError, Summary};
use agv_types::angle::angle_diff;
use agv_types::calibration::SonarCharacterisation;
use agv_types::frame::LocalFrame;
use agv_types::geometry::SensorMount;
use agv_types::state::Status;
use agv_types::{Board, EchoCause, EchoTruth, NotchPassage, Pose, RigRecord, SensorId};
use serde::{Deserialize, Serialize};

/// What the core concluded about a detected notch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectionVerdict {
    Identified,
    Spurious,
    Ambiguous,
}

/// One notch detection of the core.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub stamp_ns: u64,
    pub sensor: SensorId,
    /// Board datproc was watching (index in the board map).
    pub board: usize,
    pub verdict: DetectionVerdict,
    /// Notch centre as measured, local x of the segment frame (estimate).
    pub measured_x_m: f64,
    /// The claim moved into the true frame: `measured − (x̂ − x_true)`;
    /// absent without truth.
    pub claimed_true_x_m: Option<f64>,
}

/// Why a true notch passage is not one a detector should find: the first
/// eligibility rule it fails, in the order the rules apply (module docs:
/// visible → watched → history).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ineligible {
    /// Outside the sensor's characterised region (§4.5.2).
    NotVisible,
    /// *datproc* was not watching that board with that side's pair on a
    /// line segment (§6.12).
    NotWatched,
    /// The watch began less than [`NOTCH_HISTORY_M`] before the notch.
    NoHistory,
}

impl Ineligible {
    /// The snake_case name (as in the JSON and the passage table).
    pub fn name(self) -> &'static str {
        match self {
            Ineligible::NotVisible => "not_visible",
            Ineligible::NotWatched => "not_watched",
            Ineligible::NoHistory => "no_history",
        }
    }
}

/// One true notch passage with what the collector knows about it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PassageRecord {
    pub passage: NotchPassage,
    /// Visible, and datproc watched that board with that side's pair.
    pub eligible: bool,
    /// The first rule an ineligible passage fails (`None`: eligible).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ineligible: Option<Ineligible>,
    /// The notch centre's local x in the segment frame of the frame that
    /// contains the passage (absent off a line segment).
    pub notch_x_m: Option<f64>,
}

/// The estimate after a frame with at least one correction, against truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FixRecord {
    pub stamp_ns: u64,
    /// Truth travelled from the start of the run.
    pub distance_m: f64,
    /// The widest correction of the frame (full > lateral > heading).
    pub kind: CorrectionKind,
    /// Estimate − truth after the correction, global frame.
    pub error_x_m: f64,
    pub error_y_m: f64,
    pub error_heading_rad: f64,
    /// The same error along and across the segment (local frame).
    pub error_along_m: Option<f64>,
    pub error_across_m: Option<f64>,
}

/// One (y, θ') measurement (§8.8, §8.9) against truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntervalRecord {
    pub stamp_ns: u64,
    /// Measured − true local y of the reference point, and θ'.
    pub error_y_m: f64,
    pub error_heading_rad: f64,
    /// The claimed 95 % half-widths (eqs. 8.25, 8.26).
    pub half_y_m: f64,
    pub half_heading_rad: f64,
    pub y_inside: bool,
    pub heading_inside: bool,
    /// Compensated perpendicular distance − true distance, per sensor
    /// (the line fits' end points after offset compensation, §8.5, §8.8).
    /// Absent without a rig record (no true sensor or board position).
    pub rear_distance_error_m: Option<f64>,
    pub front_distance_error_m: Option<f64>,
    /// The claimed end-point half-widths (eq. 8.22) and whether the true
    /// distance lay inside each (eq. 8.23; absent without a rig record).
    pub rear_half_width_m: f64,
    pub front_half_width_m: f64,
    pub rear_inside: Option<bool>,
    pub front_inside: Option<bool>,
}

/// The bands against truth at one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BandRecord {
    pub stamp_ns: u64,
    /// Truth travelled from the start of the run.
    pub distance_m: f64,
    pub inside_x: bool,
    pub inside_y: bool,
    pub inside_heading: bool,
    pub half_x_m: f64,
    pub half_y_m: f64,
    pub half_heading_rad: f64,
    /// Estimate − truth.
    pub error_x_m: f64,
    pub error_y_m: f64,
    pub error_heading_rad: f64,
}

/// A correction's change to the estimate (truth-free: the innovation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Innovation {
    pub stamp_ns: u64,
    pub kind: CorrectionKind,
    pub dx_m: f64,
    pub dy_m: f64,
    pub dheading_rad: f64,
}

/// The filter constant behind Table 4.2's σ (§4.6.3: readings filtered
/// by eq. 4.5 with α = 0.2 before the statistics were taken).
pub const TABLE_FILTER_ALPHA: f64 = 0.2;

/// Standardised raw residuals beyond this are tail events.
pub const TAIL_Z: f64 = 3.0;

/// The truth-free scatter check of one log (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ScatterCheck {
    /// Quiet sensor intervals used.
    pub intervals: u64,
    /// Σ RSS/σ² over them, and Σ (n − 2).
    pub chi2: f64,
    pub dof: u64,
    /// Standardised residuals, and those beyond [`TAIL_Z`].
    pub residuals: u64,
    pub beyond_tail: u64,
}

impl ScatterCheck {
    /// Add one quiet interval's raw readings `(x, range)` with the raw σ
    /// the characterisation claims.
    pub fn add(&mut self, points: &[(f64, f64)], sigma_raw_m: f64) {
        let n = points.len();
        if n < 4 || !(sigma_raw_m.is_finite() && sigma_raw_m > 0.0) {
            return;
        }
        let nf = n as f64;
        let mean_x = points.iter().map(|p| p.0).sum::<f64>() / nf;
        let mean_y = points.iter().map(|p| p.1).sum::<f64>() / nf;
        let sxx: f64 = points.iter().map(|p| (p.0 - mean_x).powi(2)).sum();
        if sxx.is_nan() || sxx <= 0.0 {
            return;
        }
        let b1 = points.iter().map(|p| (p.0 - mean_x) * (p.1 - mean_y)).sum::<f64>() / sxx;
        let mut rss = 0.0;
        for &(x, y) in points {
            let r = y - (mean_y + b1 * (x - mean_x));
            rss += r * r;
            let leverage = 1.0 / nf + (x - mean_x).powi(2) / sxx;
            let z = r / (sigma_raw_m * (1.0 - leverage).max(1e-12).sqrt());
            self.residuals += 1;
            self.beyond_tail += u64::from(z.abs() > TAIL_Z);
        }
        self.intervals += 1;
        self.chi2 += rss / (sigma_raw_m * sigma_raw_m);
        self.dof += (n - 2) as u64;
    }
}

/// Corrections further apart than this (estimated travel) start a new
/// chain of the drift check.
pub const DRIFT_CHAIN_M: f64 = 0.25;

/// The truth-free heading-drift check of one log (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DriftCheck {
    /// Σ dheading of the chained corrections, and the estimated travel
    /// they were made over.
    pub heading_corrected_rad: f64,
    pub travel_m: f64,
    pub corrections: u64,
    /// The effective wheelbase the drift is turned into a wheel error by.
    pub wheelbase_m: f64,
    /// The bands' allowance for a wheel's error, `α − 1` (§4.4.2).
    pub band_allowance: f64,
}

impl DriftCheck {
    /// The relative wheel error the corrections imply, `−W_b Σ dθ / Σ s`;
    /// `None` without chained travel.
    pub fn implied_wheel_error(&self) -> Option<f64> {
        (self.travel_m > 0.0)
            .then(|| -self.wheelbase_m * self.heading_corrected_rad / self.travel_m)
    }
}

/// Where the drift check stands between corrections.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DriftChain {
    command_index: usize,
    travel_m: f64,
}

/// Everything observed over one replay.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Observations {
    pub source: String,
    /// The scenario the log was simulated from (`/sim/rig`); absent
    /// without a rig record.
    #[serde(default)]
    pub scenario: Option<String>,
    pub frames: u64,
    pub has_truth: bool,
    /// The log carries the simulator's sonar truth (`/sim/echoes` or
    /// `/sim/notch_passages`). A rig's log with external pose truth only
    /// (`agvtool import` of a `truth.csv`) has none: its notch detections
    /// are not scored (there is no passage truth to score them against).
    #[serde(default)]
    pub has_sonar_truth: bool,
    /// The claimed coverage of each sensor's end-point interval
    /// (`correction.sensor_confidence`, §8.9: 0.975).
    pub sensor_confidence: f64,
    pub frames_without_truth: u64,
    pub detections: Vec<Detection>,
    pub passages: Vec<PassageRecord>,
    pub fixes: Vec<FixRecord>,
    pub intervals: Vec<IntervalRecord>,
    pub bands: Vec<BandRecord>,
    pub innovations: Vec<Innovation>,
    /// Corrections by kind and refusals by reason (snake_case names).
    pub corrections: BTreeMap<String, u64>,
    pub refusals: BTreeMap<String, u64>,
    pub lost_events: u64,
    pub aborts: u64,
    /// Notch detector: front edges seen (OUTNOTCH → INNOTCH, §8.6) and
    /// returns to OUTNOTCH without a notch, by reason (fig. 8.9b).
    pub notch_front_edges: u64,
    pub notch_rejections: BTreeMap<String, u64>,
    /// The spike rule (§8.3) against the echoes' truth: true spikes it
    /// rejected / let through, genuine echoes it rejected / let through.
    pub spikes_rejected: u64,
    pub spikes_accepted: u64,
    pub genuine_rejected: u64,
    pub genuine_accepted: u64,
    /// Readings the ranger drops before the spike rule sees them (outside
    /// `sonar.min_range_m`..`max_range_m`, §8.3: "readings below 10 cm are
    /// ignored"), true spikes or not: counted apart, not as let through.
    #[serde(default)]
    pub readings_dropped: u64,
    /// `SpikeRejected` events with no echo of that reading in the truth.
    pub unmatched_rejections: u64,
    /// The truth-free scatter check (module docs); zero without a
    /// characterisation.
    #[serde(default)]
    pub scatter: ScatterCheck,
    /// The truth-free heading-drift check (module docs).
    #[serde(default)]
    pub drift: DriftCheck,
    pub final_status: String,
    /// Estimate − truth at the last frame.
    pub final_error_x_m: Option<f64>,
    pub final_error_y_m: Option<f64>,
    pub final_error_heading_rad: Option<f64>,
    pub distance_m: f64,
    /// The on-line calibration's claim against truth at the last frame
    /// that had both (`adaptation.enabled` and wheel-travel truth).
    #[serde(default)]
    pub adaptation: Option<crate::adaptation::AdaptationRecord>,
}

/// The snake_case name of a notch rejection (as in the JSON).
pub fn rejection_name(rejection: &NotchRejection) -> &'static str {
    match rejection {
        NotchRejection::TravelExceeded { .. } => "travel_exceeded",
        NotchRejection::DepthOutOfBounds { .. } => "depth_out_of_bounds",
        NotchRejection::LengthOutOfBounds { .. } => "length_out_of_bounds",
        NotchRejection::NoRearCrossing { .. } => "no_rear_crossing",
    }
}

fn rank(kind: CorrectionKind) -> u8 {
    match kind {
        CorrectionKind::Heading => 0,
        CorrectionKind::HeadingAndLateral => 1,
        CorrectionKind::Full => 2,
    }
}

/// Board a sensor's beam must have covered, while *datproc* watched, in
/// front of a notch's near end for the passage to be eligible: one line
/// on the board outside the notch (one 100 ms interval, 2 cm at the
/// thesis' 0.2 m/s, §6.12, §8.5) plus the reach of the beam's footprint,
/// which meets the notch before the beam centre does (§8.4, figure 8.4b
/// (1); about 3 cm at the 0.5 m ranges of the shipped scenarios).
pub const NOTCH_HISTORY_M: f64 = 0.05;

/// Where a sensor's beam was on a board when *datproc* began watching it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct WatchStart {
    board: usize,
    /// Along the board from its start, on the true pose; `None` while the
    /// frames so far had no truth.
    along_m: Option<f64>,
}

/// The replay sink of a validation.
#[derive(Debug, Clone)]
pub struct Collector {
    passages: Vec<NotchPassage>,
    echoes: Vec<EchoTruth>,
    next_echo: usize,
    /// Echoes of the previous frame not yet matched to a rejection, with
    /// whether they are true spikes.
    pending: Vec<(EchoTruth, bool)>,
    spike_threshold_m: f64,
    /// The ranger's valid readings (`sonar.min_range_m`, `max_range_m`).
    valid_range_m: (f64, f64),
    next_passage: usize,
    /// Per corner sensor being watched: where its watch began.
    watch: BTreeMap<SensorId, WatchStart>,
    queue: Option<PreparedQueue>,
    /// The rig as it physically is: the only source of true geometry
    /// (module docs).
    rig: Option<RigRecord>,
    /// The characterisation the core compensates with (the claim the
    /// scatter check tests).
    characterisation: Option<SonarCharacterisation>,
    /// The drift check's open chain, and the estimate after the last frame.
    drift_chain: Option<DriftChain>,
    last_estimate: Option<Pose>,
    last_truth: Option<Pose>,
    adaptation: crate::adaptation::AdaptationTracker,
    pub observations: Observations,
}

impl Collector {
    /// A collector for a log with this truth: notch passages and echoes
    /// (any order; `/sim/notch_passages`, `/sim/echoes`) and the rig
    /// (`/sim/rig`).
    pub fn with_truth(
        passages: &[NotchPassage],
        echoes: &[EchoTruth],
        rig: Option<&RigRecord>,
    ) -> Self {
        let mut passages = passages.to_vec();
        passages.sort_by_key(|p| p.stamp_ns);
        let mut echoes = echoes.to_vec();
        echoes.sort_by_key(|e| e.stamp_ns);
        let observations = Observations {
            scenario: rig.map(|r| r.scenario.clone()),
            has_sonar_truth: !passages.is_empty() || !echoes.is_empty(),
            ..Observations::default()
        };
        Self {
            passages,
            echoes,
            next_echo: 0,
            pending: Vec::new(),
            spike_threshold_m: 0.03,
            valid_range_m: (0.0, f64::INFINITY),
            next_passage: 0,
            watch: BTreeMap::new(),
            queue: None,
            rig: rig.cloned(),
            characterisation: None,
            drift_chain: None,
            last_estimate: None,
            last_truth: None,
            adaptation: crate::adaptation::AdaptationTracker::default(),
            observations,
        }
    }

    /// Also run the truth-free scatter check against the characterisation
    /// the core compensates with (the log's run record).
    pub fn with_characterisation(mut self, characterisation: SonarCharacterisation) -> Self {
        self.characterisation = Some(characterisation);
        self
    }

    /// The scatter check of one frame's quiet sensor intervals.
    fn check_scatter(&mut self, output: &StepOutput) {
        let (Some(table), Some(d)) = (&self.characterisation, &output.datproc) else { return };
        let Some(m) = d.measurement else { return };
        let incidence_rad = m.heading_rad.abs();
        let factor = ((2.0 - TABLE_FILTER_ALPHA) / TABLE_FILTER_ALPHA).sqrt();
        for (report, distance_m) in [(&d.rear, m.rear_m), (&d.front, m.front_m)] {
            if report.line.is_none() || report.in_notch || !report.events.is_empty() {
                continue;
            }
            let Some(sigma_f) = table.std_range_m(distance_m, incidence_rad) else { continue };
            let points: Vec<(f64, f64)> =
                report.samples.iter().map(|s| (s.track_x_m, s.range_m)).collect();
            self.observations.scatter.add(&points, factor * sigma_f);
        }
    }

    /// The drift check of one frame (module docs): the estimate's travel
    /// into the open chain, and the frame's heading corrections on a line.
    fn check_drift(&mut self, output: &StepOutput, on_line: bool) {
        let state = &output.state;
        let mut before = state.pose;
        let mut dheading = 0.0;
        let mut corrected = false;
        for event in &output.events {
            if let GuidanceEvent::Corrected { dx_m, dy_m, dheading_rad, .. } = event {
                before.x_m -= dx_m;
                before.y_m -= dy_m;
                dheading += dheading_rad;
                corrected = true;
            }
        }
        let moved_m =
            self.last_estimate.map_or(0.0, |p| (before.x_m - p.x_m).hypot(before.y_m - p.y_m));
        self.last_estimate = Some(state.pose);
        if let Some(chain) = self.drift_chain.as_mut() {
            chain.travel_m += moved_m;
        }
        if !corrected {
            return;
        }
        let index = state.command_index;
        let chained = self
            .drift_chain
            .filter(|c| on_line && c.command_index == index && c.travel_m <= DRIFT_CHAIN_M);
        if let Some(chain) = chained {
            let d = &mut self.observations.drift;
            d.heading_corrected_rad += dheading;
            d.travel_m += chain.travel_m;
            d.corrections += 1;
        }
        self.drift_chain = on_line.then_some(DriftChain { command_index: index, travel_m: 0.0 });
    }

    /// A board as it physically stands.
    fn board(&self, board: usize) -> Option<&Board> {
        self.rig.as_ref()?.boards.boards.get(board)
    }

    /// A sensor's true mount.
    fn mount(&self, sensor: SensorId) -> Option<SensorMount> {
        self.rig.as_ref()?.mount(sensor)
    }

    /// Local x of a point along a board, in a segment frame.
    fn board_point_x(&self, frame: &LocalFrame, board: usize, along_m: f64) -> Option<f64> {
        let b = self.board(board)?;
        let (s, c) = b.heading_rad.sin_cos();
        let p = Pose::new(b.start_x_m + along_m * c, b.start_y_m + along_m * s, b.heading_rad);
        Some(frame.to_local(p).x_m)
    }

    /// A sensor's beam position along a board (from its start), on the
    /// true pose: the sensor's projection onto the board line (specular
    /// reflection, §4.5.2).
    fn sensor_along_m(&self, sensor: SensorId, truth: Pose, board: usize) -> Option<f64> {
        let b = self.board(board)?;
        let at = self.mount(sensor)?.placed(truth);
        let (s, c) = b.heading_rad.sin_cos();
        Some((at.x_m - b.start_x_m) * c + (at.y_m - b.start_y_m) * s)
    }

    /// Update the watch starts for this frame: *datproc* reported the
    /// sensors it watched on the command's board `view` (board index).
    fn update_watch(&mut self, output: &StepOutput, view: Option<usize>, truth: Option<Pose>) {
        for sensor in
            [SensorId::RearLeft, SensorId::FrontLeft, SensorId::RearRight, SensorId::FrontRight]
        {
            let report =
                output.datproc.iter().flat_map(|d| d.sensors()).find(|r| r.sensor == sensor);
            let (Some(report), Some(board)) = (report, view) else {
                self.watch.remove(&sensor);
                continue;
            };
            // The watch counts from the first line fitted (a vehicle at
            // rest gives readings but no line, §6.12).
            let along_now = truth
                .filter(|_| report.line.is_some())
                .and_then(|t| self.sensor_along_m(sensor, t, board));
            match self.watch.get_mut(&sensor) {
                Some(w) if w.board == board => {
                    if w.along_m.is_none() {
                        w.along_m = along_now;
                    }
                }
                _ => {
                    self.watch.insert(sensor, WatchStart { board, along_m: along_now });
                }
            }
        }
    }

    /// The passage's sensor began watching its board at least
    /// [`NOTCH_HISTORY_M`] before the notch's near end.
    fn has_history(&self, p: &NotchPassage) -> bool {
        let Some(start) = self.watch.get(&p.sensor).filter(|w| w.board == p.board) else {
            return false;
        };
        let Some(start_m) = start.along_m else { return false };
        let half_m = self.board(p.board).map_or(0.0, |b| 0.5 * b.notch_length_m);
        (p.along_m - start_m).abs() >= half_m + NOTCH_HISTORY_M
    }

    /// True perpendicular distance of a corner sensor to the line of a
    /// board (specular reflection, §4.5.2): the rig's mount at the true
    /// pose against the board as it stands.
    fn true_distance_m(&self, sensor: SensorId, truth: Pose, board: usize) -> Option<f64> {
        let b = self.board(board)?;
        let at = self.mount(sensor)?.placed(truth);
        let (s, c) = b.heading_rad.sin_cos();
        Some(((at.y_m - b.start_y_m) * c - (at.x_m - b.start_x_m) * s).abs())
    }
}

impl Sink for Collector {
    fn begin(&mut self, scene: &Scene<'_>) -> Result<(), SinkError> {
        self.queue = Some(scene.queue.clone());
        self.adaptation = crate::adaptation::AdaptationTracker::new(
            scene.config.geometry.counter_bits,
            scene.config.geometry.wheelbase_m,
            scene.config.geometry.metres_per_count,
        );
        self.spike_threshold_m = scene.config.sonar.spike_threshold_m;
        self.valid_range_m = (scene.config.sonar.min_range_m, scene.config.sonar.max_range_m);
        let g = &scene.config.geometry;
        self.observations.drift.wheelbase_m = g.wheelbase_m * g.wheelbase_scale;
        self.observations.drift.band_allowance = scene.config.bands.alpha - 1.0;
        self.observations.source = scene.source.to_string();
        self.observations.has_truth = scene.has_truth;
        self.observations.sensor_confidence = scene.config.correction.sensor_confidence;
        Ok(())
    }

    fn frame(&mut self, record: &FrameRecord<'_>) -> Result<(), SinkError> {
        let output = record.output;
        let state = &output.state;
        let stamp_ns = record.frame.stamp_ns;
        let obs = &mut self.observations;
        obs.frames += 1;
        if let Some(r) =
            self.adaptation.frame(&record.frame.encoders, state.adaptation, record.truth)
        {
            obs.adaptation = Some(r);
        }
        let truth = record.truth.map(|t| t.pose);
        if truth.is_none() {
            obs.frames_without_truth += 1;
        }
        let cmd = self.queue.as_ref().and_then(|q| q.commands.get(state.command_index)).cloned();
        let started =
            output.events.iter().any(|e| matches!(e, GuidanceEvent::CommandStarted { .. }));
        let frame = if started {
            None
        } else {
            cmd.as_ref().and_then(|c| c.path()).and_then(|p| line_frame(&p))
        };
        let view = cmd.as_ref().and_then(|c| c.board.clone());

        // Outcomes, innovations and detections, walking the events.
        let mut widest: Option<CorrectionKind> = None;
        for (i, event) in output.events.iter().enumerate() {
            match event {
                GuidanceEvent::Corrected { kind, dx_m, dy_m, dheading_rad } => {
                    *obs.corrections.entry(kind.name().to_string()).or_default() += 1;
                    obs.innovations.push(Innovation {
                        stamp_ns,
                        kind: *kind,
                        dx_m: *dx_m,
                        dy_m: *dy_m,
                        dheading_rad: *dheading_rad,
                    });
                    if widest.is_none_or(|w| rank(*kind) > rank(w)) {
                        widest = Some(*kind);
                    }
                }
                GuidanceEvent::CorrectionRefused { refusal } => {
                    *obs.refusals.entry(refusal.name().to_string()).or_default() += 1;
                }
                GuidanceEvent::Lost { .. } => obs.lost_events += 1,
                GuidanceEvent::Aborted { .. } => obs.aborts += 1,
                GuidanceEvent::NotchIdentified { sensor, measured_x_m, .. }
                | GuidanceEvent::SpuriousNotch { sensor, measured_x_m }
                | GuidanceEvent::AmbiguousNotch { sensor, measured_x_m, .. } => {
                    let verdict = match event {
                        GuidanceEvent::NotchIdentified { .. } => DetectionVerdict::Identified,
                        GuidanceEvent::SpuriousNotch { .. } => DetectionVerdict::Spurious,
                        _ => DetectionVerdict::Ambiguous,
                    };
                    // The estimate the detection was matched with: the
                    // final pose less the corrections made after it.
                    let mut before = state.pose;
                    for later in &output.events[i + 1..] {
                        if let GuidanceEvent::Corrected { dx_m, dy_m, dheading_rad, .. } = later {
                            before.x_m -= dx_m;
                            before.y_m -= dy_m;
                            before.heading_rad -= dheading_rad;
                        }
                    }
                    let claimed_true_x_m = match (frame, truth) {
                        (Some(f), Some(t)) => {
                            Some(measured_x_m - (f.to_local(before).x_m - f.to_local(t).x_m))
                        }
                        _ => None,
                    };
                    obs.detections.push(Detection {
                        stamp_ns,
                        sensor: *sensor,
                        board: view.as_ref().map_or(usize::MAX, |v| v.board_index),
                        verdict,
                        measured_x_m: *measured_x_m,
                        claimed_true_x_m,
                    });
                }
                _ => {}
            }
        }

        for report in output.datproc.iter().flat_map(|d| d.sensors()) {
            for e in &report.events {
                match e {
                    SonarEvent::FrontEdge { .. } => obs.notch_front_edges += 1,
                    SonarEvent::NotchRejected { rejection, .. } => {
                        *obs.notch_rejections
                            .entry(rejection_name(rejection).into())
                            .or_default() += 1;
                    }
                    _ => {}
                }
            }
        }

        self.check_scatter(output);
        self.check_drift(output, frame.is_some());

        // The spike rule against the echoes' truth.
        let mut current = Vec::new();
        while let Some(e) = self.echoes.get(self.next_echo).copied() {
            if e.stamp_ns > stamp_ns {
                break;
            }
            self.next_echo += 1;
            current.push(e);
        }
        let processed: Vec<SensorId> =
            output.datproc.iter().flat_map(|d| d.sensors().map(|s| s.sensor)).collect();
        let rejected: Vec<(SensorId, f64)> = output
            .datproc
            .iter()
            .flat_map(|d| d.sensors())
            .flat_map(|s| {
                s.events.iter().filter_map(move |e| match e {
                    SonarEvent::SpikeRejected { raw_m, .. } => Some((s.sensor, *raw_m)),
                    _ => None,
                })
            })
            .collect();
        let threshold = self.spike_threshold_m;
        let valid = self.valid_range_m;
        // (echo, true spike, arrived in an earlier frame)
        let mut candidates: Vec<(EchoTruth, bool, bool)> =
            std::mem::take(&mut self.pending).into_iter().map(|(e, s)| (e, s, true)).collect();
        for e in current.into_iter().filter(|e| processed.contains(&e.sensor)) {
            let Some(reading) = e.reading_m else { continue };
            if !(valid.0..=valid.1).contains(&reading) {
                self.observations.readings_dropped += 1;
                continue;
            }
            let spike = match e.cause {
                // A spurious reading within the threshold of the surface's
                // is no spike the rule could see (nor one that harms).
                EchoCause::Spurious => {
                    e.expected_m.is_none_or(|expected| (reading - expected).abs() > threshold)
                }
                EchoCause::SplitEdge => match e.expected_m {
                    Some(expected) => (reading - expected).abs() > threshold,
                    None => continue,
                },
                EchoCause::Surface => false,
                _ => continue,
            };
            candidates.push((e, spike, false));
        }
        let mut matched = vec![false; candidates.len()];
        for (sensor, raw_m) in rejected {
            let best = candidates
                .iter()
                .enumerate()
                .filter(|(k, (e, _, _))| !matched[*k] && e.sensor == sensor)
                .filter_map(|(k, (e, _, _))| Some((k, (e.reading_m? - raw_m).abs())))
                .filter(|(_, d)| *d <= 1e-3)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((k, _)) => matched[k] = true,
                None => self.observations.unmatched_rejections += 1,
            }
        }
        let obs = &mut self.observations;
        for ((e, spike, earlier), rejected) in candidates.into_iter().zip(matched) {
            // A suspect reading is decided at most one interval late (§8.3).
            if !rejected && !earlier {
                self.pending.push((e, spike));
                continue;
            }
            match (spike, rejected) {
                (true, true) => obs.spikes_rejected += 1,
                (true, false) => obs.spikes_accepted += 1,
                (false, true) => obs.genuine_rejected += 1,
                (false, false) => obs.genuine_accepted += 1,
            }
        }

        // Passages inside this frame's interval.
        self.update_watch(output, view.as_ref().map(|v| v.board_index), truth);
        while let Some(p) = self.passages.get(self.next_passage).copied() {
            if p.stamp_ns > stamp_ns {
                break;
            }
            self.next_passage += 1;
            let watching = output.datproc.as_ref().is_some_and(|d| Some(d.side) == p.sensor.side())
                && view.as_ref().is_some_and(|v| v.board_index == p.board);
            let notch_x_m = frame.and_then(|f| self.board_point_x(&f, p.board, p.along_m));
            let ineligible = if !p.visible {
                Some(Ineligible::NotVisible)
            } else if !(watching && frame.is_some()) {
                Some(Ineligible::NotWatched)
            } else if !self.has_history(&p) {
                Some(Ineligible::NoHistory)
            } else {
                None
            };
            self.observations.passages.push(PassageRecord {
                passage: p,
                eligible: ineligible.is_none(),
                ineligible,
                notch_x_m,
            });
        }
        let obs = &mut self.observations;

        let Some(truth) = truth else { return Ok(()) };
        if let Some(previous) = self.last_truth {
            obs.distance_m += (truth.x_m - previous.x_m).hypot(truth.y_m - previous.y_m);
        }
        self.last_truth = Some(truth);
        let error = (
            state.pose.x_m - truth.x_m,
            state.pose.y_m - truth.y_m,
            angle_diff(state.pose.heading_rad, truth.heading_rad),
        );
        obs.final_error_x_m = Some(error.0);
        obs.final_error_y_m = Some(error.1);
        obs.final_error_heading_rad = Some(error.2);

        if let Some(kind) = widest {
            let local = frame.map(|f| (f.to_local(state.pose), f.to_local(truth)));
            obs.fixes.push(FixRecord {
                stamp_ns,
                distance_m: obs.distance_m,
                kind,
                error_x_m: error.0,
                error_y_m: error.1,
                error_heading_rad: error.2,
                error_along_m: local.map(|(e, t)| e.x_m - t.x_m),
                error_across_m: local.map(|(e, t)| e.y_m - t.y_m),
            });
        }

        if let (Some(f), Some(view), Some(m)) =
            (frame, view.as_ref(), output.datproc.as_ref().and_then(|d| d.measurement))
        {
            let t = f.to_local(truth);
            let error_y_m = m.y_m - t.y_m;
            let error_heading_rad = angle_diff(m.heading_rad, t.heading_rad);
            let (rear, front) = SensorId::pair(view.side);
            let rear_true = self.true_distance_m(rear, truth, view.board_index);
            let front_true = self.true_distance_m(front, truth, view.board_index);
            let obs = &mut self.observations;
            obs.intervals.push(IntervalRecord {
                stamp_ns,
                error_y_m,
                error_heading_rad,
                half_y_m: m.half_y_m,
                half_heading_rad: m.half_heading_rad,
                y_inside: error_y_m.abs() <= m.half_y_m,
                heading_inside: error_heading_rad.abs() <= m.half_heading_rad,
                rear_distance_error_m: rear_true.map(|t| m.rear_m - t),
                front_distance_error_m: front_true.map(|t| m.front_m - t),
                rear_half_width_m: m.rear_half_width_m,
                front_half_width_m: m.front_half_width_m,
                rear_inside: rear_true.map(|t| (m.rear_m - t).abs() <= m.rear_half_width_m),
                front_inside: front_true.map(|t| (m.front_m - t).abs() <= m.front_half_width_m),
            });
        }

        let obs = &mut self.observations;
        if !matches!(state.status, Status::Lost { .. } | Status::Aborted { .. }) {
            let b = &state.bands;
            let dh = angle_diff(truth.heading_rad, state.pose.heading_rad);
            obs.bands.push(BandRecord {
                stamp_ns,
                distance_m: obs.distance_m,
                inside_x: b.x_lo_m <= truth.x_m && truth.x_m <= b.x_hi_m,
                inside_y: b.y_lo_m <= truth.y_m && truth.y_m <= b.y_hi_m,
                inside_heading: b.heading_lo_rad - state.pose.heading_rad <= dh
                    && dh <= b.heading_hi_rad - state.pose.heading_rad,
                half_x_m: 0.5 * b.width_x_m(),
                half_y_m: 0.5 * b.width_y_m(),
                half_heading_rad: 0.5 * b.width_heading_rad(),
                error_x_m: error.0,
                error_y_m: error.1,
                error_heading_rad: error.2,
            });
        }
        Ok(())
    }

    fn end(&mut self, summary: &Summary) -> Result<(), SinkError> {
        self.observations.final_status = match &summary.final_status {
            Status::Running => "running",
            Status::Stopped => "stopped",
            Status::Finished => "finished",
            Status::Aborted { .. } => "aborted",
            Status::Lost { .. } => "lost",
        }
        .to_string();
        Ok(())
    }
}

/// Score every variant on the baseline's passages (issue 24: "use the
/// same denominator for every variant"; a sign test over different sets
/// compares nothing). `by_variant[v][l]` is variant `v`'s observations of
/// log `l`, the baseline first. Whether *datproc* watched a passage is the
/// one eligibility rule a variant can change (it may leave a board, or
/// be lost); each variant's passages take the baseline's verdicts, so a
/// passage the baseline could see and the variant did not watch is a
/// miss of the variant. Passages are matched one to one by their truth
/// (stamp, sensor, board, notch); a log whose lists differ keeps its own
/// verdicts. Returns how many verdicts changed.
pub fn share_eligibility(by_variant: &mut [Vec<Observations>]) -> usize {
    let Some((baseline, others)) = by_variant.split_first_mut() else { return 0 };
    let mut changed = 0;
    for variant in others {
        for (base, obs) in baseline.iter().zip(variant.iter_mut()) {
            let key = |p: &PassageRecord| {
                (p.passage.stamp_ns, p.passage.sensor, p.passage.board, p.passage.notch)
            };
            let same = base.passages.len() == obs.passages.len()
                && base.passages.iter().zip(&obs.passages).all(|(a, b)| key(a) == key(b));
            if !same {
                continue;
            }
            for (a, b) in base.passages.iter().zip(obs.passages.iter_mut()) {
                if (b.eligible, b.ineligible) != (a.eligible, a.ineligible) {
                    changed += 1;
                    b.eligible = a.eligible;
                    b.ineligible = a.ineligible;
                }
            }
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Readings on a line leave no scatter; a residual pattern of known
    /// size gives its χ² over n − 2 degrees of freedom, and one reading
    /// 10σ off is a tail event.
    #[test]
    fn the_scatter_check_measures_residuals_about_the_interval_line() {
        let line = |x: f64| 0.5 + 0.1 * x;
        let mut c = ScatterCheck::default();
        let on: Vec<(f64, f64)> =
            (0..10).map(|k| (0.002 * k as f64, line(0.002 * k as f64))).collect();
        c.add(&on, 0.001);
        assert_eq!((c.intervals, c.dof, c.residuals, c.beyond_tail), (1, 8, 10, 0));
        assert!(c.chi2 < 1e-12);
        // ±σ alternating about the line: RSS ≈ nσ² less what the fit takes.
        let mut c = ScatterCheck::default();
        let alt: Vec<(f64, f64)> = (0..10)
            .map(|k| {
                let x = 0.002 * k as f64;
                (x, line(x) + if k % 2 == 0 { 0.001 } else { -0.001 })
            })
            .collect();
        c.add(&alt, 0.001);
        assert!(c.chi2 > 9.0 && c.chi2 <= 10.0, "{}", c.chi2);
        let mut spiked = on.clone();
        spiked[5].1 += 0.01;
        let mut c = ScatterCheck::default();
        c.add(&spiked, 0.001);
        assert!(c.beyond_tail >= 1);
        // Too few readings, or no σ: nothing is counted.
        let mut c = ScatterCheck::default();
        c.add(&on[..3], 0.001);
        c.add(&on, 0.0);
        assert_eq!(c, ScatterCheck::default());
    }

    /// The drift check turns Σ dθ over the travel into a wheel error
    /// (eq. 5.4: dθ/ds = e/W_b).
    #[test]
    fn the_drift_check_implies_the_wheel_error() {
        let d = DriftCheck {
            heading_corrected_rad: -0.01 * 4.0 / 0.72,
            travel_m: 4.0,
            corrections: 200,
            wheelbase_m: 0.72,
            band_allowance: 0.01,
        };
        assert!((d.implied_wheel_error().unwrap() - 0.01).abs() < 1e-12);
        assert_eq!(DriftCheck::default().implied_wheel_error(), None);
    }

    /// A variant whose datproc did not watch a passage the baseline
    /// watched is scored on it all the same (a miss), and a passage the
    /// baseline could not see leaves the variant's denominator too.
    #[test]
    fn every_variant_is_scored_on_the_baselines_passages() {
        let passage = |stamp_ns: u64, notch: usize| NotchPassage {
            stamp_ns,
            sensor: SensorId::FrontLeft,
            board: 0,
            notch,
            along_m: 0.5 + notch as f64,
            true_range_m: 0.5,
            incidence_rad: 0.0,
            visible: true,
        };
        let record = |p: NotchPassage, ineligible: Option<Ineligible>| PassageRecord {
            passage: p,
            eligible: ineligible.is_none(),
            ineligible,
            notch_x_m: None,
        };
        let obs = |records: Vec<PassageRecord>| Observations {
            passages: records,
            ..Observations::default()
        };
        let (a, b) = (passage(1, 0), passage(2, 1));
        let baseline = obs(vec![record(a, None), record(b, Some(Ineligible::NoHistory))]);
        let variant = obs(vec![record(a, Some(Ineligible::NotWatched)), record(b, None)]);
        // A log whose passages differ keeps its own verdicts.
        let other = obs(vec![record(a, Some(Ineligible::NotWatched))]);
        let mut by_variant = vec![vec![baseline.clone(), baseline.clone()], vec![variant, other]];
        assert_eq!(share_eligibility(&mut by_variant), 2);
        assert_eq!(by_variant[1][0].passages, baseline.passages);
        assert_eq!(by_variant[1][1].passages[0].ineligible, Some(Ineligible::NotWatched));
        assert_eq!(share_eligibility(&mut by_variant), 0);
    }
}
