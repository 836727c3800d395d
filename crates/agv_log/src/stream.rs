//! [`RecordStream`]: the records of a log in log-time order, read while
//! they are handed on.
//!
//! Invariants:
//! * Memory is bounded by the chunks being merged and the reordering
//!   window ([`crate::ReadOptions::reorder_window`]), not by the log's
//!   length: a chunk is loaded only when its start time (from the chunk
//!   index, or the chunk's own header on the linear path) is due, and a
//!   record is handed on once no chunk still to load can hold an earlier
//!   one. With truthful chunk times the order is exactly the sort by (log
//!   time, channel order, sequence, file position) whatever the chunk
//!   layout; a record that arrives after a later one was handed on (a
//!   chunk header that lies, or overlap beyond the window) is skipped and
//!   counted in a [`ReadIssue::BeyondWindow`].
//! * Every guarantee of the reader's damage handling holds (see
//!   [`crate::reader`]); a panic of a dependency is contained per step.
//! * The path is chosen before the first record: *indexed* when the
//!   summary is usable and indexes every chunk the walk over the data
//!   section finds; otherwise *linear* over the union of the walked chunks
//!   and the indexed ones past the walk's end.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use std::panic::{AssertUnwindSafe, catch_unwind};

use mcap::records::op;

use crate::records::{LogRecord, TimedRecord, Topic};
use crate::report::{ReadError, ReadIssue, ReadPath, ReadReport};
use crate::scan::{
    ChannelInfo, Found, HEADER_CAP, IndexedRecordError, SummaryIndex, chunk_records, contained,
    indexed_record, panic_message, top_level,
};
use crate::source::{FrameHead, Source, SourceError, frame_head, read_body};
use crate::{FORMAT_VERSION, METADATA_FORMAT, ReadMode, ReadOptions};

/// A chunk or lone message still to be read.
#[derive(Debug, Clone, Copy)]
struct Unit {
    offset: u64,
    start_ns: u64,
    opcode: u8,
    /// From the chunk index: the record's length to check, and the data
    /// section's end. `None` for a record the walk framed itself.
    indexed: Option<(u64, u64)>,
}

/// Sort key of a record: (log time, channel order, sequence, file
/// position).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Key {
    log_time_ns: u64,
    topic: Topic,
    sequence: u32,
    unit_offset: u64,
    position: u32,
}

#[derive(Debug)]
struct Pending {
    key: Key,
    record: LogRecord,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key.cmp(&other.key)
    }
}

/// Why a unit could not be read: damage (reported, skipped) or I/O.
enum LoadError {
    Bad(String),
    Io(std::io::Error),
}

impl From<SourceError> for LoadError {
    fn from(e: SourceError) -> Self {
        match e {
            SourceError::Io(e) => LoadError::Io(e),
            other => LoadError::Bad(other.to_string()),
        }
    }
}

/// The records of one loaded unit, sorted, handed on from the front; the
/// merge's heap orders runs by their head.
#[derive(Debug)]
struct Run {
    head: Pending,
    rest: std::vec::IntoIter<Pending>,
}

impl PartialEq for Run {
    fn eq(&self, other: &Self) -> bool {
        self.head == other.head
    }
}
impl Eq for Run {}
impl PartialOrd for Run {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Run {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.head.cmp(&other.head)
    }
}

/// Records skipped because a later one had already been handed on.
#[derive(Debug, Clone, Copy)]
struct Late {
    messages: usize,
    first_log_time_ns: u64,
    passed_ns: u64,
}

/// The records of a log, streamed; see the module docs. Iterate it, then
/// take the [`ReadReport`] with [`RecordStream::finish`].
pub struct RecordStream<'a> {
    name: String,
    src: Box<dyn Source + 'a>,
    max_chunk_bytes: u64,
    window: usize,
    units: Vec<Unit>,
    next_unit: usize,
    /// Loaded units not yet handed on, by their next record.
    runs: BinaryHeap<Reverse<Run>>,
    /// Records of the unit being loaded, and its first and last time per
    /// topic.
    loading: Vec<Pending>,
    loading_spans: [Option<(u64, u64)>; Topic::ALL.len()],
    /// Records in `runs`.
    pending: usize,
    /// Channels resolved to an agvtool topic.
    topics: BTreeMap<u16, Topic>,
    /// Topics the consumer does not want: framed, not decoded, not handed
    /// on (`skip_topics`).
    skipped: [bool; Topic::ALL.len()],
    channels: BTreeMap<u16, ChannelInfo>,
    /// Per unit (by file offset) and topic: first and last log time, to
    /// report time going backwards in file order across units.
    spans: BTreeMap<u64, [Option<(u64, u64)>; Topic::ALL.len()]>,
    seen: [bool; Topic::ALL.len()],
    unknown: BTreeMap<u16, (Option<String>, usize, String)>,
    last_key: Option<Key>,
    late: Option<Late>,
    issues: Vec<ReadIssue>,
    read_path: ReadPath,
    format_version: Option<u32>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    expected: BTreeMap<Topic, u64>,
    emitted: usize,
    peak_pending: usize,
    done: bool,
}

impl std::fmt::Debug for RecordStream<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordStream")
            .field("name", &self.name)
            .field("read_path", &self.read_path)
            .field("units", &self.units.len())
            .field("next_unit", &self.next_unit)
            .field("pending", &self.pending)
            .field("emitted", &self.emitted)
            .finish_non_exhaustive()
    }
}

/// What a finished stream leaves: the report and the file's metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamEnd {
    pub report: ReadReport,
    /// The file's MCAP metadata records by name (the first of a name wins).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Most records held at once while merging (the window used).
    pub peak_pending: usize,
}

impl<'a> RecordStream<'a> {
    /// Plan the read: header, summary, walk, version check.
    pub(crate) fn open(
        name: &str,
        mut src: Box<dyn Source + 'a>,
        options: &ReadOptions,
    ) -> Result<Self, ReadError> {
        let s: &mut dyn Source = &mut *src;
        let header_issue = crate::scan::header(s, name)?;
        let Plan { summary, read_path, mut units, mut channels, mut metadata_found, mut issues } =
            plan(s, name, options)?;
        issues.splice(0..0, header_issue);
        let mut expected = BTreeMap::new();
        if let Some(index) = &summary {
            // Channel records live in the chunks; if the one holding them
            // is lost, the summary's copies still name the channels.
            for (id, info) in &index.channels {
                channels.entry(*id).or_insert_with(|| info.clone());
            }
            for (id, count) in &index.channel_message_counts {
                if let Some(topic) = index.channels.get(id).and_then(|c| Topic::from_name(&c.topic))
                {
                    *expected.entry(topic).or_insert(0) += count;
                }
            }
            for mi in &index.metadata_indexes {
                if metadata_found.iter().any(|(at, _, _)| *at == mi.offset) {
                    continue;
                }
                let body = indexed_record(s, mi.offset, mi.length, index.data_end, op::METADATA)
                    .map_err(|e| e.to_string())
                    .and_then(|head| read_body(s, &head, HEADER_CAP).map_err(|e| e.to_string()));
                match body {
                    Ok(body) => match top_level(mi.offset, op::METADATA, &body) {
                        Found::Metadata { name, entries } => {
                            metadata_found.push((mi.offset, name, entries))
                        }
                        Found::Issue(issue) => issues.push(issue),
                        _ => {}
                    },
                    Err(reason) => issues.push(ReadIssue::BadRecord { offset: mi.offset, reason }),
                }
            }
        }
        metadata_found.sort_by_key(|m| m.0);
        let format_version = check_versions(name, &metadata_found)?;
        let mut metadata = BTreeMap::new();
        for (_, key, entries) in metadata_found {
            metadata.entry(key).or_insert(entries);
        }
        units.sort_by_key(|u| (u.start_ns, u.offset));
        Ok(Self {
            name: name.to_string(),
            src,
            max_chunk_bytes: options.max_chunk_bytes,
            window: options.reorder_window.max(1),
            units,
            next_unit: 0,
            runs: BinaryHeap::new(),
            loading: Vec::new(),
            loading_spans: [None; Topic::ALL.len()],
            pending: 0,
            topics: BTreeMap::new(),
            skipped: [false; Topic::ALL.len()],
            channels,
            spans: BTreeMap::new(),
            seen: [false; Topic::ALL.len()],
            unknown: BTreeMap::new(),
            last_key: None,
            late: None,
            issues,
            read_path,
            format_version,
            metadata,
            expected,
            emitted: 0,
            peak_pending: 0,
            done: false,
        })
    }

    /// Do not decode or hand on messages of `topics` (a consumer that
    /// does not need them, e.g. replay and the simulator's per-echo
    /// truth): they are still framed inside their chunks, so damage is
    /// found as before, but their JSON is never parsed. Call before the
    /// first record.
    pub fn skip_topics(&mut self, topics: &[Topic]) {
        for t in topics {
            self.skipped[t.index()] = true;
        }
    }

    /// Name of the file (or buffer) read.
    pub fn source(&self) -> &str {
        &self.name
    }

    /// The path chosen.
    pub fn read_path(&self) -> ReadPath {
        self.read_path
    }

    /// The file's metadata records by name (known before the first record).
    pub fn metadata(&self) -> &BTreeMap<String, BTreeMap<String, String>> {
        &self.metadata
    }

    /// Messages on `topic` according to the summary's statistics (`None`
    /// without a usable summary): for progress bars.
    pub fn expected_messages(&self, topic: Topic) -> Option<u64> {
        self.expected.get(&topic).copied()
    }

    /// Whether a channel of `topic` is known so far (from the summary, or
    /// the chunks read).
    pub fn has_channel(&self, topic: Topic) -> bool {
        self.channels.values().any(|c| c.topic == topic.name())
    }

    /// Issues found so far (complete once the stream is exhausted).
    pub fn issues(&self) -> &[ReadIssue] {
        &self.issues
    }

    /// Drain what is left and give the report (the metadata is moved out:
    /// call once).
    pub fn finish(&mut self) -> Result<StreamEnd, ReadError> {
        for r in self.by_ref() {
            r?;
        }
        Ok(StreamEnd {
            report: ReadReport {
                source: self.name.clone(),
                read_path: self.read_path,
                format_version: self.format_version,
                record_count: self.emitted,
                issues: std::mem::take(&mut self.issues),
            },
            metadata: std::mem::take(&mut self.metadata),
            peak_pending: self.peak_pending,
        })
    }

    fn step(&mut self) -> Option<Result<TimedRecord, ReadError>> {
        loop {
            let due = self.units.get(self.next_unit).copied().filter(|u| match self.runs.peek() {
                None => true,
                Some(Reverse(min)) => {
                    u.start_ns <= min.head.key.log_time_ns && self.pending < self.window
                }
            });
            let Some(unit) = due else { break };
            self.next_unit += 1;
            if let Err(e) = self.load(unit) {
                self.done = true;
                return Some(Err(e));
            }
        }
        self.peak_pending = self.peak_pending.max(self.pending);
        let Some(mut top) = self.runs.peek_mut() else {
            self.done = true;
            return self.conclude().map(Err);
        };
        let p = match top.0.rest.next() {
            Some(next) => std::mem::replace(&mut top.0.head, next),
            None => std::collections::binary_heap::PeekMut::pop(top).0.head,
        };
        self.pending -= 1;
        self.last_key = Some(p.key);
        self.emitted += 1;
        Some(Ok(TimedRecord { log_time_ns: p.key.log_time_ns, record: p.record }))
    }

    /// Frame the unit's record: through the index (checked against it)
    /// or as the walk framed it.
    fn frame(&mut self, unit: Unit) -> Result<FrameHead, LoadError> {
        let src: &mut dyn Source = &mut *self.src;
        match unit.indexed {
            Some((length, data_end)) => {
                indexed_record(src, unit.offset, length, data_end, unit.opcode).map_err(|e| match e
                {
                    IndexedRecordError::Read(SourceError::Io(e)) => LoadError::Io(e),
                    other => LoadError::Bad(other.to_string()),
                })
            }
            None => frame_head(src, unit.offset, u64::MAX).map_err(LoadError::from),
        }
    }

    /// Read one unit into the pending heap.
    fn load(&mut self, unit: Unit) -> Result<(), ReadError> {
        let cap = if unit.opcode == op::CHUNK { self.max_chunk_bytes } else { HEADER_CAP };
        let body = match self
            .frame(unit)
            .and_then(|head| read_body(&mut *self.src, &head, cap).map_err(LoadError::from))
        {
            Ok(body) => body,
            Err(LoadError::Io(source)) => {
                return Err(ReadError::Io { path: self.name.clone(), source });
            }
            Err(LoadError::Bad(reason)) => {
                self.issues.push(bad(unit, reason));
                return Ok(());
            }
        };
        let mut position = 0u32;
        let mut fatal = None;
        let mut handle = |this: &mut Self, f: Found<'_>| match f {
            Found::Channel { id, info } => {
                this.channels.entry(id).or_insert(info);
            }
            Found::Message { channel_id, sequence, log_time_ns, data } => {
                position += 1;
                let at = Key {
                    log_time_ns,
                    topic: Topic::Vehicle,
                    sequence,
                    unit_offset: unit.offset,
                    position,
                };
                if let Err(e) = this.accept(at, channel_id, &data) {
                    fatal.get_or_insert(e);
                }
            }
            Found::Metadata { .. } | Found::Other => {}
            Found::Issue(issue) => this.issues.push(issue),
        };
        if unit.opcode == op::CHUNK {
            let max = self.max_chunk_bytes;
            if let Some(issue) = chunk_records(unit.offset, &body, max, |f| handle(self, f)) {
                self.issues.push(issue);
            }
        } else {
            let f = top_level(unit.offset, unit.opcode, &body);
            handle(self, f);
        }
        // Sorted within the unit (a stable, adaptive sort: linear when the
        // writer kept time order), then merged with the others by head.
        let spans = std::mem::replace(&mut self.loading_spans, [None; Topic::ALL.len()]);
        if spans.iter().any(Option::is_some) {
            self.spans.insert(unit.offset, spans);
        }
        let mut records = std::mem::take(&mut self.loading);
        records.sort_by_key(|p| p.key);
        self.pending += records.len();
        let mut rest = records.into_iter();
        if let Some(head) = rest.next() {
            self.runs.push(Reverse(Run { head, rest }));
        }
        fatal.map_or(Ok(()), Err)
    }

    /// Resolve, decode and queue one message.
    /// `at` holds the message's place; its topic is resolved here.
    fn accept(&mut self, at: Key, channel_id: u16, data: &[u8]) -> Result<(), ReadError> {
        let Key { log_time_ns, unit_offset, .. } = at;
        let topic = match self.topics.get(&channel_id) {
            Some(t) => Ok(*t),
            None => self.resolve(channel_id),
        };
        let topic = match topic {
            Ok(t) if self.skipped[t.index()] => {
                self.seen[t.index()] = true;
                return Ok(());
            }
            Ok(t) => t,
            Err((topic, reason)) => {
                self.unknown.entry(channel_id).or_insert((topic, 0, reason)).1 += 1;
                return Ok(());
            }
        };
        let span = &mut self.loading_spans[topic.index()];
        match span {
            None => *span = Some((log_time_ns, log_time_ns)),
            Some((_, last)) => {
                if log_time_ns < *last {
                    self.issues.push(ReadIssue::OutOfOrder {
                        topic: topic.name(),
                        log_time_ns,
                        previous_ns: *last,
                    });
                }
                *last = log_time_ns;
            }
        }
        let record = match contained(|| LogRecord::from_json(topic, data)) {
            Ok(Ok(record)) => record,
            Ok(Err(e)) => {
                self.issues.push(ReadIssue::UndecodableMessage {
                    topic: topic.name().to_string(),
                    log_time_ns,
                    offset: unit_offset,
                    reason: e.to_string(),
                });
                return Ok(());
            }
            Err(panic) => {
                self.issues.push(ReadIssue::ContainedPanic {
                    offset: unit_offset,
                    message: panic.message,
                });
                return Ok(());
            }
        };
        let record = match record {
            LogRecord::Vehicle(v) => {
                if v.format_version > FORMAT_VERSION {
                    return Err(ReadError::UnsupportedVersion {
                        path: self.name.clone(),
                        offset: unit_offset,
                        found: v.format_version,
                        supported: FORMAT_VERSION,
                    });
                }
                LogRecord::Vehicle(Box::new((*v).upgraded()))
            }
            other => other,
        };
        if let Some(stamp_ns) = record.stamp_ns()
            && stamp_ns != log_time_ns
        {
            self.issues.push(ReadIssue::StampMismatch {
                topic: topic.name(),
                log_time_ns,
                stamp_ns,
            });
        }
        self.seen[topic.index()] = true;
        let key = Key { topic, ..at };
        if self.last_key.is_some_and(|last| key < last) {
            let passed_ns = self.last_key.map_or(0, |k| k.log_time_ns);
            let late = self.late.get_or_insert(Late {
                messages: 0,
                first_log_time_ns: log_time_ns,
                passed_ns,
            });
            late.messages += 1;
            return Ok(());
        }
        self.loading.push(Pending { key, record });
        Ok(())
    }

    /// The topic of a channel (cached once known), or why its messages
    /// are skipped.
    fn resolve(&mut self, channel_id: u16) -> Result<Topic, (Option<String>, String)> {
        let topic = match self.channels.get(&channel_id) {
            None => Err((None, "no channel record".to_string())),
            Some(c) => match Topic::from_name(&c.topic) {
                None => Err((Some(c.topic.clone()), "not an agvtool topic".to_string())),
                Some(_) if c.encoding != "json" => Err((
                    Some(c.topic.clone()),
                    format!("message encoding {:?}, not json", c.encoding),
                )),
                Some(t) => Ok(t),
            },
        }?;
        self.topics.insert(channel_id, topic);
        Ok(topic)
    }

    /// End-of-stream issues; the error when nothing was readable.
    fn conclude(&mut self) -> Option<ReadError> {
        // Time going backwards between units, in file order.
        let mut last: [Option<u64>; Topic::ALL.len()] = [None; Topic::ALL.len()];
        for spans in std::mem::take(&mut self.spans).values() {
            for (topic, span) in Topic::ALL.iter().zip(spans) {
                let Some((first, end)) = *span else { continue };
                if let Some(previous_ns) = last[topic.index()]
                    && first < previous_ns
                {
                    self.issues.push(ReadIssue::OutOfOrder {
                        topic: topic.name(),
                        log_time_ns: first,
                        previous_ns,
                    });
                }
                last[topic.index()] = Some(end);
            }
        }
        if let Some(late) = self.late.take() {
            self.issues.push(ReadIssue::BeyondWindow {
                messages: late.messages,
                log_time_ns: late.first_log_time_ns,
                passed_ns: late.passed_ns,
                window: self.window,
            });
        }
        for (channel_id, (topic, messages, reason)) in std::mem::take(&mut self.unknown) {
            self.issues.push(ReadIssue::UnknownChannel { channel_id, topic, messages, reason });
        }
        for required in Topic::REQUIRED {
            if !self.seen[required.index()] {
                self.issues.push(ReadIssue::MissingChannel { topic: required.name() });
            }
        }
        if self.emitted == 0
            && let Some(first) = self.issues.iter().find(|i| i.is_damage())
        {
            return Some(ReadError::Damaged {
                path: self.name.clone(),
                offset: first.offset().unwrap_or(0),
                reason: format!("no message readable; first damage: {first}"),
            });
        }
        None
    }
}

impl Iterator for RecordStream<'_> {
    type Item = Result<TimedRecord, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match catch_unwind(AssertUnwindSafe(|| self.step())) {
            Ok(item) => item,
            Err(payload) => {
                self.done = true;
                Some(Err(ReadError::Panic {
                    path: self.name.clone(),
                    message: panic_message(&payload),
                }))
            }
        }
    }
}

/// Which records a read will load, and what planning found.
struct Plan {
    summary: Option<SummaryIndex>,
    read_path: ReadPath,
    units: Vec<Unit>,
    channels: BTreeMap<u16, ChannelInfo>,
    /// (offset, name, entries) of the metadata records the walk found.
    metadata_found: Vec<(u64, String, BTreeMap<String, String>)>,
    issues: Vec<ReadIssue>,
}

/// Choose the path (module docs) and the units to load.
fn plan(s: &mut dyn Source, name: &str, options: &ReadOptions) -> Result<Plan, ReadError> {
    let io = |source| ReadError::Io { path: name.to_string(), source };
    let cap = options.max_chunk_bytes;
    let mut plan = Plan {
        summary: None,
        read_path: ReadPath::Linear,
        units: Vec::new(),
        channels: BTreeMap::new(),
        metadata_found: Vec::new(),
        issues: Vec::new(),
    };
    if options.mode == ReadMode::IndexedOnly {
        let index = crate::scan::summary(s, cap)
            .map_err(|source| ReadError::NoSummary { path: name.to_string(), source })?;
        plan.units.extend(index_units(&index));
        plan.summary = Some(index);
        plan.read_path = ReadPath::Indexed;
        return Ok(plan);
    }
    let walk = crate::scan::walk(s).map_err(io)?;
    plan.channels = walk.channels;
    plan.metadata_found = walk.metadata;
    let summary = crate::scan::summary(s, cap);
    if options.mode == ReadMode::LinearOnly {
        plan.units.extend(walk.units.iter().map(walked_unit));
        plan.issues.extend(walk.issues);
        plan.summary = summary.ok();
        return Ok(plan);
    }
    let index = match summary {
        Err(e) => {
            plan.issues.push(ReadIssue::SummaryUnusable { reason: e.to_string() });
            plan.units.extend(walk.units.iter().map(walked_unit));
            plan.issues.extend(walk.issues);
            return Ok(plan);
        }
        Ok(index) => index,
    };
    let merged = merge_units(&index, &walk.units);
    if merged.unindexed.is_empty() && merged.mismatched.is_empty() {
        plan.units.extend(index_units(&index));
        plan.read_path = ReadPath::Indexed;
    } else {
        let disagree = if merged.mismatched.is_empty() {
            String::new()
        } else {
            format!(", and {} index entr(ies) disagree with the records", merged.mismatched.len())
        };
        plan.issues.push(ReadIssue::SummaryUnusable {
            reason: format!(
                "the summary indexes {} chunk(s); the data section holds {} more it does not index{disagree}",
                index.chunk_indexes.len(),
                merged.unindexed.len(),
            ),
        });
        plan.issues.extend(merged.mismatched);
        plan.issues.extend(walk.issues);
        plan.units = merged.units;
    }
    plan.summary = Some(index);
    Ok(plan)
}

fn bad(unit: Unit, reason: String) -> ReadIssue {
    if unit.opcode == op::CHUNK {
        ReadIssue::BadChunk { offset: unit.offset, reason }
    } else {
        ReadIssue::BadRecord { offset: unit.offset, reason }
    }
}

fn index_units(index: &SummaryIndex) -> impl Iterator<Item = Unit> + '_ {
    index.chunk_indexes.iter().map(|ci| index_unit(index, ci))
}

fn walked_unit(w: &crate::scan::Walked) -> Unit {
    Unit { offset: w.offset, start_ns: w.start_ns, opcode: w.opcode, indexed: None }
}

/// The summary's chunks against the walk's.
struct Merged {
    units: Vec<Unit>,
    /// Walked records the summary does not index.
    unindexed: Vec<u64>,
    /// Index entries whose length disagrees with the record there.
    mismatched: Vec<ReadIssue>,
}

/// The union of the walked records and the indexed chunks: a walked record
/// is read as framed; an index entry the walk did not reach (it stopped at
/// damage) or that is not at a record boundary is read, and checked,
/// through the index.
fn merge_units(index: &SummaryIndex, walked: &[crate::scan::Walked]) -> Merged {
    let by_offset: BTreeMap<u64, &crate::scan::Walked> =
        walked.iter().map(|w| (w.offset, w)).collect();
    let mut units: Vec<Unit> = walked.iter().map(walked_unit).collect();
    let mut indexed = std::collections::BTreeSet::new();
    let mut mismatched = Vec::new();
    for ci in &index.chunk_indexes {
        match by_offset.get(&ci.chunk_start_offset) {
            Some(w) if w.opcode == op::CHUNK && w.length == ci.chunk_length => {
                indexed.insert(w.offset);
            }
            Some(w) => mismatched.push(ReadIssue::BadChunk {
                offset: ci.chunk_start_offset,
                reason: format!(
                    "record is {} bytes (opcode {:#04x}), index says {}",
                    w.length, w.opcode, ci.chunk_length
                ),
            }),
            // Past where the walk stopped, or not at a record boundary:
            // read (and checked) through the index.
            None => {
                indexed.insert(ci.chunk_start_offset);
                units.push(index_unit(index, ci));
            }
        }
    }
    let unindexed = walked.iter().filter(|w| !indexed.contains(&w.offset)).map(|w| w.offset);
    let unindexed: Vec<u64> =
        unindexed.filter(|o| !mismatched.iter().any(|m| m.offset() == Some(*o))).collect();
    Merged { units, unindexed, mismatched }
}

fn index_unit(index: &SummaryIndex, ci: &mcap::records::ChunkIndex) -> Unit {
    Unit {
        offset: ci.chunk_start_offset,
        start_ns: ci.message_start_time,
        opcode: op::CHUNK,
        indexed: Some((ci.chunk_length, index.data_end)),
    }
}

/// The format version of the file; newer than ours is an error.
fn check_versions(
    name: &str,
    metadata: &[(u64, String, BTreeMap<String, String>)],
) -> Result<Option<u32>, ReadError> {
    let mut found = None;
    for (offset, key, entries) in metadata {
        if key != METADATA_FORMAT {
            continue;
        }
        let Some(text) = entries.get("format_version") else { continue };
        let version: u32 = text.trim().parse().map_err(|_| ReadError::Damaged {
            path: name.to_string(),
            offset: *offset,
            reason: format!("format_version {text:?} is not a number"),
        })?;
        if version > FORMAT_VERSION {
            return Err(ReadError::UnsupportedVersion {
                path: name.to_string(),
                offset: *offset,
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        found = Some(version);
    }
    Ok(found)
}
