//! Simulated characterisation with tables 4.1/4.2 as the truth, calibrated
//! back (thesis §4.6.3): offsets within their confidence intervals for all
//! but the expected few percent, σ within 10 %, missing cells missing, and
//! board passes agreeing with the static tests.

use crate::support;

use std::path::PathBuf;

use agv_calibrate::{CalibrateOptions, Calibration, SampleSource, calibrate, load_inputs};
use agv_types::calibration::SonarCharacterisation;
use statrs::distribution::{Binomial, DiscreteCDF};

/// 200 frames × 10 transmits = 2000 readings per cell (the thesis took 6000).
const FRAMES: usize = 200;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agv_calibrate_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Upper 99.9 % point of the number of failures among `n` cells that
/// each fail with probability `p`.
fn allowed_failures(n: usize, p: f64) -> usize {
    let b = Binomial::new(p, n as u64).unwrap();
    (0..=n).find(|&k| b.cdf(k as u64) >= 0.999).unwrap()
}

fn static_calibration(
    dir: &std::path::Path,
    raw_to_filtered: f64,
) -> (Calibration, support::Nodes, support::Nodes) {
    static_calibration_of(dir, &SonarCharacterisation::pears1989().unwrap(), raw_to_filtered)
}

/// The static tests of §4.6.3 at every node of Table 4.1 on a rig whose
/// sonar follows `rig_sonar`, calibrated.
fn static_calibration_of(
    dir: &std::path::Path,
    rig_sonar: &SonarCharacterisation,
    raw_to_filtered: f64,
) -> (Calibration, support::Nodes, support::Nodes) {
    let t = SonarCharacterisation::pears1989().unwrap();
    let (present, beyond) = support::cells();
    let mut paths = Vec::new();
    for (i, &(r, k)) in present.iter().chain(&beyond).enumerate() {
        let p = dir.join(format!("static_{r}_{k}.mcap"));
        support::static_log_of(
            &p,
            rig_sonar,
            t.distances_m()[r],
            t.angles_rad()[k],
            FRAMES,
            1000 + i as u64,
            raw_to_filtered,
            true,
        );
        paths.push(p);
    }
    let (inputs, failures) = load_inputs(&paths, None, |_| {});
    assert!(failures.is_empty(), "{failures:?}");
    let cal = calibrate(&inputs, &CalibrateOptions::default()).unwrap();
    (cal, present, beyond)
}

#[test]
fn static_tests_recover_tables_4_1_and_4_2() {
    let dir = tmp("static");
    let t = SonarCharacterisation::pears1989().unwrap();
    // raw σ = 3 × table σ: then white noise filtered with α = 0.2 has
    // exactly the table's σ (√(α/(2−α)) = 1/3).
    let (cal, present, beyond) = static_calibration(&dir, 3.0);
    assert_eq!(cal.table_source, SampleSource::Static);
    let cell =
        |r: usize, k: usize| cal.fits.cells.iter().find(|c| c.row == r && c.column == k).unwrap();
    let mut outside_ci = 0;
    let mut sigma_bad = 0;
    for &(r, k) in &present {
        let c = cell(r, k);
        assert!(c.present, "({r},{k}) missing: {c:?}");
        assert_eq!(c.visibility, 1.0);
        let truth_offset = t.mean_cell_m(r, k).unwrap() - t.distances_m()[r];
        let err = c.offset_filtered_m.unwrap() - truth_offset;
        if err.abs() > c.ci_half_width_m.unwrap() {
            outside_ci += 1;
        }
        let sigma = t.std_cell_m(r, k).unwrap();
        // Raw σ: the simulator's truth (3 × table), within 10 %.
        let raw = c.std_raw_m.unwrap() / (3.0 * sigma);
        assert!((raw - 1.0).abs() < 0.10, "({r},{k}) raw σ ratio {raw}");
        // Filtered σ: table 4.2, within 10 %.
        let filtered = c.std_filtered_m.unwrap() / sigma;
        if (filtered - 1.0).abs() >= 0.10 {
            sigma_bad += 1;
        }
        // The filtered/raw ratio is the white-noise one, not eq. 8.2's.
        let ratio = c.filter_ratio().unwrap();
        assert!((ratio - 1.0 / 3.0).abs() < 0.04, "({r},{k}) ratio {ratio}");
    }
    let n = present.len();
    assert_eq!(n, 45);
    let allowed = allowed_failures(n, 0.05);
    assert!(
        outside_ci <= allowed,
        "{outside_ci} of {n} offsets outside their 95 % interval (allowed {allowed})"
    );
    assert!(sigma_bad <= allowed_failures(n, 0.01), "{sigma_bad} filtered σ off by ≥ 10 %");
    eprintln!(
        "offsets outside their 95 % CI: {outside_ci}/{n}; filtered σ off by ≥ 10 %: {sigma_bad}/{n}"
    );
    // Cells beyond the edge of the beam: no echo, missing.
    for &(r, k) in &beyond {
        let c = cell(r, k);
        assert!(!c.present && c.echoes == 0 && c.visibility == 0.0, "({r},{k}) {c:?}");
    }
    // Missing cells of the written table = those of table 4.1 (only the
    // measured cells were simulated), and the table loads in the core.
    let fitted = cal.tables.characterisation("fitted").unwrap();
    for r in 0..t.distances_m().len() {
        for k in 0..t.angles_rad().len() {
            assert_eq!(
                fitted.mean_cell_m(r, k).is_some(),
                t.mean_cell_m(r, k).is_some(),
                "({r},{k})"
            );
        }
    }
    // Gaussian noise through the 0.8 MHz timer: the quantised-normal test
    // must not reject, pooled over all 90 000 readings (figure 4.8).
    let p = &cal.fits.pooled;
    eprintln!("pooled normality: {:?}", p);
    assert_eq!(p.readings, 45 * 10 * FRAMES);
    assert!(p.p_value.unwrap() > 1e-3, "{p:?}");
    assert!(p.skewness.unwrap().abs() < 0.05 && p.excess_kurtosis.unwrap().abs() < 0.1, "{p:?}");
    // The monotone model equals the fitted cells where they are already
    // monotone, and fills the interior holes (e.g. 15° at 20–90 cm).
    let model = cal.model.characterisation("model").unwrap();
    assert!(model.mean_cell_m(0, 2).is_some());
    assert!(cal.model.present() > cal.tables.present());
    // The fitted table in the core: corrections on held-out simulated runs
    // (the §8.10.1 corrected run on seeds the fit never saw) are at least as
    // accurate as with the shipped table, to a millimetre, on average over
    // six runs (one run's final error varies by millimetres with the seed).
    let seeds = 71..=76u64;
    let mean = |table: &SonarCharacterisation| {
        seeds.clone().map(|seed| held_out_final_error_m(table, seed)).sum::<f64>() / 6.0
    };
    let (shipped, with_fitted) = (mean(&t), mean(&fitted));
    eprintln!("mean final error {shipped:.4} m (shipped), {with_fitted:.4} m (fitted)");
    assert!(with_fitted <= shipped + 0.001, "{with_fitted} vs {shipped}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Distance of the true final pose from the goal of the §8.10.1 corrected
/// 5 m run, with the core compensating with `calibration` (the rig's sonar
/// follows Tables 4.1/4.2).
fn held_out_final_error_m(calibration: &SonarCharacterisation, seed: u64) -> f64 {
    let p = held_out_final_pose(calibration, &SonarCharacterisation::pears1989().unwrap(), seed);
    (p.x_m - 5.0).hypot(p.y_m)
}

/// The true final pose of the §8.10.1 corrected 5 m run (goal (5, 0)),
/// the core compensating with `calibration`, the rig's sonar following
/// `rig_sonar`.
fn held_out_final_pose(
    calibration: &SonarCharacterisation,
    rig_sonar: &SonarCharacterisation,
    seed: u64,
) -> agv_types::Pose {
    use agv_sim::closed_loop::{ClosedLoop, Tables, prepare};
    let boards = agv_types::BoardMap::from_toml_str(
        include_str!("../../../data/boards/section-8.10.1.toml"),
        "section-8.10.1.toml",
    )
    .unwrap();
    let text = format!(
        "seed = {seed}\nduration_s = 45.0\ncorrections = true\n\
         queue = [\"LF,F,0.2,0.0,5.0,0.0\", \"ST,0\"]\n\
         [initial_pose]\nx_m = 0.0\ny_m = -0.02\nheading_rad = -0.01\n\
         [initial_estimate_error]\ny_m = 0.02\nheading_rad = 0.01\n"
    );
    let scenario = agv_sim::Scenario::from_toml_str(&text, "held-out").unwrap();
    let (mean_csv, std_csv) = calibration.to_csv_strings();
    let tables = Tables {
        truth: rig_sonar.clone(),
        calibration: agv_types::calibration::Calibration::from_texts(
            "under test",
            &mean_csv,
            &std_csv,
            agv_types::calibration::SHIPPED_THRESHOLD_CSV,
        )
        .unwrap(),
    };
    let prepared =
        prepare(&scenario, "held-out", agv_types::VehicleConfig::default(), boards, &tables)
            .unwrap();
    let mut cl = ClosedLoop::new(&prepared, tables.truth.clone()).unwrap();
    let mut last = None;
    cl.run(prepared.max_frames, |s| last = Some(s.truth.pose));
    last.unwrap()
}

/// Table 4.1 with every offset changed by `+0.8 cm + 1 cm · (d − 20 cm)/80
/// cm + 0.5 cm · (θ/20°)²`: a second sensor set, as smooth and as far from
/// the thesis' as one would expect of another pair of transducers and
/// another detector threshold (§4.6.3, §4.6.4). σ (Table 4.2) unchanged.
fn second_sensor_set() -> SonarCharacterisation {
    let t = SonarCharacterisation::pears1989().unwrap();
    let (mean_csv, std_csv) = t.to_csv_strings();
    let mut lines = mean_csv.lines();
    let header = lines.next().unwrap();
    let angles_deg: Vec<f64> =
        header.split(',').skip(1).map(|a| a.trim().parse().unwrap()).collect();
    let mut out = vec![header.to_string()];
    for line in lines {
        if line.trim().is_empty() || line.starts_with('#') {
            out.push(line.to_string());
            continue;
        }
        let mut fields = line.split(',');
        let d_cm: f64 = fields.next().unwrap().trim().parse().unwrap();
        let mut row = vec![format!("{d_cm}")];
        for (cell, a) in fields.zip(&angles_deg) {
            row.push(match cell.trim().parse::<f64>() {
                Ok(v) => {
                    let delta_cm = 0.8 + (d_cm - 20.0) / 80.0 + 0.5 * (a / 20.0).powi(2);
                    format!("{:.4}", v + delta_cm)
                }
                Err(_) => cell.to_string(),
            });
        }
        out.push(row.join(","));
    }
    SonarCharacterisation::from_csv_str(&out.join("\n"), &std_csv, "second sensor set").unwrap()
}

/// Issue 14's chapter-8 test that can fail: the simulated rig has its own
/// characterisation (a second sensor set), not the Table 4.1 the core
/// inverts. Compensating with Table 4.1 leaves a lateral error of about
/// the offset difference (§8.8); the static tests of §4.6.3 on that rig
/// recover its table; with the recovered table the runs are as good as
/// with the rig's true one.
#[test]
fn a_second_sensor_set_is_recovered_by_its_static_tests() {
    let dir = tmp("second_set");
    let rig = second_sensor_set();
    let thesis = SonarCharacterisation::pears1989().unwrap();
    let (cal, present, _) = static_calibration_of(&dir, &rig, 3.0);
    let fitted = cal.tables.characterisation("fitted").unwrap();
    // The fit recovers the rig's offsets, not the thesis': every measured
    // cell within 2 mm of the rig's table (the 2000-reading cells' 95 %
    // intervals are under 0.5 mm), and each ≥ 7 mm from Table 4.1's.
    let mut worst_m = 0.0f64;
    for &(r, k) in &present {
        let got = fitted.mean_cell_m(r, k).unwrap();
        let want = rig.mean_cell_m(r, k).unwrap();
        worst_m = worst_m.max((got - want).abs());
        assert!(got - thesis.mean_cell_m(r, k).unwrap() > 0.007, "({r},{k}) {got}");
    }
    eprintln!("second sensor set: fitted cells within {:.2} mm of the rig's", worst_m * 1e3);
    assert!(worst_m < 0.002, "worst cell {worst_m} m from the rig's table");
    // Closed loop, six held-out seeds of the §8.10.1 corrected run: the
    // true final lateral error |y| (the goal is y = 0) with each table.
    let seeds = 81..=86u64;
    let mean_abs_y = |calibration: &SonarCharacterisation| {
        seeds.clone().map(|s| held_out_final_pose(calibration, &rig, s).y_m.abs()).sum::<f64>()
            / 6.0
    };
    let (with_thesis, with_truth, with_fitted) =
        (mean_abs_y(&thesis), mean_abs_y(&rig), mean_abs_y(&fitted));
    eprintln!(
        "second sensor set, mean final |y|: {:.2} mm with Table 4.1, {:.2} mm with the rig's \
         table, {:.2} mm with the recovered one",
        with_thesis * 1e3,
        with_truth * 1e3,
        with_fitted * 1e3
    );
    // Table 4.1 is wrong for this rig by ≈ 1.1 cm at the run's 45 cm.
    assert!(with_thesis > with_truth + 0.005, "{with_thesis} vs {with_truth}");
    assert!(with_fitted <= with_truth + 0.001, "{with_fitted} vs {with_truth}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn thesis_factor_four_gives_filtered_sigma_four_thirds_of_the_table() {
    // With the simulator's default raw σ = 4 × table σ (§4.6.3's "factor
    // of four"), white-noise filtering leaves 4/3 of the table's σ: the
    // thesis' factor is not that of eq. 4.5 on white noise.
    let dir = tmp("factor4");
    let t = SonarCharacterisation::pears1989().unwrap();
    let p = dir.join("s.mcap");
    support::static_log(&p, 0.6, 20f64.to_radians(), FRAMES, 7, 4.0, true);
    let (inputs, _) = load_inputs(&[p], None, |_| {});
    let cal = calibrate(&inputs, &CalibrateOptions::default()).unwrap();
    let c = cal.fits.cells.iter().find(|c| c.present).unwrap();
    let sigma = t.std_range_m(0.6, 20f64.to_radians()).unwrap();
    let raw = c.std_raw_m.unwrap() / sigma;
    let filtered = c.std_filtered_m.unwrap() / sigma;
    eprintln!("raw/table {raw:.3}, filtered/table {filtered:.3}");
    assert!((raw - 4.0).abs() < 0.4);
    assert!((filtered - 4.0 / 3.0).abs() < 0.13);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn board_passes_agree_with_static_tests_and_give_thresholds() {
    let dir = tmp("pass");
    let t = SonarCharacterisation::pears1989().unwrap();
    let mut paths = Vec::new();
    for (i, d) in [0.3, 0.5, 0.8, 1.0].into_iter().enumerate() {
        let p = dir.join(format!("pass_{i}.mcap"));
        support::pass_log(&p, d, 150, 50 + i as u64, 3.0);
        paths.push(p);
        let s = dir.join(format!("static_{i}.mcap"));
        support::static_log(&s, d, 0.0, FRAMES, 60 + i as u64, 3.0, true);
        paths.push(s);
    }
    let (inputs, failures) = load_inputs(&paths, None, |_| {});
    assert!(failures.is_empty(), "{failures:?}");
    let cal = calibrate(&inputs, &CalibrateOptions::default()).unwrap();
    for d in [0.3, 0.5, 0.8, 1.0] {
        let r = t.distances_m().iter().position(|x| (x - d).abs() < 1e-9).unwrap();
        let of = |s| {
            cal.fits.cells.iter().find(|c| c.source == s && c.row == r && c.column == 0).unwrap()
        };
        let (st, pa) = (of(SampleSource::Static), of(SampleSource::Pass));
        assert!(st.present && pa.present, "{st:?} {pa:?}");
        let diff = pa.offset_filtered_m.unwrap() - st.offset_filtered_m.unwrap();
        let tol = st.ci_half_width_m.unwrap().hypot(pa.ci_half_width_m.unwrap());
        eprintln!(
            "{d} m: pass − static offset {:.4} cm (tolerance {:.4} cm, pass readings {})",
            diff * 100.0,
            tol * 100.0,
            pa.readings
        );
        assert!(diff.abs() <= 1.5 * tol, "{d} m: {diff} vs {tol}");
        let ratio = pa.std_raw_m.unwrap() / st.std_raw_m.unwrap();
        assert!((ratio - 1.0).abs() < 0.15, "{d} m: raw σ ratio {ratio}");
    }
    assert_eq!(cal.thresholds.len(), 4, "{:?}", cal.thresholds);
    // The shipped table (calibration/notch_threshold, §8.6), re-derived on
    // the simulator's default sonar (raw σ = 3 × Table 4.2, so that the
    // filtered σ is the table's): at every distance it lies between the
    // largest quiet gradient change and the smallest edge change.
    let shipped = agv_types::calibration::GradientThresholdTable::from_csv_str(
        agv_types::calibration::SHIPPED_THRESHOLD_CSV,
    )
    .unwrap();
    for row in &cal.thresholds {
        let th = row.threshold.expect("separable");
        let at = shipped.threshold_at(row.distance_m);
        eprintln!(
            "{:.2} m: quiet max {:.3}, edge min {:.3} ({} edges), fitted {th:.3}, shipped {at:.3}",
            row.distance_m, row.quiet_max, row.edge_min, row.edges
        );
        assert!(row.quiet_max < th && th < row.edge_min);
        assert!(row.edges >= 8, "{row:?}");
        assert!(row.quiet_max < at && at < row.edge_min, "shipped {at} at {row:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
