//! Log records of a simulated run: what the rig would record (vehicle,
//! queue, boards, run record, encoder ticks, raw echoes, wheel outputs,
//! the on-board state) plus the simulator's ground truth (the rig as it
//! physically is, `/sim/rig`; poses, echoes, notch passages), in log order.
//!
//! This is the one place a simulated run becomes log records: the CLI's
//! `simulate` and `bench`, and every test that needs a simulated log, go
//! through [`header_records`] and [`frame_records`] (or [`record_run`],
//! which runs the closed loop and collects both).
//!
//! Invariant: the header stores what the core ran — the commands of the
//! prepared queue (after `stpchk`), the path start it was validated from,
//! the estimate and bands it started with, whether board search ran and
//! the calibration texts — so that replaying the records with no
//! overrides reproduces every on-board state bit for bit (tested in
//! `crates/agv_replay/tests/determinism.rs` and
//! `tests/tests/experiments/determinism.rs`).

use agv_guidance::guidance::StepOutput;
use agv_log::{CommandQueue, LogRecord, RunRecord, StampedWheels, TimedRecord};
use agv_types::{ControlFrame, TruthSample};

use crate::closed_loop::{ClosedLoop, PrepareError, Prepared, SimSummary, Tables};
use crate::world::{SonarTruth, Truth};

/// The static records written at log time 0.
pub fn header_records(prepared: &Prepared) -> Vec<TimedRecord> {
    let g = &prepared.guidance;
    let at0 = |record| TimedRecord { log_time_ns: 0, record };
    vec![
        at0(LogRecord::vehicle(g.config.clone())),
        at0(LogRecord::Commands(CommandQueue {
            lines: prepared.queue_lines.clone(),
            commands: g.queue.commands.iter().map(|c| c.command.clone()).collect(),
        })),
        at0(LogRecord::Boards(prepared.boards.clone())),
        at0(LogRecord::Run(RunRecord {
            path_start: g.queue.initial,
            initial_estimate: g.initial_estimate,
            initial_bands: g.initial_bands,
            board_search: prepared.board_search,
            calibration: prepared.calibration.clone(),
        })),
        at0(LogRecord::Rig(Box::new(crate::rig::rig_record(
            &prepared.rig,
            &prepared.scenario_name,
            &prepared.rig_characterisation,
        )))),
    ]
}

impl Truth {
    /// The log's ground-truth sample at this tick.
    pub fn sample(&self) -> TruthSample {
        TruthSample {
            stamp_ns: self.stamp_ns,
            pose: self.pose,
            left_wheel_distance_m: Some(self.left_ground_m),
            right_wheel_distance_m: Some(self.right_ground_m),
        }
    }
}

/// The records of one closed-loop interval, in log order: the frame's
/// echoes (transmitted before its tick), the encoder tick, then the core's
/// outputs and the truth at the tick.
pub fn frame_records(
    frame: &ControlFrame,
    output: &StepOutput,
    truth: &Truth,
    sonar_truth: &SonarTruth,
) -> Vec<TimedRecord> {
    let mut out = Vec::with_capacity(2 * frame.echoes.len() + sonar_truth.passages.len() + 4);
    for e in &frame.echoes {
        out.push(TimedRecord { log_time_ns: e.stamp_ns, record: LogRecord::Sonar(*e) });
    }
    for e in &sonar_truth.echoes {
        out.push(TimedRecord { log_time_ns: e.stamp_ns, record: LogRecord::Echo(*e) });
    }
    for p in &sonar_truth.passages {
        out.push(TimedRecord { log_time_ns: p.stamp_ns, record: LogRecord::Passage(*p) });
    }
    let t = frame.stamp_ns;
    out.push(TimedRecord { log_time_ns: t, record: LogRecord::Encoders(frame.encoders) });
    out.push(TimedRecord {
        log_time_ns: t,
        record: LogRecord::Wheels(StampedWheels { stamp_ns: t, wheels: output.state.wheels }),
    });
    out.push(TimedRecord { log_time_ns: t, record: LogRecord::State(output.state.clone()) });
    out.push(TimedRecord {
        log_time_ns: t,
        record: LogRecord::Truth(TruthSample { stamp_ns: t, ..truth.sample() }),
    });
    out
}

/// A simulated run as log records.
#[derive(Debug, Clone)]
pub struct RecordedRun {
    /// Header records, then every frame's, in log order.
    pub records: Vec<TimedRecord>,
    pub summary: SimSummary,
}

/// Run a prepared scenario in closed loop for at most `max_frames` and
/// collect its records (the fixture of every test that needs a log).
pub fn record_run(
    prepared: &Prepared,
    tables: &Tables,
    max_frames: usize,
) -> Result<RecordedRun, PrepareError> {
    let mut closed_loop = ClosedLoop::new(prepared, tables.truth.clone())?;
    let mut records = header_records(prepared);
    let summary = closed_loop.run(max_frames, |s| {
        records.extend(frame_records(s.frame, s.output, s.truth, s.sonar_truth))
    });
    Ok(RecordedRun { records, summary })
}
