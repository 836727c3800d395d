//! Notch detection and the notch's local x (thesis §8.4, §8.6, §8.7, figures
//! 8.4–8.9).
//!
//! **What a notch looks like.** The "notches" are *protruding* features,
//! 10 cm long and 4 cm deep, on the board face (§4.2: "protruding features,
//! which have been labelled notches"), so opposite a notch the range
//! *decreases* by about 4 cm. §8.4 explains the rounded shape with a spike
//! at each end: where the beam footprint is split between board and notch
//! the echo amplitude falls and the measured range *increases* (figure
//! 8.4b, 2 and 6–10); the first readings off the notch face carry an
//! offset that decays (3–5). The edges are therefore local *maxima* of
//! range (§8.6), which is why the refit splits at the data maximum.
//! Depth is measured as `range outside − range on the face` (≈ +4 cm).
//!
//! **State machine** (§8.6, figure 8.6), one step per fitted line, on the
//! gradient change `Δb = b1_{i−1} − b1_i` between consecutive lines with
//! the threshold `T(range)` looked up in a [`GradientThresholdTable`]:
//!
//! * OUTNOTCH: `|Δb| > T` → front edge at the junction of the two lines
//!   (the last x of line i−1), INNOTCH. The level outside is recorded
//!   (see *the level outside* below).
//! * INNOTCH: travel from the front edge to the current junction > 12 cm
//!   → reject, OUTNOTCH.
//!   Otherwise, *before* the depth is accepted: a gradient change from
//!   negative to positive means the sensor is on the notch face (§8.6);
//!   the depth is checked (3–5 cm): accepted, or reject → OUTNOTCH (this
//!   is what removes front edges caused by oscillation before a notch,
//!   figure 8.5b, 8.9b). *After* the depth is accepted: `|Δb| > T` is the
//!   rear edge; length 8–12 cm → notch accepted, else rejected; OUTNOTCH.
//!
//! *Choice* (the flowchart, figure 8.6, is not in our copy of the text):
//! large gradient changes between the front edge and the depth acceptance
//! (the inside of the front spike) are not rear-edge candidates; the
//! order front edge → depth → rear edge is the one figure 8.9b shows.
//!
//! **The level outside** (§8.6: the current reading "compared with that
//! recorded outside the notch") is the least-squares line (eqs. 8.14,
//! 8.15) through the filtered readings kept before the front edge (up to
//! the rig's 0.5 s, §8.1), carried to the current x along *its measured
//! gradient*. The range trend a corner sensor sees is not the heading's
//! `±tan θ'` alone: a sensor `a` ahead of the reference point swings by
//! `a Δθ'` when the vehicle turns (eq. 4.3), `a κ` per metre — 0.08 m/m
//! for the front sensors (a = 0.8 m) at κ = 0.1 m⁻¹, 8 mm over a notch,
//! which pushed true notches out of the 3–5 cm depth window while the
//! controller was still taking out a heading error. The measured trend
//! holds both, and a θ' estimate that is still wrong. Readings of an
//! earlier INNOTCH episode (a rejected front edge, e.g. the oscillation
//! before a notch of figure 8.5b, or the last notch) are not outside
//! readings and are left out. With less than one interval's readings
//! (2 cm) left before the edge, the level of line i−1 at its first
//! reading and the heading's gradient
//! (see [`SensorMount`]) are used. The face level compared with it is
//! the current line's mean reading ȳ (§8.6: "the current level"; the
//! regression's least-variance value, eq. 8.21 at x̄) — the previous
//! line's when the current one departs from the outside trend by more
//! than `T`, i.e. already rises off the face as the rear edge — not the
//! junction's end points, which are extrapolated into the V that the
//! negative → positive change makes and so read the face too low.
//!
//! **Rear edge on a gradual rise.** The rear spike of §8.4 (6–10) starts
//! as a rise of the notch echo's range as its amplitude fails, which may
//! take two lines or more; then no *consecutive* change exceeds `T` until
//! the rise ends, 3–4 cm past the notch end, and the 12 cm travel check
//! rejects the notch first. *After the depth is accepted*, a line whose
//! gradient departs from the outside trend by more than `T` is therefore
//! also a rear edge: on the face the previous line follows the outside
//! trend, so this is the same threshold on the same gradient change,
//! measured against a steadier reference than the previous line alone.
//!
//! **Junction quantisation.** Junctions come one interval apart, so the
//! travel and the length between them are whole intervals' travel. The
//! thesis' limits, 12 cm and 8–12 cm, are 6 and 4–6 intervals at its
//! 0.2 m/s; they are applied with half the current interval's travel of
//! slack on either side, so that a vehicle 2 % fast (6 intervals =
//! 12.3 cm) does not lose every notch to the travel check.
//!
//! **Local x** (§8.7): the vehicle x at the notch centre is the mean of the
//! vehicle x at the two edges, "symmetrical around the true centre" (§8.7)
//! so that the apparent shifts of the two edges cancel. *Choice*: the
//! line junctions of §8.6 decide *whether* there is a notch (gradient
//! changes, the 8–12 cm length), but they are not symmetric about the
//! centre: both are taken where a spike *starts* to rise, i.e. at the
//! outer end of the front spike and the inner end of the rear one, and
//! are quantised to the line ends (≈ 2 cm at 0.2 m/s). The centre is
//! therefore measured on the same filtered readings at the two
//! **mid-depth crossings** (the level half-way between the level outside
//! and the accepted depth, carried along the board gradient), each
//! interpolated between its two readings. The raw notch shape of §8.4 is
//! symmetric, so these crossings are too, up to the filter: eq. 8.1 lags
//! slowly varying input by its group delay of `(1 − α)/α` readings (eq.
//! 8.10 divided by the per-reading ramp step), 4 readings = 8 mm at
//! 0.2 m/s with α = 0.2, in the direction of travel. That lag is
//! subtracted (signed by the reading spacing, so it holds in reverse).
//! If the rear crossing has not been read yet when the rear edge is
//! found, acceptance waits for it (at most [`NotchLimits::length_max_m`]
//! of further travel).
//!
//! **The thesis variant** (`sonar.notch_detector = "thesis"`, §8.7 as
//! printed): the centre's vehicle x is the mean of the front and rear
//! edges' x as §8.6 records them — the junctions of the lines between
//! which the large gradient changes occur — with no mid-depth crossings
//! and no filter-lag correction; the notch is accepted at the rear edge
//! without waiting for a crossing. §8.7 prints no equation, only the
//! inputs ("the measured x positions of the front and rear edges …, the
//! position of the sensor … relative to the AGV's reference point, and
//! the estimated angle of the AGV as the sensor entered the state
//! INNOTCH"); the mean is the reading of "for the apparent shifts of the
//! two edges from the notch centre to cancel one another". *Inconsistency
//! in the printed algorithm*: that cancellation needs edges symmetric
//! about the centre, but the §8.6 junctions are not (both are where a
//! spike starts, the outer end of the front spike and the inner end of the
//! rear one, see *Local x* above), and the edges are read on filtered data
//! that lag by eq. 8.1's group delay. The printed version is implemented
//! as printed; `agvtool validate` measures what it costs.
//!
//! **While turning** (`sonar.notch_turn_compensation`, off by default;
//! *choice*). §8.7 assumes "the vehicle's heading ... constant as a sensor
//! passes a notch". After a curve the §7.6 limiter steers out at up to
//! 1 m⁻¹ while the front sensors already watch the final board, and a
//! corner sensor `a` ahead of the reference point then swings towards or
//! away from the board by `a Δθ'`: its range gradient is `±(tan θ' + a κ)`
//! (≈ 0.9 at κ = 1.1 m⁻¹), changing by `a Δκ` from line to line — a
//! "front edge" with no notch, whose 12 cm travel check then runs out over
//! the real notch (§8.10.3's first notch of the last board was lost on
//! every seed). Its lateral offset `b` also moves it along the board by
//! `b Δθ'`, so the sensor crosses a 10 cm notch in more or less than 10 cm
//! of the reference point's travel. The detector therefore works on each
//! reading in the sensor's own frame ([`track`]): at the sensor's x along
//! the path, `x + a cos θ'_k − b sin θ'_k`, and with the range freed of the
//! turn, `r − s ((a sin φ_k + b cos φ_k) − (a sin φ_0 + b cos φ_0))` (`s`
//! +1 for a board on the left, −1 on the right: `r = C + s (y + a sin θ' +
//! b cos θ')` for a board parallel to the path), where θ'_k is θ' at the
//! tick carried back to the reading by the commanded turn rate (the
//! stepper rates of `guidance::commanded_turn_per_m`) and φ_k the same
//! rotation accumulated since the track began, free of the corrections'
//! jumps in θ'. The board's own profile is then what the §8.6 state
//! machine sees, turning or not; the thresholds, limits and states are
//! unchanged, and on a straight run the two frames differ by the constant
//! sensor offset. The regression lines of the position measurement (§8.5,
//! §8.8) stay in the reference point's x; the detector fits its own line
//! through the same readings in the sensor frame.
//!
//! At constant heading (`notch_turn_compensation = false`, §8.7 as
//! printed) the notch's own x along the path is the centre's vehicle x
//! plus the sensor's offset rotated by θ' at the front edge:
//! `x_notch = x̄_edges + a cos θ' − b sin θ'` with `a` the sensor's
//! offset ahead of the reference point and `b` its offset to the right.
//! (Specular reflection (§4.5.2) makes every range the perpendicular from
//! the sensor to the board, so the reflecting point has the sensor's x.)
//! In the sensor's frame the centre already is that x.

pub mod events;
pub mod track;

use agv_types::config::{NotchDetectorKind, SonarConfig};
use serde::{Deserialize, Serialize};

use crate::sonar::regression::LineFit;
use events::{NotchRejection, SonarEvent};

/// Where a sensor sits on the vehicle (the one mount type, with its
/// §8.6 board gradient and §8.7 x offset).
pub use agv_types::geometry::SensorMount;

/// The notch limits of §8.6 (from [`SonarConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NotchLimits {
    pub max_travel_m: f64,
    pub length_min_m: f64,
    pub length_max_m: f64,
    pub depth_min_m: f64,
    pub depth_max_m: f64,
    /// The recursive filter's constant α (eq. 8.1), for its group delay.
    pub filter_alpha: f64,
    /// The range filter in use and its median window (`sonar.filter`).
    pub filter: agv_types::config::RangeFilterKind,
    pub median_window: usize,
    /// How the centre is placed (`sonar.notch_detector`, module doc).
    pub detector: NotchDetectorKind,
    /// The readings are in the sensor's own frame
    /// (`sonar.notch_turn_compensation`, module doc "While turning"): the
    /// centre is already the notch's x, no sensor offset is added.
    pub turn_compensation: bool,
}

impl NotchLimits {
    pub fn from_config(cfg: &SonarConfig) -> Self {
        Self {
            max_travel_m: cfg.notch_max_travel_m,
            length_min_m: cfg.notch_length_min_m,
            length_max_m: cfg.notch_length_max_m,
            depth_min_m: cfg.notch_depth_min_m,
            depth_max_m: cfg.notch_depth_max_m,
            filter_alpha: cfg.filter_alpha,
            filter: cfg.filter,
            median_window: cfg.median_window,
            detector: cfg.notch_detector,
            turn_compensation: cfg.notch_turn_compensation,
        }
    }

    /// Group delay of the range filter in readings: `(1 − α)/α` for
    /// eq. 8.1 (0 for an α outside (0, 1]), `(w − 1)/2` for the running
    /// median, 0 without a filter.
    pub fn filter_lag_readings(&self) -> f64 {
        self.filter.delay_readings(self.filter_alpha, self.median_window)
    }
}

/// An accepted notch (§8.7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NotchObservation {
    /// The x of the front / rear edge as the line junctions of §8.6 give
    /// them (used for the length test): the sensor's own x along the board
    /// (`sonar.notch_turn_compensation`), or the vehicle
    /// reference x (§8.7's constant heading).
    pub front_edge_x_m: f64,
    pub rear_edge_x_m: f64,
    /// |rear − front|.
    pub length_m: f64,
    pub depth_m: f64,
    /// θ' as the sensor entered INNOTCH.
    pub theta_local_rad: f64,
    /// Vehicle reference x when the sensor was opposite the notch centre:
    /// the mean of the two mid-depth crossings less the filter lag
    /// (default), or of the two edges (`sonar.notch_detector = "thesis"`);
    /// in the sensor's frame, that centre less the sensor offset at θ' of
    /// the front edge.
    pub vehicle_x_at_centre_m: f64,
    /// The notch centre's local x as measured (vehicle x + sensor offset).
    pub notch_x_m: f64,
}

/// The range outside a notch: `level_m` at `x_m`, changing by
/// `gradient` metres of range per metre of x.
#[derive(Debug, Clone, Copy, PartialEq)]
struct OutsideTrend {
    level_m: f64,
    x_m: f64,
    gradient: f64,
}

/// INNOTCH bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq)]
struct InNotch {
    front_x_m: f64,
    theta_local_rad: f64,
    outside: OutsideTrend,
    depth_m: Option<f64>,
    /// The rear edge's junction x and the measured length, once found,
    /// while the rear mid-depth crossing is still to be read.
    rear: Option<(f64, f64)>,
}

/// Filtered readings kept while OUTNOTCH (§8.1: the rig keeps 0.5 s, 50
/// readings, per sensor); the front edge lies within the last interval.
const KEEP_OUTSIDE: usize = 50;
/// The outside trend needs this many readings before the front edge
/// (one control interval's at 100 Hz, §6.12) …
const MIN_OUTSIDE_READINGS: usize = 10;
/// … spanning at least this much travel (one interval at the thesis'
/// 0.2 m/s); otherwise the level of the line before the edge and the
/// heading's board gradient are used.
const MIN_OUTSIDE_SPAN_M: f64 = 0.02;
/// Bound on the readings kept while INNOTCH (12 cm of travel plus a
/// pending rear crossing at ≥ 0.5 mm per reading).
const KEEP_INSIDE: usize = 600;

/// The per-sensor notch detector.
#[derive(Debug, Clone, PartialEq)]
pub struct NotchDetector {
    limits: NotchLimits,
    mount: SensorMount,
    state: Option<InNotch>,
    prev_line: Option<LineFit>,
    /// Recent filtered readings `(x_m, range_m)` in time order.
    readings: Vec<(f64, f64)>,
    /// Where the last INNOTCH episode ended (accepted or rejected): the
    /// readings before it belonged to a candidate notch, not to the board
    /// outside one, and are not used for the outside trend.
    episode_end_x_m: Option<f64>,
}

impl NotchDetector {
    pub fn new(limits: NotchLimits, mount: SensorMount) -> Self {
        Self {
            limits,
            mount,
            state: None,
            prev_line: None,
            readings: Vec::new(),
            episode_end_x_m: None,
        }
    }

    /// INNOTCH?
    pub fn in_notch(&self) -> bool {
        self.state.is_some()
    }

    /// Forget the previous line (non-contiguous data); the state stays.
    pub fn break_line_chain(&mut self) {
        self.prev_line = None;
    }

    pub fn reset(&mut self) {
        self.state = None;
        self.prev_line = None;
        self.readings.clear();
        self.episode_end_x_m = None;
    }

    /// Record the interval's filtered readings (time order) before
    /// [`Self::step`]; the centre is measured on them.
    pub fn record(&mut self, filtered: &[(f64, f64)]) {
        self.readings.extend_from_slice(filtered);
        let keep = if self.state.is_some() { KEEP_INSIDE } else { KEEP_OUTSIDE };
        let excess = self.readings.len().saturating_sub(keep);
        self.readings.drain(..excess);
    }

    /// One step with the current interval's line (figure 8.6).
    pub fn step(
        &mut self,
        line: &LineFit,
        threshold: f64,
        theta_local_rad: f64,
        events: &mut Vec<SonarEvent>,
    ) -> Option<NotchObservation> {
        let prev = self.prev_line.replace(*line)?;
        let change = prev.b1 - line.b1;
        let edge_x_m = prev.x_last_m;
        let big = change.abs() > threshold;
        let Some(mut s) = self.state else {
            let dir = if line.x_last_m >= line.x_first_m { 1.0 } else { -1.0 };
            let measured = self.outside_trend(edge_x_m, dir);
            // Front edge (§8.6): a large change from the previous line, or
            // from the range trend before it (module doc).
            let departs = measured.is_some_and(|o| (line.b1 - o.gradient).abs() > threshold);
            if big || departs {
                let outside = measured.unwrap_or(OutsideTrend {
                    level_m: prev.predict_m(prev.x_first_m),
                    x_m: prev.x_first_m,
                    gradient: self.mount.board_gradient(theta_local_rad),
                });
                self.state = Some(InNotch {
                    front_x_m: edge_x_m,
                    theta_local_rad,
                    outside,
                    depth_m: None,
                    rear: None,
                });
                events.push(SonarEvent::FrontEdge {
                    x_m: edge_x_m,
                    gradient_change: change,
                    threshold,
                });
            }
            return None;
        };
        if let (Some(depth_m), Some((rear_x_m, length_m))) = (s.depth_m, s.rear) {
            return self.try_accept(&s, depth_m, rear_x_m, length_m, edge_x_m, events);
        }
        // §8.6's 12 cm and 8–12 cm with half an interval of slack (module
        // doc, junction quantisation).
        let slack_m = 0.5 * (line.x_last_m - prev.x_last_m).abs();
        let travel_m = (edge_x_m - s.front_x_m).abs();
        if travel_m > self.limits.max_travel_m + slack_m {
            return self.reject(edge_x_m, NotchRejection::TravelExceeded { travel_m }, events);
        }
        match s.depth_m {
            None => {
                // Negative → positive along the direction of travel (the
                // range first falls onto the face, then rises): in reverse
                // the x-gradients change sign.
                let dir = if line.x_last_m >= line.x_first_m { 1.0 } else { -1.0 };
                if dir * prev.b1 < 0.0 && dir * line.b1 > 0.0 {
                    // §8.6's "current level": the current line's mean
                    // reading, or the previous line's when the current one
                    // already rises off the face as a rear edge (module doc).
                    let rising = (line.b1 - s.outside.gradient).abs() > threshold;
                    let face = if rising { &prev } else { line };
                    let depth_m = self.outside_at(&s, face.mean_x_m) - face.mean_y_m;
                    if (self.limits.depth_min_m..=self.limits.depth_max_m).contains(&depth_m) {
                        s.depth_m = Some(depth_m);
                        self.state = Some(s);
                        events.push(SonarEvent::DepthAccepted { x_m: edge_x_m, depth_m });
                    } else {
                        return self.reject(
                            edge_x_m,
                            NotchRejection::DepthOutOfBounds { depth_m },
                            events,
                        );
                    }
                }
                None
            }
            // Rear edge (§8.6): a large change from the previous line, or,
            // on a gradual rise, from the outside trend (module doc).
            Some(depth_m) if big || (line.b1 - s.outside.gradient).abs() > threshold => {
                let length_m = (edge_x_m - s.front_x_m).abs();
                let (min_m, max_m) =
                    (self.limits.length_min_m - slack_m, self.limits.length_max_m + slack_m);
                if !(min_m..=max_m).contains(&length_m) {
                    return self.reject(
                        edge_x_m,
                        NotchRejection::LengthOutOfBounds { length_m },
                        events,
                    );
                }
                self.try_accept(&s, depth_m, edge_x_m, length_m, edge_x_m, events)
            }
            Some(_) => None,
        }
    }

    /// The level outside the notch carried to `x_m` along the range
    /// trend measured before the front edge.
    fn outside_at(&self, s: &InNotch, x_m: f64) -> f64 {
        let o = &s.outside;
        o.level_m + o.gradient * (x_m - o.x_m)
    }

    /// The range trend outside the notch (module doc, "level outside"):
    /// the least-squares line (eqs. 8.14, 8.15) through the kept filtered
    /// readings up to the front edge `edge_x_m` (travelling along `dir`),
    /// evaluated at the edge. `None` with fewer than
    /// [`MIN_OUTSIDE_READINGS`] readings or less than
    /// [`MIN_OUTSIDE_SPAN_M`] of board behind the edge since the last
    /// INNOTCH episode ended.
    fn outside_trend(&self, edge_x_m: f64, dir: f64) -> Option<OutsideTrend> {
        let after_episode = |x: f64| self.episode_end_x_m.is_none_or(|e| dir * (x - e) > 0.0);
        let before: Vec<(f64, f64)> = self
            .readings
            .iter()
            .copied()
            .filter(|&(x, _)| dir * (x - edge_x_m) <= 0.0 && after_episode(x))
            .collect();
        if before.len() < MIN_OUTSIDE_READINGS {
            return None;
        }
        let fit = crate::sonar::regression::fit_line(&before).ok()?;
        if (fit.x_last_m - fit.x_first_m).abs() < MIN_OUTSIDE_SPAN_M {
            return None;
        }
        let level_m = fit.predict_m(edge_x_m);
        (level_m.is_finite() && fit.b1.is_finite()).then_some(OutsideTrend {
            level_m,
            x_m: edge_x_m,
            gradient: fit.b1,
        })
    }

    /// Accept the notch with its centre from the mid-depth crossings (or
    /// the edges, thesis variant), or wait for the rear crossing (at most `length_max_m` past the rear
    /// edge, then reject).
    fn try_accept(
        &mut self,
        s: &InNotch,
        depth_m: f64,
        rear_x_m: f64,
        length_m: f64,
        now_x_m: f64,
        events: &mut Vec<SonarEvent>,
    ) -> Option<NotchObservation> {
        let centre = match self.limits.detector {
            NotchDetectorKind::MidDepth => self.mid_depth_centre(s, depth_m, rear_x_m),
            // §8.7 as printed (module doc): the mean of the §8.6 edge
            // junctions, no crossings, no lag correction.
            NotchDetectorKind::Thesis => Some(0.5 * (s.front_x_m + rear_x_m)),
        };
        let Some(centre_m) = centre else {
            let waited_m = (now_x_m - rear_x_m).abs();
            if waited_m > self.limits.length_max_m {
                return self.reject(now_x_m, NotchRejection::NoRearCrossing { waited_m }, events);
            }
            self.state = Some(InNotch { rear: Some((rear_x_m, length_m)), ..*s });
            return None;
        };
        self.state = None;
        self.episode_end_x_m = Some(now_x_m);
        // In the sensor's frame the centre is the notch's x; the vehicle x
        // reported beside it takes the offset at θ' of the front edge.
        let offset_m = self.mount.x_offset_m(s.theta_local_rad);
        let (vehicle_x_at_centre_m, notch_x_m) = if self.limits.turn_compensation {
            (centre_m - offset_m, centre_m)
        } else {
            (centre_m, centre_m + offset_m)
        };
        let observation = NotchObservation {
            front_edge_x_m: s.front_x_m,
            rear_edge_x_m: rear_x_m,
            length_m,
            depth_m,
            theta_local_rad: s.theta_local_rad,
            vehicle_x_at_centre_m,
            notch_x_m,
        };
        events.push(SonarEvent::NotchAccepted { observation });
        Some(observation)
    }

    /// The vehicle x at the notch centre: the mean of the down- and
    /// up-crossings of the mid-depth level by the filtered readings after
    /// the front edge, less the filter's group delay (module doc).
    fn mid_depth_centre(&self, s: &InNotch, depth_m: f64, rear_x_m: f64) -> Option<f64> {
        let dir = if rear_x_m >= s.front_x_m { 1.0 } else { -1.0 };
        // Height above the mid-depth level; the search starts at the
        // front edge.
        let above = |&(x, y): &(f64, f64)| (x, y - (self.outside_at(s, x) - 0.5 * depth_m));
        let pts: Vec<(f64, f64)> = self
            .readings
            .iter()
            .skip_while(|(x, _)| dir * (x - s.front_x_m) < 0.0)
            .map(above)
            .collect();
        let crossing = |a: (f64, f64), b: (f64, f64)| a.0 + (b.0 - a.0) * a.1 / (a.1 - b.1);
        // (index, x of the reading before the crossing, crossing x)
        let mut front: Option<(usize, f64, f64)> = None;
        for (i, w) in pts.windows(2).enumerate() {
            let &[a, b] = w else { continue };
            match front {
                None if a.1 >= 0.0 && b.1 < 0.0 => front = Some((i, a.0, crossing(a, b))),
                Some((i0, x0, fx)) if a.1 < 0.0 && b.1 >= 0.0 => {
                    let rx = crossing(a, b);
                    let spacing_m = (a.0 - x0) / (i - i0).max(1) as f64;
                    let lag_m = self.limits.filter_lag_readings() * spacing_m;
                    return Some(0.5 * (fx + rx) - lag_m);
                }
                _ => {}
            }
        }
        None
    }

    fn reject(
        &mut self,
        x_m: f64,
        rejection: NotchRejection,
        events: &mut Vec<SonarEvent>,
    ) -> Option<NotchObservation> {
        self.state = None;
        self.episode_end_x_m = Some(x_m);
        events.push(SonarEvent::NotchRejected { x_m, rejection });
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::SensorId;

    /// Readings 2 mm apart; a notch whose filtered shape is symmetric about
    /// the mean of the two §8.6 edge junctions (`c`), mid-depth crossings
    /// at `c ± 4.1 cm`, face 4 cm closer than the board at 0.5 m.
    fn range_m(x_m: f64, c_m: f64) -> f64 {
        let d = (x_m - c_m).abs();
        0.5 - 0.04 * ((0.049 - d) / 0.016).clamp(0.0, 1.0)
    }

    /// One synthetic pass: lines of 10 readings with the gradients of
    /// figure 8.8b (flat, front spike up, down onto the face, a small
    /// negative → positive change on the face, flat, rear spike up).
    fn locate(detector: NotchDetectorKind) -> NotchObservation {
        // Readings at the reference point's x (the detector alone, no track).
        let cfg = SonarConfig {
            notch_detector: detector,
            notch_turn_compensation: false,
            ..SonarConfig::default()
        };
        let mount = SensorMount {
            sensor: SensorId::FrontLeft,
            forward_m: 0.8,
            lateral_m: -0.4,
            beam_rad: -std::f64::consts::FRAC_PI_2,
        };
        let mut det = NotchDetector::new(NotchLimits::from_config(&cfg), mount);
        // Interval k's readings are x = 0.9001 + 0.02 k + 0.002 j, j < 10;
        // the front junction is the last x of interval 3, the rear one the
        // last x of interval 8.
        let last_x = |k: usize| 0.9001 + 0.02 * k as f64 + 0.018;
        let c_m = 0.5 * (last_x(3) + last_x(8));
        // (gradient, mean range) of each interval's line.
        let lines = [
            (0.0, 0.5),
            (0.0, 0.5),
            (0.0, 0.5),
            (0.0, 0.5),
            (1.0, 0.49),
            (-1.0, 0.47),
            (0.05, 0.46),
            (0.0, 0.46),
            (0.0, 0.46),
            (1.0, 0.47),
        ];
        let mut events = Vec::new();
        let mut found = None;
        for (k, &(b1, mean_y)) in lines.iter().enumerate() {
            let xs: Vec<f64> =
                (0..10).map(|j| 0.9001 + 0.02 * k as f64 + 0.002 * j as f64).collect();
            let readings: Vec<(f64, f64)> = xs.iter().map(|&x| (x, range_m(x, c_m))).collect();
            let mean_x = xs.iter().sum::<f64>() / 10.0;
            let pts: Vec<(f64, f64)> =
                xs.iter().map(|&x| (x, mean_y + b1 * (x - mean_x))).collect();
            let line = crate::sonar::regression::fit_line(&pts).expect("ten distinct points");
            det.record(&readings);
            if let Some(n) = det.step(&line, 0.1, 0.0, &mut events) {
                found = Some(n);
            }
        }
        found.unwrap_or_else(|| panic!("no notch: {events:?}"))
    }

    /// §8.7 as printed places the centre at the mean of the edge junctions
    /// (plus the sensor offset); the default, on a shape symmetric about
    /// that mean, sits eq. 8.1's group delay, (1 − α)/α = 4 readings =
    /// 8 mm, behind it.
    #[test]
    fn thesis_variant_uses_the_edges_and_no_lag_correction() {
        let thesis = locate(NotchDetectorKind::Thesis);
        let mid = locate(NotchDetectorKind::MidDepth);
        let edges_m = 0.5 * (thesis.front_edge_x_m + thesis.rear_edge_x_m);
        assert!((thesis.vehicle_x_at_centre_m - edges_m).abs() < 1e-12, "{thesis:?}");
        assert!((thesis.notch_x_m - (edges_m + 0.8)).abs() < 1e-12, "{thesis:?}");
        assert!((thesis.length_m - 0.1).abs() < 1e-9, "{thesis:?}");
        assert!((thesis.depth_m - 0.04).abs() < 1e-9, "{thesis:?}");
        // Same edges, same depth: only the centre differs.
        assert_eq!(mid.front_edge_x_m, thesis.front_edge_x_m);
        assert_eq!(mid.rear_edge_x_m, thesis.rear_edge_x_m);
        let lag_m = 4.0 * 0.002;
        let diff_m = thesis.vehicle_x_at_centre_m - mid.vehicle_x_at_centre_m;
        assert!((diff_m - lag_m).abs() < 1e-9, "difference {diff_m} m, lag {lag_m} m");
    }
}
