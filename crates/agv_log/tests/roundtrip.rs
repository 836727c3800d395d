//! Round trip, determinism, both read paths, atomic writing.

use crate::common;

use agv_log::{
    LogReader, LogRecord, LogWriter, ReadMode, ReadOptions, ReadPath, WriteError, assemble_frames,
};
use agv_types::EncoderSample;
use agv_types::state::StepState;
use common::*;

fn reader(mode: ReadMode) -> LogReader {
    LogReader::new(ReadOptions { mode, ..ReadOptions::default() })
}

#[test]
fn round_trip_equals_input_and_report_is_clean() {
    let input = sample_records();
    write_log("rt.mcap", &input, 1 << 20);
    let got = LogReader::default().read_path(tmp("rt.mcap")).unwrap();
    assert!(got.report.is_clean(), "{:?}", got.report.issues);
    assert_eq!(got.report.read_path, ReadPath::Indexed);
    assert_eq!(got.report.format_version, Some(agv_log::FORMAT_VERSION));
    assert_eq!(got.report.record_count, input.len());
    assert_same(&got.records, &sorted(&input));
}

#[test]
fn same_records_give_byte_identical_files() {
    let input = sample_records();
    let a = write_log("det_a.mcap", &input, 4096);
    let b = write_log("det_b.mcap", &input, 4096);
    assert!(chunks_of(&a).len() > 3, "want several chunks, got {}", chunks_of(&a).len());
    assert_eq!(a, b);
}

#[test]
fn indexed_and_linear_paths_agree() {
    let input = sample_records();
    let bytes = write_log("paths.mcap", &input, 4096);
    let indexed = reader(ReadMode::IndexedOnly).read_bytes("paths", &bytes).unwrap();
    let linear = reader(ReadMode::LinearOnly).read_bytes("paths", &bytes).unwrap();
    assert_eq!(indexed.report.read_path, ReadPath::Indexed);
    assert_eq!(linear.report.read_path, ReadPath::Linear);
    assert!(indexed.report.is_clean() && linear.report.is_clean());
    assert_same(&indexed.records, &linear.records);
    assert_same(&indexed.records, &sorted(&input));
}

#[test]
fn reader_sorts_records_written_in_channel_blocks() {
    // Same records, written channel by channel: each channel is in time
    // order, so the file is valid, but interleaving differs.
    let input = sample_records();
    let mut by_channel = input.clone();
    by_channel.sort_by_key(|r| r.record.topic());
    write_log("blocks.mcap", &by_channel, 4096);
    let got = LogReader::default().read_path(tmp("blocks.mcap")).unwrap();
    assert!(got.report.is_clean(), "{:?}", got.report.issues);
    assert_same(&got.records, &sorted(&input));
}

#[test]
fn frames_follow_the_frame_definition() {
    let input = sample_records();
    write_log("frames.mcap", &input, 4096);
    let got = LogReader::default().read_path(tmp("frames.mcap")).unwrap();
    let a = assemble_frames(&got.records);
    assert_eq!(a.frames.len(), 40);
    // Frame 0 (tick 1): no echo before it. Frame k: the ten echoes of the
    // previous tick's interval [t_{k-1}, t_k).
    assert!(a.frames[0].echoes.is_empty());
    for (k, f) in a.frames.iter().enumerate().skip(1) {
        assert_eq!(f.echoes.len(), 10);
        assert!(
            f.echoes.iter().all(|e| e.stamp_ns >= k as u64 * TICK_NS && e.stamp_ns < f.stamp_ns)
        );
    }
    assert_eq!(a.trailing_echoes, 10);
}

#[test]
fn nan_is_refused_at_write_time() {
    let path = tmp("nan.mcap");
    let mut w = LogWriter::create(&path).unwrap();
    let state = StepState { remaining_m: f64::NAN, ..StepState::default() };
    let err = w.write(&LogRecord::State(state)).unwrap_err();
    assert!(matches!(err, WriteError::Unencodable { topic: "/agv/state", .. }), "{err}");
    // Infinity too (serde_json writes it as null as well).
    let state = StepState { remaining_m: f64::NEG_INFINITY, ..StepState::default() };
    let err = w.write(&LogRecord::State(state)).unwrap_err();
    assert!(matches!(err, WriteError::Unencodable { topic: "/agv/state", .. }), "{err}");
    // A legitimate null (no echo) is written.
    let no_echo = agv_types::SonarEcho {
        stamp_ns: 5,
        sensor: agv_types::SensorId::RearLeft,
        tof_ticks: None,
    };
    w.write(&LogRecord::Sonar(no_echo)).unwrap();
}

#[test]
fn time_going_backwards_on_a_channel_is_refused() {
    let mut w = LogWriter::create(tmp("back.mcap")).unwrap();
    let enc =
        |t| LogRecord::Encoders(EncoderSample { stamp_ns: t, left_counter: 0, right_counter: 0 });
    w.write(&enc(200)).unwrap();
    let err = w.write(&enc(100)).unwrap_err();
    assert!(
        matches!(err, WriteError::OutOfOrder { log_time_ns: 100, previous_ns: 200, .. }),
        "{err}"
    );
}

#[test]
fn unfinished_writer_leaves_the_old_file_intact_and_no_partial_file() {
    let input = sample_records();
    let good = write_log("atomic.mcap", &input, 1 << 20);
    {
        let mut w = LogWriter::create(tmp("atomic.mcap")).unwrap();
        w.write(&input[0].record).unwrap();
        // Dropped without finish (e.g. the run crashed).
    }
    assert_eq!(std::fs::read(tmp("atomic.mcap")).unwrap(), good);
    let leftovers: Vec<_> = std::fs::read_dir(tmp("atomic.mcap").parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("atomic.mcap."))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn vehicle_config_is_also_a_metadata_record() {
    let bytes = write_log("meta.mcap", &sample_records(), 1 << 20);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let names: Vec<&str> = summary.metadata_indexes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["agvtool.format", "agvtool.vehicle"]);
    let vehicle = mcap::read::metadata(&bytes, &summary.metadata_indexes[1]).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&vehicle.metadata["vehicle_record"]).unwrap();
    assert_eq!(json["format_version"], agv_log::FORMAT_VERSION);
    assert_eq!(json["config"]["geometry"]["counts_per_rev"], 100);
}

#[test]
fn stamp_and_log_time_must_agree() {
    let mut w = LogWriter::create(tmp("stamp.mcap")).unwrap();
    let rec =
        LogRecord::Encoders(EncoderSample { stamp_ns: 100, left_counter: 0, right_counter: 0 });
    let err = w.write_at(101, &rec).unwrap_err();
    assert!(
        matches!(err, WriteError::StampMismatch { log_time_ns: 101, stamp_ns: 100, .. }),
        "{err}"
    );
    w.write_at(100, &rec).unwrap();
}

/// What `check_with_python.py` does, with Rust's peer crates: every
/// message of a written file validates against the `jsonschema` schema
/// its channel carries in that same file, and every channel has one.
#[test]
fn every_message_validates_against_the_schema_stored_with_it() {
    let bytes = write_log("schemas.mcap", &sample_records(), 4096);
    let mut validators = std::collections::BTreeMap::new();
    let mut topics = std::collections::BTreeSet::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let channel = &message.channel;
        let schema = channel.schema.as_ref().expect("channel without schema");
        assert_eq!(schema.encoding, "jsonschema", "{}", channel.topic);
        assert_eq!(channel.message_encoding, "json", "{}", channel.topic);
        let validator = validators.entry(schema.id).or_insert_with(|| {
            let value: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(value["title"], schema.name.as_str());
            jsonschema::draft202012::new(&value).unwrap()
        });
        let value: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        if let Err(e) = validator.validate(&value) {
            panic!("{} @ {}: {e} at {}", channel.topic, message.log_time, e.instance_path());
        }
        topics.insert(channel.topic.clone());
    }
    assert_eq!(topics.len(), agv_log::Topic::ALL.len(), "{topics:?}");
}

#[test]
fn named_metadata_reads_back_on_both_paths_and_reserved_names_are_refused() {
    let input = sample_records();
    let path = unique("meta.mcap");
    let mut w = LogWriter::create_with_chunk_size(&path, 4096).unwrap();
    for r in &input {
        w.write_at(r.log_time_ns, &r.record).unwrap();
    }
    let entries = std::collections::BTreeMap::from([("k".to_string(), "v".to_string())]);
    let reserved = w.write_metadata(agv_log::METADATA_VEHICLE, entries.clone()).unwrap_err();
    assert!(matches!(reserved, WriteError::ReservedMetadata { .. }), "{reserved}");
    w.write_metadata(agv_log::METADATA_IMPORT, entries.clone()).unwrap();
    w.finish().unwrap();
    for mode in [ReadMode::IndexedOnly, ReadMode::LinearOnly] {
        let got = reader(mode).read_path(&path).unwrap();
        assert!(got.report.is_clean(), "{:?}", got.report.issues);
        assert_eq!(got.metadata.get(agv_log::METADATA_IMPORT), Some(&entries), "{mode:?}");
        assert!(got.metadata.contains_key(agv_log::METADATA_FORMAT));
        assert_same(&got.records, &sorted(&input));
    }
}

#[test]
fn a_log_without_named_metadata_reads_with_only_the_writers_own() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/sample-8.10.3.mcap");
    let got = LogReader::default().read_path(path).unwrap();
    let names: Vec<&str> = got.metadata.keys().map(String::as_str).collect();
    assert_eq!(names, vec![agv_log::METADATA_FORMAT, agv_log::METADATA_VEHICLE]);
}
