//! Load a scenario from `data/scenarios/`, resolve its files (relative to
//! the scenario's directory, as the CLI does), and run it in closed loop
//! on the simulated rig, recording per frame the core's output and the
//! simulator's ground truth.

use std::path::{Path, PathBuf};

use agv_guidance::guidance::{GuidanceEvent, StepOutput};
use agv_sim::Scenario;
use agv_sim::closed_loop::{ClosedLoop, Prepared, SimSummary, Tables, prepare};
use agv_sim::scenario::{BoardsSource, VehicleSource};
use agv_types::{BoardMap, Pose, VehicleConfig};

pub fn scenario_path(name: &str) -> PathBuf {
    agv_system_tests::workspace_root().join("data/scenarios").join(name)
}

/// The shipped calibration, which the simulated rig also follows.
pub fn tables() -> Tables {
    Tables::shipped().unwrap()
}

/// Why a scenario could not be prepared; every message names the
/// scenario's source.
#[derive(Debug, thiserror::Error)]
pub enum SupportError {
    #[error("{0}")]
    Scenario(#[from] agv_types::config::ConfigError),
    #[error("{source_name}: cannot read {path}: {error}")]
    Read { source_name: String, path: PathBuf, error: std::io::Error },
    #[error("{source_name}: {error}")]
    Vehicle { source_name: String, error: agv_types::config::ConfigError },
    #[error("{source_name}: {error}")]
    Boards { source_name: String, error: agv_types::board::BoardMapError },
    /// Most of prepare's errors already name the source.
    #[error("{}", named(source_name, &error.to_string()))]
    Prepare { source_name: String, error: agv_sim::closed_loop::PrepareError },
}

fn named(source_name: &str, message: &str) -> String {
    if message.starts_with(source_name) {
        message.to_string()
    } else {
        format!("{source_name}: {message}")
    }
}

/// Parse, resolve and prepare a scenario given as text; every error names
/// `source` and the problem.
pub fn prepare_text(text: &str, source: &str, dir: &Path) -> Result<Prepared, SupportError> {
    let scenario = Scenario::from_toml_str(text, source)?;
    let source_name = || source.to_string();
    let read = |p: &str| {
        let path = dir.join(p);
        std::fs::read_to_string(&path)
            .map(|t| (t, path.display().to_string()))
            .map_err(|error| SupportError::Read { source_name: source_name(), path, error })
    };
    let vehicle = match scenario.vehicle_source() {
        VehicleSource::Inline(v) => v.clone(),
        VehicleSource::File(p) => {
            let (t, name) = read(p)?;
            VehicleConfig::from_toml_str(&t, &name)
                .map_err(|error| SupportError::Vehicle { source_name: source_name(), error })?
        }
        VehicleSource::Default => VehicleConfig::default(),
    };
    let boards = match scenario.boards_source() {
        BoardsSource::Inline(b) => BoardMap { boards: b.to_vec() },
        BoardsSource::File(p) => {
            let (t, name) = read(p)?;
            BoardMap::from_toml_str(&t, &name)
                .map_err(|error| SupportError::Boards { source_name: source_name(), error })?
        }
        BoardsSource::None => BoardMap::default(),
    };
    prepare(&scenario, source, vehicle, boards, &tables())
        .map_err(|error| SupportError::Prepare { source_name: source_name(), error })
}

pub fn prepare_file(name: &str) -> Result<Prepared, SupportError> {
    let path = scenario_path(name);
    let text = std::fs::read_to_string(&path).map_err(|error| SupportError::Read {
        source_name: name.to_string(),
        path: path.clone(),
        error,
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    prepare_text(&text, &path.display().to_string(), dir)
}

/// One frame of a run.
#[derive(Debug, Clone)]
pub struct Frame {
    pub t_s: f64,
    pub truth: Pose,
    /// The echoes of the frame the core stepped on.
    pub echoes: Vec<agv_types::SonarEcho>,
    pub output: StepOutput,
}

#[derive(Debug)]
pub struct Run {
    pub frames: Vec<Frame>,
    pub summary: SimSummary,
}

impl Run {
    /// Time at which command `index` started (its CommandStarted event; 0
    /// for the first command).
    pub fn command_start_s(&self, index: usize) -> f64 {
        if index == 0 {
            return 0.0;
        }
        self.frames
            .iter()
            .find(|f| {
                f.output.events.iter().any(
                    |e| matches!(e, GuidanceEvent::CommandStarted { index: i, .. } if *i == index),
                )
            })
            .map(|f| f.t_s)
            .unwrap_or_else(|| panic!("command {index} never started"))
    }

    pub fn last(&self) -> &Frame {
        self.frames.last().unwrap()
    }

    pub fn corrections(&self) -> usize {
        self.frames
            .iter()
            .flat_map(|f| &f.output.events)
            .filter(|e| matches!(e, GuidanceEvent::Corrected { .. }))
            .count()
    }
}

pub fn run_prepared(prepared: &Prepared) -> Run {
    let mut cl = ClosedLoop::new(prepared, tables().truth).unwrap();
    let mut frames = Vec::with_capacity(prepared.max_frames);
    let summary = cl.run(prepared.max_frames, |s| {
        frames.push(Frame {
            t_s: s.truth.stamp_ns as f64 * 1e-9,
            truth: s.truth.pose,
            echoes: s.frame.echoes.clone(),
            output: s.output.clone(),
        })
    });
    Run { frames, summary }
}

pub fn run_file(name: &str) -> Run {
    let prepared = prepare_file(name).unwrap_or_else(|e| panic!("{e}"));
    run_prepared(&prepared)
}

/// Signed angle a − b wrapped to (−π, π].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI { d - std::f64::consts::TAU } else { d }
}
