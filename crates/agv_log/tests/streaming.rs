//! The streaming reader: bounded memory on long logs, the same records
//! from a file as from memory, and a reordering window that says when it
//! cannot restore the order.

use crate::common;

use agv_log::{LogReader, ReadIssue, ReadMode, ReadOptions, TimedRecord};
use common::*;

fn stream_all(reader: &LogReader, bytes: &[u8]) -> (Vec<TimedRecord>, agv_log::StreamEnd) {
    let mut stream = reader.open_bytes("stream", bytes).unwrap();
    let records: Vec<TimedRecord> = stream.by_ref().map(|r| r.unwrap()).collect();
    (records, stream.finish().unwrap())
}

#[test]
fn memory_is_bounded_by_the_chunk_not_the_log() {
    let input = sample_records();
    // Many small chunks: the merge must hold about one chunk's records.
    let bytes = write_log("bounded.mcap", &input, 2048);
    let chunks = chunks_of(&bytes).len();
    assert!(chunks > 20, "{chunks} chunks");
    for mode in [ReadMode::Auto, ReadMode::IndexedOnly, ReadMode::LinearOnly] {
        let reader = LogReader::new(ReadOptions { mode, ..ReadOptions::default() });
        let (records, end) = stream_all(&reader, &bytes);
        assert!(end.report.is_clean(), "{mode:?}: {:?}", end.report.issues);
        assert_same(&records, &sorted(&input));
        let per_chunk = input.len().div_ceil(chunks);
        assert!(
            end.peak_pending <= 4 * per_chunk,
            "{mode:?}: held {} records at once; a chunk holds about {per_chunk} of {}",
            end.peak_pending,
            input.len()
        );
    }
}

#[test]
fn a_file_streams_the_same_records_as_its_bytes() {
    let input = sample_records();
    let bytes = write_log("file_vs_bytes.mcap", &input, 4096);
    let reader = LogReader::default();
    let mut from_file = reader.open_path(tmp("file_vs_bytes.mcap")).unwrap();
    let file_records: Vec<TimedRecord> = from_file.by_ref().map(|r| r.unwrap()).collect();
    let file_end = from_file.finish().unwrap();
    let (byte_records, byte_end) = stream_all(&reader, &bytes);
    assert_same(&file_records, &byte_records);
    assert_eq!(file_end.report.record_count, byte_end.report.record_count);
    assert_eq!(file_end.metadata, byte_end.metadata);
}

#[test]
fn overlapping_chunks_are_merged_in_order_within_the_window() {
    // Written channel by channel: every chunk overlaps the others in time.
    let input = sample_records();
    let mut by_channel = input.clone();
    by_channel.sort_by_key(|r| r.record.topic());
    let bytes = write_log("overlap.mcap", &by_channel, 4096);
    let (records, end) = stream_all(&LogReader::default(), &bytes);
    assert!(end.report.is_clean(), "{:?}", end.report.issues);
    assert_same(&records, &sorted(&input));
    // The overlap makes the merge hold much more than a chunk.
    assert!(end.peak_pending > input.len() / 4, "{}", end.peak_pending);
}

#[test]
fn order_beyond_a_small_window_is_reported_not_invented() {
    let input = sample_records();
    let mut by_channel = input.clone();
    by_channel.sort_by_key(|r| r.record.topic());
    let bytes = write_log("window.mcap", &by_channel, 4096);
    let reader = LogReader::new(ReadOptions { reorder_window: 16, ..ReadOptions::default() });
    let (records, end) = stream_all(&reader, &bytes);
    assert!(end.peak_pending <= 16 + 4096, "{}", end.peak_pending);
    let skipped: usize = end
        .report
        .issues
        .iter()
        .filter_map(|i| match i {
            ReadIssue::BeyondWindow { messages, window: 16, .. } => Some(*messages),
            _ => None,
        })
        .sum();
    assert!(skipped > 0, "{:?}", end.report.issues);
    // What was handed on is in order, and nothing else is lost.
    assert!(records.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
    assert_eq!(records.len() + skipped, input.len());
    assert_subsequence(&records, &sorted(&input));
}

#[test]
fn skipped_topics_are_not_handed_on_and_the_rest_is_unchanged() {
    use agv_log::Topic;
    let input = sample_records();
    let bytes = write_log("skip.mcap", &input, 4096);
    let mut stream = LogReader::default().open_bytes("skip", &bytes).unwrap();
    stream.skip_topics(&[Topic::Sonar, Topic::Truth]);
    let got: Vec<TimedRecord> = stream.by_ref().map(|r| r.unwrap()).collect();
    let end = stream.finish().unwrap();
    assert!(end.report.is_clean(), "{:?}", end.report.issues);
    let want: Vec<TimedRecord> = sorted(&input)
        .into_iter()
        .filter(|r| !matches!(r.record.topic(), Topic::Sonar | Topic::Truth))
        .collect();
    assert!(want.len() < input.len() && !want.is_empty());
    assert_same(&got, &want);
    assert_eq!(end.report.record_count, want.len());
}
