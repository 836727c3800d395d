//! Chapter 8.10: the vehicle with and without position corrections
//! (tables 8.1-8.3, figures 8.10, 8.11), checked on the simulator's
//! ground truth.

use agv_guidance::guidance::GuidanceEvent;
use agv_types::Pose;
use agv_types::state::Status;

use crate::support::{Run, angle_diff, prepare_text, run_file, run_prepared, scenario_path};

/// Final error (x, y, θ) of `pose` from the goal.
fn error(pose: Pose, goal: Pose) -> (f64, f64, f64) {
    (pose.x_m - goal.x_m, pose.y_m - goal.y_m, angle_diff(pose.heading_rad, goal.heading_rad))
}

fn show(name: &str, what: &str, e: (f64, f64, f64)) {
    eprintln!(
        "{name}: {what} error X {:+.2} cm, Y {:+.2} cm, θ {:+.2}°",
        e.0 * 100.0,
        e.1 * 100.0,
        e.2.to_degrees()
    );
}

/// True and estimated final errors of a finished run.
fn final_errors(name: &str, run: &Run, goal: Pose) -> ((f64, f64, f64), (f64, f64, f64)) {
    let last = run.last();
    assert!(run.summary.terminal, "{name} ran out of time");
    assert_eq!(last.output.state.status, Status::Finished, "{name} did not finish");
    let t = error(last.truth, goal);
    let e = error(last.output.state.pose, goal);
    show(name, "true", t);
    show(name, "estimated", e);
    (t, e)
}

const FIVE_METRES: Pose = Pose { x_m: 5.0, y_m: 0.0, heading_rad: 0.0 };

fn within_table_8_3(e: (f64, f64, f64)) -> bool {
    e.0.abs() < 0.015 && e.1.abs() < 0.015 && e.2.abs() < 1.5f64.to_radians()
}

fn corrected_five_metres() -> (f64, f64, f64) {
    let name = "section-8.10.1-corrected.toml";
    let run = run_file(name);
    let (t, _) = final_errors(name, &run, FIVE_METRES);
    let n = run.corrections();
    eprintln!("{name}: {n} corrections");
    assert!(n > 10, "corrections were not made continually: {n}");
    t
}

/// Table 8.3, the lateral and heading part: under 1.5 cm in Y (across
/// the path) and 1.5° in θ.
#[test]
fn corrected_five_metres_ends_within_table_8_3_across_the_path() {
    let t = corrected_five_metres();
    assert!(t.1.abs() < 0.015 && t.2.abs() < 1.5f64.to_radians(), "true final error {t:?}");
}

/// Table 8.3, along the path: under 1.5 cm in X (the notch corrections
/// of §8.7; what is left is the odometric drift after the last notch).
#[test]
fn corrected_five_metres_ends_within_table_8_3_along_the_path() {
    let t = corrected_five_metres();
    assert!(within_table_8_3(t), "true final error {t:?} outside 1.5 cm / 1.5°");
}

/// The uncorrected run on four floors ("four different paths in the
/// laboratory", table 8.1): the estimate ends within millimetres of the
/// goal while the true pose drifts by centimetres to decimetres.
#[test]
fn uncorrected_five_metres_drift_like_tables_8_1_8_2() {
    let name = "section-8.10.1-uncorrected.toml";
    let path = scenario_path(name);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("floor_seed = 1 "), "the preset line changed");
    let mut worst_lateral_m: f64 = 0.0;
    for floor in 1..=4 {
        let source = format!("{name} (floor {floor})");
        let text = text.replace("floor_seed = 1 ", &format!("floor_seed = {floor} "));
        let prepared = prepare_text(&text, &source, path.parent().unwrap()).unwrap();
        let run = run_prepared(&prepared);
        assert_eq!(run.corrections(), 0, "{source} corrected");
        let (t, e) = final_errors(&source, &run, FIVE_METRES);
        assert!(e.1.abs() < 0.01 && e.2.abs() < 1f64.to_radians(), "{source}: estimate {e:?}");
        let drift = t.0.hypot(t.1);
        println!(
            "{source}: true final error x {:+.4} m, y {:+.4} m, θ {:+.2}°, drift {drift:.4} m",
            t.0,
            t.1,
            t.2.to_degrees()
        );
        // Centimetres to decimetres: tables 8.1/8.2's final position
        // errors are 47 to 201 mm (√(X² + Y²)); accepted from two thirds
        // of the smallest to one and a half times the largest (the floors
        // are our guesses). Measured: 47,
        // 53, 69, 71 mm. Not reproduced: the thesis' paths veer both
        // ways (Y −20 … +6 cm), ours all to −Y (−4.0 … −6.6 cm), so the
        // guessed preset's systematic wheel error outweighs its floor,
        // where §8.10.1 concludes the floor "must form a large proportion".
        assert!((0.031..0.302).contains(&drift), "{source}: drift {drift:.3} m");
        worst_lateral_m = worst_lateral_m.max(t.1.abs());
    }
    assert!(worst_lateral_m > 0.03, "no run drifted laterally by centimetres");
}

/// §8.10.2, figures 8.10a-b: with every twentieth valid measurement used
/// (`correction.use_every = 20`), "the vehicle moved approximately 0.7m
/// before a position correction of 22cm occurred"; the corrections after it
/// are "consistently made in the same direction" (the floor of test 1
/// veers the vehicle left, tables 8.1/8.2) while it recovers its demand
/// path; it ends near the goal.
#[test]
fn large_initial_misalignment_is_recovered_8_10_2() {
    use agv_guidance::guidance::{CorrectionKind, CorrectionRefusal};
    let name = "section-8.10.2-misalignment.toml";
    let run = run_file(name);
    // Lateral corrections (not notch fixes): true X travelled, dy.
    let mut lateral = Vec::new();
    let mut decimated = 0usize;
    for f in &run.frames {
        for e in &f.output.events {
            match e {
                GuidanceEvent::Corrected { kind, dy_m, .. } if *kind != CorrectionKind::Full => {
                    lateral.push((f.truth.x_m, *dy_m))
                }
                GuidanceEvent::CorrectionRefused {
                    refusal: CorrectionRefusal::Decimated { every: 20 },
                } => decimated += 1,
                _ => {}
            }
        }
    }
    let (x_first, dy_first) = *lateral.first().expect("no correction");
    let later = &lateral[1..];
    // Left of the direction of travel is −Y (the board's side, §8.10.1).
    let left = later.iter().filter(|(_, dy)| *dy < 0.0).count();
    let later_cm: Vec<String> =
        later.iter().map(|(x, dy)| format!("{:+.1} cm at {x:.2} m", dy * 100.0)).collect();
    eprintln!("{name}: later corrections {}", later_cm.join(", "));
    eprintln!(
        "{name}: first correction {:+.1} cm after {x_first:.2} m; then {} corrections, {left} to \
         the left; {decimated} valid measurements decimated",
        dy_first * 100.0,
        later.len()
    );
    // One segment: 19 valid measurements skipped per one used, and fewer
    // than 20 after the last.
    let used = lateral.len();
    assert!((19 * used..19 * used + 20).contains(&decimated), "{decimated} for {used} used");
    // About 22 cm after about 0.7 m (the figure is read to a few cm and
    // tenths of a metre; the start pose is our guess, see the scenario).
    assert!((dy_first.abs() - 0.22).abs() < 0.04, "first correction {dy_first} m");
    assert!((x_first - 0.7).abs() < 0.2, "first correction after {x_first} m");
    // Then small corrections, on balance to the left (−Y), the way the
    // floor of test 1 turns the vehicle. Not reproduced as strongly as the
    // thesis' "consistently made in the same direction": with our guessed
    // floor (left wheel 0.3 % small) the veer between two used
    // measurements (≈ 0.7 m) is about a millimetre, the size of the
    // measurement noise, so single corrections go either way (2 of 5 to
    // the left on this seed) and only their sum, a few millimetres, shows
    // the veer; the rig's floor veered more.
    assert!(later.len() >= 4, "{} corrections after the first", later.len());
    assert!(later.iter().all(|(_, dy)| dy.abs() < 0.01), "{later_cm:?}");
    let net_m: f64 = later.iter().map(|(_, dy)| dy).sum();
    assert!(net_m < 0.0, "net {net_m} m, {left} to the left");
    // Recovered: back on the demand path and at the goal (table 8.3's
    // bounds; §8.10.2 quotes no final error of its own).
    let (t, _) = final_errors(name, &run, FIVE_METRES);
    assert!(within_table_8_3(t), "true final error {t:?}");
}

/// §8.10.3: the complex path completes near the goal (thesis: 1.2 cm X,
/// 1.4 cm Y, 0.7°, i.e. within table 8.3's 1.5 cm / 1.5°).
#[test]
fn complex_path_finishes_near_the_goal_8_10_3() {
    let name = "section-8.10.3-complex.toml";
    let run = run_file(name);
    let goal = Pose { x_m: 2.9, y_m: 2.9, heading_rad: std::f64::consts::FRAC_PI_2 };
    let (t, _) = final_errors(name, &run, goal);
    let by_command: Vec<usize> = (0..3)
        .map(|k| {
            run.frames
                .iter()
                .filter(|f| f.output.state.command_index == k)
                .flat_map(|f| &f.output.events)
                .filter(|e| matches!(e, GuidanceEvent::Corrected { .. }))
                .count()
        })
        .collect();
    eprintln!("{name}: corrections per command {by_command:?}");
    assert!(by_command[0] > 0 && by_command[1] == 0 && by_command[2] > 0, "{by_command:?}");
    assert!(within_table_8_3(t), "true final error {t:?}");
}

/// Error of each notch's measured local x (§8.7): the measured notch x
/// less the board's, less the along-path error of the estimate before
/// the correction (taken one frame earlier, along the estimated heading).
fn notch_x_errors(run: &Run) -> Vec<(agv_types::SensorId, f64, f64)> {
    run.frames
        .windows(2)
        .flat_map(|w| {
            let (before, now) = (&w[0], &w[1]);
            let est = before.output.state.pose;
            let (s, c) = est.heading_rad.sin_cos();
            let along_err = (est.x_m - before.truth.x_m) * c + (est.y_m - before.truth.y_m) * s;
            now.output.events.iter().filter_map(move |e| match e {
                GuidanceEvent::NotchIdentified { sensor, measured_x_m, true_x_m } => {
                    Some((*sensor, *true_x_m, measured_x_m - true_x_m - along_err))
                }
                _ => None,
            })
        })
        .collect()
}

/// §8.7: "the local x coordinate can be measured to about ±1 cm", on
/// every notch of the three runs of §8.10.
#[test]
fn notch_x_is_measured_to_about_a_centimetre_8_7() {
    let mut all = Vec::new();
    for name in [
        "section-8.10.1-corrected.toml",
        "section-8.10.2-misalignment.toml",
        "section-8.10.3-complex.toml",
    ] {
        let errs = notch_x_errors(&run_file(name));
        for (sensor, x, e) in &errs {
            eprintln!("{name}: {sensor:?} notch at {x:.2} m: x error {:+.2} cm", e * 100.0);
        }
        assert!(!errs.is_empty(), "{name}: no notch identified");
        all.extend(errs.into_iter().map(|e| e.2));
    }
    let n = all.len() as f64;
    let mean = all.iter().sum::<f64>() / n;
    let worst = all.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    eprintln!("{n} notches: mean {:+.2} cm, worst {:.2} cm", mean * 100.0, worst * 100.0);
    assert!(mean.abs() < 0.005, "notch x bias {mean:+.4} m");
    assert!(worst < 0.015, "worst notch x error {worst:.4} m");
}
