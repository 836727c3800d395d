//! Ultrasonic ranging (thesis §3.4.1, §4.5.2, §4.6, §6.17, §8.3, §8.4).
//!
//! Five sensors (§3.2): four corner sensors looking sideways — rear ones
//! `s_r` and front ones `s_f` ahead of the reference point, at ∓w/2
//! laterally (left at local y = −w/2, y being positive to the right) —
//! and the obstacle sensor at the front centre looking forward
//! ([`SensorMount`], the placement shared with the core and calibration).
//! All fire together on a common start signal every transmit interval
//! (§3.4.1).
//!
//! # Echo model
//!
//! * **Specular reflection (§4.5.2).** The boards are smooth at 40 kHz, so a
//!   plane face returns the echo from the foot of the perpendicular from
//!   the sensor: the true range is the perpendicular distance, whatever
//!   the sensor's orientation. The *incidence angle* is the angle between
//!   the sensor axis and the face normal. A cylinder (a person, a post; a
//!   point is a cylinder of radius 0) returns the echo along the line to
//!   its centre, incidence = the angle off the sensor axis.
//! * **Visibility, offset and spread** come from a [`Characterisation`]
//!   (Tables 4.1/4.2): `None` outside its region = no echo (the effective
//!   beam narrows with range, §4.5.2). Measured range = true range +
//!   offset + white Gaussian noise of σ = `raw_to_filtered_sigma` ×
//!   σ_filtered, the factor derived so that the recursive filter of eq. 4.5
//!   leaves exactly the table's σ ([`white_noise_raw_to_filtered`]: 3 for
//!   α = 0.2, not §4.6.3's measured "factor of four", see there).
//! * **Notches (§4.2, §8.4).** §4.2 calls them "protruding features"; §8.4
//!   describes the echo from the notch arriving before "the signal portion
//!   from the back of the board ... because it is further away", so a
//!   notch is a block standing `notch_depth_m` *proud of* the board face,
//!   towards the observer: the range *drops* by the depth over the notch.
//!   `agv_types::Board` has no face side, so notches protrude towards
//!   whichever side the sensor is on (a board is only ever watched from
//!   its face).
//! * **Split echoes (§8.4, figure 8.5).** The echo comes from a patch of the
//!   face around the foot, of half-width `patch_half_width_per_m` × range.
//!   Where the patch straddles a notch edge (or a board end) each surface
//!   returns the fraction `a` of the full echo it covers. An echo weaker
//!   than the detection threshold `a_min(range)` is not detected; a
//!   detectable but weak one is detected late in its envelope (§4.6.4), by
//!   `spike_height(range) · w²` with `w = (1 − a)/(1 − a_min)`, and
//!   fluctuates more (σ × (1 + `split_noise_gain`·w)). The first arrival
//!   is measured (§6.17: first echo only). This reproduces the spikes at
//!   both notch edges and the rounded notch of figure 8.4a, and the
//!   threshold and spike height growing with range make the notch less
//!   distinct far away (figure 8.5).
//! * **The noise law of the rig** (issue 24: the rig apart from the
//!   belief). By default the raw noise is white and Gaussian, so the
//!   filtered readings are the AR(1) process the core's intervals assume.
//!   `student_t_nu = ν` makes it Student-t with ν degrees of freedom,
//!   scaled to the same σ (`√((ν − 2)/ν)` for ν > 2; for ν ≤ 2 the scale
//!   of the Gaussian, the variance being infinite): heavy tails the core
//!   does not model. `raw_ar_coefficient = ρ` correlates the raw noise of
//!   successive transmits of one sensor, `e_k = ρ e_{k−1} + √(1 − ρ²) z_k`
//!   (the same stationary σ), which the filter's AR(1) model does not
//!   expect either.
//! * **Spurious low readings (§8.3, §6.17).** With probability
//!   `spurious_low_rate` per transmit (× `rear_spurious_factor` on the rear
//!   sensors, whose long leads pick up more noise) the transmit couples
//!   onto the receiver and a reading uniform in `[spurious_min_m,
//!   reading)` is returned.
//! * **Timing (eq. 4.4, §4.6.2).** The range becomes a time of flight at the
//!   *true* air temperature (configured + `temperature_error_c`, eq. 4.4)
//!   counted by the 0.8 MHz timer with a uniformly random clock phase; an
//!   echo later than the next transmit is lost (`None`).
//!
//! Invariants: each transmit of each sensor draws exactly four numbers
//! from that sensor's own stream, whatever happens, so the output is a
//! pure function of (seed, geometry, trajectory) and one sensor's faults
//! never shift another's noise. Heavy tails draw ν more Gaussians per
//! transmit from the sensor's own second stream, only when configured. The flight time of the pulse (≤ 10 ms,
//! ≤ 2 mm of travel at 0.2 m/s) is neglected: the echo is computed at the
//! pose of the transmit.

use std::fmt;

use agv_guidance::sound::{range_m_to_tof_s, speed_of_sound_m_s, tof_s_to_range_m};
use agv_types::config::{Issues, SonarConfig, Timing, Validate};
use agv_types::geometry::SensorMount;
use agv_types::{Board, EchoCause, EchoTruth, Pose, SensorId};
use serde::{Deserialize, Serialize};

use crate::rng::{SimRng, stream};

/// The sensing system's characterisation (thesis §4.6.3, Tables 4.1/4.2):
/// mean offset and spread of *filtered* range measurements as functions of
/// true perpendicular range and incidence angle (≥ 0).
pub trait Characterisation: fmt::Debug {
    /// Mean measured − true range; `None` = no echo (outside the beam).
    fn offset_m(&self, true_range_m: f64, incidence_rad: f64) -> Option<f64>;
    /// Standard deviation of the filtered range; `None` = no echo.
    fn sigma_filtered_m(&self, true_range_m: f64, incidence_rad: f64) -> Option<f64>;
}

/// Split-echo model parameters (§8.4, figure 8.5); see the module docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SplitEcho {
    /// Half-width of the reflecting patch per metre of range.
    pub patch_half_width_per_m: f64,
    /// Detection threshold as a fraction of the full echo:
    /// `a_min = threshold_base + threshold_per_m · range`, within [0.05, 0.95].
    pub threshold_base: f64,
    pub threshold_per_m: f64,
    /// Extra range of a just-detectable echo:
    /// `spike_base_m + spike_per_m · range`, at most one pulse length.
    pub spike_base_m: f64,
    pub spike_per_m: f64,
    /// Extra relative spread of a split echo at the threshold.
    pub split_noise_gain: f64,
}

impl Default for SplitEcho {
    fn default() -> Self {
        Self {
            patch_half_width_per_m: 0.06,
            threshold_base: 0.15,
            threshold_per_m: 0.35,
            spike_base_m: 0.01,
            spike_per_m: 0.05,
            split_noise_gain: 3.0,
        }
    }
}

impl Validate for SplitEcho {
    fn validate(&self, i: &mut Issues) {
        i.in_range("patch_half_width_per_m", self.patch_half_width_per_m, 1e-4, 1.0);
        i.in_range("threshold_base", self.threshold_base, 0.0, 0.95);
        i.in_range("threshold_per_m", self.threshold_per_m, 0.0, 1.0);
        i.non_negative("spike_base_m", self.spike_base_m);
        i.non_negative("spike_per_m", self.spike_per_m);
        i.non_negative("split_noise_gain", self.split_noise_gain);
    }
}

/// The filter constant of the readings behind Tables 4.1 and 4.2 (§4.6.3,
/// eq. 4.5: α = 0.2).
pub const TABLE_FILTER_ALPHA: f64 = 0.2;

/// Raw σ over filtered σ for *white* noise through the recursive filter
/// `y_i = (1 − α) y_{i−1} + α γ_i` (eqs. 4.5, 8.1): its steady-state output
/// variance is `α/(2 − α)` of the input's, so the ratio is `√((2 − α)/α)`,
/// 3 for α = 0.2.
///
/// The thesis is inconsistent here: §4.6.3 reports the filter reducing the
/// measured σ "by a factor of four" and eq. 8.2 writes it as
/// `σ_f = α/(1 − α) σ`, which no first-order filter does to white noise.
/// The rig's raw spread presumably included the late detections and
/// spurious readings (§4.6.4, §8.3) that the spike rule removes and that this
/// simulator models separately (split echoes, `spurious_low_rate`). Table
/// 4.2 — the σ of *filtered* static readings, which the core's confidence
/// intervals (§8.9) are built from — is the primary datum, so the
/// simulator's raw Gaussian σ is derived from it with this exact factor:
/// with 4 the simulated filtered σ would be 4/3 of the table it claims to
/// reproduce (checked in the tests below).
pub fn white_noise_raw_to_filtered(alpha: f64) -> f64 {
    ((2.0 - alpha) / alpha).sqrt()
}

/// Sonar noise and idiosyncrasy parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SonarNoise {
    /// Raw σ / filtered σ of the Gaussian reading noise. Default
    /// [`white_noise_raw_to_filtered`]`(`[`TABLE_FILTER_ALPHA`]`)` = 3, so
    /// that the filtered σ equals Table 4.2's.
    pub raw_to_filtered_sigma: f64,
    /// True air temperature − configured temperature (eq. 4.4, §4.6.2).
    pub temperature_error_c: f64,
    /// Probability per transmit of a spurious low reading, front sensors.
    pub spurious_low_rate: f64,
    /// Multiplier of that rate on the rear sensors (§8.3).
    pub rear_spurious_factor: f64,
    /// Lowest spurious reading.
    pub spurious_min_m: f64,
    /// Transmit pulse length (§4.6.1: 1 ms), bounding the late-detection offset.
    pub pulse_length_s: f64,
    pub split: SplitEcho,
    /// Sensors that transmit; the others produce no echoes at all.
    pub enabled: Vec<SensorId>,
    /// Student-t raw noise with this many degrees of freedom, scaled to
    /// the Gaussian's σ (module docs); absent: Gaussian.
    pub student_t_nu: Option<u32>,
    /// Lag-one autocorrelation of each sensor's raw noise between its
    /// successive transmits, in [0, 0.99]; 0: white.
    pub raw_ar_coefficient: f64,
}

impl Default for SonarNoise {
    fn default() -> Self {
        Self {
            raw_to_filtered_sigma: white_noise_raw_to_filtered(TABLE_FILTER_ALPHA),
            temperature_error_c: 0.0,
            spurious_low_rate: 0.0,
            rear_spurious_factor: 4.0,
            spurious_min_m: 0.02,
            pulse_length_s: 1e-3,
            split: SplitEcho::default(),
            enabled: SensorId::ALL.to_vec(),
            student_t_nu: None,
            raw_ar_coefficient: 0.0,
        }
    }
}

impl Validate for SonarNoise {
    fn validate(&self, i: &mut Issues) {
        i.non_negative("raw_to_filtered_sigma", self.raw_to_filtered_sigma);
        i.in_range("temperature_error_c", self.temperature_error_c, -30.0, 30.0);
        i.in_range("spurious_low_rate", self.spurious_low_rate, 0.0, 1.0);
        i.non_negative("rear_spurious_factor", self.rear_spurious_factor);
        if self.spurious_low_rate * self.rear_spurious_factor > 1.0 {
            i.push("rear_spurious_factor", "spurious_low_rate × rear_spurious_factor exceeds 1");
        }
        i.in_range("spurious_min_m", self.spurious_min_m, 0.0, 1.0);
        i.in_range("pulse_length_s", self.pulse_length_s, 1e-5, 1e-2);
        i.section("split", |i| self.split.validate(i));
        if let Some(nu) = self.student_t_nu
            && !(1..=1000).contains(&nu)
        {
            i.push("student_t_nu", format!("{nu} is not in 1..=1000"));
        }
        i.in_range("raw_ar_coefficient", self.raw_ar_coefficient, 0.0, 0.99);
        for (k, a) in self.enabled.iter().enumerate() {
            if self.enabled[..k].contains(a) {
                i.push("enabled", format!("sensor {} listed twice", a.name()));
            }
        }
    }
}

/// A plane reflecting face (a board or a flat obstacle) with optional
/// protruding notches.
#[derive(Debug, Clone, PartialEq)]
pub struct Face {
    origin: (f64, f64),
    along: (f64, f64),
    length_m: f64,
    /// Notch spans `[start, end]` along the face, clipped to the face, with
    /// the index of the notch in the board's `notch_centres_m`.
    notches: Vec<(usize, (f64, f64))>,
    notch_depth_m: f64,
    /// The board's index in the board map (`None` for an obstacle face).
    board: Option<usize>,
}

/// Where a sensor's beam meets a face: the foot of the perpendicular from
/// the sensor (§4.5.2, specular reflection).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foot {
    /// Along the face from its origin (may lie beyond either end).
    pub along_m: f64,
    /// Perpendicular distance from the sensor to the face plane.
    pub range_m: f64,
    /// Angle between the sensor axis and the face normal.
    pub incidence_rad: f64,
}

impl Face {
    /// The face of board number `index` (from 0) of a board map.
    pub fn from_board(index: usize, board: &Board) -> Self {
        let half = board.notch_length_m / 2.0;
        let notches = board
            .notch_centres_m
            .iter()
            .enumerate()
            .map(|(k, &c)| (k, ((c - half).max(0.0), (c + half).min(board.length_m))))
            .filter(|(_, (a, b))| b > a)
            .collect();
        Self {
            origin: (board.start_x_m, board.start_y_m),
            along: (libm::cos(board.heading_rad), libm::sin(board.heading_rad)),
            length_m: board.length_m,
            notches,
            notch_depth_m: board.notch_depth_m,
            board: Some(index),
        }
    }

    /// A plain flat face from one end point to the other.
    pub fn segment(from: (f64, f64), to: (f64, f64)) -> Self {
        let (dx, dy) = (to.0 - from.0, to.1 - from.1);
        let length_m = libm::hypot(dx, dy);
        let along = if length_m > 0.0 { (dx / length_m, dy / length_m) } else { (1.0, 0.0) };
        Self { origin: from, along, length_m, notches: Vec::new(), notch_depth_m: 0.0, board: None }
    }

    /// The foot of the beam of a sensor at `position` looking along the
    /// unit vector `axis`, or `None` when the sensor does not face the
    /// face plane (it is behind it, on it, or looks away).
    pub fn foot(&self, position: (f64, f64), axis: (f64, f64)) -> Option<Foot> {
        let (dx, dy) = (position.0 - self.origin.0, position.1 - self.origin.1);
        let (tx, ty) = self.along;
        let u = dx * tx + dy * ty;
        // Normal (−t_y, t_x); v > 0 means the sensor is on that side.
        let v = -dx * ty + dy * tx;
        let side = if v >= 0.0 { 1.0 } else { -1.0 };
        let range_m = v.abs();
        // Unit normal from the face towards the sensor; the axis must point
        // against it for the sensor to face the board.
        let (nx, ny) = (-ty * side, tx * side);
        let facing = -(axis.0 * nx + axis.1 * ny);
        if facing.is_nan() || facing <= 0.0 || range_m.is_nan() || range_m <= 0.0 {
            return None;
        }
        Some(Foot { along_m: u, range_m, incidence_rad: libm::acos(facing.min(1.0)) })
    }
}

/// Anything that returns an echo.
#[derive(Debug, Clone, PartialEq)]
pub enum Reflector {
    Face(Face),
    /// A vertical cylinder (a person, a post); radius 0 is a point.
    Cylinder {
        centre: (f64, f64),
        radius_m: f64,
    },
}

/// One reflecting surface as a sensor sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EchoSource {
    pub true_range_m: f64,
    pub incidence_rad: f64,
    /// Echo strength relative to a full patch (1 away from edges).
    pub amplitude: f64,
    /// Noise-free range the rig would report: true + offset + split delay.
    pub mean_range_m: f64,
    /// Noise-free reading of a full echo: true + offset (no split delay).
    pub surface_range_m: f64,
    /// σ of a raw reading.
    pub sigma_raw_m: f64,
    /// The board the surface belongs to (`None`: an obstacle).
    pub board: Option<usize>,
    /// The board's notch the reflecting patch overlaps, if any.
    pub notch: Option<usize>,
}

/// Amplitudes below this count as a split echo (§8.4).
const FULL_ECHO: f64 = 1.0 - 1e-9;

impl EchoSource {
    /// What kind of genuine echo this is (ground truth, `/sim/echoes`).
    pub fn cause(&self) -> EchoCause {
        if self.board.is_none() {
            EchoCause::Obstacle
        } else if self.amplitude < FULL_ECHO {
            EchoCause::SplitEdge
        } else {
            EchoCause::Surface
        }
    }
}

/// One transmit's reading and its ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transmit {
    pub tof_ticks: Option<u32>,
    pub truth: EchoTruth,
}

fn overlap(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.1.min(b.1) - a.0.max(b.0)).max(0.0)
}

/// The echo model, shared by all sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct EchoModel {
    noise: SonarNoise,
    /// Range equivalent of one transmit pulse at the true temperature.
    pulse_range_m: f64,
}

impl EchoModel {
    pub fn new(noise: &SonarNoise, true_speed_of_sound_m_s: f64) -> Self {
        Self {
            noise: noise.clone(),
            pulse_range_m: tof_s_to_range_m(noise.pulse_length_s, true_speed_of_sound_m_s),
        }
    }

    fn threshold(&self, range_m: f64) -> f64 {
        let s = &self.noise.split;
        (s.threshold_base + s.threshold_per_m * range_m).clamp(0.05, 0.95)
    }

    /// The echo of one surface of true range `range_m` and strength
    /// `amplitude`, or `None` if invisible.
    fn source(
        &self,
        characterisation: &dyn Characterisation,
        range_m: f64,
        incidence_rad: f64,
        amplitude: f64,
    ) -> Option<EchoSource> {
        let a_min = self.threshold(range_m);
        if range_m.is_nan() || range_m <= 0.0 || amplitude < a_min {
            return None;
        }
        let offset_m = characterisation.offset_m(range_m, incidence_rad)?;
        let sigma_m = characterisation.sigma_filtered_m(range_m, incidence_rad)?;
        let s = &self.noise.split;
        let w = ((1.0 - amplitude) / (1.0 - a_min)).clamp(0.0, 1.0);
        let spike_m = (s.spike_base_m + s.spike_per_m * range_m).min(self.pulse_range_m);
        Some(EchoSource {
            true_range_m: range_m,
            incidence_rad,
            amplitude,
            mean_range_m: range_m + offset_m + spike_m * w,
            surface_range_m: range_m + offset_m,
            sigma_raw_m: self.noise.raw_to_filtered_sigma
                * sigma_m
                * (1.0 + s.split_noise_gain * w),
            board: None,
            notch: None,
        })
    }

    fn face_sources(
        &self,
        characterisation: &dyn Characterisation,
        face: &Face,
        position: (f64, f64),
        axis: (f64, f64),
        out: &mut Vec<EchoSource>,
    ) {
        let Some(foot) = face.foot(position, axis) else { return };
        let (u, range_m, incidence_rad) = (foot.along_m, foot.range_m, foot.incidence_rad);
        let half_m = (self.noise.split.patch_half_width_per_m * range_m).max(1e-6);
        let patch = (u - half_m, u + half_m);
        let on_face = overlap(patch, (0.0, face.length_m));
        let on_notch: f64 = face.notches.iter().map(|&(_, n)| overlap(patch, n)).sum();
        let notch = face.notches.iter().find(|&&(_, n)| overlap(patch, n) > 0.0).map(|&(k, _)| k);
        let width = 2.0 * half_m;
        let tag = |s: EchoSource| EchoSource { board: face.board, notch, ..s };
        if let Some(s) =
            self.source(characterisation, range_m, incidence_rad, (on_face - on_notch) / width)
        {
            out.push(tag(s));
        }
        let notch_range_m = range_m - face.notch_depth_m;
        if on_notch > 0.0
            && notch_range_m > 0.0
            && let Some(s) =
                self.source(characterisation, notch_range_m, incidence_rad, on_notch / width)
        {
            out.push(tag(s));
        }
    }

    /// Every surface visible from a sensor at `position` looking along the
    /// unit vector `axis`.
    pub fn sources(
        &self,
        characterisation: &dyn Characterisation,
        reflectors: &[Reflector],
        position: (f64, f64),
        axis: (f64, f64),
    ) -> Vec<EchoSource> {
        let mut out = Vec::new();
        for r in reflectors {
            match r {
                Reflector::Face(face) => {
                    self.face_sources(characterisation, face, position, axis, &mut out)
                }
                Reflector::Cylinder { centre, radius_m } => {
                    let (dx, dy) = (centre.0 - position.0, centre.1 - position.1);
                    let d = libm::hypot(dx, dy);
                    let range_m = d - radius_m;
                    if range_m > 0.0 {
                        let cos_off = ((dx * axis.0 + dy * axis.1) / d).clamp(-1.0, 1.0);
                        if cos_off > 0.0 {
                            let off_rad = libm::acos(cos_off);
                            if let Some(s) = self.source(characterisation, range_m, off_rad, 1.0) {
                                out.push(s);
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// The first-arriving echo (§6.17: only the first pulse is accepted).
    pub fn first_echo(
        &self,
        characterisation: &dyn Characterisation,
        reflectors: &[Reflector],
        position: (f64, f64),
        axis: (f64, f64),
    ) -> Option<EchoSource> {
        self.sources(characterisation, reflectors, position, axis)
            .into_iter()
            .min_by(|a, b| a.mean_range_m.total_cmp(&b.mean_range_m))
    }
}

/// The ranging electronics of all five sensors: noise streams and timer.
#[derive(Debug, Clone)]
pub struct SonarArray {
    mounts: [SensorMount; 5],
    model: EchoModel,
    rngs: Vec<SimRng>,
    /// Each sensor's second stream, for heavy tails only.
    tail_rngs: Vec<SimRng>,
    /// Each sensor's last raw noise in σ units (AR(1) state).
    ar_state: [f64; 5],
    true_speed_m_s: f64,
    timer_hz: f64,
    listen_s: f64,
}

impl SonarArray {
    /// The array with the sensors at `mounts` (in [`SensorId::ALL`]
    /// order: the rig's true mounts, `RigSetup::mounts`).
    pub fn new(
        mounts: [SensorMount; 5],
        timing: &Timing,
        sonar: &SonarConfig,
        noise: &SonarNoise,
        seed: u64,
    ) -> Self {
        // Eq. 4.4 at the true temperature; a non-physical one gives NaN
        // (and so no echoes).
        let true_speed_m_s =
            speed_of_sound_m_s(sonar.temperature_c + noise.temperature_error_c).unwrap_or(f64::NAN);
        Self {
            mounts,
            model: EchoModel::new(noise, true_speed_m_s),
            rngs: (0..SensorId::ALL.len() as u64)
                .map(|k| SimRng::stream(seed, stream::SONAR_BASE + k))
                .collect(),
            tail_rngs: (0..SensorId::ALL.len() as u64)
                .map(|k| SimRng::stream(seed, stream::SONAR_TAIL_BASE + k))
                .collect(),
            ar_state: [0.0; 5],
            true_speed_m_s,
            timer_hz: timing.sonar_timer_hz,
            listen_s: timing.sonar_interval_s,
        }
    }

    pub fn model(&self) -> &EchoModel {
        &self.model
    }

    pub fn mount(&self, sensor: SensorId) -> SensorMount {
        let k = sensor_index(sensor);
        self.mounts.get(k).copied().unwrap_or(self.mounts[0])
    }

    pub fn is_enabled(&self, sensor: SensorId) -> bool {
        self.model.noise.enabled.contains(&sensor)
    }

    /// The noise-free echo a sensor would see at vehicle pose `pose`.
    pub fn expected(
        &self,
        sensor: SensorId,
        pose: Pose,
        reflectors: &[Reflector],
        characterisation: &dyn Characterisation,
    ) -> Option<EchoSource> {
        let at = self.mount(sensor).placed(pose);
        let (position, axis) = ((at.x_m, at.y_m), (at.beam_unit_x, at.beam_unit_y));
        self.model.first_echo(characterisation, reflectors, position, axis)
    }

    /// One transmit of `sensor` at vehicle pose `pose`: the time of flight
    /// in timer ticks, or `None` (no echo, or the sensor is in a dropout).
    pub fn transmit(
        &mut self,
        sensor: SensorId,
        pose: Pose,
        reflectors: &[Reflector],
        characterisation: &dyn Characterisation,
        dropout: bool,
    ) -> Option<u32> {
        self.transmit_with_truth(0, sensor, pose, reflectors, characterisation, dropout).tof_ticks
    }

    /// [`SonarArray::transmit`] with the ground truth of the reading
    /// (`/sim/echoes`), stamped `stamp_ns`. The truth draws no random
    /// numbers: the readings are the same whether or not it is kept.
    pub fn transmit_with_truth(
        &mut self,
        stamp_ns: u64,
        sensor: SensorId,
        pose: Pose,
        reflectors: &[Reflector],
        characterisation: &dyn Characterisation,
        dropout: bool,
    ) -> Transmit {
        let echo = self.expected(sensor, pose, reflectors, characterisation);
        let mut truth = EchoTruth {
            stamp_ns,
            sensor,
            cause: echo.map_or(EchoCause::NoReflector, |e| e.cause()),
            true_range_m: echo.map(|e| e.true_range_m),
            incidence_rad: echo.map(|e| e.incidence_rad),
            reading_m: None,
            expected_m: echo.map(|e| e.surface_range_m),
            board: echo.and_then(|e| e.board),
            notch: echo.and_then(|e| e.notch),
        };
        let k = sensor_index(sensor);
        let Some(rng) = self.rngs.get_mut(k) else {
            return Transmit { tof_ticks: None, truth };
        };
        // Always four draws (module invariant).
        let z = rng.gaussian();
        let spurious_u = rng.uniform();
        let spurious_level = rng.uniform();
        let phase = rng.uniform();
        let z = self.shaped_noise(k, z);
        if dropout {
            truth.cause = EchoCause::Dropout;
            return Transmit { tof_ticks: None, truth };
        }
        let noise = &self.model.noise;
        let max_range_m = tof_s_to_range_m(self.listen_s, self.true_speed_m_s);
        let mut reading_m = echo.map(|e| e.mean_range_m + e.sigma_raw_m * z);
        let rate = noise.spurious_low_rate
            * if sensor.is_front_corner() || sensor == SensorId::Obstacle {
                1.0
            } else {
                noise.rear_spurious_factor
            };
        if spurious_u < rate {
            let upper = reading_m.unwrap_or(max_range_m).max(noise.spurious_min_m);
            reading_m =
                Some(noise.spurious_min_m + spurious_level * (upper - noise.spurious_min_m));
            truth.cause = EchoCause::Spurious;
        }
        let Some(reading_m) = reading_m else {
            return Transmit { tof_ticks: None, truth };
        };
        let tof_s = range_m_to_tof_s(reading_m.max(0.0), self.true_speed_m_s);
        if tof_s.is_nan() || tof_s >= self.listen_s {
            truth.cause = EchoCause::Late;
            return Transmit { tof_ticks: None, truth };
        }
        let ticks = (tof_s * self.timer_hz + phase).floor();
        let tof_ticks = (ticks >= 0.0 && ticks < f64::from(u32::MAX)).then_some(ticks as u32);
        if tof_ticks.is_some() {
            truth.reading_m = Some(reading_m);
        }
        Transmit { tof_ticks, truth }
    }
}

impl SonarArray {
    /// The raw noise of sensor `k` in σ units from its Gaussian draw `z`:
    /// Student-t and AR(1) when the rig has them (module docs), `z`
    /// itself otherwise.
    fn shaped_noise(&mut self, k: usize, z: f64) -> f64 {
        let noise = &self.model.noise;
        let mut e = z;
        if let (Some(nu), Some(tail)) = (noise.student_t_nu, self.tail_rngs.get_mut(k)) {
            // t = z / √(χ²_ν / ν), χ²_ν a sum of ν squared Gaussians.
            let chi2: f64 = (0..nu).map(|_| tail.gaussian().powi(2)).sum();
            let nu = f64::from(nu);
            let unit_variance = if nu > 2.0 { ((nu - 2.0) / nu).sqrt() } else { 1.0 };
            e = if chi2 > 0.0 { z / (chi2 / nu).sqrt() * unit_variance } else { z };
        }
        let rho = noise.raw_ar_coefficient;
        if rho > 0.0
            && let Some(state) = self.ar_state.get_mut(k)
        {
            e = rho * *state + (1.0 - rho * rho).sqrt() * e;
            *state = e;
        }
        e
    }
}

/// Index of a sensor in `SensorId::ALL`.
pub fn sensor_index(sensor: SensorId) -> usize {
    SensorId::ALL.iter().position(|&s| s == sensor).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::Analytic;
    use agv_types::config::Geometry;

    /// A 5 m board along +X from the origin, notches at 1..4 m.
    fn board() -> Board {
        Board {
            name: "b".into(),
            start_x_m: 0.0,
            start_y_m: 0.0,
            heading_rad: 0.0,
            length_m: 5.0,
            notch_centres_m: vec![1.0, 2.0, 3.0, 4.0],
            notch_length_m: 0.10,
            notch_depth_m: 0.04,
        }
    }

    fn reflectors() -> Vec<Reflector> {
        vec![Reflector::Face(Face::from_board(0, &board()))]
    }

    /// Vehicle pose putting `sensor` at (u, −range) with heading `alpha`
    /// (the right sensors then look towards +Y, at the board, at
    /// incidence |alpha|).
    fn pose_for(sensor: SensorId, u: f64, range: f64, alpha: f64) -> Pose {
        let m = SensorMount::all(&Geometry::default())[sensor_index(sensor)];
        let (s, c) = alpha.sin_cos();
        Pose::new(
            u - (c * m.forward_m - s * m.lateral_m),
            -range - (s * m.forward_m + c * m.lateral_m),
            agv_types::angle::wrap_two_pi(alpha),
        )
    }

    fn array(noise: &SonarNoise, seed: u64) -> SonarArray {
        SonarArray::new(
            SensorMount::all(&Geometry::default()),
            &Timing::default(),
            &SonarConfig::default(),
            noise,
            seed,
        )
    }

    fn speed_of_sound_m_s(temperature_c: f64) -> f64 {
        super::speed_of_sound_m_s(temperature_c).unwrap()
    }

    /// Ticks → range at the configured temperature, as the core converts.
    fn to_range(ticks: u32) -> f64 {
        let v = speed_of_sound_m_s(SonarConfig::default().temperature_c);
        agv_guidance::sound::tof_ticks_to_range_m(ticks, Timing::default().sonar_timer_hz, v)
            .unwrap()
    }

    fn readings(noise: &SonarNoise, sensor: SensorId, pose: Pose, n: usize) -> Vec<Option<f64>> {
        let mut a = array(noise, 5);
        (0..n)
            .map(|_| a.transmit(sensor, pose, &reflectors(), &Analytic, false).map(to_range))
            .collect()
    }

    fn mean_std(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        (m, (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
    }

    #[test]
    fn sensors_sit_at_the_corners_and_look_sideways() {
        let g = Geometry::default();
        let pose = Pose::new(1.0, 2.0, std::f64::consts::FRAC_PI_2); // heading +Y
        let mounts = SensorMount::all(&g);
        let place = |m: SensorMount| {
            let p = m.placed(pose);
            ((p.x_m, p.y_m), (p.beam_unit_x, p.beam_unit_y))
        };
        let ((x, y), axis) = place(mounts[sensor_index(SensorId::FrontLeft)]);
        // Heading +Y: forward is +Y, right is −X, left is +X.
        assert!(
            (x - (1.0 + g.width_m / 2.0)).abs() < 1e-12
                && (y - (2.0 + g.front_sensor_offset_m)).abs() < 1e-12
        );
        assert!((axis.0 - 1.0).abs() < 1e-12 && axis.1.abs() < 1e-12);
        let ((x, y), axis) = place(mounts[sensor_index(SensorId::RearRight)]);
        assert!(
            (x - (1.0 - g.width_m / 2.0)).abs() < 1e-12
                && (y - (2.0 - g.rear_sensor_offset_m)).abs() < 1e-12
        );
        assert!((axis.0 + 1.0).abs() < 1e-12);
        let (_, axis) = place(mounts[sensor_index(SensorId::Obstacle)]);
        assert!(axis.0.abs() < 1e-12 && (axis.1 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn mean_is_true_plus_offset_and_spread_is_three_sigma() {
        let noise = SonarNoise::default();
        for (range, alpha_deg) in [(0.5, 10.0), (0.3, -20.0), (0.8, 5.0)] {
            let alpha = f64::to_radians(alpha_deg);
            let pose = pose_for(SensorId::FrontRight, 2.5, range, alpha);
            let xs: Vec<f64> = readings(&noise, SensorId::FrontRight, pose, 4000)
                .into_iter()
                .map(|r| r.unwrap())
                .collect();
            let (m, s) = mean_std(&xs);
            let incidence = alpha.abs();
            let offset = Analytic.offset_m(range, incidence).unwrap();
            let sigma_raw = 3.0 * Analytic.sigma_filtered_m(range, incidence).unwrap();
            let tick_m = speed_of_sound_m_s(SonarConfig::default().temperature_c) / 0.8e6 / 2.0;
            let expect_s = (sigma_raw.powi(2) + tick_m.powi(2) / 12.0).sqrt();
            assert!(
                (m - (range + offset)).abs() < 4.0 * expect_s / 4000f64.sqrt() + 1e-5,
                "{range} {alpha_deg}: mean {m} vs {}",
                range + offset
            );
            assert!(
                (s / expect_s - 1.0).abs() < 0.06,
                "{range} {alpha_deg}: std {s} vs {expect_s}"
            );
        }
    }

    #[test]
    fn filtered_spread_is_the_tables() {
        // Eq. 4.5 with α = 0.2 on the default readings leaves Table 4.2's σ
        // (§4.6.3: the table is of filtered readings).
        assert!((white_noise_raw_to_filtered(0.2) - 3.0).abs() < 1e-12);
        let noise = SonarNoise::default();
        let (range, incidence) = (0.5, 10f64.to_radians());
        let pose = pose_for(SensorId::FrontRight, 2.5, range, incidence);
        let xs: Vec<f64> = readings(&noise, SensorId::FrontRight, pose, 20_000)
            .into_iter()
            .map(|r| r.unwrap())
            .collect();
        let a = TABLE_FILTER_ALPHA;
        let mut y = xs[0];
        let filtered: Vec<f64> = xs
            .iter()
            .map(|&r| {
                y = (1.0 - a) * y + a * r;
                y
            })
            .skip(50)
            .collect();
        let (_, s) = mean_std(&filtered);
        let table = Analytic.sigma_filtered_m(range, incidence).unwrap();
        // 20 000 AR(1) readings ≈ 2 000 independent ones: σ to ~±3 %.
        assert!((s / table - 1.0).abs() < 0.08, "filtered σ {s} vs table {table}");
    }

    #[test]
    fn nothing_is_visible_outside_the_characterised_region() {
        let noise = SonarNoise::default();
        let seen = |pose| {
            readings(&noise, SensorId::FrontRight, pose, 20).iter().filter(|r| r.is_some()).count()
        };
        assert_eq!(seen(pose_for(SensorId::FrontRight, 2.5, 0.5, 25f64.to_radians())), 20);
        // Beyond 1 m, or beyond the narrowing beam (30.6° at 0.5 m).
        assert_eq!(seen(pose_for(SensorId::FrontRight, 2.5, 1.05, 0.0)), 0);
        assert_eq!(seen(pose_for(SensorId::FrontRight, 2.5, 0.5, 33f64.to_radians())), 0);
        assert_eq!(seen(pose_for(SensorId::FrontRight, 2.5, 0.95, 17f64.to_radians())), 0);
        // Off the end of the board, and looking away from it.
        assert_eq!(seen(pose_for(SensorId::FrontRight, 5.2, 0.5, 0.0)), 0);
        assert_eq!(seen(pose_for(SensorId::FrontRight, -0.2, 0.5, 0.0)), 0);
        let away = pose_for(SensorId::FrontRight, 2.5, 0.5, 0.0);
        assert!(readings(&noise, SensorId::FrontLeft, away, 20).iter().all(Option::is_none));
    }

    /// Noise-free profile of a sensor passing the notch at 1 m.
    fn profile(range: f64) -> Vec<(f64, Option<EchoSource>)> {
        let model = EchoModel::new(
            &SonarNoise::default(),
            speed_of_sound_m_s(SonarConfig::default().temperature_c),
        );
        (0..=1000)
            .map(|k| {
                let u = 0.8 + 0.0004 * k as f64;
                (u, model.first_echo(&Analytic, &reflectors(), (u, -range), (0.0, 1.0)))
            })
            .collect()
    }

    #[test]
    fn notches_appear_at_their_positions_with_their_depth() {
        let range = 0.3;
        let p = profile(range);
        let half = SplitEcho::default().patch_half_width_per_m * range;
        let board_level = range + Analytic.offset_m(range, 0.0).unwrap();
        let notch_level = range - 0.04 + Analytic.offset_m(range - 0.04, 0.0).unwrap();
        for (u, e) in &p {
            let e = e.unwrap();
            if (0.95 + half..=1.05 - half).contains(u) {
                assert!(
                    (e.true_range_m - 0.26).abs() < 1e-12
                        && (e.mean_range_m - notch_level).abs() < 1e-12,
                    "{u}"
                );
            }
            if *u < 0.95 - half || *u > 1.05 + half {
                assert!(
                    (e.true_range_m - 0.30).abs() < 1e-12
                        && (e.mean_range_m - board_level).abs() < 1e-12,
                    "{u}"
                );
            }
        }
        // Depth as the rig measures it lies in §8.6's 3–5 cm acceptance band.
        let depth = board_level - notch_level;
        assert!((0.03..=0.05).contains(&depth), "measured depth {depth}");
        // The edges (first and last notch readings) lie within one patch
        // half-width of the true edges.
        let in_notch: Vec<f64> =
            p.iter().filter(|(_, e)| e.unwrap().true_range_m < 0.28).map(|(u, _)| *u).collect();
        let (front, back) = (in_notch[0], in_notch[in_notch.len() - 1]);
        assert!((front - 0.95).abs() <= half && (back - 1.05).abs() <= half, "{front} {back}");
        // Spikes at both ends (§8.4): readings above the board level.
        let spike = |lo: f64, hi: f64| {
            p.iter()
                .filter(|(u, _)| (lo..=hi).contains(u))
                .map(|(_, e)| e.unwrap().mean_range_m)
                .fold(f64::MIN, f64::max)
        };
        assert!(
            spike(0.9, 0.95) > board_level + 0.005,
            "front spike {}",
            spike(0.9, 0.95) - board_level
        );
        assert!(
            spike(1.05, 1.1) > board_level + 0.005,
            "back spike {}",
            spike(1.05, 1.1) - board_level
        );
    }

    #[test]
    fn notch_shape_degrades_with_range() {
        // Length over which the reading sits on its plateau, and spike
        // height above the board level (figure 8.5).
        let shape = |range: f64| {
            let p = profile(range);
            let notch_level = range - 0.04 + Analytic.offset_m(range - 0.04, 0.0).unwrap();
            let board_level = range + Analytic.offset_m(range, 0.0).unwrap();
            let plateau = p
                .iter()
                .filter(|(_, e)| (e.unwrap().mean_range_m - notch_level).abs() < 0.002)
                .count() as f64
                * 0.0004;
            let spike = p
                .iter()
                .map(|(_, e)| e.unwrap().mean_range_m - board_level)
                .fold(f64::MIN, f64::max);
            (plateau, spike)
        };
        let (near_plateau, near_spike) = shape(0.3);
        let (far_plateau, far_spike) = shape(0.8);
        assert!(
            near_plateau > 0.05 && far_plateau < 0.7 * near_plateau,
            "{near_plateau} {far_plateau}"
        );
        assert!(far_spike > 1.5 * near_spike, "{near_spike} {far_spike}");
    }

    #[test]
    fn spurious_low_readings_are_more_frequent_at_the_rear() {
        let noise = SonarNoise {
            spurious_low_rate: 0.01,
            rear_spurious_factor: 4.0,
            ..SonarNoise::default()
        };
        let count = |sensor| {
            let pose = pose_for(sensor, 2.5, 0.5, 0.0);
            readings(&noise, sensor, pose, 5000).iter().filter(|r| r.unwrap() < 0.45).count()
        };
        let (front, rear) = (count(SensorId::FrontRight), count(SensorId::RearRight));
        // Expected ≈ 5000 · 0.01 · 0.93 = 46 and 4× that.
        assert!((20..=80).contains(&front), "front {front}");
        assert!(rear as f64 > 2.5 * front as f64, "rear {rear} front {front}");
        let quiet = SonarNoise::default();
        let pose = pose_for(SensorId::RearRight, 2.5, 0.5, 0.0);
        assert!(readings(&quiet, SensorId::RearRight, pose, 2000).iter().all(|r| r.unwrap() > 0.5));
    }

    #[test]
    fn temperature_error_scales_the_reading() {
        let warm = SonarNoise {
            temperature_error_c: 10.0,
            raw_to_filtered_sigma: 0.0,
            ..SonarNoise::default()
        };
        let pose = pose_for(SensorId::FrontRight, 2.5, 0.5, 0.0);
        let xs: Vec<f64> = readings(&warm, SensorId::FrontRight, pose, 500)
            .into_iter()
            .map(Option::unwrap)
            .collect();
        let (m, _) = mean_std(&xs);
        let apparent = 0.5 + Analytic.offset_m(0.5, 0.0).unwrap();
        let configured = SonarConfig::default().temperature_c;
        let ratio = speed_of_sound_m_s(configured) / speed_of_sound_m_s(configured + 10.0);
        assert!((m - apparent * ratio).abs() < 2e-5, "{m} vs {}", apparent * ratio);
    }

    #[derive(Debug)]
    struct Everywhere;
    impl Characterisation for Everywhere {
        fn offset_m(&self, _: f64, _: f64) -> Option<f64> {
            Some(0.0)
        }
        fn sigma_filtered_m(&self, _: f64, _: f64) -> Option<f64> {
            Some(0.0)
        }
    }

    #[test]
    fn echoes_after_the_next_transmit_are_lost_and_posts_are_ranged() {
        let mut a = array(&SonarNoise::default(), 1);
        // Obstacle sensor at (0.8, 0) looking +X: a wall across at x = 0.8 + r.
        let across = |r: f64| vec![Reflector::Face(Face::segment((0.8 + r, -5.0), (0.8 + r, 5.0)))];
        let pose = Pose::default();
        // 10 ms at 337 m/s is 1.685 m of range.
        assert!(a.transmit(SensorId::Obstacle, pose, &across(1.6), &Everywhere, false).is_some());
        assert!(a.transmit(SensorId::Obstacle, pose, &across(1.75), &Everywhere, false).is_none());
        let post = vec![Reflector::Cylinder { centre: (1.4, 0.0), radius_m: 0.05 }];
        let ticks = a.transmit(SensorId::Obstacle, pose, &post, &Everywhere, false).unwrap();
        assert!((to_range(ticks) - 0.55).abs() < 3e-4, "{}", to_range(ticks));
        // The nearest of several reflectors answers first.
        let both: Vec<Reflector> = across(1.0).into_iter().chain(post).collect();
        let ticks = a.transmit(SensorId::Obstacle, pose, &both, &Everywhere, false).unwrap();
        assert!((to_range(ticks) - 0.55).abs() < 3e-4);
    }

    #[test]
    fn a_dropout_silences_without_shifting_the_noise_stream() {
        let pose = pose_for(SensorId::FrontRight, 2.5, 0.5, 0.0);
        let mut clean = array(&SonarNoise::default(), 9);
        let mut faulty = array(&SonarNoise::default(), 9);
        for k in 0..50 {
            let dropout = (10..20).contains(&k);
            let a = clean.transmit(SensorId::FrontRight, pose, &reflectors(), &Analytic, false);
            let b = faulty.transmit(SensorId::FrontRight, pose, &reflectors(), &Analytic, dropout);
            if dropout {
                assert!(b.is_none());
            } else {
                assert_eq!(a, b);
            }
        }
    }
}
