//! Every row of thesis tables 7.1 and 7.2, transcribed exactly, checked to
//! the printed precision (half a unit of the last printed digit).
//!
//! Three printed values do not reproduce to their precision. Their tests
//! assert *our* computed value with a stated tolerance (so they still catch
//! regressions) and name the printed value and why it differs, in a
//! [`Differs`] next to the row and in the failure message.

use agv_guidance::analysis::{DiscreteLoop, stall_step_m};

const V: f64 = 0.2;
const T_S: f64 = 0.1;
/// Table 7.1 assumes `k_p V = 0.8`.
const K_P: f64 = 0.8 / V;
/// Stall curvature change of table 7.1 (0.8 m⁻¹ per control interval).
const STALL_KAPPA: f64 = 0.8;

// Our values where the printed ones differ (each row says why).

/// Table 7.1, k_l = 0.1: rise time with the printed k_pd = 0.656 (s).
const T71_K_L_0_1_RISE_S: f64 = 17.039;
/// Table 7.1, no limiter: the root of eq. 7.19 (s).
const T71_UNLIMITED_RISE_S: f64 = 11.8597;
/// Table 7.2, k_l = 0.2, k_p = 4: the w-plane breakaway gain.
const T72_K_L_0_2_W_GAIN: f64 = 0.8298;

// Table 7.1 (*CC* predictions for curvature rate limited system) and Table 7.2
// (a comparison of s-plane and w-plane analyses, V = 0.2 m/s) as printed,
// transcribed once in `agv_guidance::analysis::design` (which `agvtool
// analyze --tables` prints beside our values).
use agv_guidance::analysis::design::{
    TABLE_7_1, TABLE_7_2, s_plane_critical_k_pd, table_rise_time_s,
};

fn within(got: f64, printed: f64, half_unit: f64, what: &str) {
    assert!(
        (got - printed).abs() <= half_unit + 1e-12,
        "{what}: got {got:.5}, thesis prints {printed}"
    );
}

/// A printed value we do not reproduce to its printed precision: what we
/// compute instead, to what tolerance, and why the thesis differs.
#[derive(Debug, Clone, Copy)]
struct Differs {
    /// Our computed value.
    ours: f64,
    /// Tolerance on `ours`.
    tolerance: f64,
    /// Why the printed value differs from ours.
    why: &'static str,
}

impl Differs {
    fn check(&self, got: f64, printed: f64, what: &str) {
        assert!(
            (got - self.ours).abs() <= self.tolerance,
            "{what}: got {got:.5}, expected our {} ± {}; the thesis prints {printed} \
             ({:+.4} from ours) because {}",
            self.ours,
            self.tolerance,
            printed - self.ours,
            self.why
        );
    }
}

/// `within` the printed precision, or, for a row that [`Differs`], our value.
fn check_row(got: f64, printed: f64, half_unit: f64, what: &str, differs: Option<Differs>) {
    match differs {
        None => within(got, printed, half_unit, what),
        Some(d) => d.check(got, printed, what),
    }
}

/// s-plane critical `k_pd`: eq. 7.15 without a limiter, the breakaway of
/// eq. 7.43 with one.
fn s_plane_k_pd(k_p: f64, k_l: Option<f64>) -> f64 {
    s_plane_critical_k_pd(k_p, k_l).unwrap()
}

/// Rise time with the row's printed gain.
fn rise_time(k_p: f64, k_pd: f64, k_l: Option<f64>) -> f64 {
    table_rise_time_s(k_p, k_pd, k_l).unwrap()
}

macro_rules! table_7_1_row {
    ($row:literal, $gain:ident, $rise:ident, $stall:ident) => {
        table_7_1_row!($row, $gain, $rise, $stall, None);
    };
    ($row:literal, $gain:ident, $rise:ident, $stall:ident, $rise_differs:expr) => {
        #[test]
        fn $gain() {
            let (k_l, k_pd, _, _) = TABLE_7_1[$row];
            within(s_plane_k_pd(K_P, k_l), k_pd, 0.0005, "table 7.1 k_pd");
        }
        #[test]
        fn $rise() {
            let (k_l, k_pd, t_r, _) = TABLE_7_1[$row];
            let differs: Option<Differs> = $rise_differs;
            check_row(rise_time(K_P, k_pd, k_l), t_r, 0.005, "table 7.1 t_r", differs);
        }
        #[test]
        fn $stall() {
            let (k_l, _, _, step) = TABLE_7_1[$row];
            let k_pd = s_plane_k_pd(K_P, k_l);
            let got = stall_step_m(STALL_KAPPA, K_P, k_pd, k_l.unwrap_or(1.0)).unwrap();
            within(got, step, 0.0005, "table 7.1 stall step");
        }
    };
}

table_7_1_row!(
    0,
    t71_k_l_0_1_gain,
    t71_k_l_0_1_rise,
    t71_k_l_0_1_stall,
    // Thesis 17.05 s; unexplained. The continuous model of eq. 7.43 with the
    // printed k_pd = 0.656 rises in 17.039 s (17.024 s with the unrounded
    // breakaway gain 0.65642), 0.011 s (0.06 %) below CC's figure, twice the
    // half unit of its last digit; the other five rows reproduce to 0.005 s
    // with the same code.
    Some(Differs {
        ours: T71_K_L_0_1_RISE_S,
        tolerance: 0.0005,
        why: "unexplained (CC's figure; our model of eq. 7.43 reproduces the other five rows to 0.005 s)",
    })
);
table_7_1_row!(1, t71_k_l_0_2_gain, t71_k_l_0_2_rise, t71_k_l_0_2_stall);
table_7_1_row!(2, t71_k_l_0_5_gain, t71_k_l_0_5_rise, t71_k_l_0_5_stall);
table_7_1_row!(3, t71_k_l_0_8_gain, t71_k_l_0_8_rise, t71_k_l_0_8_stall);
table_7_1_row!(4, t71_k_l_1_0_gain, t71_k_l_1_0_rise, t71_k_l_1_0_stall);
table_7_1_row!(
    5,
    t71_unlimited_gain,
    t71_unlimited_rise,
    t71_unlimited_stall,
    // Thesis 11.90 s: rounding in the thesis. The exact root of eq. 7.19,
    // (1 + 0.4 t_r) e^(−0.4 t_r) = 0.05, is 11.860 s; §7.3.1 states it as
    // "t_r = 11.9 s" and the table prints that to two decimals, 0.040 s
    // above the root (11.860 rounds to 11.9).
    Some(Differs {
        ours: T71_UNLIMITED_RISE_S,
        tolerance: 0.0005,
        why: "the thesis rounds the root 11.860 s of eq. 7.19 to 11.9 s (§7.3.1) and prints it as 11.90",
    })
);

#[test]
fn text_of_7_6_k_p_10_k_l_0_1() {
    // §7.6: k_p = 10, k_l = 0.1: k_pd = 0.962, t_r = 11.73 s, 0.832 m
    // (the latter from the rounded gain 0.962).
    let k_pd = s_plane_k_pd(10.0, Some(0.1));
    within(k_pd, 0.962, 0.0005, "k_pd");
    within(rise_time(10.0, 0.962, Some(0.1)), 11.73, 0.005, "t_r");
    within(stall_step_m(0.8, 10.0, 0.962, 0.1).unwrap(), 0.832, 0.0005, "step");
}

#[test]
fn text_of_7_6_ratio_4_93() {
    // §7.6: k_l = 0.2 needs k_pd = 0.81, so k_p/k_pd goes from 4 to 4.93.
    let k_pd = s_plane_k_pd(4.0, Some(0.2));
    within(k_pd, 0.81, 0.005, "k_pd");
    within(4.0 / k_pd, 4.93, 0.005, "ratio");
}

macro_rules! table_7_2_row {
    ($row:literal, $s:ident, $w:ident) => {
        table_7_2_row!($row, $s, $w, None);
    };
    ($row:literal, $s:ident, $w:ident, $w_differs:expr) => {
        #[test]
        fn $s() {
            let (k_l, k_p, s_gain, _) = TABLE_7_2[$row];
            within(s_plane_k_pd(k_p, k_l), s_gain, 0.0005, "table 7.2 s-plane");
        }
        #[test]
        fn $w() {
            let (k_l, k_p, _, w_gain) = TABLE_7_2[$row];
            let got = DiscreteLoop::new(k_p, V, k_l, T_S).unwrap().critical_w().unwrap().gain;
            let differs: Option<Differs> = $w_differs;
            check_row(got, w_gain, 0.0005, "table 7.2 w-plane", differs);
        }
    };
}

table_7_2_row!(0, t72_unlimited_s, t72_unlimited_w);
table_7_2_row!(1, t72_k_l_0_1_s, t72_k_l_0_1_w);
table_7_2_row!(
    2,
    t72_k_l_0_2_s,
    t72_k_l_0_2_w,
    // Thesis 0.823 (the gain then run on the rig, §7.6, figure 7.15);
    // unexplained. The exact ZOH model of eq. 7.46 in series with eq. 7.51
    // gives a w-plane breakaway gain of 0.8298, 0.0068 (0.8 %) above the
    // printed value. With eq. 7.46's printed, rounded coefficients it is
    // 0.8204, 0.0026 below, but those would also move the rows k_l = 0.1
    // and unlimited off (0.663 and 0.969), which the exact model
    // reproduces, like the row k_p = 10, to 0.0005.
    Some(Differs {
        ours: T72_K_L_0_2_W_GAIN,
        tolerance: 0.0005,
        why: "unexplained (it lies between the exact ZOH model's 0.8298 and the 0.8204 of \
              eq. 7.46's rounded coefficients; the exact model reproduces the other three rows)",
    })
);
table_7_2_row!(3, t72_k_p_10_s, t72_k_p_10_w);
