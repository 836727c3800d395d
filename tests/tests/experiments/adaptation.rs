//! Issue 11, on line: the core estimates the diameter ratio E_d from its
//! own corrections (`adaptation.enabled`, `agv_guidance::guidance::adapt`)
//! and tracks a tyre change (the simulator's `[odometry.diameter_step]`).

use crate::support::{prepare_text, run_prepared};

/// A 24 m run beside one long board, the left wheel 0.4 % small (true
/// E_d = 1/0.996), its diameter 0.5 % larger from 60 s on (true E_d =
/// 1/(0.996 × 1.005)); corrections on, the core starting from E_d = 1.
const SCENARIO: &str = r#"
seed = 11
duration_s = 135.0
corrections = true
queue = ["LF,F,0.2,0.0,24.0,0.0", "ST,0"]

[initial_pose]
x_m = 0.0
y_m = 0.0
heading_rad = 0.0

[[boards]]
name = "long"
start_x_m = -0.5
start_y_m = -0.85
heading_deg = 0.0
length_m = 25.0

[odometry]
left_diameter_scale = 0.996
right_diameter_scale = 1.0

[odometry.diameter_step]
at_s = 60.0
wheel = "left"
scale = 1.005

[vehicle.adaptation]
enabled = true
"#;

#[test]
fn the_diameter_ratio_is_learnt_on_line_and_a_tyre_change_is_tracked() {
    let prepared = prepare_text(SCENARIO, "adaptation.toml", std::path::Path::new(".")).unwrap();
    let run = run_prepared(&prepared);
    let at = |t_s: f64| {
        let f = run.frames.iter().rev().find(|f| f.t_s <= t_s).unwrap();
        f.output.state.adaptation.expect("adaptation state in every step")
    };
    let (before, after) = (1.0 / 0.996, 1.0 / (0.996 * 1.005));
    let (a, b) = (at(59.9), run.frames.last().unwrap().output.state.adaptation.unwrap());
    eprintln!(
        "E_d at 60 s {:.5} ± {:.5} (true {before:.5}); at the end {:.5} ± {:.5} (true {after:.5}); {} updates; E_b {:.5} ± {:.5}",
        a.diameter_ratio,
        a.diameter_ratio_sigma,
        b.diameter_ratio,
        b.diameter_ratio_sigma,
        b.fixes,
        b.wheelbase_scale,
        b.wheelbase_scale_sigma
    );
    assert!(run.summary.terminal, "the run did not finish");
    // Learnt from E_d = 1 to the truth, within 3 σ and a tenth of the error.
    assert!((a.diameter_ratio - before).abs() < (3.0 * a.diameter_ratio_sigma).max(4e-4), "{a:?}");
    // Tracked the 0.5 % change.
    assert!((b.diameter_ratio - after).abs() < (3.0 * b.diameter_ratio_sigma).max(8e-4), "{b:?}");
    // No turns: E_b is barely observable (only through E_d's own heading
    // drift, correlated with E_d): it stays within its σ of the prior,
    // which shrank little.
    assert!((b.wheelbase_scale - 1.0).abs() < 2.0 * b.wheelbase_scale_sigma, "{b:?}");
    assert!(b.wheelbase_scale_sigma > 0.8 * 0.005, "{b:?}");
    // Determinism: the same scenario gives the same estimates.
    let again = run_prepared(&prepared);
    assert_eq!(again.frames.last().unwrap().output.state.adaptation, Some(b));
}
