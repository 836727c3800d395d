//! Shared fixtures: a small synthetic run and byte-level helpers.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use agv_log::{
    CalibrationRecord, CommandQueue, LogRecord, LogWriter, RunRecord, StampedWheels, TimedRecord,
    TruthSample,
};
use agv_types::state::{PoseBands, Status, StepState};
use agv_types::{
    Board, BoardMap, Command, Direction, EncoderSample, Pose, SensorId, SonarEcho, VehicleConfig,
    WheelOutput,
};

pub const TICK_NS: u64 = 100_000_000;

/// A 40-tick run: static descriptions at 0, then per tick encoders, ten
/// echoes (one every 10 ms, some missing), wheels, state and truth.
/// A `/sim/rig` record: the default vehicle with one sensor 5 mm off.
pub fn sample_rig() -> agv_log::RigRecord {
    let config = VehicleConfig::default();
    let mut mounts = agv_types::geometry::SensorMount::all(&config.geometry).to_vec();
    mounts[3].lateral_m += 0.005;
    agv_log::RigRecord {
        scenario: "sample".into(),
        mounts,
        boards: BoardMap::default(),
        characterisation: "pears1989".into(),
        noise: agv_types::RigNoise {
            raw_to_filtered_sigma: 3.0,
            student_t_nu: Some(3),
            raw_ar_coefficient: 0.0,
            spurious_low_rate: 0.0,
        },
        air_temperature_c: 21.0,
        left_wheel_diameter_m: 0.2,
        right_wheel_diameter_m: 0.2,
        wheelbase_m: 0.72,
    }
}

pub fn sample_records() -> Vec<TimedRecord> {
    let mut out = vec![
        TimedRecord { log_time_ns: 0, record: LogRecord::vehicle(VehicleConfig::default()) },
        TimedRecord {
            log_time_ns: 0,
            record: LogRecord::Commands(CommandQueue {
                lines: vec!["LF,F,0.2,0.0,5.0,0.0".into(), "ST,0".into()],
                commands: vec![
                    Command::LineFollow {
                        direction: Direction::Forward,
                        speed_m_s: 0.2,
                        heading_rad: 0.0,
                        end_x_m: 5.0,
                        end_y_m: 0.0,
                        offset_m: None,
                    },
                    Command::Stop { wait_s: 0.0 },
                ],
            }),
        },
        TimedRecord {
            log_time_ns: 0,
            record: LogRecord::Boards(BoardMap {
                boards: vec![Board {
                    name: "B1".into(),
                    start_x_m: 0.5,
                    start_y_m: -1.0,
                    heading_rad: 0.0,
                    length_m: 4.0,
                    notch_centres_m: vec![1.0, 2.0, 3.0],
                    notch_length_m: 0.10,
                    notch_depth_m: 0.04,
                }],
            }),
        },
        TimedRecord { log_time_ns: 0, record: LogRecord::Run(sample_run()) },
        TimedRecord { log_time_ns: 0, record: LogRecord::Rig(Box::new(sample_rig())) },
    ];
    let sensors = [SensorId::RearRight, SensorId::FrontRight];
    for k in 1..=40u64 {
        let t = k * TICK_NS;
        let counts = (k * 3) as u32;
        out.push(TimedRecord {
            log_time_ns: t,
            record: LogRecord::Encoders(EncoderSample {
                stamp_ns: t,
                left_counter: counts,
                right_counter: counts + (k % 2) as u32,
            }),
        });
        for j in 0..10u64 {
            let te = t + j * 10_000_000;
            out.push(TimedRecord {
                log_time_ns: te,
                record: LogRecord::Sonar(SonarEcho {
                    stamp_ns: te,
                    sensor: sensors[(j % 2) as usize],
                    tof_ticks: if j == 7 { None } else { Some(2_400 + (k * 7 + j) as u32) },
                }),
            });
        }
        out.push(TimedRecord {
            log_time_ns: t,
            record: LogRecord::Wheels(StampedWheels {
                stamp_ns: t,
                wheels: WheelOutput {
                    left_steps_per_s: 1234.5,
                    right_steps_per_s: -0.1 * k as f64,
                },
            }),
        });
        let x = 0.02 * k as f64;
        let status = if k == 40 {
            let rule = agv_types::state::AbortRule::DistanceError { error_m: 1.0 + x };
            Status::Aborted { reason: agv_types::state::AbortReason::Rule(rule) }
        } else {
            Status::Running
        };
        out.push(TimedRecord {
            log_time_ns: t,
            record: LogRecord::State(StepState {
                stamp_ns: t,
                frame: k - 1,
                status,
                pose: Pose::new(x, 0.001 * k as f64, 6.2 + 0.001 * k as f64),
                remaining_m: 5.0 - x,
                k_p: 4.0,
                k_pd: 1.0,
                ..StepState::default()
            }),
        });
        out.push(TimedRecord {
            log_time_ns: t,
            record: LogRecord::Truth(TruthSample {
                stamp_ns: t,
                pose: Pose::new(x + 1e-3, 0.0, 0.1),
                left_wheel_distance_m: (k % 3 != 0).then_some(x),
                right_wheel_distance_m: (k % 3 != 0).then_some(x + 1e-4),
            }),
        });
        out.push(TimedRecord {
            log_time_ns: t,
            record: LogRecord::Echo(agv_log::EchoTruth {
                stamp_ns: t,
                sensor: agv_types::SensorId::RearRight,
                cause: agv_types::EchoCause::Surface,
                true_range_m: Some(0.5),
                incidence_rad: Some(0.01),
                reading_m: Some(0.501),
                expected_m: Some(0.5004),
                board: Some(0),
                notch: (k % 5 == 0).then_some(1),
            }),
        });
        if k % 10 == 0 {
            out.push(TimedRecord {
                log_time_ns: t,
                record: LogRecord::Passage(agv_log::NotchPassage {
                    stamp_ns: t,
                    sensor: agv_types::SensorId::FrontRight,
                    board: 0,
                    notch: (k / 10) as usize,
                    along_m: x,
                    true_range_m: 0.5,
                    incidence_rad: 0.0,
                    visible: k % 20 == 0,
                }),
            });
        }
    }
    out
}

/// The records sorted as the reader returns them.
pub fn sorted(records: &[TimedRecord]) -> Vec<TimedRecord> {
    let mut v: Vec<(usize, TimedRecord)> = records.iter().cloned().enumerate().collect();
    v.sort_by_key(|(i, r)| (r.log_time_ns, r.record.topic(), *i));
    v.into_iter().map(|(_, r)| r).collect()
}

pub fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("agv_log_tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Write records (in the given order) with a small chunk size so the file
/// has several chunks; returns the file bytes.
pub fn write_log(name: &str, records: &[TimedRecord], chunk_bytes: u64) -> Vec<u8> {
    let path = tmp(name);
    write_log_at(&path, records, chunk_bytes)
}

/// A unique file name per call (tests run in parallel).
pub fn unique(name: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    tmp(&format!("{n}_{name}"))
}

pub fn write_log_at(path: &Path, records: &[TimedRecord], chunk_bytes: u64) -> Vec<u8> {
    let mut w = LogWriter::create_with_chunk_size(path, chunk_bytes).unwrap();
    for r in records {
        w.write_at(r.log_time_ns, &r.record).unwrap();
    }
    w.finish().unwrap();
    std::fs::read(path).unwrap()
}

/// A top-level record: (offset, opcode, total length incl. 9-byte frame).
#[derive(Debug, Clone, Copy)]
pub struct Rec {
    pub offset: usize,
    pub opcode: u8,
    pub len: usize,
}

/// Top-level records of a well-formed file (magic to end magic).
pub fn records_of(buf: &[u8]) -> Vec<Rec> {
    let mut at = 8;
    let mut out = vec![];
    while at + 9 <= buf.len() - 8 {
        let opcode = buf[at];
        let len = u64::from_le_bytes(buf[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push(Rec { offset: at, opcode, len: 9 + len });
        at += 9 + len;
    }
    out
}

pub fn chunks_of(buf: &[u8]) -> Vec<Rec> {
    records_of(buf).into_iter().filter(|r| r.opcode == 0x06).collect()
}

pub fn set_u64(buf: &mut [u8], at: usize, v: u64) {
    buf[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

pub fn set_u32(buf: &mut [u8], at: usize, v: u32) {
    buf[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

/// Compare record lists, reporting only the first difference.
pub fn assert_same(got: &[TimedRecord], want: &[TimedRecord]) {
    if let Some(i) = (0..got.len().min(want.len())).find(|&i| got[i] != want[i]) {
        panic!("first difference at {i}:\n got  {:?}\n want {:?}", got[i], want[i]);
    }
    assert_eq!(got.len(), want.len(), "lengths differ");
}

/// A run record with small stand-in tables.
pub fn sample_run() -> RunRecord {
    let start = Pose::new(0.0, 0.0, 0.0);
    RunRecord {
        path_start: start,
        initial_estimate: Pose::new(0.01, -0.02, 0.001),
        initial_bands: PoseBands::around(start, 0.05, 0.05, 0.02),
        board_search: true,
        calibration: CalibrationRecord {
            name: "test".into(),
            mean_range_cm_csv: "true_distance_cm/incidence_deg,0\n20,21.0\n".into(),
            std_range_cm_csv: "true_distance_cm/incidence_deg,0\n20,0.1\n".into(),
            notch_threshold_csv: "distance_m,threshold\n0.2,0.4\n".into(),
        },
    }
}

/// `got` is `all` with some records left out, in the same order.
pub fn assert_subsequence(got: &[TimedRecord], all: &[TimedRecord]) {
    let mut it = all.iter();
    for g in got {
        assert!(it.any(|a| a == g), "record not in original (or out of order): {g:?}");
    }
}
