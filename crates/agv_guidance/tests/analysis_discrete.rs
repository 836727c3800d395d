//! The sampled loop of thesis §7.7: z-transforms eqs. 7.46, 7.51, 7.53, the
//! w-plane critical gain as a double z-plane pole, and the effect of the
//! sampling interval (§7.7.4, §7.7.5).

use agv_guidance::analysis::discrete::to_w_plane;
use agv_guidance::analysis::{BasicLoop, DiscreteLoop, LimitedLoop, Poly, Rational};
use approx::assert_abs_diff_eq;

fn zero_and_poles(g: &Rational) -> (f64, Vec<f64>, f64) {
    // gain · (z − zero) / Π (z − pole), for a first-order numerator.
    let lead = g.num.coeff(1);
    let zero = -g.num.coeff(0) / lead;
    let mut poles: Vec<f64> = g.den.roots().unwrap().iter().map(|p| p.re).collect();
    poles.sort_by(|a, b| b.total_cmp(a));
    (lead / g.den.coeff(g.den.degree()), poles, zero)
}

#[test]
fn eq_7_46_unlimited_zoh_model() {
    // G(z) = 0.00079 (z + 0.974) / ((z − 1)(z − 0.923)), k_p = 4, k_pd = 1.
    let g = DiscreteLoop::new(4.0, 0.2, None, 0.1).unwrap().plant_z();
    let (_, poles, zero) = zero_and_poles(&g);
    assert!((zero - -0.974).abs() < 0.0005, "{zero}");
    assert!((poles[0] - 1.0).abs() < 1e-12 && (poles[1] - 0.923).abs() < 0.0005);
}

/// Our gain of eq. 7.46: `K/a² · (aT − 1 + e^(−aT))` with `K = 0.16`,
/// `a = 0.8`, `T = 0.1`, i.e. `0.25 · (e^(−0.08) − 0.92)`.
const EQ_7_46_GAIN: f64 = 7.7909e-4;

#[test]
fn eq_7_46_gain() {
    // Thesis 0.00079; unexplained. The ZOH closed form gives 7.791e-4,
    // which rounds to 0.00078: the printed value is 1.1e-5 (1.4 %) higher.
    // The same closed form reproduces eq. 7.46's zero (−0.974) and pole
    // (0.923) above and all of eq. 7.53 (1.873e-3, −0.9355, 0.819), so the
    // printed gain looks like a slip in the thesis rather than another
    // discretisation.
    let g = DiscreteLoop::new(4.0, 0.2, None, 0.1).unwrap().plant_z();
    let (gain, _, _) = zero_and_poles(&g);
    let printed = 0.00079;
    assert!(
        (gain - EQ_7_46_GAIN).abs() <= 0.00005e-4,
        "eq. 7.46 gain: got {gain:.5e}, expected our {EQ_7_46_GAIN:e} ± 5e-9; the thesis prints \
         {printed} ({:+.2e} from ours), unexplained: the same closed form reproduces 7.46's \
         zero and pole and all of eq. 7.53",
        printed - EQ_7_46_GAIN
    );
}

#[test]
fn eq_7_53_zoh_model_k_p_10() {
    // G(z) = 1.873e-3 (z + 0.9355) / ((z − 1)(z − 0.819)).
    let g = DiscreteLoop::new(10.0, 0.2, None, 0.1).unwrap().plant_z();
    let (gain, poles, zero) = zero_and_poles(&g);
    assert!((gain - 1.873e-3).abs() < 0.0005e-3, "{gain}");
    assert!((zero - -0.9355).abs() < 0.00005, "{zero}");
    assert!((poles[1] - 0.819).abs() < 0.0005);
}

#[test]
fn eq_7_51_limit_block_is_the_recursive_filter_7_41() {
    // k_l z / (z − (1 − k_l)) has the impulse response k_l (1 − k_l)^i, the
    // response of κ_i = (1 − k_l) κ_{i−1} + k_l κ_dem,i to a unit pulse.
    let k_l = 0.2;
    let g = DiscreteLoop::limit_block_z(k_l);
    let mut kappa = 0.0;
    for i in 0..10 {
        let input = if i == 0 { 1.0 } else { 0.0 };
        kappa = (1.0 - k_l) * kappa + k_l * input;
        // z-domain series coefficient i of k_l / (1 − (1 − k_l) z⁻¹).
        assert_abs_diff_eq!(kappa, k_l * (1.0 - k_l).powi(i), epsilon = 1e-15);
    }
    assert_abs_diff_eq!(g.eval(1.0), 1.0, epsilon = 1e-15); // unit DC gain
}

#[test]
fn eq_7_54_gain_is_7_53_times_k_l() {
    let d = DiscreteLoop::new(10.0, 0.2, Some(0.1), 0.1).unwrap();
    let g = d.open_loop_z();
    let lead = g.num.coeff(g.num.degree()) / g.den.coeff(g.den.degree());
    assert!((lead - 1.873e-4).abs() < 0.0005e-4, "{lead}");
    assert_eq!(g.den.degree(), 3);
}

#[test]
fn zoh_model_tends_to_the_s_plane_as_t_s_shrinks() {
    // Critical w-plane gain → s-plane gain (1.0) and pole → −0.4.
    let fine = DiscreteLoop::new(4.0, 0.2, None, 0.001).unwrap().critical_w().unwrap();
    assert!((fine.gain - 1.0).abs() < 1e-3, "{}", fine.gain);
    assert!((fine.double_pole - -0.4).abs() < 1e-3);
}

#[test]
fn w_plane_critical_gain_gives_a_double_real_z_pole() {
    for (k_l, k_p) in [(None, 4.0), (Some(0.1), 4.0), (Some(0.2), 4.0), (Some(0.1), 10.0)] {
        for t_s in [0.1, 0.2] {
            let d = DiscreteLoop::new(k_p, 0.2, k_l, t_s).unwrap();
            let c = d.critical_w().unwrap();
            let z_double = (1.0 + c.double_pole * t_s / 2.0) / (1.0 - c.double_pole * t_s / 2.0);
            let char_z = d.open_loop_z().characteristic(c.gain);
            // Double root: the polynomial and its derivative vanish there.
            assert!(char_z.eval(z_double).abs() < 1e-12, "{k_l:?} {k_p} {t_s}");
            assert!(char_z.derivative().eval(z_double).abs() < 1e-7, "{k_l:?} {k_p} {t_s}");
        }
    }
}

#[test]
fn bilinear_transform_round_trips_a_point() {
    let g = DiscreteLoop::new(4.0, 0.2, Some(0.2), 0.1).unwrap().open_loop_z();
    let gw = to_w_plane(&g, 0.1);
    for w in [-3.0, -0.5, 0.7] {
        let z = (1.0 + w * 0.05) / (1.0 - w * 0.05);
        assert_abs_diff_eq!(gw.eval(w), g.eval(z), epsilon = 1e-12 * g.eval(z).abs().max(1.0));
    }
}

#[test]
fn s_plane_gain_sampled_at_100ms_behaves_like_the_continuous_loop() {
    // §7.7.5 (1): at T_s = 100 ms the continuous model is a good
    // approximation: sampled rise time within 2 samples of 11.86 s, no
    // overshoot of note.
    let d = DiscreteLoop::new(4.0, 0.2, None, 0.1).unwrap();
    let s = d.step(1.0).unwrap();
    let continuous = BasicLoop::new(4.0, 1.0, 0.2).unwrap().rise_time_95_s().unwrap();
    assert!((s.rise_time_95_s - continuous).abs() <= 0.2, "{}", s.rise_time_95_s);
    assert!(s.overshoot.fraction < 0.001);
    let lim = LimitedLoop::new(4.0, 0.823, 0.2, 0.2, 0.1).unwrap().step().unwrap();
    let dl = DiscreteLoop::new(4.0, 0.2, Some(0.2), 0.1).unwrap().step(0.823).unwrap();
    assert!((dl.rise_time_95_s - lim.rise_time_95_s).abs() <= 0.3);
    assert!(dl.overshoot.fraction < 0.001);
}

#[test]
fn doubling_t_s_barely_changes_the_unlimited_loop() {
    // §7.7.5 (2): unlimited, T_s = 200 ms: almost identical to 100 ms.
    let at = |t_s| DiscreteLoop::new(4.0, 0.2, None, t_s).unwrap().step(1.0).unwrap();
    let (a, b) = (at(0.1), at(0.2));
    assert!((a.rise_time_95_s - b.rise_time_95_s).abs() <= 0.2);
    assert!(b.overshoot.fraction < 0.001);
}

#[test]
fn the_limited_loop_is_more_sensitive_to_t_s() {
    // §7.7.4: the rate-limited loop overshoots as T_s grows past 0.2 s and
    // its critical gain must be recomputed from the w-plane.
    let os = |t_s| {
        DiscreteLoop::new(10.0, 0.2, Some(0.1), t_s)
            .unwrap()
            .step(0.962)
            .unwrap()
            .overshoot
            .fraction
    };
    let unlimited =
        |t_s| DiscreteLoop::new(4.0, 0.2, None, t_s).unwrap().step(1.0).unwrap().overshoot.fraction;
    assert!(os(0.1) < 0.001);
    assert!(os(0.2) > 0.01);
    assert!(os(0.5) > 0.1, "large overshoot at 0.5 s: {}", os(0.5));
    assert!(unlimited(0.5) < 0.01);
    // Critical gain drops a lot for the limited loop, little without.
    let w =
        |k_l, k_p, t_s| DiscreteLoop::new(k_p, 0.2, k_l, t_s).unwrap().critical_w().unwrap().gain;
    assert!(w(None, 4.0, 0.2) / w(None, 4.0, 0.1) > 0.97);
    assert!(w(Some(0.1), 10.0, 0.2) / w(Some(0.1), 10.0, 0.1) < 0.7);
}

#[test]
fn poly_helpers_agree_with_hand_values() {
    let p = Poly::from_real_roots(&[1.0, -2.0, 0.5]);
    let mut r: Vec<f64> = p.roots().unwrap().iter().map(|c| c.re).collect();
    r.sort_by(|a, b| a.total_cmp(b));
    for (a, b) in r.iter().zip([-2.0, 0.5, 1.0]) {
        assert_abs_diff_eq!(*a, b, epsilon = 1e-10);
    }
    assert!(DiscreteLoop::new(4.0, 0.2, Some(1.5), 0.1).is_err());
    assert!(DiscreteLoop::new(4.0, 0.2, None, 0.0).is_err());
    assert!(DiscreteLoop::new(f64::NAN, 0.2, None, 0.1).is_err());
}

#[test]
fn absurd_sampling_or_gains_are_errors_not_hangs() {
    let d = DiscreteLoop::new(4.0, 0.2, None, 1e-9).unwrap();
    assert!(d.step(1.0).is_err());
    let fast = BasicLoop::new(1e9, 1e9, 0.2).unwrap();
    let sim = agv_guidance::analysis::response::continuous_step(&fast.open_loop(), 1.0);
    assert!(sim.is_err());
}
