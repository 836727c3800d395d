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
    let t = SonarCharacterisation::pears1989().unwrap();
    let (present, beyond) = support::cells();
    let mut paths = Vec::new();
    for (i, &(r, k)) in present.iter().chain(&beyond).enumerate() {
        let p = dir.join(format!("static_{r}_{k}.mcap"));
        support::static_log(
            &p,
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
        truth: SonarCharacterisation::pears1989().unwrap(),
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
    let p = last.unwrap();
    (p.x_m - 5.0).hypot(p.y_m)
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
    for (i, d) in [0.3, 0.5, 0.8].into_iter().enumerate() {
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
    for d in [0.3, 0.5, 0.8] {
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
    assert_eq!(cal.thresholds.len(), 3, "{:?}", cal.thresholds);
    for row in &cal.thresholds {
        eprintln!("{row:?}");
        let th = row.threshold.expect("separable");
        assert!(row.quiet_max < th && th < row.edge_min);
        assert!(row.edges >= 8, "{row:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
