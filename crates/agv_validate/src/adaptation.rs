//! The on-line odometric calibration's claim against truth (issue 11):
//! the core's `adaptation` state says E_d = D_right/D_left and E_b (the
//! effective wheelbase over the configured one) with a σ each; the
//! simulator's truth says what they are, from the wheels' true ground
//! travel against the counts.
//!
//! True values, at a frame with truth (`TruthSample` with wheel distances):
//! * `E_d = (Δg₂/Δn₂) / (Δg₁/Δn₁)` over the trailing [`TRUE_WINDOW_M`] of
//!   travel (so that a tyre change is followed), `g` the true ground
//!   travel and `n` the unwrapped counts of each wheel;
//! * `E_b = (Δg₁ − Δg₂) / (Δθ W_b λ)` over the whole run (eq. 5.4 with the
//!   true travels, θ clockwise), only once the run has turned by at least
//!   [`MIN_TURN_RAD`] (straight lines do not determine the wheelbase).
//!   `λ` is the wheels' true mean travel per count over the trailing
//!   [`LAMBDA_WINDOW_M`] (or the run so far, if shorter) divided by the
//!   configured `k` (`metres_per_count`): the core
//!   holds `k` and adapts E_d and E_b only, so when one wheel's diameter
//!   changes (a tyre change) the mean travel per count moves by `λ` and
//!   the core's turns come out right only with `E_b / λ`. That, not the
//!   physical wheelbase ratio, is the value the core's E_b claims
//!   (`λ = 1` while `k` is right).
//!
//! The per-log normalised estimation error squared, `(ê − e)²/σ²`, is
//! taken at the last frame; over N logs its mean should lie within the
//! χ²_N 95 % bounds divided by N if the σ is honest (Bar-Shalom et al.,
//! *Estimation with Applications to Tracking and Navigation*, §5.4).
//!
//! Invariant: nothing is recorded for a log whose core ran without
//! adaptation or whose truth lacks wheel travel.

use std::collections::VecDeque;

use agv_guidance::odometry::counts_delta;
use agv_types::state::AdaptationState;
use agv_types::{EncoderSample, TruthSample};
use serde::{Deserialize, Serialize};

/// Travel over which the true E_d is taken (m, mean of the wheels).
pub const TRUE_WINDOW_M: f64 = 5.0;

/// Travel over which the true mean travel per count (`λ`) is taken (m):
/// longer than [`TRUE_WINDOW_M`], since one count in 5 m of an inner
/// wheel on a curve is 0.2 % (it raised the circuit's E_b NEES from 1.36
/// to 1.52 with the 5 m window), short enough to follow a tyre change.
pub const LAMBDA_WINDOW_M: f64 = 20.0;

/// Turn before the true E_b counts as determined (rad).
pub const MIN_TURN_RAD: f64 = 1.0;

/// The core's calibration claim at a frame and the truth at it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptationRecord {
    pub stamp_ns: u64,
    pub claimed: AdaptationState,
    pub true_diameter_ratio: f64,
    /// `None` until the run has turned by [`MIN_TURN_RAD`].
    pub true_wheelbase_scale: Option<f64>,
}

impl AdaptationRecord {
    /// `(ê − e)²/σ²` of E_d.
    pub fn nees_diameter_ratio(&self) -> Option<f64> {
        nees(
            self.claimed.diameter_ratio,
            self.true_diameter_ratio,
            self.claimed.diameter_ratio_sigma,
        )
    }

    /// `(ê − e)²/σ²` of E_b, when the truth determines it.
    pub fn nees_wheelbase_scale(&self) -> Option<f64> {
        let truth = self.true_wheelbase_scale?;
        nees(self.claimed.wheelbase_scale, truth, self.claimed.wheelbase_scale_sigma)
    }
}

fn nees(estimate: f64, truth: f64, sigma: f64) -> Option<f64> {
    let v = ((estimate - truth) / sigma).powi(2);
    (sigma > 0.0 && v.is_finite()).then_some(v)
}

/// Cumulative true travel and counts at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Travelled {
    left_counts: i64,
    right_counts: i64,
    left_m: f64,
    right_m: f64,
    heading_rad: f64,
}

/// Follows the counts and the true travel frame by frame.
#[derive(Debug, Clone, Default)]
pub struct AdaptationTracker {
    counter_bits: u32,
    wheelbase_m: f64,
    metres_per_count: f64,
    previous_encoders: Option<EncoderSample>,
    counts: (i64, i64),
    /// Unwrapped true heading and the last wrapped one.
    heading: Option<(f64, f64)>,
    first: Option<Travelled>,
    window: VecDeque<Travelled>,
    lambda_window: VecDeque<Travelled>,
}

impl AdaptationTracker {
    /// From the configured geometry: the counter width, `W_b` and `k`.
    pub fn new(counter_bits: u32, wheelbase_m: f64, metres_per_count: f64) -> Self {
        Self { counter_bits, wheelbase_m, metres_per_count, ..Self::default() }
    }

    /// One frame: its encoders, the core's claim (if adapting) and the
    /// truth (if any). Returns the record for this frame when both exist.
    pub fn frame(
        &mut self,
        encoders: &EncoderSample,
        claimed: Option<AdaptationState>,
        truth: Option<&TruthSample>,
    ) -> Option<AdaptationRecord> {
        if let Some(prev) = self.previous_encoders
            && let Ok((n1, n2)) = counts_delta(&prev, encoders, self.counter_bits)
        {
            self.counts.0 += i64::from(n1);
            self.counts.1 += i64::from(n2);
        }
        self.previous_encoders = Some(*encoders);
        let truth = truth?;
        let (left_m, right_m) = (truth.left_wheel_distance_m?, truth.right_wheel_distance_m?);
        let wrapped = truth.pose.heading_rad;
        let heading_rad = match self.heading {
            None => wrapped,
            Some((unwrapped, last)) => unwrapped + agv_types::angle::angle_diff(wrapped, last),
        };
        self.heading = Some((heading_rad, wrapped));
        let now = Travelled {
            left_counts: self.counts.0,
            right_counts: self.counts.1,
            left_m,
            right_m,
            heading_rad,
        };
        let first = *self.first.get_or_insert(now);
        self.window.push_back(now);
        let travel =
            |a: &Travelled, b: &Travelled| 0.5 * ((b.left_m - a.left_m) + (b.right_m - a.right_m));
        while self.window.len() > 2 && travel(&self.window[1], &now) >= TRUE_WINDOW_M {
            self.window.pop_front();
        }
        self.lambda_window.push_back(now);
        while self.lambda_window.len() > 2
            && travel(&self.lambda_window[1], &now) >= LAMBDA_WINDOW_M
        {
            self.lambda_window.pop_front();
        }
        let claimed = claimed?;
        let start = self.window.front()?;
        if travel(start, &now) < TRUE_WINDOW_M {
            return None;
        }
        let per_count = |dm: f64, dn: i64| (dn != 0).then(|| dm / dn as f64);
        let left = per_count(now.left_m - start.left_m, now.left_counts - start.left_counts)?;
        let right = per_count(now.right_m - start.right_m, now.right_counts - start.right_counts)?;
        let turn = now.heading_rad - first.heading_rad;
        let long = self.lambda_window.front()?;
        let lambda = 0.5
            * (per_count(now.left_m - long.left_m, now.left_counts - long.left_counts)?
                + per_count(now.right_m - long.right_m, now.right_counts - long.right_counts)?)
            / self.metres_per_count;
        let true_wheelbase_scale = (turn.abs() >= MIN_TURN_RAD
            && self.wheelbase_m > 0.0
            && lambda.is_finite()
            && lambda > 0.0)
            .then(|| {
                ((now.left_m - first.left_m) - (now.right_m - first.right_m))
                    / (turn * self.wheelbase_m * lambda)
            });
        Some(AdaptationRecord {
            stamp_ns: truth.stamp_ns,
            claimed,
            true_diameter_ratio: right / left,
            true_wheelbase_scale,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::Pose;

    fn state(e_d: f64, sigma: f64) -> AdaptationState {
        AdaptationState {
            diameter_ratio: e_d,
            wheelbase_scale: 1.0,
            diameter_ratio_sigma: sigma,
            wheelbase_scale_sigma: 0.005,
            fixes: 3,
            band_epsilon: None,
        }
    }

    /// A vehicle on a circle of radius 2 m whose right wheel travels 0.3 %
    /// further per count than the left (true E_d = 1.003) and whose true
    /// wheelbase is 2 % over the configured 0.5 m.
    #[test]
    fn the_true_factors_come_back_from_travel_and_counts() {
        let (w_true, w_b) = (0.51, 0.5);
        let (m1, m2) = (1e-4, 1.003e-4);
        // The configured k is the true mean travel per count (λ = 1).
        let mut t = AdaptationTracker::new(16, w_b, 0.5 * (m1 + m2));
        // A configured k 0.2 % short of the true mean (λ = 1.002, as after
        // a tyre change): the core's E_b must absorb 1/λ.
        let mut short = AdaptationTracker::new(16, w_b, 0.5 * (m1 + m2) / 1.002);
        let mut short_last = None;
        let (r, dphi) = (2.0, 0.002);
        let mut last = None;
        for k in 0..5000u64 {
            let phi = dphi * k as f64;
            // Turning left (θ decreasing, clockwise convention): the
            // right wheel is outside.
            let (g1, g2) = ((r - w_true / 2.0) * phi, (r + w_true / 2.0) * phi);
            let counts = |g: f64, m: f64| ((g / m).round() as i64).rem_euclid(1 << 16) as u32;
            let enc = EncoderSample {
                stamp_ns: k,
                left_counter: counts(g1, m1),
                right_counter: counts(g2, m2),
            };
            let truth = TruthSample {
                stamp_ns: k,
                pose: Pose { x_m: 0.0, y_m: 0.0, heading_rad: agv_types::angle::wrap_pi(-phi) },
                left_wheel_distance_m: Some(g1),
                right_wheel_distance_m: Some(g2),
            };
            last = t.frame(&enc, Some(state(1.003, 1e-3)), Some(&truth)).or(last);
            short_last = short.frame(&enc, Some(state(1.003, 1e-3)), Some(&truth)).or(short_last);
        }
        let rec = last.expect("a record once 5 m are travelled");
        assert!((rec.true_diameter_ratio - 1.003).abs() < 2e-5, "{rec:?}");
        let e_b = rec.true_wheelbase_scale.expect("the run turned");
        assert!((e_b - w_true / w_b).abs() < 1e-3, "{e_b}");
        let e_b_short = short_last.and_then(|r| r.true_wheelbase_scale).expect("the run turned");
        assert!((e_b_short * 1.002 - e_b).abs() < 1e-9, "{e_b_short} vs {e_b}");
        assert!(rec.nees_diameter_ratio().unwrap() < 1e-3);
        // A claim 2 σ off has NEES 4.
        let off = AdaptationRecord { claimed: state(1.003 + 2e-3, 1e-3), ..rec };
        assert!((off.nees_diameter_ratio().unwrap() - 4.0).abs() < 0.1);
        // No adaptation or no wheel truth: nothing.
        let mut t = AdaptationTracker::new(16, w_b, 1e-4);
        let enc = EncoderSample { stamp_ns: 0, left_counter: 0, right_counter: 0 };
        let bare = TruthSample { left_wheel_distance_m: None, ..TruthSample::default() };
        assert_eq!(t.frame(&enc, Some(state(1.0, 1e-3)), Some(&bare)), None);
        assert_eq!(t.frame(&enc, None, None), None);
    }
}
