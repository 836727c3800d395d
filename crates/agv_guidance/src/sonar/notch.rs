//! Notch detection and the notch's local x (thesis 8.4, 8.6, 8.7, figures
//! 8.4–8.9).
//!
//! **What a notch looks like.** The "notches" are *protruding* features,
//! 10 cm long and 4 cm deep, on the board face (4.2: "protruding features,
//! which have been labelled notches"), so opposite a notch the range
//! *decreases* by about 4 cm. 8.4 explains the rounded shape with a spike
//! at each end: where the beam footprint is split between board and notch
//! the echo amplitude falls and the measured range *increases* (figure
//! 8.4b, 2 and 6–10); the first readings off the notch face carry an
//! offset that decays (3–5). The edges are therefore local *maxima* of
//! range (8.6), which is why the refit splits at the data maximum.
//! Depth is measured as `range outside − range on the face` (≈ +4 cm).
//!
//! **State machine** (8.6, figure 8.6), one step per fitted line, on the
//! gradient change `Δb = b1_{i−1} − b1_i` between consecutive lines with
//! the threshold `T(range)` looked up in a [`GradientThresholdTable`]:
//!
//! * OUTNOTCH: `|Δb| > T` → front edge at the junction of the two lines
//!   (the last x of line i−1), INNOTCH. The level outside is recorded from
//!   line i−1 at its first reading.
//! * INNOTCH: travel from the front edge to the current junction > 12 cm
//!   → reject, OUTNOTCH.
//!   Otherwise, *before* the depth is accepted: a gradient change from
//!   negative to positive means the sensor is on the notch face (8.6);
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
//! The level outside is carried to the current x along the board
//! gradient implied by the heading (`±tan θ'`, see [`SensorMount`]), so
//! the depth check holds on a slanted course.
//!
//! **Local x** (8.7): the vehicle x at the notch centre is the mean of the
//! vehicle x at the two edges, "symmetrical around the true centre" (8.7)
//! so that the apparent shifts of the two edges cancel. *Choice*: the
//! line junctions of 8.6 decide *whether* there is a notch (gradient
//! changes, the 8–12 cm length), but they are not symmetric about the
//! centre: both are taken where a spike *starts* to rise, i.e. at the
//! outer end of the front spike and the inner end of the rear one, and
//! are quantised to the line ends (≈ 2 cm at 0.2 m/s). The centre is
//! therefore measured on the same filtered readings at the two
//! **mid-depth crossings** (the level half-way between the level outside
//! and the accepted depth, carried along the board gradient), each
//! interpolated between its two readings. The raw notch shape of 8.4 is
//! symmetric, so these crossings are too, up to the filter: eq. 8.1 lags
//! slowly varying input by its group delay of `(1 − α)/α` readings (eq.
//! 8.10 divided by the per-reading ramp step), 4 readings = 8 mm at
//! 0.2 m/s with α = 0.2, in the direction of travel. That lag is
//! subtracted (signed by the reading spacing, so it holds in reverse).
//! If the rear crossing has not been read yet when the rear edge is
//! found, acceptance waits for it (at most [`NotchLimits::length_max_m`]
//! of further travel).
//!
//! The notch's own x along the path is the centre's vehicle x
//! plus the sensor's offset rotated by θ' at the front edge:
//! `x_notch = x̄_edges + a cos θ' − b sin θ'` with `a` the sensor's
//! offset ahead of the reference point and `b` its offset to the right.
//! (Specular reflection (4.5.2) makes every range the perpendicular from
//! the sensor to the board, so the reflecting point has the sensor's x.)

pub mod events;
pub mod track;

use agv_types::config::SonarConfig;
use serde::{Deserialize, Serialize};

use crate::sonar::regression::LineFit;
use events::{NotchRejection, SonarEvent};

/// Where a sensor sits on the vehicle (the one mount type, with its
/// §8.6 board gradient and §8.7 x offset).
pub use agv_types::geometry::SensorMount;

/// The notch limits of 8.6 (from [`SonarConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NotchLimits {
    pub max_travel_m: f64,
    pub length_min_m: f64,
    pub length_max_m: f64,
    pub depth_min_m: f64,
    pub depth_max_m: f64,
    /// The recursive filter's constant α (8.1), for its group delay.
    pub filter_alpha: f64,
    /// The range filter in use and its median window (`sonar.filter`).
    pub filter: agv_types::config::RangeFilterKind,
    pub median_window: usize,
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
        }
    }

    /// Group delay of the range filter in readings: `(1 − α)/α` for
    /// eq. 8.1 (0 for an α outside (0, 1]), `(w − 1)/2` for the running
    /// median, 0 without a filter.
    pub fn filter_lag_readings(&self) -> f64 {
        self.filter.delay_readings(self.filter_alpha, self.median_window)
    }
}

/// An accepted notch (8.7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NotchObservation {
    /// Vehicle reference x when the sensor was at the front / rear edge,
    /// as the line junctions of 8.6 give them (used for the length test).
    pub front_edge_x_m: f64,
    pub rear_edge_x_m: f64,
    /// |rear − front|.
    pub length_m: f64,
    pub depth_m: f64,
    /// θ' as the sensor entered INNOTCH.
    pub theta_local_rad: f64,
    /// Vehicle reference x when the sensor was opposite the notch centre:
    /// the mean of the two mid-depth crossings less the filter lag.
    pub vehicle_x_at_centre_m: f64,
    /// The notch centre's local x as measured (vehicle x + sensor offset).
    pub notch_x_m: f64,
}

/// INNOTCH bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq)]
struct InNotch {
    front_x_m: f64,
    theta_local_rad: f64,
    outside_level_m: f64,
    outside_x_m: f64,
    depth_m: Option<f64>,
    /// The rear edge's junction x and the measured length, once found,
    /// while the rear mid-depth crossing is still to be read.
    rear: Option<(f64, f64)>,
}

/// Filtered readings kept while OUTNOTCH (8.1: the rig keeps 0.5 s, 50
/// readings, per sensor); the front edge lies within the last interval.
const KEEP_OUTSIDE: usize = 50;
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
}

impl NotchDetector {
    pub fn new(limits: NotchLimits, mount: SensorMount) -> Self {
        Self { limits, mount, state: None, prev_line: None, readings: Vec::new() }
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
            if big {
                self.state = Some(InNotch {
                    front_x_m: edge_x_m,
                    theta_local_rad,
                    outside_level_m: prev.predict_m(prev.x_first_m),
                    outside_x_m: prev.x_first_m,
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
        let travel_m = (edge_x_m - s.front_x_m).abs();
        if travel_m > self.limits.max_travel_m {
            return self.reject(edge_x_m, NotchRejection::TravelExceeded { travel_m }, events);
        }
        match s.depth_m {
            None => {
                // Negative → positive along the direction of travel (the
                // range first falls onto the face, then rises): in reverse
                // the x-gradients change sign.
                let dir = if line.x_last_m >= line.x_first_m { 1.0 } else { -1.0 };
                if dir * prev.b1 < 0.0 && dir * line.b1 > 0.0 {
                    let face_m = 0.5 * (prev.end_y_m() + line.predict_m(edge_x_m));
                    let depth_m = self.outside_at(&s, edge_x_m) - face_m;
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
            Some(depth_m) if big => {
                let length_m = (edge_x_m - s.front_x_m).abs();
                if !(self.limits.length_min_m..=self.limits.length_max_m).contains(&length_m) {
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

    /// The level outside the notch carried to `x_m` along the board.
    fn outside_at(&self, s: &InNotch, x_m: f64) -> f64 {
        s.outside_level_m + self.mount.board_gradient(s.theta_local_rad) * (x_m - s.outside_x_m)
    }

    /// Accept the notch with its centre from the mid-depth crossings, or
    /// wait for the rear crossing (at most `length_max_m` past the rear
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
        let Some(centre_m) = self.mid_depth_centre(s, depth_m, rear_x_m) else {
            let waited_m = (now_x_m - rear_x_m).abs();
            if waited_m > self.limits.length_max_m {
                return self.reject(now_x_m, NotchRejection::NoRearCrossing { waited_m }, events);
            }
            self.state = Some(InNotch { rear: Some((rear_x_m, length_m)), ..*s });
            return None;
        };
        self.state = None;
        let observation = NotchObservation {
            front_edge_x_m: s.front_x_m,
            rear_edge_x_m: rear_x_m,
            length_m,
            depth_m,
            theta_local_rad: s.theta_local_rad,
            vehicle_x_at_centre_m: centre_m,
            notch_x_m: centre_m + self.mount.x_offset_m(s.theta_local_rad),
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
        events.push(SonarEvent::NotchRejected { x_m, rejection });
        None
    }
}
