//! Compensation of the recursive filter's lag in the line end points
//! (§8.2, eq. 8.10; §8.5, §8.9).
//!
//! The regression lines of §8.5 are fitted to *filtered* readings (eq.
//! 8.1). On a ramp — the sensor's perpendicular distance changing by
//! `Δr` per reading — the filter's output trails its input by the
//! steady-state following error of eq. 8.10, `(1 − α)/α · Δr` (with
//! `Δr = V T_s sin θ'` for straight travel), i.e. by `(1 − α)/α` reading
//! spacings along the path. The line through the filtered readings is
//! therefore the line of the true distances shifted back by that much,
//! and its end point `ŷ_kn` is the distance `(1 − α)/α` spacings behind
//! the last reading. The position measurement is applied to the estimate
//! at the end of the control interval (§8.5: "the best estimate of the
//! sensor's position at the end of the interval"; 6.12 *correct*), one
//! more gap (last transmit → tick) further on. §8.2 quantifies the lag
//! (2.7 mm at 20° and 0.2 m/s) but leaves it in, arguing θ' is small after
//! corrections; `agvtool validate` measures it as the largest systematic
//! error of the end points (a mean of −0.4 mm on the rear sensors of
//! §8.10.3, correlating with the true range rate), so it is removed here:
//!
//! `r_k(tick) = ŷ_kn(compensated) + (dr_k/dx) · lead_k`, with
//! `lead_k = (1 − α)/α · s_k + (x_tick − x_n)` ([`lead_m`]), `s_k` the
//! line's mean reading spacing.
//!
//! The range rate is taken from the geometry of eqs. 4.1 and 4.2, not from
//! the line's own gradient: a ten-reading gradient of correlated filtered
//! readings is noisier than the lag it would correct (extrapolating the
//! line five spacings more than doubles the end point's variance), while
//! θ' from the sensor pair is known to a few mrad. Differentiating the
//! inverse of eqs. 4.1/4.2 ([`super::offset::ranges_at`]) along the path, with
//! `dy/dx = tan θ'` and `ω = dθ'/dx` the turn per metre the wheel speeds
//! commanded over the interval (the encoders' 0.5° count is too coarse for
//! one interval; see `guidance::commanded_turn_per_m`) ([`range_rates`]):
//!
//! * rear: `tan θ' + ((w/2) sin θ' − s_r cos θ') ω`,
//! * front: `tan θ' + ((w/2) sin θ' + s_f cos θ') ω`.
//!
//! Invariants: pure functions of their inputs; a zero or non-finite input
//! gives no lead (0) rather than a panic or a NaN. The lead's own error
//! (θ' to ~3 mrad over ~1 cm: ~0.03 mm) is neglected in the intervals of
//! [`super::confidence`]; the filter is taken in steady state (after a
//! track reset the lag builds up as `1 − (1 − α)^k`, over ~10 readings).

use agv_types::config::Geometry;

use super::offset::BoardRelativePose;
use super::regression::LineFit;

/// How far along the path (track x) the true distance at the end of the
/// interval lies beyond the line's end point: the filter lag of eq. 8.10
/// in reading spacings, `(1 − α)/α`, times the line's mean spacing, plus
/// the gap from the last reading to `x_tick_m`. 0 for a line without
/// spread or an α outside (0, 1].
pub fn lead_m(filter_alpha: f64, line: &LineFit, x_tick_m: f64) -> f64 {
    if !(filter_alpha > 0.0 && filter_alpha <= 1.0) || line.n < 2 {
        return 0.0;
    }
    let spacing_m = (line.x_last_m - line.x_first_m) / (line.n - 1) as f64;
    let lead = (1.0 - filter_alpha) / filter_alpha * spacing_m + (x_tick_m - line.x_last_m);
    if lead.is_finite() { lead } else { 0.0 }
}

/// The rates of change of the rear and front perpendicular distances per
/// metre along the path, at board-relative pose `pose` (θ' positive away
/// from the board) turning by `angle_rate_per_m` (dθ'/dx, board-relative
/// sense). See the module docs for the derivation.
pub fn range_rates(
    geometry: &Geometry,
    pose: BoardRelativePose,
    angle_rate_per_m: f64,
) -> (f64, f64) {
    let (s, c) = pose.angle_rad.sin_cos();
    if c.abs() < 1e-9 || !angle_rate_per_m.is_finite() {
        return (0.0, 0.0);
    }
    let t = s / c;
    let half_w = 0.5 * geometry.width_m;
    let rear = t + (half_w * s - geometry.rear_sensor_offset_m * c) * angle_rate_per_m;
    let front = t + (half_w * s + geometry.front_sensor_offset_m * c) * angle_rate_per_m;
    (rear, front)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sonar::offset::ranges_at;
    use crate::sonar::regression::fit_line;

    #[test]
    fn rates_are_the_derivative_of_the_sensor_distances() {
        let g = Geometry::default();
        let (y, th, omega) = (0.5, 0.07, 0.3);
        let h = 1e-6;
        let at = |x: f64| {
            // Reference point moves along its heading; θ' grows by ω per m.
            let a = th + omega * x;
            // y(x) = y + ∫ tan θ'(x) dx, to second order.
            let yy = y + th.tan() * x + 0.5 * omega / th.cos().powi(2) * x * x;
            ranges_at(&g, BoardRelativePose { distance_m: yy, angle_rad: a })
        };
        let (r1, f1) = at(h);
        let (r0, f0) = at(-h);
        let (rr, fr) = range_rates(&g, BoardRelativePose { distance_m: y, angle_rad: th }, omega);
        assert!(((r1 - r0) / (2.0 * h) - rr).abs() < 1e-6, "{rr}");
        assert!(((f1 - f0) / (2.0 * h) - fr).abs() < 1e-6, "{fr}");
    }

    #[test]
    fn the_lead_undoes_the_steady_state_lag_of_a_ramp() {
        // Eq. 8.1 on a noise-free ramp r = 0.4 + 0.05 x, readings every
        // 2 mm, the tick one spacing after the last reading.
        let alpha = 0.2;
        let slope = 0.05;
        let dx = 0.002;
        let mut y = 0.4;
        let mut pts = Vec::new();
        for i in 0..200 {
            let x = i as f64 * dx;
            y = (1.0 - alpha) * y + alpha * (0.4 + slope * x);
            pts.push((x, y));
        }
        let tail = &pts[pts.len() - 10..];
        let line = fit_line(tail).unwrap();
        let x_tick = tail[9].0 + dx;
        let corrected = line.end_y_m() + slope * lead_m(alpha, &line, x_tick);
        let truth = 0.4 + slope * x_tick;
        assert!((line.end_y_m() - truth).abs() > 4.0 * slope * dx);
        assert!((corrected - truth).abs() < 1e-9, "{corrected} vs {truth}");
    }
}
