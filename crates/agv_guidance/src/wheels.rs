//! Wheel speeds from base speed and curvature, and their stepper
//! quantisation (thesis §5.8, §6.15, §6.16, equations 5.31–5.43, 6.8–6.9).
//!
//! * `V₁ = V(1 + W_b κ/2)` (left), `V₂ = V(1 − W_b κ/2)` (right), eqs. 6.8/6.9.
//!   With §5.1/§5.4 (left counts minus right counts turn θ up), a faster left
//!   wheel is a right turn, i.e. positive κ: consistent.
//! * `V` is signed (`d_n·|V|`): in reverse both wheels run backwards. A
//!   wheel whose speed comes out negative in forward travel (or positive
//!   in reverse) is a *tight turn* (§6.16): that wheel runs against the
//!   travel direction.
//! * Steps per metre = steps/rev × (wheel teeth / motor teeth) / (π
//!   d_wheel) with d_wheel from k_dr (§5.3): the 7:36 reduction means the
//!   wheel turns 7/36 of a motor revolution. (With it, one divisor count
//!   on each wheel at 0.2 m/s is κ = 0.00226 m⁻¹, the thesis' 0.00227 of
//!   §7.3.2.) Each wheel has its own steps per metre when the configured
//!   diameters differ (`Geometry::diameter_ratio`, Borenstein & Feng
//!   1996), and `W_b` is the effective wheelbase `W_b·E_b`; at the
//!   defaults both are the nominal values bit for bit.
//! * The timer divisor is `n = round(f/|v|)` with `v = f/n` (eq. 5.32, f =
//!   400 kHz); a speed below `f/max_divisor` is zero. The divisor is at
//!   least 1.
//! * Maximum speed: if a wheel would exceed `max_speed_m_s`, both wheel
//!   demands are scaled by the same factor (curvature kept, base speed
//!   reduced) and `saturated` is set. The thesis only limits base speed
//!   (§6.7); the scaling rule is our choice.

use agv_types::WheelOutput;
use agv_types::config::{DriveConfig, Geometry};

/// Motor steps per metre of wheel travel of the nominal (mean) wheel.
pub fn steps_per_metre(geometry: &Geometry, drive: &DriveConfig) -> f64 {
    steps_per_metre_of(geometry.wheel_diameter_m(), drive)
}

fn steps_per_metre_of(wheel_diameter_m: f64, drive: &DriveConfig) -> f64 {
    let motor_revs_per_wheel_rev =
        f64::from(drive.gear_wheel_teeth) / f64::from(drive.gear_motor_teeth);
    f64::from(drive.steps_per_rev) * motor_revs_per_wheel_rev
        / (std::f64::consts::PI * wheel_diameter_m)
}

/// Motor steps per metre of each wheel's travel, from its calibrated
/// diameter (both [`steps_per_metre`] when `diameter_ratio` is 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelStepsPerMetre {
    pub left: f64,
    pub right: f64,
}

pub fn wheel_steps_per_metre(geometry: &Geometry, drive: &DriveConfig) -> WheelStepsPerMetre {
    WheelStepsPerMetre {
        left: steps_per_metre_of(geometry.left_wheel_diameter_m(), drive),
        right: steps_per_metre_of(geometry.right_wheel_diameter_m(), drive),
    }
}

/// One wheel after quantisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelCommand {
    /// Latched divisor `n`; `None` when the wheel is stopped.
    pub divisor: Option<u32>,
    /// Realised signed step rate (steps/s).
    pub steps_per_s: f64,
    /// Realised signed wheel speed (m/s).
    pub speed_m_s: f64,
    /// The wheel runs against the direction of travel (§6.16).
    pub tight_turn: bool,
}

/// Both wheels of one interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSpeeds {
    /// Realised step rates, as commanded to the drives.
    pub output: WheelOutput,
    pub left: WheelCommand,
    pub right: WheelCommand,
    /// Demanded (unquantised, after max-speed scaling) wheel speeds (m/s).
    pub left_demand_m_s: f64,
    pub right_demand_m_s: f64,
    /// A wheel demand exceeded the maximum speed and both were scaled.
    pub saturated: bool,
}

impl WheelSpeeds {
    /// Base speed `(V₁ + V₂)/2` realised by the quantised wheels (eq. 5.41).
    pub fn realised_speed_m_s(&self) -> f64 {
        0.5 * (self.left.speed_m_s + self.right.speed_m_s)
    }

    /// Curvature `(V₁ − V₂)/(W_b V)` realised by the quantised wheels
    /// (eq. 5.42); `None` at zero base speed.
    pub fn realised_curvature_per_m(&self, wheelbase_m: f64) -> Option<f64> {
        let v = self.realised_speed_m_s();
        (v != 0.0).then(|| (self.left.speed_m_s - self.right.speed_m_s) / (wheelbase_m * v))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum WheelError {
    #[error("speed or curvature is not finite")]
    NonFinite,
}

fn quantise(
    speed_m_s: f64,
    travel_sign: f64,
    steps_per_m: f64,
    drive: &DriveConfig,
) -> WheelCommand {
    let demand_steps = (speed_m_s * steps_per_m).abs();
    let tight_turn = speed_m_s * travel_sign < 0.0;
    let min_steps = drive.step_clock_hz / f64::from(drive.max_divisor);
    if demand_steps < min_steps || demand_steps == 0.0 {
        return WheelCommand { divisor: None, steps_per_s: 0.0, speed_m_s: 0.0, tight_turn };
    }
    // Bounded by max_divisor above and 1 below, so the cast is exact.
    let n = (drive.step_clock_hz / demand_steps).round().clamp(1.0, f64::from(drive.max_divisor));
    let divisor = n as u32;
    let steps = (drive.step_clock_hz / n).copysign(speed_m_s);
    WheelCommand {
        divisor: Some(divisor),
        steps_per_s: steps,
        speed_m_s: steps / steps_per_m,
        tight_turn,
    }
}

/// Wheel speed outputs for signed base speed `speed_m_s` (= d_n·|V|) and
/// curvature `curvature_per_m` (eqs. 6.8, 6.9, §6.16, eq. 5.32).
pub fn wheel_outputs(
    speed_m_s: f64,
    curvature_per_m: f64,
    geometry: &Geometry,
    drive: &DriveConfig,
) -> Result<WheelSpeeds, WheelError> {
    if !speed_m_s.is_finite() || !curvature_per_m.is_finite() {
        return Err(WheelError::NonFinite);
    }
    let half = geometry.effective_wheelbase_m() * curvature_per_m / 2.0;
    let mut left = speed_m_s * (1.0 + half);
    let mut right = speed_m_s * (1.0 - half);
    let fastest = left.abs().max(right.abs());
    let saturated = fastest > drive.max_speed_m_s;
    if saturated {
        let scale = drive.max_speed_m_s / fastest;
        left *= scale;
        right *= scale;
    }
    let spm = wheel_steps_per_metre(geometry, drive);
    let travel_sign = if speed_m_s < 0.0 { -1.0 } else { 1.0 };
    let l = quantise(left, travel_sign, spm.left, drive);
    let r = quantise(right, travel_sign, spm.right, drive);
    Ok(WheelSpeeds {
        output: WheelOutput { left_steps_per_s: l.steps_per_s, right_steps_per_s: r.steps_per_s },
        left: l,
        right: r,
        left_demand_m_s: left,
        right_demand_m_s: right,
        saturated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn quantisation_is_the_nearest_divisor(v in -0.5..0.5f64, k in -3.0..3.0f64) {
            let (g, d) = cfg();
            let w = wheel_outputs(v, k, &g, &d).unwrap();
            let spm = steps_per_metre(&g, &d);
            for (demand, cmd) in [(w.left_demand_m_s, w.left), (w.right_demand_m_s, w.right)] {
                let steps = demand * spm;
                match cmd.divisor {
                    Some(n) => {
                        let n = f64::from(n);
                        prop_assert!((d.step_clock_hz / steps.abs() - n).abs() <= 0.5 + 1e-9);
                        prop_assert!(cmd.steps_per_s * steps > 0.0);
                        prop_assert!((cmd.speed_m_s * spm - cmd.steps_per_s).abs() < 1e-9);
                    }
                    None => prop_assert!(steps.abs() < d.step_clock_hz / f64::from(d.max_divisor)),
                }
            }
            prop_assert!(w.left_demand_m_s.abs() <= d.max_speed_m_s + 1e-12);
            prop_assert!(w.right_demand_m_s.abs() <= d.max_speed_m_s + 1e-12);
        }
    }

    fn cfg() -> (Geometry, DriveConfig) {
        (Geometry::default(), DriveConfig::default())
    }

    #[test]
    fn steps_per_metre_from_gearing() {
        let (g, d) = cfg();
        // 200 · 36/7 steps per wheel revolution over a 0.631 m circumference.
        let expected = 200.0 * 36.0 / 7.0 / 0.631;
        assert!((steps_per_metre(&g, &d) - expected).abs() < 1e-9);
    }

    #[test]
    fn straight_line_is_quantised_to_a_divisor() {
        let (g, d) = cfg();
        let w = wheel_outputs(0.2, 0.0, &g, &d).unwrap();
        let n = w.left.divisor.unwrap();
        assert_eq!(Some(n), w.right.divisor);
        assert!((w.output.left_steps_per_s - 400_000.0 / f64::from(n)).abs() < 1e-9);
        // Within one divisor count of the demand.
        let demand = 0.2 * steps_per_metre(&g, &d);
        assert!((400_000.0 / demand - f64::from(n)).abs() <= 0.5);
    }

    #[test]
    fn right_turn_has_faster_left_wheel() {
        let (g, d) = cfg();
        let w = wheel_outputs(0.2, 0.5, &g, &d).unwrap();
        assert!(w.left.speed_m_s > w.right.speed_m_s);
        let k = w.realised_curvature_per_m(g.wheelbase_m).unwrap();
        assert!((k - 0.5).abs() < 0.01, "{k}");
    }

    #[test]
    fn tight_turn_reverses_the_inner_wheel() {
        let (g, d) = cfg();
        // r = 0.2 m < W_b/2: right wheel must run backwards.
        let w = wheel_outputs(0.1, 5.0, &g, &d).unwrap();
        assert!(w.right.tight_turn && !w.left.tight_turn);
        assert!(w.output.right_steps_per_s < 0.0 && w.output.left_steps_per_s > 0.0);
        // In reverse both run backwards, the inner one forwards if tight.
        let w = wheel_outputs(-0.1, 1.0, &g, &d).unwrap();
        assert!(w.output.left_steps_per_s < 0.0 && w.output.right_steps_per_s < 0.0);
        assert!(!w.left.tight_turn && !w.right.tight_turn);
        let w = wheel_outputs(-0.1, -5.0, &g, &d).unwrap();
        assert!(w.left.tight_turn && w.output.left_steps_per_s > 0.0);
    }

    #[test]
    fn saturation_keeps_curvature() {
        let (g, d) = cfg();
        let w = wheel_outputs(0.5, 1.0, &g, &d).unwrap();
        assert!(w.saturated);
        assert!((w.left_demand_m_s - 0.5).abs() < 1e-12);
        let k = (w.left_demand_m_s - w.right_demand_m_s)
            / (g.wheelbase_m * 0.5 * (w.left_demand_m_s + w.right_demand_m_s));
        assert!((k - 1.0).abs() < 1e-12);
    }

    #[test]
    fn zero_and_tiny_speeds_stop_the_wheels() {
        let (g, d) = cfg();
        let w = wheel_outputs(0.0, 0.3, &g, &d).unwrap();
        assert_eq!(w.left.divisor, None);
        assert_eq!(w.output, WheelOutput::default());
        let w = wheel_outputs(1e-4, 0.0, &g, &d).unwrap();
        assert_eq!(w.left.divisor, None);
        assert!(wheel_outputs(f64::NAN, 0.0, &g, &d).is_err());
        assert!(wheel_outputs(0.1, f64::INFINITY, &g, &d).is_err());
    }

    #[test]
    fn smallest_curvature_at_0_2_m_s_matches_7_3_2() {
        // §7.3.2: "the smallest curvature that the AGV can actuate ... at a
        // base speed of 0.2 m/s is 0.00227 m⁻¹". Sweep small demands and
        // find the smallest non-zero realised curvature.
        let (g, d) = cfg();
        let mut smallest = f64::INFINITY;
        for i in 1..2000 {
            let k = f64::from(i) * 1e-5;
            let w = wheel_outputs(0.2, k, &g, &d).unwrap();
            let (nl, nr) = (w.left.divisor.unwrap(), w.right.divisor.unwrap());
            if nl != nr {
                let real = w.realised_curvature_per_m(g.wheelbase_m).unwrap();
                smallest = smallest.min(real.abs());
            }
        }
        // One divisor count on one wheel is half the thesis value; the
        // thesis' figure is one count on each wheel (symmetric demand).
        let symmetric = {
            let spm = steps_per_metre(&g, &d);
            let n = (400_000.0 / (0.2 * spm)).round();
            let dv = (400_000.0 / (n - 1.0) - 400_000.0 / n) / spm;
            2.0 * dv / (g.wheelbase_m * 0.2)
        };
        assert!((symmetric - 0.00227).abs() / 0.00227 < 0.01, "{symmetric}");
        assert!(smallest <= symmetric * 0.6, "{smallest}");
    }

    #[test]
    fn calibrated_wheels_realise_the_demanded_curvature() {
        // With E_d ≠ 1 each wheel's step rate is its own speed over its own
        // circumference; with E_b the curvature uses the effective
        // wheelbase. The realised ground speeds then give the demand.
        let d = DriveConfig::default();
        let g = Geometry { diameter_ratio: 1.01, wheelbase_scale: 1.02, ..Geometry::default() };
        let w = wheel_outputs(0.2, 0.5, &g, &d).unwrap();
        let spm = wheel_steps_per_metre(&g, &d);
        assert!((spm.left / spm.right - 1.01).abs() < 1e-12);
        let v1 = w.output.left_steps_per_s / spm.left;
        let v2 = w.output.right_steps_per_s / spm.right;
        let k = (v1 - v2) / (g.effective_wheelbase_m() * 0.5 * (v1 + v2));
        // Within the divisor quantisation (about 0.01 m⁻¹ at 0.2 m/s).
        assert!((k - 0.5).abs() < 0.02, "{k}");
        assert!((0.5 * (v1 + v2) - 0.2).abs() < 1e-3);
        // The defaults are the nominal steps per metre exactly.
        let g0 = Geometry::default();
        let spm0 = wheel_steps_per_metre(&g0, &d);
        assert_eq!(spm0.left, steps_per_metre(&g0, &d));
        assert_eq!(spm0.right, steps_per_metre(&g0, &d));
    }
}
