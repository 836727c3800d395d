//! Log records of a simulated run: what the rig would record (vehicle,
//! queue, boards, run record, encoder ticks, raw echoes, wheel outputs,
//! the on-board state) plus the simulator's ground truth.
//!
//! Invariant: replaying the records with no overrides reproduces every
//! on-board state bit for bit (tested in `tests/determinism.rs`).

use agv_guidance::guidance::StepOutput;
use agv_log::{CommandQueue, LogRecord, RunRecord, StampedWheels, TimedRecord, TruthSample};
use agv_sim::Truth;
use agv_sim::closed_loop::Prepared;
use agv_types::{BoardMap, ControlFrame};

use crate::replay::Calibration;

/// The static records written at log time 0.
pub fn header_records(
    prepared: &Prepared,
    queue_lines: &[String],
    boards: &BoardMap,
    board_search: bool,
    calibration: &Calibration,
) -> Vec<TimedRecord> {
    let g = &prepared.guidance;
    let at0 = |record| TimedRecord { log_time_ns: 0, record };
    vec![
        at0(LogRecord::vehicle(g.config.clone())),
        at0(LogRecord::Commands(CommandQueue {
            lines: queue_lines.to_vec(),
            commands: g.queue.commands.iter().map(|c| c.command.clone()).collect(),
        })),
        at0(LogRecord::Boards(boards.clone())),
        at0(LogRecord::Run(RunRecord {
            path_start: g.queue.initial,
            initial_estimate: g.initial_estimate,
            initial_bands: g.initial_bands,
            board_search,
            calibration: calibration.record.clone(),
        })),
    ]
}

/// The records of one closed-loop interval, in log order: the frame's
/// echoes (transmitted before its tick), the encoder tick, then the core's
/// outputs and the truth at the tick.
pub fn frame_records(frame: &ControlFrame, output: &StepOutput, truth: &Truth) -> Vec<TimedRecord> {
    let mut out = Vec::with_capacity(frame.echoes.len() + 4);
    for e in &frame.echoes {
        out.push(TimedRecord { log_time_ns: e.stamp_ns, record: LogRecord::Sonar(*e) });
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
        record: LogRecord::Truth(TruthSample {
            stamp_ns: t,
            pose: truth.pose,
            left_wheel_distance_m: Some(truth.left_ground_m),
            right_wheel_distance_m: Some(truth.right_ground_m),
        }),
    });
    out
}
