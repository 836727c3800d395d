//! Records → `RawWriter` → `import` gives back the rig's records exactly.

use agv_import::{ImportOptions, RawWriter, import, report_from_metadata};
use agv_log::{LogReader, LogRecord, LogWriter, TimedRecord};
use agv_sim::closed_loop::{Tables, prepare};
use agv_sim::record::record_run;
use agv_sim::scenario::Scenario;
use agv_types::{BoardMap, VehicleConfig};

fn simulated() -> Vec<TimedRecord> {
    let scenario = Scenario::from_toml_str(
        r#"
seed = 7
duration_s = 6.0
corrections = true
queue = ["LF,F,0.2,0.0,5.0,0.0"]
[initial_pose]
x_m = 0.0
y_m = 0.0
heading_rad = 0.0
"#,
        "five-metre scenario",
    )
    .unwrap();
    let boards = BoardMap::from_toml_str(
        include_str!("../../../data/boards/section-8.10.1.toml"),
        "section-8.10.1.toml",
    )
    .unwrap();
    let tables = Tables::shipped().unwrap();
    let prepared =
        prepare(&scenario, "five-metre scenario", VehicleConfig::default(), boards, &tables)
            .unwrap();
    assert!(prepared.appended_stop);
    record_run(&prepared, &tables, prepared.max_frames).unwrap().records
}

/// What a rig records (no on-board state, no simulator echo truth).
fn rig_part(records: &[TimedRecord]) -> Vec<TimedRecord> {
    records
        .iter()
        .filter(|r| {
            !matches!(
                r.record,
                LogRecord::State(_)
                    | LogRecord::Echo(_)
                    | LogRecord::Passage(_)
                    | LogRecord::Rig(_)
            )
        })
        .cloned()
        .collect()
}

#[test]
fn a_simulated_run_written_raw_imports_back_to_the_same_records() {
    let dir = tempfile::tempdir().unwrap();
    let records = simulated();
    let mut raw = RawWriter::create(dir.path().join("raw")).unwrap();
    for r in &records {
        raw.write(&r.record).unwrap();
    }
    let written = raw.finish().unwrap();
    assert!(written.encoder_rows > 50 && written.sonar_rows > 500, "{written:?}");
    assert!(written.left_out > 0);

    let direct = dir.path().join("direct.mcap");
    let mut w = LogWriter::create(&direct).unwrap();
    for r in &records {
        w.write_at(r.log_time_ns, &r.record).unwrap();
    }
    w.finish().unwrap();

    let imported_path = dir.path().join("imported.mcap");
    let imported =
        import(&dir.path().join("raw"), &imported_path, &ImportOptions::default()).unwrap();
    assert!(imported.report.is_clean(), "{}", imported.report);
    assert!(!imported.report.appended_stop, "the raw queue already holds the stop");
    assert_eq!(imported.report.encoders.ticks, written.encoder_rows);
    assert_eq!(imported.report.encoders.jitter.max_abs_deviation_ns, 0);

    let a = LogReader::default().read_path(&direct).unwrap();
    let b = LogReader::default().read_path(&imported_path).unwrap();
    assert!(b.report.is_clean(), "{:?}", b.report);
    let (a, b) = (rig_part(&a.records), b.records.clone());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x, y);
    }
    let meta = LogReader::default().read_path(&imported_path).unwrap().metadata;
    let stored = report_from_metadata(&meta[agv_import::METADATA_IMPORT]).unwrap();
    assert_eq!(stored, imported.report);
}

#[test]
fn the_raw_writer_refuses_an_incomplete_run_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("raw");
    let raw = RawWriter::create(&target).unwrap();
    let e = raw.finish().unwrap_err().to_string();
    assert!(e.contains("no vehicle, commands, boards, run record"), "{e}");
    assert!(!target.exists());
}

#[test]
fn a_calibration_other_than_the_shipped_one_travels_in_the_raw_directory() {
    let dir = tempfile::tempdir().unwrap();
    let mut records = simulated();
    for r in &mut records {
        if let LogRecord::Run(run) = &mut r.record {
            run.calibration.name = "rig-2026-03".into();
        }
    }
    let raw_dir = dir.path().join("raw");
    let mut raw = RawWriter::create(&raw_dir).unwrap();
    for r in &records {
        raw.write(&r.record).unwrap();
    }
    raw.finish().unwrap();
    assert!(raw_dir.join("calibration/mean_range_cm.csv").exists());
    let out = dir.path().join("imported.mcap");
    import(&raw_dir, &out, &ImportOptions::default()).unwrap();
    let got = LogReader::default().read_path(&out).unwrap().records;
    let run_of = |rs: &[TimedRecord]| {
        rs.iter()
            .find_map(|r| match &r.record {
                LogRecord::Run(x) => Some(x.clone()),
                _ => None,
            })
            .unwrap()
    };
    assert_eq!(run_of(&got), run_of(&records));
}
