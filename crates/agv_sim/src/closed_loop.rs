//! The closed loop: the guidance core drives the simulated rig (DESIGN:
//! "the guidance core drives the simulated vehicle; the log holds what the
//! rig would record plus truth").
//!
//! [`prepare`] turns a scenario (with the vehicle, boards and tables the
//! caller resolved) into the rig and the core's setup, through the core's
//! one set-up path ([`agv_guidance::prepare`]: parsed, `stpchk`ed (§6.10),
//! validated (§6.7), checked for obstructing boards and, when corrections
//! are on, board-searched (§6.9) — without board search the core believes
//! it sees no board, exactly the uncorrected runs of §8.10.1).
//! [`ClosedLoop::run`] then steps both, frame by frame; [`crate::record`]
//! turns the run into log records.
//!
//! Invariant: a run is a pure function of (scenario, seed, tables).

use agv_guidance::guidance::{Guidance, GuidanceSetup, SetupError, StepOutput};
use agv_guidance::prepare::{QueueSource, SetupRequest};
use agv_types::calibration::{Calibration, CalibrationRecord, SonarCharacterisation};
use agv_types::config::ConfigError;
use agv_types::{BoardMap, ControlFrame, VehicleConfig};

use crate::scenario::Scenario;
use crate::sonar::Characterisation;
use crate::world::{Rig, RigSetup, SonarTruth, Truth};

/// The thesis' tables as the simulator's ground truth (§4.6.3): offset =
/// Table 4.1 − true distance, σ_filtered = Table 4.2.
///
/// The query is first put onto the table's measured region
/// ([`table_query`]): a distance or angle within [`TABLE_SNAP`] of a grid
/// line is taken *on* it, so floating rounding in the geometry (a sensor
/// exactly on a cell) never turns a measured cell into "no echo". *Our
/// extrapolation, for the simulator only*: below the table's first row
/// (20 cm) and down to the sonar's 10 cm floor (§8.3: shorter readings
/// are ignored) the sensor behaves like the first row, same offset and
/// spread; below 10 cm there is no echo. The core's tables
/// (`agv_types::calibration`) still refuse to extrapolate.
impl Characterisation for SonarCharacterisation {
    fn offset_m(&self, true_range_m: f64, incidence_rad: f64) -> Option<f64> {
        let (d, a) = table_query(self, true_range_m, incidence_rad)?;
        SonarCharacterisation::offset_m(self, d, a)
    }

    fn sigma_filtered_m(&self, true_range_m: f64, incidence_rad: f64) -> Option<f64> {
        let (d, a) = table_query(self, true_range_m, incidence_rad)?;
        self.std_range_m(d, a)
    }
}

/// Distances and angles this close to a grid line are taken on it
/// (metres and radians; far below the timer's 0.2 mm and any geometry
/// the scenarios set).
pub const TABLE_SNAP: f64 = 1e-6;

/// The simulator's sonar floor (§8.3: readings below 10 cm are ignored).
pub const SIM_RANGE_FLOOR_M: f64 = 0.10;

/// Where the simulator looks up `(range, |incidence|)` in `table` (see
/// the impl above): snapped onto a grid line within [`TABLE_SNAP`], the
/// first row below it down to [`SIM_RANGE_FLOOR_M`]; `None` below the
/// floor or for non-finite input.
pub fn table_query(
    table: &SonarCharacterisation,
    true_range_m: f64,
    incidence_rad: f64,
) -> Option<(f64, f64)> {
    if !(true_range_m.is_finite() && incidence_rad.is_finite()) {
        return None;
    }
    let snap = |v: f64, grid: &[f64]| {
        grid.iter().copied().find(|g| (v - g).abs() <= TABLE_SNAP).unwrap_or(v)
    };
    let first_row_m = table.distances_m().first().copied()?;
    let d = snap(true_range_m, table.distances_m());
    let d = if (SIM_RANGE_FLOOR_M..first_row_m).contains(&d) { first_row_m } else { d };
    if d < SIM_RANGE_FLOOR_M {
        return None;
    }
    Some((d, snap(incidence_rad.abs(), table.angles_rad())))
}

/// Why a scenario cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    /// The core's set-up refused the queue or the boards.
    #[error(transparent)]
    Setup(#[from] agv_guidance::prepare::PrepareError),
    /// The rig's own description is invalid.
    #[error(transparent)]
    Rig(#[from] ConfigError),
    /// The core refused the prepared set-up.
    #[error("{source_name}: guidance setup: {source}")]
    Guidance {
        source_name: String,
        #[source]
        source: SetupError,
    },
}

/// Tables the core and the rig use.
#[derive(Debug, Clone)]
pub struct Tables {
    /// What the rig's sonar physically does (ground truth).
    pub truth: SonarCharacterisation,
    /// What the core compensates with (the calibration under test).
    pub calibration: Calibration,
}

impl Tables {
    /// The shipped calibration, which the simulated rig also follows.
    pub fn shipped() -> Result<Self, agv_types::calibration::CalibrationSetError> {
        let calibration = Calibration::shipped()?;
        Ok(Self { truth: calibration.characterisation.clone(), calibration })
    }
}

/// A prepared run: the rig, the core's setup (from the core's one
/// [`agv_guidance::prepare::prepare`]) and what the log's header records.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub rig: RigSetup,
    pub guidance: GuidanceSetup,
    pub max_frames: usize,
    /// Whether `stpchk` appended a stop.
    pub appended_stop: bool,
    /// The queue as thesis text: the scenario's lines, plus the stop
    /// `stpchk` appended.
    pub queue_lines: Vec<String>,
    pub boards: BoardMap,
    /// Board search ran (corrections on).
    pub board_search: bool,
    /// The calibration tables the core compensates with.
    pub calibration: CalibrationRecord,
    /// The scenario's name (its file stem), for `/sim/rig`.
    pub scenario_name: String,
    /// The name of the characterisation set the rig's sonar follows.
    pub rig_characterisation: String,
}

/// Resolve a scenario into the rig and the core's setup.
pub fn prepare(
    scenario: &Scenario,
    source: &str,
    mut vehicle: VehicleConfig,
    boards: BoardMap,
    tables: &Tables,
) -> Result<Prepared, PrepareError> {
    vehicle.correction.enabled = scenario.corrections;
    let text = scenario.queue.join("\n");
    let source_name = format!("{source}: queue");
    // The AGV validates its queue from where it believes it starts (its
    // estimate), not from the true pose it cannot see (§8.10.2, §8.10.3).
    let core = agv_guidance::prepare::prepare(&SetupRequest {
        source_name: &source_name,
        queue: QueueSource::Text { text: &text },
        path_start: scenario.initial_estimate(),
        initial_estimate: scenario.initial_estimate(),
        initial_bands: scenario.initial_bands(),
        config: &vehicle,
        boards: &boards,
        board_search: scenario.corrections,
        calibration: &tables.calibration,
    })?;
    let rig = scenario.rig_setup(vehicle.clone(), &boards, source)?;
    rig.check(source)?;
    let mut queue_lines = scenario.queue.clone();
    if core.appended_stop()
        && let Some(stop) = core.setup.queue.commands.last()
    {
        queue_lines.push(stop.text());
    }
    Ok(Prepared {
        max_frames: scenario.max_frames(vehicle.timing.control_interval_s),
        rig,
        appended_stop: core.appended_stop(),
        guidance: core.setup,
        queue_lines,
        boards,
        board_search: scenario.corrections,
        calibration: tables.calibration.record.clone(),
        scenario_name: std::path::Path::new(source)
            .file_stem()
            .map_or_else(|| source.to_string(), |s| s.to_string_lossy().into_owned()),
        rig_characterisation: tables.truth.set_name().to_string(),
    })
}

/// One closed-loop interval as a log would record it.
#[derive(Debug, Clone, Copy)]
pub struct SimStep<'a> {
    /// The frame the core stepped on.
    pub frame: &'a ControlFrame,
    pub output: &'a StepOutput,
    /// Ground truth at the frame's tick.
    pub truth: &'a Truth,
    /// Ground truth of the frame's echoes and of the notch passages of
    /// its interval.
    pub sonar_truth: &'a SonarTruth,
}

/// How a closed-loop run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimSummary {
    pub frames: usize,
    /// The core reached a terminal status (finished, aborted, lost).
    pub terminal: bool,
}

/// The rig and the core, wired.
#[derive(Debug)]
pub struct ClosedLoop {
    rig: Rig,
    guidance: Guidance,
    /// Frames to run on after the core turns terminal, so logs show the
    /// vehicle at rest.
    pub settle_frames: usize,
}

impl ClosedLoop {
    pub fn new(prepared: &Prepared, truth: SonarCharacterisation) -> Result<Self, PrepareError> {
        let rig = Rig::new(&prepared.rig, Box::new(truth))?;
        let guidance =
            Guidance::new(prepared.guidance.clone()).map_err(|source| PrepareError::Guidance {
                source_name: prepared.guidance.queue.source_name.clone(),
                source,
            })?;
        Ok(Self { rig, guidance, settle_frames: 2 })
    }

    pub fn guidance(&self) -> &Guidance {
        &self.guidance
    }

    /// Step until `max_frames` or the core is terminal (plus settling).
    pub fn run(&mut self, max_frames: usize, mut observer: impl FnMut(SimStep<'_>)) -> SimSummary {
        let mut frame = self.rig.initial_frame();
        let mut truth = self.rig.truth();
        let mut sonar_truth = SonarTruth::default();
        let mut settle = None;
        for k in 0..max_frames {
            let output = self.guidance.step(&frame);
            observer(SimStep {
                frame: &frame,
                output: &output,
                truth: &truth,
                sonar_truth: &sonar_truth,
            });
            if output.state.status.is_terminal() {
                let left = settle.get_or_insert(self.settle_frames);
                if *left == 0 {
                    return SimSummary { frames: k + 1, terminal: true };
                }
                *left -= 1;
            }
            (frame, truth) = self.rig.step(output.state.wheels);
            sonar_truth = self.rig.sonar_truth().clone();
        }
        SimSummary { frames: max_frames, terminal: self.guidance.status().is_terminal() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tables() -> Tables {
        Tables::shipped().unwrap()
    }

    /// The vehicle placed 20 cm and 3° off the start of its queue while
    /// its estimate says it is on it (§8.10.2, §8.10.3).
    const MISPLACED: &str = r#"
seed = 1
duration_s = 5.0
corrections = false
queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]
[initial_pose]
x_m = 0.0
y_m = -0.2
heading_rad = -0.05
[initial_estimate_error]
y_m = 0.2
heading_rad = 0.05
"#;

    /// The AGV knows only its estimate: the queue is validated (§6.7) from
    /// the estimated start, not from the true pose it cannot see.
    #[test]
    fn the_queue_is_validated_from_the_estimate_not_the_true_pose() {
        let s = Scenario::from_toml_str(MISPLACED, "misplaced.toml").unwrap();
        let prepared =
            prepare(&s, "misplaced.toml", VehicleConfig::default(), BoardMap::default(), &tables());
        assert!(prepared.is_ok(), "{}", prepared.unwrap_err());
    }

    /// Queries on a grid line (up to rounding) are taken on it; below the
    /// first row down to the 10 cm floor the first row is used; the
    /// core's table itself still refuses both.
    #[test]
    fn the_simulated_sonar_sees_the_whole_measured_region() {
        let t = SonarCharacterisation::pears1989().unwrap();
        let c: &dyn Characterisation = &t;
        let d0 = t.distances_m()[0];
        let a0 = t.angles_rad()[0];
        let on = c.offset_m(d0, a0).unwrap();
        assert_eq!(c.offset_m(d0 - 1e-9, a0), Some(on));
        assert_eq!(t.offset_m(d0 - 1e-9, a0), None, "the core must not extrapolate");
        assert_eq!(c.offset_m(0.15, a0), Some(on));
        assert_eq!(c.sigma_filtered_m(0.15, a0), c.sigma_filtered_m(d0, a0));
        assert_eq!(t.offset_m(0.15, a0), None);
        assert_eq!(c.offset_m(0.0999, a0), None);
        assert_eq!(c.offset_m(f64::NAN, a0), None);
        // The widest visible angle of every row, and a hair beyond it.
        for (i, &d) in t.distances_m().iter().enumerate() {
            let widest = (0..t.angles_rad().len()).rev().find(|&j| t.mean_cell_m(i, j).is_some());
            let Some(j) = widest else { continue };
            let a = t.angles_rad()[j];
            let want = t.offset_m(d, a).unwrap();
            assert_eq!(c.offset_m(d * (1.0 + 1e-12), a + 1e-9), Some(want), "row {i}");
            assert_eq!(c.offset_m(d, -a), Some(want), "row {i}, negative incidence");
            if let Some(&next) = t.angles_rad().get(j + 1) {
                assert_eq!(c.offset_m(d, 0.5 * (a + next)), None, "row {i} beyond the beam");
            }
        }
        let last = *t.distances_m().last().unwrap();
        assert!(c.offset_m(last + 1e-9, a0).is_some());
        assert_eq!(c.offset_m(last + 0.01, a0), None);
    }
}
