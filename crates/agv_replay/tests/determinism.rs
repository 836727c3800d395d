//! A simulated run written as a log replays bit for bit; an override
//! changes what it should.

use agv_log::{LogReader, LogWriter, TimedRecord};
use agv_replay::record::{frame_records, header_records};
use agv_replay::table::{ColumnData, TableSink};
use agv_replay::{Calibration, Determinism, LogInput, Overrides, Window, replay};
use agv_sim::Scenario;
use agv_sim::closed_loop::{ClosedLoop, Tables, prepare};
use agv_types::{BoardMap, VehicleConfig};

const SCENARIO: &str = r#"
seed = 11
duration_s = 45.0
corrections = true
queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]
# The vehicle stands 3 cm and 0.01 rad off the start of its path, which
# it believes it is on (the path starts at the estimate).
[initial_pose]
x_m = 0.0
y_m = -0.03
heading_rad = -0.01
[initial_estimate_error]
y_m = 0.03
heading_rad = 0.01
[sonar]
spurious_low_rate = 0.01
"#;

fn simulate() -> Vec<TimedRecord> {
    let boards = BoardMap::from_toml_str(
        include_str!("../../../data/boards/section-8.10.1.toml"),
        "section-8.10.1.toml",
    )
    .unwrap();
    let calibration = Calibration::shipped().unwrap();
    let tables = Tables {
        truth: calibration.characterisation.clone(),
        calibration: calibration.characterisation.clone(),
        thresholds: calibration.thresholds.clone(),
    };
    let scenario = Scenario::from_toml_str(SCENARIO, "test.toml").unwrap();
    let prepared =
        prepare(&scenario, "test.toml", VehicleConfig::default(), boards.clone(), &tables).unwrap();
    let mut records = header_records(&prepared, &scenario.queue, &boards, true, &calibration);
    let mut cl = ClosedLoop::new(&prepared, tables.truth.clone()).unwrap();
    cl.run(prepared.max_frames, |s| records.extend(frame_records(s.frame, s.output, s.truth)));
    records
}

#[test]
fn simulated_log_replays_bit_for_bit_and_overrides_change_it() {
    let records = simulate();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = LogWriter::create(&path).unwrap();
    for r in &records {
        w.write_at(r.log_time_ns, &r.record).unwrap();
    }
    w.finish().unwrap();
    let contents = LogReader::default().read_path(&path).unwrap();
    assert!(contents.report.is_clean(), "{:?}", contents.report);
    let input =
        LogInput::from_records("run.mcap", &contents.records, Some(&contents.report)).unwrap();

    let none = &mut |_: usize, _: usize| {};
    let base = replay(&input, &Overrides::default(), Window::default(), &mut [], none).unwrap();
    match &base.determinism {
        Determinism::Identical { frames_compared } => {
            assert_eq!(*frames_compared, input.frames.len())
        }
        other => panic!("not identical: {other:?}"),
    }
    assert!(base.corrections.heading_and_lateral > 10, "{:?}", base.corrections);
    assert_eq!(base.final_status, agv_types::state::Status::Finished, "{base:#?}");
    // Twice: the same summary.
    let again = replay(&input, &Overrides::default(), Window::default(), &mut [], none).unwrap();
    assert_eq!(base, again);

    // Corrections off: no corrections, and the comparison is not made.
    let off = Overrides { set: vec!["correction.enabled=false".into()], ..Default::default() };
    let s = replay(&input, &off, Window::default(), &mut [], none).unwrap();
    assert_eq!(s.determinism, Determinism::NotChecked);
    assert_eq!(s.corrections.heading + s.corrections.heading_and_lateral + s.corrections.full, 0);
    // The notches are still seen (datproc runs), only not used.
    assert_eq!(s.notches.accepted, base.notches.accepted);

    // A time window selects frames for the summary only.
    let w = Window { from_ns: Some(5_000_000_000), to_ns: Some(10_000_000_000) };
    let s = replay(&input, &Overrides::default(), w, &mut [], none).unwrap();
    assert_eq!(s.frames, 51);
    assert!(s.corrections.heading_and_lateral < base.corrections.heading_and_lateral);
}

#[test]
fn frame_table_rows_match_the_summary() {
    let records = simulate();
    let input = LogInput::from_records("run", &records, None).unwrap();
    let mut sink = TableSink::default();
    let s =
        replay(&input, &Overrides::default(), Window::default(), &mut [&mut sink], &mut |_, _| {})
            .unwrap();
    let t = &sink.table;
    assert_eq!(t.rows(), s.frames);
    assert!(t.columns().iter().all(|c| c.data.len() == s.frames), "ragged columns");
    let col = |name: &str| t.columns().iter().find(|c| c.name == name).unwrap().data.clone();
    let ColumnData::Str(kinds) = col("correction") else { panic!("correction is text") };
    let count = |k: &str| kinds.iter().flat_map(|x| x.split('+')).filter(|x| *x == k).count();
    assert_eq!(count("heading_and_lateral"), s.corrections.heading_and_lateral);
    assert_eq!(count("full"), s.corrections.full);
    let ColumnData::F64(truth_x) = col("truth_x_m") else { panic!("truth is numeric") };
    assert!(truth_x.iter().all(Option::is_some));
    let ColumnData::F64(x) = col("x_m") else { panic!() };
    assert_eq!(x.last().copied().flatten(), Some(s.final_estimate.x_m));
}
