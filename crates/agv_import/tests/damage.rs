//! A hand-damaged run directory imports with a report that matches the
//! damage exactly; bad directories are refused naming file and line, with
//! no output.

use std::fmt::Write as _;
use std::path::Path;

use agv_import::{Gap, ImportError, ImportOptions, IssueKind, import};

const QUEUE: &str = "LF,F,0.2,0.0,5.0,0.0\nST,0\n";

/// A run directory with ticks every 100 ms (in ms, foreign column order
/// and names mapped by run.toml), both counters wrapping once, a 2 s gap
/// after 2.0 s, three swapped pairs of lines, one duplicate, one
/// malformed line.
struct Damaged {
    malformed_line: u64,
    gap_line: u64,
    ticks: u64,
}

fn write_damaged(dir: &Path) -> Damaged {
    std::fs::write(dir.join("queue.txt"), QUEUE).unwrap();
    std::fs::write(
        dir.join("run.toml"),
        r#"board_search = false
[time]
unit = "ms"
[columns.encoders]
time = "t_ms"
left_counter = "encL"
right_counter = "encR"
"#,
    )
    .unwrap();
    // Ticks at 100, 200, …, 2000 ms, then 4000 … 5000 ms.
    let times: Vec<u64> = (1..=20).chain(40..=50).map(|k| k * 100).collect();
    let mut rows: Vec<String> = times
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let left = (65_500 + 3 * i as u64) % 65_536;
            let right = (65_530 + 2 * i as u64) % 65_536;
            format!("{right},{t},{left}")
        })
        .collect();
    // Three swapped pairs (each makes one line come 100 ms late).
    for i in [3, 9, 25] {
        rows.swap(i, i + 1);
    }
    // One duplicate (of the 100 ms line) right after it.
    rows.insert(1, rows[0].clone());
    // One malformed line.
    let malformed_index = 15;
    rows.insert(malformed_index, "12,1500,abc".into());
    let mut text = String::from("# a rig dump\nencR,t_ms,encL,battery_v\n");
    for r in &rows {
        writeln!(text, "{r},24.1").unwrap();
    }
    std::fs::write(dir.join("encoders.csv"), &text).unwrap();
    // Lines: 1 comment, 2 header, data from line 3.
    let line_of =
        |needle: &str| text.lines().position(|l| l.contains(needle)).map(|i| i as u64 + 1).unwrap();
    Damaged {
        malformed_line: malformed_index as u64 + 3,
        gap_line: line_of(",4000,"),
        ticks: times.len() as u64,
    }
}

#[test]
fn the_loss_report_matches_the_damage_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let d = write_damaged(dir.path());
    let out = dir.path().join("run.mcap");
    let lenient = ImportOptions { lenient: true, ..ImportOptions::default() };
    let imported = import(dir.path(), &out, &lenient).unwrap();
    let r = &imported.report;
    let enc = &r.files[0];
    assert_eq!(enc.file, "encoders.csv");
    assert_eq!(enc.lines, d.ticks + 2, "ticks + duplicate + malformed");
    assert_eq!(enc.records, d.ticks);
    assert_eq!(enc.ignored_columns, vec!["battery_v".to_string()]);
    assert_eq!(enc.duplicates_dropped, 1);
    assert_eq!(enc.reordered, 3);
    assert_eq!(enc.max_displacement_ns, 100_000_000);
    assert_eq!(enc.malformed.count, 1);
    assert_eq!(enc.malformed.first[0].line, d.malformed_line);
    assert_eq!(enc.malformed.first[0].column.as_deref(), Some("left_counter"));
    assert_eq!(enc.invalid.count, 0);
    let e = &r.encoders;
    assert_eq!(e.ticks, d.ticks);
    assert_eq!((e.left_wraps, e.right_wraps), (1, 1));
    assert_eq!(e.gaps.count, 1);
    assert_eq!(
        e.gaps.first,
        vec![Gap {
            after_ns: 2_000_000_000,
            length_ns: 2_000_000_000,
            ticks_lost: 19,
            line: d.gap_line,
            ambiguous: false
        }]
    );
    assert_eq!(e.jitter.intervals, d.ticks - 2);
    assert_eq!(e.jitter.max_abs_deviation_ns, 0);
    assert_eq!(r.time_unit, "ms");
    let text = r.to_string();
    let note = format!("encoders.csv:{} column left_counter: malformed", d.malformed_line);
    assert!(text.contains(&note), "{text}");
    assert!(text.contains("encoder gaps: 1 (19 ticks lost, longest 2.000 s)"), "{text}");

    // Without --lenient the malformed line is refused, naming it.
    let strict = dir.path().join("strict.mcap");
    let err = import(dir.path(), &strict, &ImportOptions::default()).unwrap_err();
    assert!(matches!(err, ImportError::Line { kind: IssueKind::Malformed, .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("encoders.csv:{} column left_counter", d.malformed_line)),
        "{msg}"
    );
    assert!(!strict.exists());
}

fn minimal(dir: &Path, encoders: &str) {
    std::fs::write(dir.join("queue.txt"), QUEUE).unwrap();
    std::fs::write(dir.join("encoders.csv"), encoders).unwrap();
}

#[test]
fn disorder_beyond_the_window_is_refused_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("time,left_counter,right_counter\n");
    for k in 1..=40u64 {
        writeln!(text, "{},{k},{k}", k * 100_000_000).unwrap();
    }
    // A line 2.5 s late (beyond the default 1 s window).
    writeln!(text, "1550000000,15,15").unwrap();
    minimal(dir.path(), &text);
    let out = dir.path().join("run.mcap");
    let err = import(dir.path(), &out, &ImportOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, ImportError::Line { kind: IssueKind::OutOfWindow, line: 42, .. }),
        "{msg}"
    );
    assert!(msg.contains("encoders.csv:42 column time"), "{msg}");
    assert!(!out.exists());
    // A wider window takes it (and it conflicts with nothing: 1.55 s is new).
    let wide = ImportOptions { reorder_window_ns: 3_000_000_000, ..ImportOptions::default() };
    let ok = import(dir.path(), &out, &wide).unwrap();
    assert_eq!(ok.report.files[0].reordered, 1);
    assert_eq!(ok.report.files[0].max_displacement_ns, 2_450_000_000);
}

#[test]
fn impossible_values_are_named_and_skipped_only_when_lenient() {
    let dir = tempfile::tempdir().unwrap();
    let text = "time,left_counter,right_counter\n100000000,0,0\n200000000,5000,3\n300000000,6,6\n400000000,-4,7\n";
    minimal(dir.path(), text);
    let out = dir.path().join("run.mcap");
    // Strict: the first problem met in reading order. Checks against the
    // previous tick run when a line leaves the reordering window, so the
    // negative counter on line 5 is met before the jump on line 3.
    let err = import(dir.path(), &out, &ImportOptions::default()).unwrap_err().to_string();
    assert!(err.contains("encoders.csv:5 column left_counter: negative: counter -4"), "{err}");
    let no_window = ImportOptions { reorder_window_lines: 1, ..ImportOptions::default() };
    let err = import(dir.path(), &out, &no_window).unwrap_err().to_string();
    assert!(err.contains("encoders.csv:3 column left_counter: impossible counter jump"), "{err}");
    assert!(!out.exists());
    std::fs::write(
        dir.path().join("sonar.csv"),
        "time,sensor,tof_ticks\n100000000,front_left,\n110000000,front_left,NaN\n120000000,left_front,5\n130000000,rear_left,99999\n",
    )
    .unwrap();
    let lenient = ImportOptions { lenient: true, ..ImportOptions::default() };
    let r = import(dir.path(), &out, &lenient).unwrap().report;
    let by_kind = |i: usize| r.files[i].invalid_by_kind.clone();
    assert_eq!(
        by_kind(0).into_iter().collect::<Vec<_>>(),
        vec![(IssueKind::Negative, 1), (IssueKind::ImpossibleJump, 1)]
    );
    assert_eq!(r.files[0].records, 2);
    assert_eq!(r.files[1].malformed.count, 2, "NaN is not a whole number; unknown sensor");
    assert_eq!(by_kind(1).into_iter().collect::<Vec<_>>(), vec![(IssueKind::OutOfRange, 1)]);
    assert_eq!(r.files[1].records, 1);
}

#[test]
fn a_missing_file_or_column_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    std::fs::write(dir.path().join("queue.txt"), QUEUE).unwrap();
    let err = import(dir.path(), &out, &ImportOptions::default()).unwrap_err().to_string();
    assert!(err.contains("encoders.csv: missing"), "{err}");
    std::fs::write(dir.path().join("encoders.csv"), "# x\ntime,left,right_counter\n").unwrap();
    let err = import(dir.path(), &out, &ImportOptions::default()).unwrap_err().to_string();
    assert!(err.contains("encoders.csv:2: header: no column \"left_counter\""), "{err}");
    std::fs::write(dir.path().join("encoders.csv"), "time,left_counter,right_counter\n").unwrap();
    let err = import(dir.path(), &out, &ImportOptions::default()).unwrap_err().to_string();
    assert!(err.contains("no encoder tick"), "{err}");
    assert!(!out.exists());
}

/// Timer ticks at 1 kHz from a non-zero origin, a truth clock 50 ms
/// behind, the rig's own sensor labels and column names: the records come
/// out on the log's clock with agvtool's names.
#[test]
fn a_rigs_own_clock_labels_and_column_names_are_mapped() {
    use agv_log::{LogReader, LogRecord};
    use agv_types::SensorId;
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("queue.txt"), QUEUE).unwrap();
    std::fs::write(
        dir.path().join("run.toml"),
        r#"[time]
unit = "ticks"
tick_hz = 1000
origin = 5000
truth_offset_ns = 50000000
[columns.sonar]
time = "ms"
sensor = "ch"
tof_ticks = "tof"
[sensors]
"2" = "front_right"
"#,
    )
    .unwrap();
    std::fs::write(
        dir.path().join("encoders.csv"),
        "time,left_counter,right_counter\n5100,1,2\n5200,4,5\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("sonar.csv"), "tof,ch,ms\n3000,2,5110\n,front_left,5120\n")
        .unwrap();
    std::fs::write(dir.path().join("truth.csv"), "time,x_m,y_m,heading_rad\n5050,0.5,-0.25,0.0\n")
        .unwrap();
    let out = dir.path().join("run.mcap");
    let imported = import(dir.path(), &out, &ImportOptions::default()).unwrap();
    assert_eq!(imported.report.time_unit, "ticks at 1000 Hz");
    let records = LogReader::default().read_path(&out).unwrap().records;
    let stamped: Vec<(u64, String)> = records
        .iter()
        .filter(|r| r.record.stamp_ns().is_some())
        .map(|r| {
            let what = match &r.record {
                LogRecord::Encoders(e) => format!("enc {} {}", e.left_counter, e.right_counter),
                LogRecord::Sonar(s) => format!("{} {:?}", s.sensor.name(), s.tof_ticks),
                LogRecord::Truth(t) => format!("truth {} {}", t.pose.x_m, t.pose.y_m),
                other => format!("{other:?}"),
            };
            (r.log_time_ns, what)
        })
        .collect();
    assert_eq!(
        stamped,
        vec![
            (100_000_000, "enc 1 2".to_string()),
            (100_000_000, "truth 0.5 -0.25".to_string()),
            (110_000_000, format!("{} Some(3000)", SensorId::FrontRight.name())),
            (120_000_000, "front_left None".to_string()),
            (200_000_000, "enc 4 5".to_string()),
        ]
    );
}

/// The mutation harness over a raw-import sample (issue 13; the harness is
/// `agv_import::mutation`, run at scale by `agvtool bench mutate --raw`).
#[test]
fn mutated_raw_files_import_or_are_refused_without_panicking() {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/raw/section-8.10.1");
    let work = tempfile::tempdir().unwrap();
    let t = agv_import::mutation::run(&sample, work.path(), 0..120).unwrap();
    assert!(t.failures.is_empty(), "{:?}", t.failures);
    eprintln!("mutated raw imports: {} imported, {} refused", t.imported, t.refused);
    assert_eq!(t.cases, 240);
    assert!(t.refused > 0 && t.imported > 0);
}
