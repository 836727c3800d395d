//! Characterisation logs → echo samples with their true distance and
//! incidence angle.
//!
//! A log is one of:
//!
//! * a **static test** (§4.6.2, §4.6.3): the vehicle stands still in front of
//!   a board. The set-point of each corner sensor is its true
//!   perpendicular distance and incidence angle to the board it faces,
//!   computed from the simulator truth and the board map
//!   ([`crate::geometry`]), or, for rig logs without truth, given by a
//!   [`crate::manifest::RunManifest`] entry (which takes precedence);
//! * a **board pass**: the truth pose moves; every transmit gets the truth
//!   interpolated to its time and its own distance and angle.
//!
//! Every transmit of a characterised sensor becomes one [`EchoSample`],
//! echo or not, so visibility (fraction of transmits with an accepted
//! echo) can be measured. Ranges are computed as the rig does (§6.17,
//! `agv_guidance::sonar::ranging::Ranger` at the speed of sound of the
//! logged temperature, eq. 4.4); readings the ranger rejects count as no
//! echo.
//!
//! Invariant: samples of a log are in transmit-time order per sensor.

use std::path::{Path, PathBuf};

use agv_guidance::sonar::ranging::Ranger;
use agv_guidance::sound::speed_of_sound_m_s;
use agv_log::{LogReader, LogRecord, ReadError, TruthSample};
use agv_types::geometry::SensorMount;
use agv_types::{BoardMap, SensorId, SonarEcho, VehicleConfig};
use sha2::{Digest, Sha256};

use crate::geometry;
use crate::manifest::RunSpec;

/// How a sample's truth was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SampleSource {
    /// A static test (one set-point per sensor).
    Static,
    /// A moving board pass (truth per transmit).
    Pass,
}

impl SampleSource {
    pub fn name(self) -> &'static str {
        match self {
            SampleSource::Static => "static",
            SampleSource::Pass => "pass",
        }
    }
}

/// One transmit of one corner sensor with its truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EchoSample {
    /// Index of the log in the inputs.
    pub log: u32,
    pub sensor: SensorId,
    /// Time of the transmit.
    pub stamp_ns: u64,
    /// Raw time of flight (0.8 MHz ticks); `None` = no echo.
    pub tof_ticks: Option<u32>,
    /// The accepted range (m); `None` = no echo or rejected by the ranger.
    pub range_m: Option<f64>,
    pub true_distance_m: f64,
    pub incidence_rad: f64,
    /// Foot of the perpendicular along the board (m); NaN when the truth
    /// came from a manifest.
    pub along_m: f64,
    /// Distance of the foot from the nearest notch edge or board end (m);
    /// infinite when unknown (manifest).
    pub clearance_m: f64,
    /// Index of the board faced in the log's map; `u32::MAX` when the
    /// truth came from a manifest.
    pub board: u32,
    pub source: SampleSource,
}

/// The set-point of one sensor in a static test.
#[derive(Debug, Clone, PartialEq)]
pub struct SetPoint {
    pub sensor: SensorId,
    pub distance_m: f64,
    pub incidence_rad: f64,
    /// Distance of the foot from the nearest notch edge or board end (m).
    pub clearance_m: f64,
    /// From a manifest entry (line) rather than the truth.
    pub manifest_line: Option<usize>,
}

/// A log read and turned into samples.
#[derive(Debug, Clone)]
pub struct LogInput {
    pub path: PathBuf,
    /// SHA-256 of the file, lower-case hex.
    pub sha256: String,
    pub bytes: u64,
    pub source: SampleSource,
    pub config: VehicleConfig,
    pub boards: BoardMap,
    /// Range per timer tick at the logged temperature (m).
    pub tick_m: f64,
    pub setpoints: Vec<SetPoint>,
    pub samples: Vec<EchoSample>,
    /// Recoverable read issues (the reader's report).
    pub issues: Vec<String>,
    /// Transmits left out: the sensor faced no board, or outside the truth.
    pub transmits_without_truth: usize,
}

/// Why a log cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{0}")]
    Read(#[from] ReadError),
    #[error("{path}: no /agv/vehicle record (a required channel), cannot convert times of flight")]
    NoVehicle { path: String },
    #[error("{path}: no /agv/sonar echoes at all")]
    NoSonar { path: String },
    #[error("{path}: no /sim/truth and no manifest entry: the true distance and angle are unknown")]
    NoTruth { path: String },
    #[error("{path}: the logged temperature {temperature_c} °C gives no speed of sound (eq. 4.4)")]
    BadTemperature { path: String, temperature_c: f64 },
    #[error("{path}: no corner sensor faces a board in this static test")]
    NoBoardInView { path: String },
    #[error("{path}: no sensor in the manifest entry (line {line}) has echoes in this log")]
    NoManifestSensor { path: String, line: usize },
    #[error("{path}: no transmit of a corner sensor faces a board during the pass")]
    EmptyPass { path: String },
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of the file at `path` in lower-case hex, and its length.
fn sha256_of_file(path: &Path) -> std::io::Result<(String, u64)> {
    use std::io::Read as _;
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut total = 0u64;
    loop {
        let n = file.read(&mut buf)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        total += n as u64;
    }
    Ok((hex(&hasher.finalize()), total))
}

/// SHA-256 of `bytes` in lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Read the log at `path` (index `log` in the inputs). `specs` are its
/// manifest entries (possibly none).
pub fn load_log(path: &Path, log: u32, specs: &[&RunSpec]) -> Result<LogInput, InputError> {
    let name = path.display().to_string();
    // Streamed: the file's digest in one pass of 1 MiB reads, its records
    // a chunk at a time (neither holds the file).
    let io = |source| InputError::Io { path: name.clone(), source };
    let (sha256, bytes) = sha256_of_file(path).map_err(io)?;
    let mut stream = LogReader::default().open_path(path)?;
    let mut config = None;
    let mut boards = BoardMap::default();
    let mut echoes: Vec<SonarEcho> = Vec::new();
    let mut truth: Vec<TruthSample> = Vec::new();
    for r in stream.by_ref() {
        match r?.record {
            LogRecord::Vehicle(v) if config.is_none() => config = Some(v.config),
            LogRecord::Boards(b) => boards = b,
            LogRecord::Sonar(e) => echoes.push(e),
            LogRecord::Truth(t) => truth.push(t),
            _ => {}
        }
    }
    let report = stream.finish()?.report;
    let config = config.ok_or_else(|| InputError::NoVehicle { path: name.clone() })?;
    if echoes.is_empty() {
        return Err(InputError::NoSonar { path: name });
    }
    let temperature_c = config.sonar.temperature_c;
    let speed = speed_of_sound_m_s(temperature_c)
        .map_err(|_| InputError::BadTemperature { path: name.clone(), temperature_c })?;
    let ranger = Ranger::from_config(&config.sonar);
    let tick_m = speed / (2.0 * config.sonar.timer_tick_hz);
    let range = |e: &SonarEcho| ranger.range_m(e, speed).ok();
    let mut input = LogInput {
        path: path.to_path_buf(),
        sha256,
        bytes,
        source: SampleSource::Static,
        config,
        boards,
        tick_m,
        setpoints: Vec::new(),
        samples: Vec::new(),
        issues: report.issues.iter().map(|i| i.to_string()).collect(),
        transmits_without_truth: 0,
    };
    let geometry = input.config.geometry.clone();
    let mounts: Vec<SensorMount> =
        SensorId::ALL.into_iter().filter_map(|s| SensorMount::corner(s, &geometry)).collect();
    let sample = |e: &SonarEcho, v: (f64, f64, f64, f64), board: usize, source| EchoSample {
        log,
        sensor: e.sensor,
        stamp_ns: e.stamp_ns,
        tof_ticks: e.tof_ticks,
        range_m: range(e),
        true_distance_m: v.0,
        incidence_rad: v.1,
        along_m: v.2,
        clearance_m: v.3,
        board: u32::try_from(board).unwrap_or(u32::MAX),
        source,
    };

    if !specs.is_empty() {
        // Rig static test: the set-points come from the manifest.
        for spec in specs {
            let sensors: Vec<SensorId> = if spec.sensors.is_empty() {
                mounts
                    .iter()
                    .map(|m| m.sensor)
                    .filter(|s| echoes.iter().any(|e| e.sensor == *s && e.tof_ticks.is_some()))
                    .collect()
            } else {
                spec.sensors.clone()
            };
            let before = input.samples.len();
            for &sensor in &sensors {
                input.setpoints.push(SetPoint {
                    sensor,
                    distance_m: spec.distance_m,
                    incidence_rad: spec.incidence_rad,
                    clearance_m: f64::INFINITY,
                    manifest_line: Some(spec.line),
                });
                let v = (spec.distance_m, spec.incidence_rad, f64::NAN, f64::INFINITY);
                input.samples.extend(
                    echoes
                        .iter()
                        .filter(|e| e.sensor == sensor)
                        .map(|e| sample(e, v, usize::MAX, SampleSource::Static)),
                );
            }
            if input.samples.len() == before {
                return Err(InputError::NoManifestSensor { path: name, line: spec.line });
            }
        }
        return Ok(input);
    }
    truth.sort_by_key(|t| t.stamp_ns);
    let Some(first) = truth.first().copied() else {
        return Err(InputError::NoTruth { path: name });
    };
    if geometry::is_stationary(&truth) {
        for mount in &mounts {
            let sensor = mount.sensor;
            let Some(v) = geometry::view(mount, first.pose, &input.boards.boards) else { continue };
            input.setpoints.push(SetPoint {
                sensor,
                distance_m: v.true_distance_m,
                incidence_rad: v.incidence_rad,
                clearance_m: v.clearance_m,
                manifest_line: None,
            });
            let t = (v.true_distance_m, v.incidence_rad, v.along_m, v.clearance_m);
            input.samples.extend(
                echoes
                    .iter()
                    .filter(|e| e.sensor == sensor)
                    .map(|e| sample(e, t, v.board, SampleSource::Static)),
            );
        }
        if input.setpoints.is_empty() {
            return Err(InputError::NoBoardInView { path: name });
        }
        return Ok(input);
    }
    input.source = SampleSource::Pass;
    for e in &echoes {
        let Some(mount) = mounts.iter().find(|m| m.sensor == e.sensor) else { continue };
        let view = geometry::pose_at(&truth, e.stamp_ns)
            .and_then(|pose| geometry::view(mount, pose, &input.boards.boards));
        match view {
            Some(v) => input.samples.push(sample(
                e,
                (v.true_distance_m, v.incidence_rad, v.along_m, v.clearance_m),
                v.board,
                SampleSource::Pass,
            )),
            None => input.transmits_without_truth += 1,
        }
    }
    if input.samples.is_empty() {
        return Err(InputError::EmptyPass { path: name });
    }
    Ok(input)
}
