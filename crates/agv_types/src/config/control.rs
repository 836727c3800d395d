//! Steering controller settings (thesis §6.14, §6.15, §7.1–§7.6).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{Issues, Validate};

/// How the gains k_p and k_pd are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum GainSchedule {
    /// Fixed gains (§7.3, §7.4 experiments).
    Fixed { k_p: f64, k_pd: f64 },
    /// Velocity dependent (§7.5, eqs. 7.37–7.38): k_p = c / V, k_pd = ρ·k_p,
    /// held at their values at `min_speed_m_s` below it. The thesis: c =
    /// 0.8 m/s (eq. 7.37 is printed "5/4V", but k_p = 4 at 0.2 m/s and 8 at
    /// 0.1 m/s make it 4/(5V)), ρ = 1/4 (eq. 7.38, critical damping without a
    /// limiter), min speed 0.1 m/s. With the linear limiter k_l = 0.2 the
    /// critical ratio is 0.823/4 = 0.2058 (table 7.2, w-plane).
    VelocityDependent { k_p_times_speed: f64, k_pd_ratio: f64, min_speed_m_s: f64 },
}

/// Curvature-rate limiting mode (§6.15, §7.6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "mode", rename_all = "snake_case", deny_unknown_fields)]
pub enum CurvatureLimiter {
    None,
    /// Non-linear (§6.15, first method): `V_rel = V·W_b·κ/2` (eq. 6.10), one
    /// wheel's speed relative to the base speed, changes by at most
    /// `max_delta_steps_per_s` per interval (thesis: typically 10 steps/s).
    MaxDeltaWheelSpeed {
        max_delta_steps_per_s: f64,
    },
    /// Non-linear (§7.6): curvature changes by at most `max_delta_per_m` per
    /// interval (figure 7.12: 0.009 m⁻¹; 0.8 m⁻¹ is "set high").
    MaxDeltaCurvature {
        max_delta_per_m: f64,
    },
    /// Linear, equation 7.39 as printed: κ_i = κ_{i−1} + k_l (κ_dem − κ_{i−1})
    /// on the whole demand curvature (thesis k_l = 0.2).
    Linear {
        k_l: f64,
    },
    /// Linear, as the thesis *analyses* it (eqs. 7.43, 7.54, tables 7.1, 7.2):
    /// the first-order block in series with the open loop G(s) of eq. 7.36,
    /// i.e. outside the θ' loop. Coded as the same recursive filter (eq. 7.41)
    /// on the demand heading θ'_r of §7.1. Tables 7.1/7.2 and the 14 s of
    /// figure 7.15a are reproduced by this form, not by `Linear`.
    LinearDemandHeading {
        k_l: f64,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    pub gains: GainSchedule,
    pub limiter: CurvatureLimiter,
    /// Feed the segment curvature κ_seg forward (§7.4, eq. 7.40); off
    /// reproduces the steady curve offset of eq. 7.31.
    pub use_segment_curvature: bool,
    /// Abort when the distance error |y − y_lw| exceeds this (§6.14: 1 m).
    pub abort_y_m: f64,
    /// Abort when |θ'| exceeds this (§6.14: 45°).
    pub abort_heading_rad: f64,
}

/// The thesis' final design (§7.6, figure 7.15): k_p = 4 and k_pd = 0.823
/// at 0.2 m/s, i.e. k_pd / k_p = 0.823 / 4, with the linear limiter k_l = 0.2
/// (the gain "suggested by the discrete analysis", Table 7.2; the
/// continuous analysis gives 0.812, Table 7.1).
pub const FINAL_DESIGN_K_PD_RATIO: f64 = 0.823 / 4.0;

/// The final design's linear limiter constant (§7.6: k_l = 0.2).
pub const FINAL_DESIGN_K_L: f64 = 0.2;

/// The default is what the rig ran (§7.6): velocity-dependent gains
/// (eqs. 7.37, 7.38) with the final design's ratio, and the linear limiter
/// applied as the rig's software applies eq. 7.39, on the curvature demand
/// ([`CurvatureLimiter::Linear`]). Which figure each limiter form
/// reproduces (tested in `agv_guidance`'s chapter7_control): `Linear` gives
/// the 20 cm step of figure 7.15 a 95 % rise time near 15 s, not the
/// ≈ 14 s of figure 7.15a and Table 7.1 (the thesis' analysis places the
/// block outside the θ' loop); [`CurvatureLimiter::LinearDemandHeading`]
/// reproduces Table 7.1 and the 14 s; [`CurvatureLimiter::None`] with
/// k_pd / k_p = 1/4 is §7.5's unlimited critically damped loop (11.9 s).
impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            gains: GainSchedule::VelocityDependent {
                k_p_times_speed: 0.8,
                k_pd_ratio: FINAL_DESIGN_K_PD_RATIO,
                min_speed_m_s: 0.1,
            },
            limiter: CurvatureLimiter::Linear { k_l: FINAL_DESIGN_K_L },
            use_segment_curvature: true,
            abort_y_m: 1.0,
            abort_heading_rad: 45f64.to_radians(),
        }
    }
}

impl Validate for ControlConfig {
    fn validate(&self, i: &mut Issues) {
        i.section("gains", |i| match self.gains {
            GainSchedule::Fixed { k_p, k_pd } => {
                i.positive("k_p", k_p);
                i.positive("k_pd", k_pd);
            }
            GainSchedule::VelocityDependent { k_p_times_speed, k_pd_ratio, min_speed_m_s } => {
                i.positive("k_p_times_speed", k_p_times_speed);
                i.positive("k_pd_ratio", k_pd_ratio);
                i.positive("min_speed_m_s", min_speed_m_s);
            }
        });
        i.section("limiter", |i| match self.limiter {
            CurvatureLimiter::None => {}
            CurvatureLimiter::MaxDeltaWheelSpeed { max_delta_steps_per_s } => {
                i.positive("max_delta_steps_per_s", max_delta_steps_per_s)
            }
            CurvatureLimiter::MaxDeltaCurvature { max_delta_per_m } => {
                i.positive("max_delta_per_m", max_delta_per_m)
            }
            CurvatureLimiter::Linear { k_l } | CurvatureLimiter::LinearDemandHeading { k_l } => {
                i.in_range("k_l", k_l, 1e-6, 1.0)
            }
        });
        i.positive("abort_y_m", self.abort_y_m);
        i.in_range("abort_heading_rad", self.abort_heading_rad, 1e-3, std::f64::consts::PI);
    }
}
