//! Base speed control: the *ramp* routine and the obstacle flag (thesis
//! §6.10.1, §6.13, figure 6.10, §6.17). A pure state machine stepped once per
//! control interval `T_s`.
//!
//! Each step picks the demand speed `V_d` and moves the base speed `V`
//! toward it:
//!
//! * `V_d` is zero while the obstacle flag is set (§6.17); else the next
//!   segment's demand once the distance remaining has fallen to the
//!   ramp-down distance `x_r = (V_d1² − V_d2²)/(2 r_0)` (eq. 6.6) and that
//!   demand is lower; else the current segment's demand. A higher next
//!   demand is taken at the start of the next segment (§6.10.1). Inside
//!   `x_r` a vehicle slower than `√(V_d2² + 2 r_0 x)` (the speed from which
//!   the nominal ramp still ends at `V_d2`) accelerates toward it, so a
//!   segment started from rest inside its ramp-down zone is still driven.
//! * Accelerating: `V += r_0·T_s` (§6.13).
//! * Decelerating: `V −= r_d·T_s` with `r_d = (V² − V_d²)/(2 x)` (eq. 6.7),
//!   `x` the distance remaining in the segment, or for an obstacle the
//!   measured range less the standoff (§6.13: "calculated using the current
//!   base speed and the measured range to the obstacle"). `r_d` is clamped
//!   to `[min_decel, max_decel]` (figure 6.10); with `x ≤ 0` it is
//!   `max_decel`.
//! * `V` never overshoots `V_d` (§6.13).
//!
//! Invariant: the base speed is finite and ≥ 0 (a magnitude; the travel
//! direction is the command's). Invalid input returns an error and leaves
//! the state unchanged.

use agv_types::config::SpeedConfig;

/// One interval's input to the ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedInput {
    /// Demand speed `V_d1` of the current segment (≥ 0; 0 in a stop).
    pub demand_m_s: f64,
    /// Demand speed `V_d2` of the next command (0 for a following stop or
    /// the end of the queue).
    pub next_demand_m_s: f64,
    /// Signed distance remaining in the current segment.
    pub remaining_m: f64,
    /// Range to the obstacle while the obstacle flag is set.
    pub obstacle_range_m: Option<f64>,
}

/// Which rule set the demand this interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpeedPhase {
    /// Demand of the current segment.
    Segment,
    /// Ramping down to the lower demand of the next segment (§6.10.1).
    EndRampDown,
    /// Stopping for an obstacle (§6.17).
    Obstacle,
}

/// One interval's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedStep {
    /// Demand speed `V_d` used.
    pub demand_m_s: f64,
    /// Base speed `V` after the step.
    pub base_m_s: f64,
    /// Signed change rate applied (m/s²): `r_0`, `−r_d` or 0.
    pub rate_m_s2: f64,
    pub phase: SpeedPhase,
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SpeedError {
    #[error("speed input is not finite or is negative")]
    InvalidInput,
    #[error("control interval must be finite and positive")]
    InvalidInterval,
}

/// Ramp-down distance `x_r` (eq. 6.6); 0 when `v2 ≥ v1`.
pub fn ramp_down_distance_m(v1_m_s: f64, v2_m_s: f64, ramp_m_s2: f64) -> f64 {
    if v2_m_s >= v1_m_s { 0.0 } else { (v1_m_s * v1_m_s - v2_m_s * v2_m_s) / (2.0 * ramp_m_s2) }
}

/// Dynamic deceleration `r_d` (eq. 6.7), limited (figure 6.10).
pub fn dynamic_decel_m_s2(v_m_s: f64, v_d_m_s: f64, distance_m: f64, cfg: &SpeedConfig) -> f64 {
    if distance_m <= 0.0 {
        return cfg.max_decel_m_s2;
    }
    ((v_m_s * v_m_s - v_d_m_s * v_d_m_s) / (2.0 * distance_m))
        .clamp(cfg.min_decel_m_s2, cfg.max_decel_m_s2)
}

/// The base speed `V` carried from interval to interval.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SpeedState {
    base_m_s: f64,
}

impl SpeedState {
    /// Start at a base speed (negative or non-finite is taken as 0).
    pub fn new(base_m_s: f64) -> Self {
        Self { base_m_s: if base_m_s.is_finite() { base_m_s.max(0.0) } else { 0.0 } }
    }

    pub fn base_m_s(&self) -> f64 {
        self.base_m_s
    }

    /// Stop dead (abort, §6.10.2/§6.14).
    pub fn halt(&mut self) {
        self.base_m_s = 0.0;
    }

    /// One interval of the *ramp* routine.
    pub fn step(
        &mut self,
        input: &SpeedInput,
        cfg: &SpeedConfig,
        interval_s: f64,
    ) -> Result<SpeedStep, SpeedError> {
        if !(interval_s.is_finite() && interval_s > 0.0) {
            return Err(SpeedError::InvalidInterval);
        }
        let valid = input.demand_m_s.is_finite()
            && input.demand_m_s >= 0.0
            && input.next_demand_m_s.is_finite()
            && input.next_demand_m_s >= 0.0
            && input.remaining_m.is_finite()
            && input.obstacle_range_m.is_none_or(f64::is_finite);
        if !valid {
            return Err(SpeedError::InvalidInput);
        }
        let v = self.base_m_s;
        let x_r = ramp_down_distance_m(input.demand_m_s, input.next_demand_m_s, cfg.ramp_m_s2);
        let (phase, demand, distance) = if let Some(range) = input.obstacle_range_m {
            (SpeedPhase::Obstacle, 0.0, range - cfg.obstacle_standoff_m)
        } else if input.next_demand_m_s < input.demand_m_s && input.remaining_m <= x_r {
            // Inside the ramp-down distance. Slower than the speed from
            // which the nominal ramp still arrives at V_d2 at the end (a
            // segment begun from rest, or resumed after an obstacle), the
            // vehicle may accelerate toward that speed; faster, it ramps
            // down by §6.7. Without this a short segment after a stop, or
            // one resumed in its ramp-down zone, would never be driven.
            let profile_m_s = (input.next_demand_m_s.powi(2)
                + 2.0 * cfg.ramp_m_s2 * input.remaining_m.max(0.0))
            .sqrt()
            .clamp(input.next_demand_m_s, input.demand_m_s);
            if v < profile_m_s {
                (SpeedPhase::EndRampDown, profile_m_s, input.remaining_m)
            } else {
                (SpeedPhase::EndRampDown, input.next_demand_m_s, input.remaining_m)
            }
        } else {
            (SpeedPhase::Segment, input.demand_m_s, input.remaining_m)
        };
        let (base, rate) = if v < demand {
            ((v + cfg.ramp_m_s2 * interval_s).min(demand), cfg.ramp_m_s2)
        } else if v > demand {
            let r_d = dynamic_decel_m_s2(v, demand, distance, cfg);
            ((v - r_d * interval_s).max(demand), -r_d)
        } else {
            (v, 0.0)
        };
        self.base_m_s = base;
        Ok(SpeedStep { demand_m_s: demand, base_m_s: base, rate_m_s2: rate, phase })
    }
}

/// The front "soft bumper" flag (§6.17): set when the obstacle sensor reads
/// below `obstacle_stop_m`, cleared `obstacle_clear_s` after the obstacle
/// has gone.
///
/// Between readings (a dropped echo, or an obstacle closer than the 10 cm
/// reading floor) the range to stop for is dead-reckoned: the last range
/// minus the distance travelled since. The thesis ramps down on "the
/// measured range to the obstacle" (§6.13); holding a stale range would let
/// the vehicle roll on at the deceleration computed for a farther
/// obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObstacleMonitor {
    range_m: Option<f64>,
    clear_for_s: f64,
}

impl ObstacleMonitor {
    /// Update with the shortest obstacle-sensor range of the interval
    /// (`None`: no echo or no reading) and the distance travelled since the
    /// previous update (≥ 0). Returns the range to stop for while the flag
    /// is set.
    ///
    /// `blind_below_m` is the sensor's reading floor (§8.3: 10 cm): while the
    /// dead-reckoned range is below it the obstacle cannot be seen to go,
    /// so the clearing time does not run and the vehicle stays stopped.
    pub fn update(
        &mut self,
        shortest_range_m: Option<f64>,
        travelled_m: f64,
        blind_below_m: f64,
        cfg: &SpeedConfig,
        interval_s: f64,
    ) -> Option<f64> {
        let close = shortest_range_m.filter(|r| r.is_finite() && *r < cfg.obstacle_stop_m);
        let travelled_m = if travelled_m.is_finite() { travelled_m.max(0.0) } else { 0.0 };
        match (close, self.range_m) {
            (Some(r), _) => {
                self.range_m = Some(r);
                self.clear_for_s = 0.0;
            }
            (None, Some(last)) => {
                let range_m = (last - travelled_m).max(0.0);
                self.range_m = Some(range_m);
                if range_m < blind_below_m {
                    return self.range_m;
                }
                if interval_s.is_finite() && interval_s > 0.0 {
                    self.clear_for_s += interval_s;
                }
                // 1 ns slack so that ten 0.1 s steps make one second.
                if self.clear_for_s + 1e-9 >= cfg.obstacle_clear_s {
                    self.range_m = None;
                    self.clear_for_s = 0.0;
                }
            }
            (None, None) => {}
        }
        self.range_m
    }

    pub fn is_set(&self) -> bool {
        self.range_m.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TS: f64 = 0.1;

    fn input(demand: f64, next: f64, remaining: f64) -> SpeedInput {
        SpeedInput {
            demand_m_s: demand,
            next_demand_m_s: next,
            remaining_m: remaining,
            obstacle_range_m: None,
        }
    }

    #[test]
    fn ramp_distance_is_6_6() {
        assert!((ramp_down_distance_m(0.2, 0.1, 0.1) - 0.15).abs() < 1e-12);
        assert_eq!(ramp_down_distance_m(0.1, 0.2, 0.1), 0.0);
    }

    #[test]
    fn accelerates_at_r0_without_overshoot() {
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::default();
        let mut n = 0;
        while s.base_m_s() < 0.2 {
            let st = s.step(&input(0.2, 0.2, 10.0), &cfg, TS).unwrap();
            assert!(st.base_m_s <= 0.2 + 1e-15);
            n += 1;
            assert!(n < 100);
        }
        // 0.2 m/s at 0.1 m/s² in 0.01 m/s steps: 20 intervals.
        assert_eq!(n, 20);
        let st = s.step(&input(0.2, 0.2, 10.0), &cfg, TS).unwrap();
        assert_eq!(st.rate_m_s2, 0.0);
    }

    #[test]
    fn ramps_down_to_stop_at_segment_end() {
        // Drive at 0.2 m/s toward the end of a 3 m segment followed by a
        // stop: the ramp begins at x_r = 0.2 m and the speed is ~0 at the end.
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.2);
        let mut remaining = 3.0;
        let mut started_at = None;
        while remaining > 0.0 {
            let st = s.step(&input(0.2, 0.0, remaining), &cfg, TS).unwrap();
            if st.phase == SpeedPhase::EndRampDown && started_at.is_none() {
                started_at = Some(remaining);
            }
            remaining -= st.base_m_s * TS;
            if st.base_m_s == 0.0 {
                break;
            }
        }
        let started = started_at.unwrap();
        assert!(started <= 0.2 && started > 0.2 - 0.2 * TS - 1e-12, "{started}");
        // Stopped within a few centimetres of the end.
        assert!(remaining.abs() < 0.03, "{remaining}");
        assert_eq!(s.base_m_s(), 0.0);
    }

    #[test]
    fn ramps_down_to_a_slower_next_segment() {
        // 0.3 → 0.1 m/s: x_r = (0.09 − 0.01)/0.2 = 0.4 m; at the end of the
        // segment the base speed is the new demand.
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.3);
        let mut remaining = 2.0;
        let mut first_ramp = None;
        while remaining > 0.0 {
            let st = s.step(&input(0.3, 0.1, remaining), &cfg, TS).unwrap();
            if st.phase == SpeedPhase::EndRampDown && first_ramp.is_none() {
                first_ramp = Some(remaining);
            }
            remaining -= st.base_m_s * TS;
        }
        let first = first_ramp.unwrap();
        assert!(first <= 0.4 && first > 0.4 - 0.3 * TS, "{first}");
        assert!((s.base_m_s() - 0.1).abs() < 0.011, "{}", s.base_m_s());
    }

    #[test]
    fn higher_next_demand_waits_for_next_segment() {
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.1);
        let st = s.step(&input(0.1, 0.3, 0.01), &cfg, TS).unwrap();
        assert_eq!(st.phase, SpeedPhase::Segment);
        assert_eq!(st.base_m_s, 0.1);
    }

    #[test]
    fn deceleration_limits_apply() {
        let cfg = SpeedConfig::default();
        // Far from the end: r_d is tiny and is held at the lower limit.
        let mut s = SpeedState::new(0.3);
        let st = s.step(&input(0.1, 0.1, 50.0), &cfg, TS).unwrap();
        assert!((st.rate_m_s2 + cfg.min_decel_m_s2).abs() < 1e-12);
        // Past the end: upper limit.
        let mut s = SpeedState::new(0.3);
        let st = s.step(&input(0.3, 0.0, -0.01), &cfg, TS).unwrap();
        assert!((st.rate_m_s2 + cfg.max_decel_m_s2).abs() < 1e-12);
    }

    #[test]
    fn obstacle_stops_short_of_it_and_resumes() {
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.2);
        let mut mon = ObstacleMonitor::default();
        // A fixed obstacle 2 m ahead of the vehicle's front sensor.
        let mut gap = 2.0;
        for _ in 0..400 {
            let seen = (gap < 1.5).then_some(gap);
            let flag = mon.update(seen, s.base_m_s() * TS, 0.1, &cfg, TS);
            let st = s
                .step(&SpeedInput { obstacle_range_m: flag, ..input(0.2, 0.2, 10.0) }, &cfg, TS)
                .unwrap();
            gap -= st.base_m_s * TS;
        }
        assert_eq!(s.base_m_s(), 0.0);
        assert!((gap - cfg.obstacle_standoff_m).abs() < 0.03, "{gap}");
        // Obstacle removed: flag holds one second, then the vehicle goes.
        let mut resumed_after = None;
        for i in 0..30 {
            let flag = mon.update(None, s.base_m_s() * TS, 0.1, &cfg, TS);
            let st = s
                .step(&SpeedInput { obstacle_range_m: flag, ..input(0.2, 0.2, 10.0) }, &cfg, TS)
                .unwrap();
            if st.base_m_s > 0.0 && resumed_after.is_none() {
                resumed_after = Some(i + 1);
            }
        }
        assert_eq!(resumed_after, Some(10));
    }

    #[test]
    fn a_short_segment_from_rest_is_driven_to_its_end() {
        // 10 cm to go from rest, a stop next: x_r = 0.2 m > 0.1 m, yet the
        // vehicle must move and arrive (nearly) at rest.
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.0);
        let mut remaining = 0.10;
        let mut moved = 0.0;
        for _ in 0..200 {
            let st = s.step(&input(0.2, 0.0, remaining), &cfg, TS).unwrap();
            remaining -= st.base_m_s * TS;
            moved += st.base_m_s * TS;
            if remaining <= 0.0 {
                break;
            }
        }
        assert!(moved > 0.09, "moved only {moved} m");
        assert!(remaining.abs() < 0.02, "remaining {remaining}");
    }

    #[test]
    fn an_obstacle_lost_from_view_is_still_stopped_for() {
        // Two echoes in three are lost: between readings the range is
        // dead-reckoned, and the vehicle still stops short of the obstacle
        // (holding the last range, it would stop past the standoff).
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.2);
        let mut mon = ObstacleMonitor::default();
        let mut gap: f64 = 0.45;
        for i in 0..100 {
            let seen = (gap >= 0.1 && i % 3 == 0).then_some(gap);
            let flag = mon.update(seen, s.base_m_s() * TS, 0.1, &cfg, TS);
            let st = s
                .step(&SpeedInput { obstacle_range_m: flag, ..input(0.2, 0.2, 10.0) }, &cfg, TS)
                .unwrap();
            gap -= st.base_m_s * TS;
        }
        assert_eq!(s.base_m_s(), 0.0);
        assert!(gap > 0.05, "too close to the obstacle: gap {gap}");
    }

    #[test]
    fn an_obstacle_inside_the_blind_zone_keeps_the_vehicle_stopped() {
        // Readings stop at 14 cm; the vehicle creeps on to within 10 cm
        // (dead-reckoned) and then must not restart after a second.
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.05);
        let mut mon = ObstacleMonitor::default();
        let mut gap: f64 = 0.2;
        for _ in 0..100 {
            let seen = (gap >= 0.14).then_some(gap);
            let flag = mon.update(seen, s.base_m_s() * TS, 0.1, &cfg, TS);
            let st = s
                .step(&SpeedInput { obstacle_range_m: flag, ..input(0.2, 0.2, 10.0) }, &cfg, TS)
                .unwrap();
            gap -= st.base_m_s * TS;
        }
        assert!(mon.is_set() && s.base_m_s() == 0.0, "restarted: V {}", s.base_m_s());
        assert!(gap > 0.0, "gap {gap}");
    }

    #[test]
    fn invalid_input_is_rejected_without_change() {
        let cfg = SpeedConfig::default();
        let mut s = SpeedState::new(0.2);
        assert!(s.step(&input(f64::NAN, 0.0, 1.0), &cfg, TS).is_err());
        assert!(s.step(&input(-0.1, 0.0, 1.0), &cfg, TS).is_err());
        assert!(s.step(&input(0.2, 0.0, 1.0), &cfg, 0.0).is_err());
        assert_eq!(s.base_m_s(), 0.2);
    }
}
