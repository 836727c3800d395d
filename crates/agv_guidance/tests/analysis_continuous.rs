//! The basic loop of thesis §7.2–§7.5 against the thesis' own numbers and
//! against an independent state-space simulation.

use agv_guidance::analysis::continuous::{critical_k_pd, steady_curve_curvature_per_m};
use agv_guidance::analysis::response::continuous_step;
use agv_guidance::analysis::{AnalysisError, BasicLoop, Damping, steady_curve_offset_m};
use approx::assert_abs_diff_eq;

fn basic(k_p: f64, k_pd: f64, v: f64) -> BasicLoop {
    BasicLoop::new(k_p, k_pd, v).unwrap()
}

#[test]
fn critical_loop_has_double_pole_minus_0_4() {
    // §7.3.1: k_p = 4, k_pd = 1, V = 0.2 m/s gives a double pole at −0.4.
    let l = basic(4.0, 1.0, 0.2);
    assert_eq!(l.damping(), Damping::Critical);
    for p in l.poles() {
        assert_abs_diff_eq!(p.re, -0.4, epsilon = 1e-12);
        assert_abs_diff_eq!(p.im, 0.0, epsilon = 1e-12);
    }
    assert_abs_diff_eq!(l.damping_factor(), 1.0, epsilon = 1e-12);
    assert_abs_diff_eq!(critical_k_pd(4.0), 1.0);
}

#[test]
fn rise_time_of_20cm_step_is_11_9s() {
    // eq. 7.19: (1 + 0.4 t_r) e^{−0.4 t_r} = 0.05 gives t_r = 11.9 s.
    let l = basic(4.0, 1.0, 0.2);
    let t_r = l.rise_time_95_s().unwrap();
    assert!((t_r - 11.9).abs() < 0.05, "t_r = {t_r}");
    // 20 cm step: within 1 cm (5 %) exactly at t_r.
    assert_abs_diff_eq!(l.distance_error_m(0.20, t_r).unwrap(), 0.01, epsilon = 1e-9);
    assert_abs_diff_eq!((1.0 + 0.4 * t_r) * (-0.4 * t_r).exp(), 0.05, epsilon = 1e-12);
}

#[test]
fn underdamped_overshoot_0_39_at_9_47s() {
    // eqs. 7.18–7.21: k_p = 1, k_pd = 3: ξ = 0.289, M_p = 0.39, t_p = 9.47 s.
    let l = basic(1.0, 3.0, 0.2);
    assert_eq!(l.damping(), Damping::Under);
    assert!((l.damping_factor() - 0.289).abs() < 0.0005);
    let o = l.peak_overshoot().unwrap();
    assert!((o.fraction - 0.39).abs() < 0.005, "M_p = {}", o.fraction);
    assert!((o.time_s - 9.47).abs() < 0.005, "t_p = {}", o.time_s);
    // The closed form agrees: the error is −M_p at t_p and extremal there.
    assert_abs_diff_eq!(l.remaining_fraction(o.time_s).unwrap(), -o.fraction, epsilon = 1e-12);
    let dt = 1e-4;
    assert!(l.remaining_fraction(o.time_s - dt).unwrap() > -o.fraction);
    assert!(l.remaining_fraction(o.time_s + dt).unwrap() > -o.fraction);
}

#[test]
fn closed_form_matches_state_space_simulation_in_all_three_cases() {
    // An independent check: the general simulator of S = D/(D + K N).
    for (k_p, k_pd) in [(4.0, 1.0), (1.0, 3.0), (8.0, 1.0)] {
        let l = basic(k_p, k_pd, 0.2);
        let sim = continuous_step(&l.open_loop(), 1.0).unwrap();
        let t_r = l.rise_time_95_s().unwrap();
        assert_abs_diff_eq!(sim.rise_time_95_s, t_r, epsilon = 1e-5);
        match l.peak_overshoot() {
            Ok(o) => {
                assert_abs_diff_eq!(sim.overshoot.fraction, o.fraction, epsilon = 1e-6);
                assert_abs_diff_eq!(sim.overshoot.time_s, o.time_s, epsilon = 2e-3);
            }
            Err(e) => {
                assert_eq!(e, AnalysisError::NoOvershoot);
                assert!(sim.overshoot.fraction < 1e-9);
            }
        }
    }
}

#[test]
fn closed_form_solves_the_state_equation() {
    // ÿ + k_pV ẏ + k_p k_pd V² y = 0 with y(0) = 1, ẏ(0) = 0 (eqs. 7.13, A4.13),
    // checked by finite differences.
    for (k_p, k_pd) in [(4.0, 1.0), (1.0, 3.0), (8.0, 1.0)] {
        let l = basic(k_p, k_pd, 0.2);
        let y = |t: f64| l.remaining_fraction(t).unwrap();
        let h = 1e-3;
        for t in [0.5, 3.0, 7.0, 15.0] {
            let d1 = (y(t + h) - y(t - h)) / (2.0 * h);
            let d2 = (y(t + h) - 2.0 * y(t) + y(t - h)) / (h * h);
            let v = 0.2;
            let residual = d2 + k_p * v * d1 + k_p * k_pd * v * v * y(t);
            assert!(residual.abs() < 1e-6, "{k_p},{k_pd} t={t}: {residual}");
        }
        assert_abs_diff_eq!(y(0.0), 1.0, epsilon = 1e-15);
        assert!(((y(h) - y(0.0)) / h).abs() < 1e-3);
    }
}

#[test]
fn damping_regimes_follow_7_15() {
    assert_eq!(basic(5.0, 1.0, 0.2).damping(), Damping::Over);
    assert_eq!(basic(3.0, 1.0, 0.2).damping(), Damping::Under);
    assert_eq!(basic(8.0, 2.0, 0.1).damping(), Damping::Critical);
}

#[test]
fn velocity_dependent_gains_keep_the_rise_time() {
    // §7.5: k_p ∝ 1/V and k_pd = k_p/4 fix the poles: (4, 1) at 0.2 m/s and
    // (8, 2) at 0.1 m/s have the same rise time.
    let fast = basic(4.0, 1.0, 0.2).rise_time_95_s().unwrap();
    let slow = basic(8.0, 2.0, 0.1).rise_time_95_s().unwrap();
    assert_abs_diff_eq!(fast, slow, epsilon = 1e-9);
}

#[test]
fn reverse_driving_needs_negative_gains() {
    // §7.2: with V < 0 the loop is stable only when k_p, k_pd < 0 (d_n).
    let rev = basic(-4.0, -1.0, -0.2);
    assert!(rev.is_stable());
    let fwd = basic(4.0, 1.0, 0.2);
    for (a, b) in rev.poles().iter().zip(fwd.poles()) {
        assert_abs_diff_eq!(a.re, b.re, epsilon = 1e-12);
    }
    assert_abs_diff_eq!(
        rev.rise_time_95_s().unwrap(),
        fwd.rise_time_95_s().unwrap(),
        epsilon = 1e-9
    );
    let wrong = basic(4.0, 1.0, -0.2);
    assert!(!wrong.is_stable());
    assert_eq!(wrong.rise_time_95_s(), Err(AnalysisError::Unstable));
}

#[test]
fn curve_offset_without_segment_curvature_7_31() {
    // §7.4: r_seg = 0.9 m: y_ss = −22.27 cm (4, 1) and −6.48 cm (8, 2);
    // κ_ss = 0.89 m⁻¹ for (4, 1) (eq. 7.28).
    let y1 = steady_curve_offset_m(0.9, 4.0, 1.0, 0.0).unwrap();
    assert!((y1 * 100.0 - -22.27).abs() < 0.005, "{y1}");
    let k1 = steady_curve_curvature_per_m(0.9, y1).unwrap();
    assert!((k1 - 0.89).abs() < 0.005, "{k1}");
    let y2 = steady_curve_offset_m(0.9, 8.0, 2.0, 0.0).unwrap();
    assert!((y2 * 100.0 - -6.48).abs() < 0.005, "{y2}");
    // The root satisfies eq. 7.29.
    assert_abs_diff_eq!(y1, 1.0 / (4.0 * (y1 - 0.9)), epsilon = 1e-12);
}

#[test]
fn curve_offset_is_zero_with_segment_curvature_input() {
    for r in [0.9, 2.0, -0.9] {
        let y = steady_curve_offset_m(r, 4.0, 1.0, 1.0 / r).unwrap();
        assert_abs_diff_eq!(y, 0.0, epsilon = 1e-12);
    }
}

#[test]
fn curve_offset_is_symmetric_for_left_turns() {
    let right = steady_curve_offset_m(0.9, 4.0, 1.0, 0.0).unwrap();
    let left = steady_curve_offset_m(-0.9, 4.0, 1.0, 0.0).unwrap();
    assert_abs_diff_eq!(left, -right, epsilon = 1e-12);
    assert!(right < 0.0, "a right turn runs wide, to the left (y < 0)");
}

#[test]
fn bad_input_is_an_error_not_a_nan() {
    assert!(BasicLoop::new(f64::NAN, 1.0, 0.2).is_err());
    assert!(BasicLoop::new(4.0, 0.0, 0.2).is_err());
    assert!(BasicLoop::new(4.0, 1.0, f64::INFINITY).is_err());
    assert!(basic(4.0, 1.0, 0.2).remaining_fraction(-1.0).is_err());
    assert!(basic(4.0, 1.0, 0.2).remaining_fraction(f64::NAN).is_err());
    assert!(steady_curve_offset_m(0.0, 4.0, 1.0, 0.0).is_err());
    assert!(steady_curve_offset_m(0.9, 4.0, f64::NAN, 0.0).is_err());
}

mod property {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn closed_form_rise_time_matches_simulation(
            k_p in 1.0f64..10.0,
            k_pd in 0.3f64..3.0,
            v in 0.05f64..0.5,
        ) {
            let l = BasicLoop::new(k_p, k_pd, v).unwrap();
            let sim = continuous_step(&l.open_loop(), 1.0).unwrap();
            let t_r = l.rise_time_95_s().unwrap();
            prop_assert!((sim.rise_time_95_s - t_r).abs() < 1e-5 * (1.0 + t_r));
        }
    }
}
