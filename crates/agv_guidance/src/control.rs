//! The steering controller (thesis §6.14, §6.15, §7.1–§7.6).
//!
//! Per control interval, from the local position `(y, θ')`:
//!
//! ```text
//! θ'_r  = −k_pd·(y − y_lw)                     (7.1)
//! κ_lp  =  k_p·(θ'_r − θ')                     (7.2, 7.33)
//! κ_dem =  κ_lp + κ_seg                        (7.40; κ_seg only if enabled)
//! κ     =  limit(κ_dem, κ_{i−1})               (6.15, 7.39 or none)
//! ```
//!
//! * **Linear limiter, two forms.** `Linear` is eq. 7.39 as printed, on the
//!   whole κ_dem. The thesis' analysis of it (eqs. 7.43, 7.54) and so tables 7.1
//!   and 7.2 put the block in series with the open loop eq. 7.36, outside the
//!   θ' loop; that is `LinearDemandHeading`, the same recursive filter
//!   (eq. 7.41) on θ'_r before §7.2. With k_p = 4, k_pd = 0.823, k_l = 0.2 at
//!   0.2 m/s the first gives t_r ≈ 15.2 s, the second 14.0 s (table 7.1:
//!   13.99, figure 7.15a: "approximately 14 s"); see
//!   `tests/chapter7_control.rs`.
//!
//! * **Sign of κ_seg.** eq. 7.32 prints `κ = κ_lp − κ_seg`, but with
//!   `θ̇' = Vκ − Vκ_seg` (eq. 7.23) the segment curvature must be *added* to
//!   the applied curvature to cancel; eq. 7.32's κ is the state `κ − κ_seg` of
//!   eq. 7.34. We follow eq. 7.40: `κ_dem = κ_lp + κ_seg`.
//! * **Gains.** Fixed, or velocity dependent: `k_p = c/V`, `k_pd = ρ·k_p`,
//!   with `V` held at `min_speed_m_s` below it (eqs. 7.37, 7.38, §7.5). eq. 7.37 is
//!   printed `k_p = 5/4V`, but the text (k_p = 4 at 0.2 m/s, 8 at 0.1 m/s)
//!   fixes it as `4/(5V) = 0.8/V`, the default.
//! * **Reverse.** With `V < 0` the characteristic equation 7.13 is stable
//!   only if both gains are negated; the thesis multiplies them by `d_n`
//!   (§7.2). The gains reported are these signed gains.
//! * **Abort** (§6.14) when `|y − y_lw| > abort_y_m` or `|θ'| >
//!   abort_heading_rad` (1 m, 45°): the distance *error* is checked, as the
//!   wall-follow `y` is the distance to the board.
//!
//! Invariant: the state (`κ_{i−1}`, the base speed of the previous
//! interval) is finite; a non-finite input returns an error and leaves it
//! unchanged.

use agv_types::Direction;
use agv_types::config::{ControlConfig, CurvatureLimiter, GainSchedule};
use agv_types::state::Curvatures;

/// One interval's controller input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// Local perpendicular distance `y` (m, + right).
    pub y_m: f64,
    /// Local heading θ' (rad).
    pub heading_rad: f64,
    /// Demand offset `y_lw` of the followed line from the local frame's
    /// x axis (§7.1; the 20 cm step of §7.3.1, the board separation in WF).
    pub y_offset_m: f64,
    /// κ_seg of the current segment.
    pub segment_curvature_per_m: f64,
    /// Base speed magnitude `|V|` after ramping (§6.13), ≥ 0.
    pub speed_m_s: f64,
    pub direction: Direction,
}

pub use agv_types::state::AbortRule;

/// One interval's controller output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    pub curvature: Curvatures,
    /// Signed gains in force (`d_n·k`).
    pub k_p: f64,
    pub k_pd: f64,
    /// Demand local heading θ'_r (§7.1; after the filter of
    /// `LinearDemandHeading`).
    pub demand_heading_rad: f64,
    /// Set when the abort rule fires; the curvatures are still computed.
    pub abort: Option<AbortRule>,
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error("controller input is not finite or speed is negative")]
    InvalidInput,
}

/// Wheel-speed units for the `MaxDeltaWheelSpeed` limiter (§6.15, eq. 6.10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringScale {
    /// W_b (m).
    pub wheelbase_m: f64,
    /// Motor steps per metre of wheel travel (see `wheels::steps_per_metre`).
    pub steps_per_metre: f64,
}

/// Gains `(k_p, k_pd)` of the schedule at base speed `|V|` (unsigned).
pub fn scheduled_gains(schedule: &GainSchedule, speed_m_s: f64) -> (f64, f64) {
    match *schedule {
        GainSchedule::Fixed { k_p, k_pd } => (k_p, k_pd),
        GainSchedule::VelocityDependent { k_p_times_speed, k_pd_ratio, min_speed_m_s } => {
            // eqs. 7.37, 7.38; held below min_speed (§7.5).
            let k_p = k_p_times_speed / speed_m_s.max(min_speed_m_s);
            (k_p, k_pd_ratio * k_p)
        }
    }
}

/// The controller with its memory of the previously applied curvature.
#[derive(Debug, Clone, PartialEq)]
pub struct Controller {
    config: ControlConfig,
    scale: SteeringScale,
    /// κ_{i−1} of eq. 7.39.
    previous_applied_per_m: f64,
    /// Filtered θ'_r of the previous interval (`LinearDemandHeading`).
    previous_demand_heading_rad: f64,
}

impl Controller {
    pub fn new(config: ControlConfig, scale: SteeringScale) -> Self {
        Self { config, scale, previous_applied_per_m: 0.0, previous_demand_heading_rad: 0.0 }
    }

    pub fn config(&self) -> &ControlConfig {
        &self.config
    }

    /// κ applied in the previous interval (κ_{i−1} of eq. 7.39).
    pub fn previous_applied_per_m(&self) -> f64 {
        self.previous_applied_per_m
    }

    /// Forget the limiter memory (κ_{i−1} = 0, filtered θ'_r = 0), e.g.
    /// after a stop.
    pub fn reset(&mut self) {
        self.previous_applied_per_m = 0.0;
        self.previous_demand_heading_rad = 0.0;
    }

    /// One control interval.
    pub fn step(&mut self, input: &ControlInput) -> Result<ControlOutput, ControlError> {
        let ok = [
            input.y_m,
            input.heading_rad,
            input.y_offset_m,
            input.segment_curvature_per_m,
            input.speed_m_s,
        ]
        .iter()
        .all(|v| v.is_finite())
            && input.speed_m_s >= 0.0;
        if !ok {
            return Err(ControlError::InvalidInput);
        }
        let d_n = input.direction.sign();
        let (k_p, k_pd) = scheduled_gains(&self.config.gains, input.speed_m_s);
        let (k_p, k_pd) = (d_n * k_p, d_n * k_pd);
        let error_m = input.y_m - input.y_offset_m;
        let mut demand_heading_rad = -k_pd * error_m; // eq. 7.1
        if let CurvatureLimiter::LinearDemandHeading { k_l } = self.config.limiter {
            let prev = self.previous_demand_heading_rad;
            demand_heading_rad = prev + k_l * (demand_heading_rad - prev); // eq. 7.41 on θ'_r
        }
        let local_position_per_m = k_p * (demand_heading_rad - input.heading_rad); // eq. 7.2
        let segment_per_m =
            if self.config.use_segment_curvature { input.segment_curvature_per_m } else { 0.0 };
        let demand_per_m = local_position_per_m + segment_per_m; // eq. 7.40
        let applied_per_m = self.limit(demand_per_m, input.speed_m_s);
        if !applied_per_m.is_finite() {
            return Err(ControlError::InvalidInput);
        }
        self.previous_applied_per_m = applied_per_m;
        self.previous_demand_heading_rad = demand_heading_rad;

        let abort = if error_m.abs() > self.config.abort_y_m {
            Some(AbortRule::DistanceError { error_m })
        } else if input.heading_rad.abs() > self.config.abort_heading_rad {
            Some(AbortRule::HeadingError { heading_rad: input.heading_rad })
        } else {
            None
        };
        Ok(ControlOutput {
            curvature: Curvatures {
                segment_per_m: input.segment_curvature_per_m,
                local_position_per_m,
                demand_per_m,
                applied_per_m,
            },
            k_p,
            k_pd,
            demand_heading_rad,
            abort,
        })
    }

    /// Curvature-rate limiting (§6.15, §7.6).
    fn limit(&self, demand_per_m: f64, speed_m_s: f64) -> f64 {
        let prev = self.previous_applied_per_m;
        match self.config.limiter {
            CurvatureLimiter::None | CurvatureLimiter::LinearDemandHeading { .. } => demand_per_m,
            CurvatureLimiter::MaxDeltaCurvature { max_delta_per_m } => {
                prev + (demand_per_m - prev).clamp(-max_delta_per_m, max_delta_per_m)
            }
            CurvatureLimiter::MaxDeltaWheelSpeed { max_delta_steps_per_s } => {
                // V_rel = V·W_b·κ/2 (eq. 6.10) in steps/s, both terms at the
                // current base speed: Δκ ≤ 2·ΔV_rel,max / (V·W_b·steps/m).
                let per_curvature =
                    speed_m_s * self.scale.wheelbase_m * self.scale.steps_per_metre / 2.0;
                if per_curvature > 0.0 {
                    let max_delta_per_m = max_delta_steps_per_s / per_curvature;
                    prev + (demand_per_m - prev).clamp(-max_delta_per_m, max_delta_per_m)
                } else {
                    // At standstill the wheels do not differ: no limit.
                    demand_per_m
                }
            }
            CurvatureLimiter::Linear { k_l } => prev + k_l * (demand_per_m - prev), // eq. 7.39
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCALE: SteeringScale = SteeringScale { wheelbase_m: 0.7236, steps_per_metre: 1630.0 };

    fn input(y: f64, th: f64) -> ControlInput {
        ControlInput {
            y_m: y,
            heading_rad: th,
            y_offset_m: 0.0,
            segment_curvature_per_m: 0.0,
            speed_m_s: 0.2,
            direction: Direction::Forward,
        }
    }

    fn controller(gains: GainSchedule, limiter: CurvatureLimiter, use_seg: bool) -> Controller {
        let config = ControlConfig {
            gains,
            limiter,
            use_segment_curvature: use_seg,
            ..ControlConfig::default()
        };
        Controller::new(config, SCALE)
    }

    #[test]
    fn default_schedule_is_0_8_over_v_held_below_0_1() {
        // The final design's ratio k_pd/k_p = 0.823/4 (§7.6).
        let s = ControlConfig::default().gains;
        for (v, k_p) in [(0.2, 4.0), (0.1, 8.0), (0.4, 2.0), (0.05, 8.0), (0.0, 8.0)] {
            let (kp, kpd) = scheduled_gains(&s, v);
            assert!((kp - k_p).abs() < 1e-12 && (kpd - k_p * 0.823 / 4.0).abs() < 1e-12, "{v}");
        }
    }

    #[test]
    fn control_law_7_1_7_2_and_7_3() {
        let mut c =
            controller(GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 }, CurvatureLimiter::None, true);
        let o = c.step(&input(0.1, 0.05)).unwrap();
        assert!((o.demand_heading_rad + 0.1).abs() < 1e-12);
        // eq. 7.3: κ = −k_p k_pd y − k_p θ'.
        assert!((o.curvature.applied_per_m - (-0.4 - 0.2)).abs() < 1e-12);
        // Left of the path and parallel: turn right (positive κ).
        assert!(c.step(&input(-0.1, 0.0)).unwrap().curvature.applied_per_m > 0.0);
    }

    #[test]
    fn segment_curvature_is_added_when_enabled() {
        let gains = GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 };
        let on_track = ControlInput { segment_curvature_per_m: 1.0 / 0.9, ..input(0.0, 0.0) };
        let mut on = controller(gains, CurvatureLimiter::None, true);
        let o = on.step(&on_track).unwrap();
        assert!((o.curvature.applied_per_m - 1.0 / 0.9).abs() < 1e-12);
        let mut off = controller(gains, CurvatureLimiter::None, false);
        let o = off.step(&on_track).unwrap();
        assert_eq!(o.curvature.applied_per_m, 0.0);
        assert!((o.curvature.segment_per_m - 1.0 / 0.9).abs() < 1e-12);
    }

    #[test]
    fn limiters_bound_the_change() {
        let gains = GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 };
        // Demand κ = 0.8 from rest.
        let step = input(-0.2, 0.0);
        let mut c = controller(gains, CurvatureLimiter::Linear { k_l: 0.2 }, true);
        let k1 = c.step(&step).unwrap().curvature.applied_per_m;
        let k2 = c.step(&step).unwrap().curvature.applied_per_m;
        assert!((k1 - 0.16).abs() < 1e-12 && (k2 - (0.16 + 0.2 * (0.8 - 0.16))).abs() < 1e-12);
        let mut c =
            controller(gains, CurvatureLimiter::MaxDeltaCurvature { max_delta_per_m: 0.05 }, true);
        assert!((c.step(&step).unwrap().curvature.applied_per_m - 0.05).abs() < 1e-12);
        assert!((c.step(&step).unwrap().curvature.applied_per_m - 0.10).abs() < 1e-12);
        let mut c = controller(
            gains,
            CurvatureLimiter::MaxDeltaWheelSpeed { max_delta_steps_per_s: 10.0 },
            true,
        );
        let k = c.step(&step).unwrap().curvature.applied_per_m;
        // ΔV_rel = V·W_b·Δκ/2 in steps/s is exactly the limit.
        assert!((0.2 * SCALE.wheelbase_m * k / 2.0 * SCALE.steps_per_metre - 10.0).abs() < 1e-9);
        // At standstill there is nothing to limit.
        let mut c = controller(
            gains,
            CurvatureLimiter::MaxDeltaWheelSpeed { max_delta_steps_per_s: 10.0 },
            true,
        );
        let o = c.step(&ControlInput { speed_m_s: 0.0, ..step }).unwrap();
        assert!((o.curvature.applied_per_m - 0.8).abs() < 1e-12);
    }

    #[test]
    fn reset_forgets_the_limiter_memory() {
        let gains = GainSchedule::Fixed { k_p: 4.0, k_pd: 1.0 };
        let mut c = controller(gains, CurvatureLimiter::Linear { k_l: 0.5 }, true);
        c.step(&input(-0.2, 0.0)).unwrap();
        assert!(c.previous_applied_per_m() > 0.0);
        c.reset();
        assert_eq!(c.previous_applied_per_m(), 0.0);
        let o = c.step(&input(0.0, 0.0)).unwrap();
        assert_eq!(o.curvature.applied_per_m, 0.0);
    }

    #[test]
    fn reverse_negates_the_gains() {
        let mut c = controller(ControlConfig::default().gains, CurvatureLimiter::None, true);
        let o = c.step(&ControlInput { direction: Direction::Reverse, ..input(0.1, 0.0) }).unwrap();
        assert!((o.k_p + 4.0).abs() < 1e-12 && (o.k_pd + 0.823).abs() < 1e-12, "{o:?}");
        // Right of the path while backing: point the nose right (θ'_r > 0).
        assert!(o.demand_heading_rad > 0.0);
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let mut c = controller(ControlConfig::default().gains, CurvatureLimiter::None, true);
        for bad in [
            input(f64::NAN, 0.0),
            input(0.0, f64::INFINITY),
            ControlInput { segment_curvature_per_m: f64::NAN, ..input(0.0, 0.0) },
            ControlInput { speed_m_s: f64::NAN, ..input(0.0, 0.0) },
        ] {
            assert_eq!(c.step(&bad), Err(ControlError::InvalidInput));
        }
    }
}
