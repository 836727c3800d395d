//! The claim of §4.4.3: "given that the distance travelled by each drive
//! wheel is within the proposed error bands, and the wheelbase is exact,
//! the true position lies within the generated bands".
//!
//! * `BandRule::Sound` satisfies it: property test over random paths.
//! * `BandRule::Thesis` (the §4.4.2 heuristic) does not: minimal
//!   counterexamples below each assert the violation and measure it.

use std::f64::consts::TAU;

use agv_guidance::bands::ErrorBands;
use agv_guidance::odometry::{advance_by_distances, sinc};
use agv_types::Pose;
use agv_types::config::{BandConfig, BandRule, Geometry};
use proptest::prelude::*;

fn cfg(rule: BandRule) -> BandConfig {
    BandConfig { rule, ..BandConfig::default() }
}

/// One interval: measured counts and the true factor on each wheel.
type Step = (i32, i32, f64, f64);

/// Run estimate, bands and truth over `steps`; return the bands and the
/// truth after each step.
fn run(rule: BandRule, start: ErrorBands, truth: Pose, steps: &[Step]) -> Vec<(ErrorBands, Pose)> {
    let g = Geometry::default();
    let c = cfg(rule);
    let (mut eb, mut truth) = (start, truth);
    steps
        .iter()
        .map(|&(n1, n2, f1, f2)| {
            let (d1, d2) = (g.metres_per_count * f64::from(n1), g.metres_per_count * f64::from(n2));
            eb.expand(n1, n2, &g, &c).unwrap();
            truth = advance_by_distances(truth, f1 * d1, f2 * d2, g.wheelbase_m).unwrap();
            (eb, truth)
        })
        .collect()
}

fn zero_bands(p: Pose) -> ErrorBands {
    ErrorBands::new(p).unwrap()
}

fn step_strategy() -> impl Strategy<Value = (i32, i32)> {
    prop_oneof![
        (-14..=14i32).prop_map(|n| (n, n)), // straight, fwd or reverse
        (-14..=14i32, 1..=4i32).prop_map(|(n, k)| (n + k, n - k)), // right turn
        (-14..=14i32, 1..=4i32).prop_map(|(n, k)| (n - k, n + k)), // left turn
        (1..=10i32).prop_map(|n| (n, -n)),  // spin
        (-20..=20i32, -20..=20i32),         // anything, incl. one wheel back
    ]
}

fn factor() -> impl Strategy<Value = f64> {
    let c = BandConfig::default();
    prop_oneof![Just(c.alpha), Just(c.beta), c.beta..=c.alpha]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// §4.4.3 holds for the Sound rule: truth ∈ bands after every interval,
    /// from zero-width bands or from a correction's bands with the truth
    /// anywhere inside them.
    #[test]
    fn sound_bands_contain_the_truth(
        x in -20.0..20.0f64, y in -20.0..20.0f64, h in 0.0..TAU,
        half in (0.0..0.05f64, 0.0..0.05f64, 0.0..0.05f64),
        at in (-1.0..=1.0f64, -1.0..=1.0f64, -1.0..=1.0f64),
        counts in prop::collection::vec((step_strategy(), factor(), factor()), 1..100),
    ) {
        let pose = Pose::new(x, y, h);
        let mut start = zero_bands(pose);
        start.reset_around(pose, half.0, half.1, half.2).unwrap();
        let truth = Pose::new(x + at.0 * half.0, y + at.1 * half.1, (h + at.2 * half.2).rem_euclid(TAU));
        let steps: Vec<Step> = counts.iter().map(|&((n1, n2), f1, f2)| (n1, n2, f1, f2)).collect();
        for (i, (eb, t)) in run(BandRule::Sound, start, truth, &steps).into_iter().enumerate() {
            prop_assert!(eb.contains(t), "step {}: truth {:?} outside {:?}", i, t, eb.bands());
        }
    }
}

const A: f64 = 1.01;
const B: f64 = 0.99;

/// Break 1 (start-of-interval heading, curvature error ignored): one
/// straight interval from zero-width bands, truth (αΔd₁, βΔd₂) turns right
/// inside the interval and leaves the Y band, which has not grown at all
/// (the heading band was zero at the start). Forward and reverse alike.
#[test]
fn thesis_breaks_on_the_first_straight_interval() {
    let g = Geometry::default();
    for n in [8, -8] {
        let start = Pose::new(0.0, 0.0, 0.0);
        let (eb, t) = run(BandRule::Thesis, zero_bands(start), start, &[(n, n, A, B)])[0];
        let b = eb.bands();
        assert_eq!((b.y_lo_m, b.y_hi_m), (0.0, 0.0), "Thesis Y band does not grow on interval 1");
        // Analytic truth: chord L = d̄ sinc(Δθ/2) at heading Δθ/2.
        let d = g.metres_per_count * f64::from(n);
        let dtheta = (A - B) * d / g.wheelbase_m;
        let expected_y = 0.5 * (A + B) * d * sinc(dtheta / 2.0) * (dtheta / 2.0).sin();
        assert!((t.y_m - expected_y).abs() < 1e-15);
        assert!(!eb.contains(t) && t.y_m.abs() > 3.5e-5, "escape {} m", t.y_m);
        let (sound, _) = run(BandRule::Sound, zero_bands(start), start, &[(n, n, A, B)])[0];
        assert!(sound.contains(t));
    }
}

/// Break 1 is not an artefact of zero-width bands: after a correction
/// (±1 cm, ±1°) a truth on the band's corner (Y high, heading high) leaves
/// on the first straight interval.
#[test]
fn thesis_breaks_from_a_correction_band_too() {
    let pose = Pose::new(1.0, 2.0, 0.0);
    let mut start = zero_bands(pose);
    start.reset_around(pose, 0.01, 0.01, 1f64.to_radians()).unwrap();
    let corner = Pose::new(1.0, 2.01, 1f64.to_radians());
    let (eb, t) = run(BandRule::Thesis, start, corner, &[(8, 8, A, B)])[0];
    assert!(t.y_m > eb.bands().y_hi_m, "truth y {} vs band {}", t.y_m, eb.bands().y_hi_m);
    let (sound, _) = run(BandRule::Sound, start, corner, &[(8, 8, A, B)])[0];
    assert!(sound.contains(t));
}

/// Break 1 persists: along a 5 m straight (100 intervals of 8 counts) a
/// truth with (α, β) every interval stays outside the Thesis Y band for
/// the whole run. Its heading rides the band's upper edge (c per interval)
/// and its chord is half an interval ahead of the heading the bound uses,
/// gaining ≈ c·d/2 per interval, while its mean distance d̄ is (α−1)d̄
/// short of the bound's: escape(n) ≈ c d (n/2 − (α−1) n²/2), peaking at
/// n = 1/(2(α−1)) = 50 intervals with c d / (8(α−1)) ≈ 0.88 mm.
#[test]
fn thesis_escape_persists_along_a_straight() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let out = run(BandRule::Thesis, zero_bands(start), start, &[(8, 8, A, B); 100]);
    let escape: Vec<f64> = out.iter().map(|(eb, t)| t.y_m - eb.bands().y_hi_m).collect();
    assert!(escape.iter().all(|&e| e > 0.0), "{escape:?}");
    let (peak_at, peak) = escape
        .iter()
        .copied()
        .enumerate()
        .fold((0, 0.0), |m, (i, e)| if e > m.1 { (i, e) } else { m });
    let g = Geometry::default();
    let d = 8.0 * g.metres_per_count;
    let c = (A - B) * d / g.wheelbase_m;
    let n_peak = 1.0 / (2.0 * (A - 1.0));
    let predicted = c * d / (8.0 * (A - 1.0));
    assert!(((peak_at + 1) as f64 - n_peak).abs() <= 2.0, "peak at interval {}", peak_at + 1);
    assert!(
        (peak / predicted - 1.0).abs() < 0.05,
        "peak escape {peak} m vs predicted {predicted} m"
    );
    let sound = run(BandRule::Sound, zero_bands(start), start, &[(8, 8, A, B); 100]);
    assert!(sound.iter().all(|(eb, t)| eb.contains(*t)));
}

/// Break 2 (curvature error ignored for X, Y): a measured right turn; the
/// truth (αΔd₁, βΔd₂) turns tighter than any (α, α) / (β, β) path.
#[test]
fn thesis_breaks_on_a_turn_with_mixed_factors() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let (eb, t) = run(BandRule::Thesis, zero_bands(start), start, &[(9, 7, A, B)])[0];
    assert!(t.y_m > eb.bands().y_hi_m, "truth y {} vs band {}", t.y_m, eb.bands().y_hi_m);
}

/// Break 3 (α, β on both wheels together): turning on the spot the
/// measured mean distance is zero, so (αΔd₁, αΔd₂) and (βΔd₁, βΔd₂) both
/// leave X, Y where they are; the truth (α, β) moves by (α−β)·d/2.
#[test]
fn thesis_breaks_turning_on_the_spot() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let (eb, t) = run(BandRule::Thesis, zero_bands(start), start, &[(8, -8, A, B)])[0];
    let b = eb.bands();
    assert_eq!((b.width_x_m(), b.width_y_m()), (0.0, 0.0));
    let moved = t.x_m.hypot(t.y_m);
    let g = Geometry::default();
    assert!(
        !eb.contains(t) && (moved / ((A - B) * 8.0 * g.metres_per_count / 2.0) - 1.0).abs() < 1e-3,
        "moved {moved} m"
    );
}

/// Break 4 (heading chosen at the start of the interval): the X upper
/// bound uses the start heading closest to 0, but a truth starting at
/// −Δθ/2 inside the heading band has its chord exactly along +X and gains
/// more X than the bound.
#[test]
fn thesis_breaks_in_x_through_the_chord_heading() {
    let g = Geometry::default();
    let pose = Pose::new(0.0, 0.0, 0.0);
    let mut start = zero_bands(pose);
    start.reset_around(pose, 0.01, 0.01, 1f64.to_radians()).unwrap();
    let half_turn = 0.5 * A * 2.0 * g.metres_per_count / g.wheelbase_m;
    let truth = Pose::new(0.01, 0.0, TAU - half_turn);
    let (eb, t) = run(BandRule::Thesis, start, truth, &[(9, 7, A, A)])[0];
    assert!(t.x_m > eb.bands().x_hi_m, "truth x {} vs band {}", t.x_m, eb.bands().x_hi_m);
    let (sound, _) = run(BandRule::Sound, start, truth, &[(9, 7, A, A)])[0];
    assert!(sound.contains(t));
}

/// The Sound bands are not much wider than the Thesis ones on an ordinary
/// run: 5 m straight from zero width.
#[test]
fn sound_bands_stay_close_to_thesis_width_on_a_straight() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let th = run(BandRule::Thesis, zero_bands(start), start, &[(8, 8, A, A); 100]);
    let so = run(BandRule::Sound, zero_bands(start), start, &[(8, 8, A, A); 100]);
    let (bt, bs) = (th[99].0.bands(), so[99].0.bands());
    let (rx, ry) = (bs.width_x_m() / bt.width_x_m(), bs.width_y_m() / bt.width_y_m());
    assert!(
        (1.0..1.01).contains(&rx) && (1.0..1.05).contains(&ry),
        "ratios X {rx}, Y {ry}; thesis {bt:?} sound {bs:?}"
    );
}
