//! Bad inputs are reported by file while the other logs are processed;
//! rig logs take their set-points from a manifest; writing is atomic and
//! reproducible.

use crate::support;

use std::path::PathBuf;

use agv_calibrate::output::{SetMeta, write_set};
use agv_calibrate::{CalibrateOptions, RunManifest, calibrate, load_inputs, report};
use agv_types::calibration::{CharacterisationManifest, SonarCharacterisation};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("agv_calibrate_in_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn meta() -> SetMeta {
    SetMeta {
        name: "test".into(),
        date: "2026-12-12".into(),
        date_source: "option".into(),
        tool_version: "test".into(),
    }
}

#[test]
fn bad_logs_are_named_and_the_rest_is_used() {
    let dir = tmp("bad");
    let good = dir.join("good.mcap");
    support::static_log(&good, 0.5, 0.0, 30, 1, 3.0, true);
    let corrupt = dir.join("corrupt.mcap");
    let mut bytes = std::fs::read(&good).unwrap();
    bytes.truncate(40);
    std::fs::write(&corrupt, &bytes).unwrap();
    let no_truth = dir.join("no_truth.mcap");
    support::static_log(&no_truth, 0.5, 0.0, 30, 2, 3.0, false);
    let missing = dir.join("missing.mcap");
    let (inputs, failures) = load_inputs(
        &[corrupt.clone(), good.clone(), no_truth.clone(), missing.clone()],
        None,
        |_| {},
    );
    assert_eq!(inputs.len(), 1);
    assert_eq!(inputs[0].path, good);
    assert_eq!(failures.len(), 3);
    for (f, p) in failures.iter().zip([&corrupt, &no_truth, &missing]) {
        assert_eq!(&f.path, p);
        assert!(f.error.contains(&p.display().to_string()), "{}", f.error);
    }
    assert!(
        failures[1].error.contains("no /sim/truth and no manifest entry"),
        "{}",
        failures[1].error
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rig_logs_take_the_set_point_from_the_manifest() {
    let dir = tmp("rig");
    let log = dir.join("rig_60_20.mcap");
    support::static_log(&log, 0.6, 20f64.to_radians(), 30, 3, 3.0, false);
    let text = "date = \"1989-03-01\"\n[[run]]\nlog = \"rig_60_20.mcap\"\ndistance_cm = 60\nangle_deg = 20\n";
    let m = RunManifest::from_toml_str(text, &dir.join("runs.toml")).unwrap();
    let (inputs, failures) = load_inputs(std::slice::from_ref(&log), Some(&m), |_| {});
    assert!(failures.is_empty(), "{failures:?}");
    assert_eq!(inputs[0].setpoints.len(), 1);
    assert_eq!(inputs[0].setpoints[0].manifest_line, Some(3));
    let cal = calibrate(
        &inputs,
        &CalibrateOptions {
            fit: agv_calibrate::FitOptions { min_readings: 100, ..Default::default() },
            ..Default::default()
        },
    )
    .unwrap();
    let c = cal.fits.cells.iter().find(|c| c.present).unwrap();
    assert_eq!((c.row, c.column), (4, 3));
    // 300 readings: the offset of table 4.1 (7.5 cm) within a few CIs.
    assert!((c.offset_filtered_m.unwrap() - 0.075).abs() < 4.0 * c.ci_half_width_m.unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn writing_is_atomic_reproducible_and_loads_in_the_core() {
    let dir = tmp("write");
    let log = dir.join("s.mcap");
    support::static_log(&log, 0.4, 10f64.to_radians(), 20, 4, 3.0, true);
    let (inputs, _) = load_inputs(std::slice::from_ref(&log), None, |_| {});
    let cal = calibrate(&inputs, &CalibrateOptions::default()).unwrap();
    let target = dir.join("set");
    write_set(&target, &cal, &inputs, &[], &meta(), &[]).unwrap();
    let read = |f: &str| std::fs::read(target.join(f)).unwrap();
    let mean = String::from_utf8(read("mean_range_cm.csv")).unwrap();
    let std = String::from_utf8(read("std_range_cm.csv")).unwrap();
    let table = SonarCharacterisation::from_csv_str(&mean, &std, "set").unwrap();
    assert!(table.mean_cell_m(2, 1).is_some());
    CharacterisationManifest::from_toml_str(
        &String::from_utf8(read("manifest.toml")).unwrap(),
        "m",
    )
    .unwrap();
    let provenance = String::from_utf8(read("provenance.toml")).unwrap();
    assert!(
        provenance.contains(&inputs[0].sha256) && provenance.contains("2026-12-12"),
        "{provenance}"
    );
    assert!(read("cells.parquet").starts_with(b"PAR1"));
    let first: Vec<Vec<u8>> =
        ["mean_range_cm.csv", "cells.csv", "provenance.toml", "model/mean_range_cm.csv"]
            .iter()
            .map(|f| read(f))
            .collect();
    // Same inputs again: byte-identical.
    write_set(&target, &cal, &inputs, &[], &meta(), &[]).unwrap();
    let again: Vec<Vec<u8>> =
        ["mean_range_cm.csv", "cells.csv", "provenance.toml", "model/mean_range_cm.csv"]
            .iter()
            .map(|f| read(f))
            .collect();
    assert_eq!(first, again);
    // A table the core would refuse (mean not increasing with distance)
    // fails before the swap and leaves the good set untouched.
    let mut bad = cal.clone();
    bad.tables.mean_m[1][1] = Some(0.9);
    bad.tables.std_m[1][1] = Some(0.001);
    let e = write_set(&target, &bad, &inputs, &[], &meta(), &[]).unwrap_err();
    assert!(e.to_string().contains("would not load"), "{e}");
    assert_eq!(read("mean_range_cm.csv"), first[0]);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // The report renders.
    report::write_report(&dir.join("report"), &cal, &[], None).unwrap();
    for f in ["report.md", "offset_vs_distance.png", "sigma_heatmap.png", "residual_histogram.png"]
    {
        assert!(dir.join("report").join(f).exists(), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
