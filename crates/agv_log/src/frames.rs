//! Control frames from a log (DESIGN.md: a *frame* is one control
//! interval, the encoder tick plus the echoes since the previous tick).
//!
//! Definition used here, on records in reader order: frame `k` is the
//! encoder sample at tick time `t_k` plus every sonar echo with
//! `t_{k-1} ≤ log_time < t_k` (frame 0 takes every echo before the first
//! tick). An echo transmitted at the very instant of a tick belongs to the
//! next frame, since its time of flight is only known after the tick; the
//! reader's channel order (encoders before sonar at equal time) makes this
//! fall out of a single pass.

use agv_types::{ControlFrame, SonarEcho};

use crate::records::{LogRecord, TimedRecord};

/// Frames of a log and the echoes left after the last tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameAssembly {
    pub frames: Vec<ControlFrame>,
    /// Echoes after the last encoder tick (belonging to no frame).
    pub trailing_echoes: usize,
}

/// Frames built one record at a time, for a stream (the single
/// definition of a frame; [`assemble_frames`] is it over a slice).
#[derive(Debug, Clone, Default)]
pub struct FrameAssembler {
    pending: Vec<SonarEcho>,
}

impl FrameAssembler {
    /// Take the next record in reader order; an encoder tick completes a
    /// frame.
    pub fn push(&mut self, timed: &TimedRecord) -> Option<ControlFrame> {
        match &timed.record {
            LogRecord::Sonar(echo) => {
                self.pending.push(*echo);
                None
            }
            LogRecord::Encoders(sample) => Some(ControlFrame {
                stamp_ns: timed.log_time_ns,
                encoders: *sample,
                echoes: std::mem::take(&mut self.pending),
            }),
            _ => None,
        }
    }

    /// Echoes since the last tick (after the last record: trailing ones).
    pub fn pending_echoes(&self) -> usize {
        self.pending.len()
    }
}

/// Group records (sorted as [`crate::LogReader`] returns them) into frames.
pub fn assemble_frames(records: &[TimedRecord]) -> FrameAssembly {
    let mut assembler = FrameAssembler::default();
    let frames = records.iter().filter_map(|r| assembler.push(r)).collect();
    FrameAssembly { frames, trailing_echoes: assembler.pending_echoes() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::{EncoderSample, SensorId};

    fn enc(t: u64) -> TimedRecord {
        TimedRecord {
            log_time_ns: t,
            record: LogRecord::Encoders(EncoderSample {
                stamp_ns: t,
                left_counter: 1,
                right_counter: 2,
            }),
        }
    }
    fn echo(t: u64) -> TimedRecord {
        TimedRecord {
            log_time_ns: t,
            record: LogRecord::Sonar(SonarEcho {
                stamp_ns: t,
                sensor: SensorId::FrontLeft,
                tof_ticks: Some(9),
            }),
        }
    }

    #[test]
    fn echo_at_tick_time_goes_to_next_frame() {
        // Reader order at equal time: encoders before sonar.
        let recs = [echo(5), enc(100), echo(100), echo(150), enc(200), echo(250)];
        let a = assemble_frames(&recs);
        let stamps: Vec<Vec<u64>> =
            a.frames.iter().map(|f| f.echoes.iter().map(|e| e.stamp_ns).collect()).collect();
        assert_eq!(stamps, vec![vec![5], vec![100, 150]]);
        assert_eq!(a.frames[1].stamp_ns, 200);
        assert_eq!(a.trailing_echoes, 1);
    }

    #[test]
    fn empty_input_gives_no_frames() {
        assert_eq!(assemble_frames(&[]), FrameAssembly::default());
    }
}
