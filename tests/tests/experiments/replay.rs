//! Simulate → log → replay: a simulated run written as a log replays bit
//! for bit through the one set-up path (also when `stpchk` changed the
//! queue), a board in the way is refused by the simulator and by replay
//! alike, and an override changes what it should.

use agv_log::{LogReader, LogRecord, LogWriter, TimedRecord};
use agv_replay::table::{ColumnData, TableSink};
use agv_replay::{Determinism, LogInput, Overrides, ReplayError, Summary, Window, replay};
use agv_sim::record::record_run;
use agv_types::BoardMap;

use crate::support::{prepare_file, prepare_text, scenario_path, tables};

const SCENARIO: &str = r#"
seed = 11
duration_s = 45.0
corrections = true
queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]
boards_file = "../boards/section-8.10.1.toml"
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
    let prepared = prepare_text(SCENARIO, "test.toml", &scenario_path("")).unwrap();
    record_run(&prepared, &tables(), prepared.max_frames).unwrap().records
}

/// Write records to an MCAP file, read them back, and decode for replay.
fn through_a_log(records: &[TimedRecord]) -> LogInput {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut w = LogWriter::create(&path).unwrap();
    for r in records {
        w.write_at(r.log_time_ns, &r.record).unwrap();
    }
    w.finish().unwrap();
    let contents = LogReader::default().read_path(&path).unwrap();
    assert!(contents.report.is_clean(), "{:?}", contents.report);
    LogInput::from_records("run.mcap", &contents.records, Some(&contents.report)).unwrap()
}

fn replay_plain(input: &LogInput) -> Summary {
    replay(input, &Overrides::default(), Window::default(), &mut [], &mut |_, _| {}).unwrap()
}

fn assert_identical(summary: &Summary, frames: usize) {
    match &summary.determinism {
        Determinism::Identical { frames_compared } => assert_eq!(*frames_compared, frames),
        other => panic!("not identical: {other:?}"),
    }
}

#[test]
fn simulated_log_replays_bit_for_bit_and_overrides_change_it() {
    let input = through_a_log(&simulate());
    let none = &mut |_: usize, _: usize| {};
    let base = replay_plain(&input);
    assert_identical(&base, input.frames.len());
    assert!(base.corrections.heading_and_lateral > 10, "{:?}", base.corrections);
    assert_eq!(base.final_status, agv_types::state::Status::Finished, "{base:#?}");
    // Twice: the same summary.
    let again = replay_plain(&input);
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
    let input = LogInput::from_records("run", &simulate(), None).unwrap();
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
    // Refusals by reason: the column and the summary's counts agree, and
    // the reasons add up to the total.
    let ColumnData::Str(refusals) = col("refusal") else { panic!("refusal is text") };
    let reasons: Vec<&str> =
        refusals.iter().flat_map(|x| x.split('+')).filter(|x| !x.is_empty()).collect();
    assert_eq!(reasons.len(), s.corrections.refused);
    assert_eq!(s.corrections.refused_by.total(), s.corrections.refused);
    assert!(s.corrections.refused > 0, "the run refuses some measurements: {:?}", s.corrections);
    for (name, n) in s.corrections.refused_by.nonzero() {
        assert_eq!(reasons.iter().filter(|r| **r == name).count(), n, "{name}");
    }
    let ColumnData::F64(truth_x) = col("truth_x_m") else { panic!("truth is numeric") };
    assert!(truth_x.iter().all(Option::is_some));
    let ColumnData::F64(x) = col("x_m") else { panic!() };
    assert_eq!(x.last().copied().flatten(), Some(s.final_estimate.x_m));
}

/// A queue that `stpchk` alters (§6.10: the §8.10.3 queue without its final
/// `ST,0`) simulates with the stop appended, and the log replays bit for
/// bit: the log stores the commands the core ran, and replay prepares
/// them through the same path.
#[test]
fn a_queue_stpchk_alters_replays_bit_for_bit() {
    let path = scenario_path("section-8.10.3-complex.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let without_stop = text.replacen(r#", "ST,0"]"#, "]", 1);
    assert_ne!(text, without_stop, "the scenario's queue ends with ST,0");
    let name = path.display().to_string();
    let prepared = prepare_text(&without_stop, &name, path.parent().unwrap()).unwrap();
    assert!(prepared.appended_stop);
    assert_eq!(prepared.queue_lines.last().map(String::as_str), Some("ST,0"));
    let run = record_run(&prepared, &tables(), prepared.max_frames).unwrap();
    let input = through_a_log(&run.records);
    assert_eq!(input.queue.commands.len(), 4, "the appended stop is logged");
    let summary = replay_plain(&input);
    assert_identical(&summary, input.frames.len());
    assert_eq!(summary.final_status, agv_types::state::Status::Finished, "{summary:#?}");

    // The same run from the unaltered scenario: the same queue, so the same
    // on-board states.
    let with_stop = prepare_file("section-8.10.3-complex.toml").unwrap();
    let commands = |p: &agv_sim::closed_loop::Prepared| {
        p.guidance.queue.commands.iter().map(|c| c.command.clone()).collect::<Vec<_>>()
    };
    assert_eq!(commands(&with_stop), commands(&prepared));
}

/// A board across the path: the simulator refuses the scenario, and a log
/// whose board map gained such a board is refused by replay with the same
/// error, naming the board.
#[test]
fn a_board_across_the_path_is_refused_by_simulate_and_replay() {
    // One board, written once in the board-file vocabulary: inline in the
    // scenario for the simulator, and as a board map for the log.
    const ACROSS: &str = "[[boards]]\nname = \"across\"\nstart_x_m = 2.5\nstart_y_m = -0.5\nheading_deg = 90.0\nlength_m = 1.0\nnotch_centres_m = []\n";
    let blocking = BoardMap::from_toml_str(ACROSS, "across.toml").unwrap().boards.remove(0);
    let inline = format!(
        "{}\n{ACROSS}",
        SCENARIO.replace("boards_file = \"../boards/section-8.10.1.toml\"\n", ""),
    );
    let e = prepare_text(&inline, "blocked.toml", &scenario_path("")).unwrap_err().to_string();
    assert!(e.contains("across"), "{e}");

    let mut records = simulate();
    for r in &mut records {
        if let LogRecord::Boards(map) = &mut r.record {
            map.boards.push(blocking.clone());
        }
    }
    let input = LogInput::from_records("blocked.mcap", &records, None).unwrap();
    let e = replay(&input, &Overrides::default(), Window::default(), &mut [], &mut |_, _| {})
        .unwrap_err();
    assert!(matches!(e, ReplayError::Prepare(_)), "{e}");
    assert!(e.to_string().contains("across"), "{e}");
}

/// Write records to an MCAP file with small chunks (many of them).
fn write_chunked(dir: &std::path::Path, records: &[TimedRecord]) -> std::path::PathBuf {
    let path = dir.join("chunked.mcap");
    let mut w = LogWriter::create_with_chunk_size(&path, 16 << 10).unwrap();
    for r in records {
        w.write_at(r.log_time_ns, &r.record).unwrap();
    }
    w.finish().unwrap();
    path
}

fn table_of(
    run: impl FnOnce(&mut TableSink) -> Result<Summary, ReplayError>,
) -> (Summary, Vec<agv_replay::table::Column>) {
    let mut sink = TableSink::default();
    let summary = run(&mut sink).unwrap();
    (summary, sink.table.columns().to_vec())
}

/// The streaming entry and the whole-log entry are one driver: the same
/// summary and the same frame table, row for row, from a log of many
/// chunks; and a log whose head records come last still replays (its
/// frames are held until the head is complete).
#[test]
fn streamed_replay_equals_the_whole_log_replay() {
    let records = simulate();
    let dir = tempfile::tempdir().unwrap();
    let path = write_chunked(dir.path(), &records);
    let whole = LogInput::from_records(
        "run",
        &LogReader::default().read_path(&path).unwrap().records,
        None,
    )
    .unwrap();
    let (a, table_a) = table_of(|sink| {
        replay(&whole, &Overrides::default(), Window::default(), &mut [sink], &mut |_, _| {})
    });
    let mut seen = (0, 0);
    let (b, table_b) = table_of(|sink| {
        let stream = LogReader::default().open_path(&path).unwrap();
        agv_replay::replay_stream(
            stream,
            &Overrides::default(),
            Window::default(),
            &mut [sink],
            &mut |d, t| seen = (d, t),
        )
    });
    assert_identical(&b, whole.frames.len());
    assert_eq!(table_a, table_b);
    let (mut a, mut b) = (a, b);
    (a.source, b.source) = (String::new(), String::new());
    assert_eq!(a, b);
    // The summary's statistics gave the progress total up front.
    assert_eq!(seen, (whole.frames.len(), whole.frames.len()));

    // The run record moved after the last frame.
    let last_ns = records.iter().map(|r| r.log_time_ns).max().unwrap();
    let late: Vec<TimedRecord> = records
        .iter()
        .map(|r| match r.record {
            LogRecord::Run(_) => TimedRecord { log_time_ns: last_ns + 1, record: r.record.clone() },
            _ => r.clone(),
        })
        .collect();
    let late_dir = tempfile::tempdir().unwrap();
    let late_path = write_chunked(late_dir.path(), &late);
    let (c, table_c) = table_of(|sink| {
        let stream = LogReader::default().open_path(&late_path).unwrap();
        agv_replay::replay_stream(
            stream,
            &Overrides::default(),
            Window::default(),
            &mut [sink],
            &mut |_, _| {},
        )
    });
    assert_identical(&c, whole.frames.len());
    assert_eq!(table_a, table_c);
}
