//! The scenario file: everything a simulator run is a pure function of,
//! with the seed (DESIGN.md: "a simulator run is a pure function of
//! (scenario, seed)").
//!
//! ```toml
//! seed = 42
//! duration_s = 30.0
//! corrections = true                 # overrides correction.enabled
//! vehicle_file = "vehicle.toml"      # or an inline [vehicle] table; neither = thesis defaults
//! boards_file = "boards.toml"        # or inline [[boards]] (board-file keys); neither = no boards
//! queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]   # thesis text lines, parsed by the core
//! initial_counters = [0, 0]          # encoder counters at power-up (left, right)
//!
//! [initial_pose]                     # true pose
//! x_m = 0.0
//! y_m = 0.0
//! heading_rad = 0.0
//!
//! [initial_estimate_error]           # estimate = true + error
//! y_m = 0.05
//!
//! [odometry]                         # vehicle::OdometryErrors
//! left_diameter_scale = 1.002
//! unevenness = { amplitude = 0.02, cell_m = 0.5, floor_seed = 3 }
//!
//! [odometry.diameter_step]           # vehicle::DiameterStep (a tyre or load change)
//! at_s = 30.0                        # from the first control interval at or after it
//! wheel = "left"                     # or "right"
//! scale = 1.005                      # that wheel's true diameter × scale, in [0.9, 1.1]
//!
//! [sonar]                            # sonar::SonarNoise
//! spurious_low_rate = 0.002
//!
//! [rig]                              # rig::RigSpec: the rig apart from the belief
//! mounts.front_right = { lateral_m = 0.005 }
//! boards = [{ name = "B2", dy_m = 0.01 }]
//!
//! [[faults.crossings]]               # faults::Faults
//! from_x_m = 2.0
//! from_y_m = -1.0
//! to_x_m = 2.0
//! to_y_m = 1.0
//! start_s = 5.0
//! end_s = 8.0
//! ```
//!
//! Unknown keys are rejected; every value is range-checked, and all
//! problems are reported at once, each with the file and the dotted key
//! (`ConfigError`). Paths are kept as strings: the CLI resolves them.

use agv_types::config::{ConfigError, Issues, Validate, parse_toml};
use agv_types::{Board, BoardMap, Pose, VehicleConfig};
use serde::{Deserialize, Serialize};

use crate::faults::{Faults, PoseError};
use crate::rig::RigSpec;
use crate::sonar::SonarNoise;
use crate::vehicle::OdometryErrors;
use crate::world::RigSetup;

/// A pose as written in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
}

impl From<PoseSpec> for Pose {
    fn from(p: PoseSpec) -> Self {
        Pose { x_m: p.x_m, y_m: p.y_m, heading_rad: agv_types::angle::wrap_two_pi(p.heading_rad) }
    }
}

fn default_true() -> bool {
    true
}

/// One simulator scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub seed: u64,
    pub duration_s: f64,
    /// Position corrections on or off (off reproduces §8.10.1's uncorrected runs).
    #[serde(default = "default_true")]
    pub corrections: bool,
    #[serde(default)]
    pub vehicle: Option<VehicleConfig>,
    #[serde(default)]
    pub vehicle_file: Option<String>,
    /// Inline `[[boards]]`, in the board-file vocabulary
    /// (`agv_types::board`): parsed by [`BoardMap::from_toml_document`]
    /// into [`Scenario::inline_boards`]; kept here only as written.
    #[serde(default)]
    pub boards: Option<toml::Value>,
    /// The inline boards, parsed and checked.
    #[serde(skip)]
    pub inline_boards: Option<BoardMap>,
    #[serde(default)]
    pub boards_file: Option<String>,
    /// Command queue lines in the thesis text format (§6.2).
    pub queue: Vec<String>,
    pub initial_pose: PoseSpec,
    #[serde(default)]
    pub initial_estimate_error: PoseError,
    /// Half-widths of the estimate's initial error bands (§4.4.2); each is
    /// widened to at least the magnitude of `initial_estimate_error`, so
    /// the true pose starts inside the bands.
    #[serde(default)]
    pub initial_band: PoseError,
    #[serde(default)]
    pub initial_counters: [u32; 2],
    #[serde(default)]
    pub odometry: OdometryErrors,
    #[serde(default)]
    pub sonar: SonarNoise,
    #[serde(default)]
    pub faults: Faults,
    /// Where the physical rig departs from the belief (`crate::rig`):
    /// its sonar table, sensor mounts and boards. `[odometry]` and
    /// `[sonar]` describe the rest of it.
    #[serde(default)]
    pub rig: RigSpec,
}

/// Where the vehicle configuration comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VehicleSource<'a> {
    Inline(&'a VehicleConfig),
    File(&'a str),
    /// Neither given: the thesis defaults.
    Default,
}

/// Where the boards come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoardsSource<'a> {
    Inline(&'a [Board]),
    File(&'a str),
    None,
}

/// Validate one board with the board-map rules (`Board::check_into`,
/// §4.2, §6.9), for boards inlined in a scenario or a rig setup.
pub fn validate_board(board: &Board, i: &mut Issues) {
    let mut found = Vec::new();
    board.check_into(&mut found);
    for (key, problem) in found {
        i.push(&key, problem);
    }
}

impl Validate for Scenario {
    fn validate(&self, i: &mut Issues) {
        i.positive("duration_s", self.duration_s);
        if self.vehicle.is_some() && self.vehicle_file.is_some() {
            i.push(
                "vehicle_file",
                "give either an inline [vehicle] table or vehicle_file, not both",
            );
        }
        if let Some(v) = &self.vehicle {
            i.section("vehicle", |i| v.validate(i));
        }
        if self.boards.is_some() && self.boards_file.is_some() {
            i.push("boards_file", "give either inline [[boards]] or boards_file, not both");
        }
        for (name, path) in
            [("vehicle_file", &self.vehicle_file), ("boards_file", &self.boards_file)]
        {
            if path.as_ref().is_some_and(|p| p.trim().is_empty()) {
                i.push(name, "must not be empty");
            }
        }
        if self.queue.is_empty() {
            i.push("queue", "must hold at least one command line");
        }
        for (k, line) in self.queue.iter().enumerate() {
            if line.trim().is_empty() {
                i.push(&format!("queue[{k}]"), "empty command line");
            }
        }
        i.section("initial_pose", |i| {
            i.finite("x_m", self.initial_pose.x_m);
            i.finite("y_m", self.initial_pose.y_m);
            i.finite("heading_rad", self.initial_pose.heading_rad);
        });
        i.section("initial_estimate_error", |i| self.initial_estimate_error.validate(i));
        i.section("initial_band", |i| self.initial_band.validate(i));
        i.section("odometry", |i| self.odometry.validate(i));
        i.section("sonar", |i| self.sonar.validate(i));
        i.section("faults", |i| self.faults.validate(i));
        i.section("rig", |i| self.rig.validate(i));
    }
}

impl Scenario {
    /// Parse and validate a scenario; `source` (usually the path) names it
    /// in errors.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, ConfigError> {
        let mut scenario: Scenario = parse_toml(text, source)?;
        let mut issues = Issues::default();
        scenario.validate(&mut issues);
        // Inline boards in the board-file vocabulary, checked by the board
        // map's own rules; their problems join the others (keys 1-based,
        // as in a board file, with the line).
        if scenario.boards.is_some() {
            match BoardMap::from_toml_document(text, source) {
                Ok(map) => scenario.inline_boards = Some(map),
                Err(e) => {
                    for i in e.issues {
                        let problem = match i.line {
                            Some(line) => format!("line {line}: {}", i.problem),
                            None => i.problem,
                        };
                        issues.push(&i.key, problem);
                    }
                }
            }
        }
        issues.into_result(source)?;
        Ok(scenario)
    }

    pub fn vehicle_source(&self) -> VehicleSource<'_> {
        match (&self.vehicle, &self.vehicle_file) {
            (Some(v), _) => VehicleSource::Inline(v),
            (None, Some(p)) => VehicleSource::File(p),
            (None, None) => VehicleSource::Default,
        }
    }

    pub fn boards_source(&self) -> BoardsSource<'_> {
        match (&self.inline_boards, &self.boards_file) {
            (Some(b), _) => BoardsSource::Inline(&b.boards),
            (None, Some(p)) => BoardsSource::File(p),
            (None, None) => BoardsSource::None,
        }
    }

    /// The true initial pose.
    pub fn initial_pose(&self) -> Pose {
        self.initial_pose.into()
    }

    /// The pose the guidance core starts from: true pose + estimate error.
    pub fn initial_estimate(&self) -> Pose {
        self.initial_estimate_error.apply(self.initial_pose())
    }

    /// The initial error bands around [`Scenario::initial_estimate`].
    pub fn initial_bands(&self) -> agv_types::state::PoseBands {
        let e = &self.initial_estimate_error;
        let b = &self.initial_band;
        agv_types::state::PoseBands::around(
            self.initial_estimate(),
            b.x_m.abs().max(e.x_m.abs()),
            b.y_m.abs().max(e.y_m.abs()),
            b.heading_rad.abs().max(e.heading_rad.abs()),
        )
    }

    /// Number of control intervals in `duration_s`.
    pub fn max_frames(&self, control_interval_s: f64) -> usize {
        let n = (self.duration_s / control_interval_s).ceil();
        if n.is_finite() && n > 0.0 { n as usize } else { 0 }
    }

    /// The rig setup, given the vehicle and the (surveyed) boards the CLI
    /// resolved: the boards moved as `[rig]` says they stand, the
    /// sensors offset; `source` names the scenario in errors.
    pub fn rig_setup(
        &self,
        vehicle: VehicleConfig,
        boards: &BoardMap,
        source: &str,
    ) -> Result<RigSetup, ConfigError> {
        Ok(RigSetup {
            vehicle,
            boards: self.rig.boards(boards, source)?,
            mount_offsets: self.rig.mounts.clone(),
            initial_pose: self.initial_pose(),
            odometry: self.odometry.clone(),
            sonar: self.sonar.clone(),
            faults: self.faults.clone(),
            seed: self.seed,
            initial_counters: (self.initial_counters[0], self.initial_counters[1]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FULL: &str = r#"
seed = 42
duration_s = 30.0
corrections = false
vehicle_file = "vehicle.toml"
queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]
initial_counters = [65530, 3]

[initial_pose]
x_m = 0.0
y_m = 0.0
heading_rad = 0.0

[initial_estimate_error]
y_m = 0.05
heading_rad = -0.02

[odometry]
left_diameter_scale = 1.002
slip_per_curvature_m = 0.02
unevenness = { amplitude = 0.01, cell_m = 0.5, floor_seed = 3 }
stall = { max_step_rate_change_steps_per_s = 94.4 }

[sonar]
spurious_low_rate = 0.002
enabled = ["rear_right", "front_right", "obstacle"]
split = { patch_half_width_per_m = 0.05 }

[[boards]]
name = "east"
start_x_m = 0.0
start_y_m = 0.9
heading_deg = 0.0
length_m = 5.0
notch_centres_m = [1.0, 2.0, 3.0, 4.0]
notch_length_m = 0.10
notch_depth_m = 0.04

[[faults.encoder_dropouts]]
wheel = "left"
start_s = 2.0
end_s = 2.5

[[faults.sonar_dropouts]]
sensor = "front_right"
start_s = 1.0
end_s = 1.2

[[faults.obstacles]]
x0_m = 6.0
y0_m = -0.3
x1_m = 6.0
y1_m = 0.3

[[faults.crossings]]
from_x_m = 2.0
from_y_m = -1.0
to_x_m = 2.0
to_y_m = 1.0
start_s = 5.0
end_s = 8.0
"#;

    #[test]
    fn a_full_scenario_parses() {
        let s = Scenario::from_toml_str(FULL, "s.toml").unwrap();
        assert_eq!(s.seed, 42);
        assert!(!s.corrections);
        assert_eq!(s.vehicle_source(), VehicleSource::File("vehicle.toml"));
        assert!(matches!(s.boards_source(), BoardsSource::Inline(b) if b.len() == 1));
        assert_eq!(s.queue.len(), 2);
        assert_eq!(s.odometry.unevenness.floor_seed, 3);
        assert_eq!(s.odometry.stall.as_ref().unwrap().delivered_fraction, 0.0);
        assert_eq!(s.sonar.enabled.len(), 3);
        assert_eq!(s.sonar.split.threshold_base, crate::sonar::SplitEcho::default().threshold_base);
        assert_eq!(s.faults.crossings[0].radius_m, 0.2);
        let est = s.initial_estimate();
        assert!((est.y_m - 0.05).abs() < 1e-12);
        assert!((est.heading_rad - (std::f64::consts::TAU - 0.02)).abs() < 1e-12);
        assert_eq!(s.max_frames(0.1), 300);
        let setup =
            s.rig_setup(VehicleConfig::default(), s.inline_boards.as_ref().unwrap(), "s").unwrap();
        assert_eq!(setup.initial_counters, (65530, 3));
        setup.check("s.toml").unwrap();
    }

    #[test]
    fn a_minimal_scenario_takes_defaults() {
        let s = Scenario::from_toml_str(
            "seed = 1\nduration_s = 5\nqueue = [\"ST,0\"]\n[initial_pose]\nx_m = 1\ny_m = 2\nheading_rad = 7.0\n",
            "min.toml",
        )
        .unwrap();
        assert!(s.corrections);
        assert_eq!(s.vehicle_source(), VehicleSource::Default);
        assert_eq!(s.boards_source(), BoardsSource::None);
        assert!((s.initial_pose().heading_rad - (7.0 - std::f64::consts::TAU)).abs() < 1e-12);
        assert_eq!(s.odometry, OdometryErrors::default());
    }

    fn err(text: &str) -> String {
        Scenario::from_toml_str(text, "bad.toml").unwrap_err().to_string()
    }

    #[test]
    fn unknown_keys_are_named_with_file_and_line() {
        let e = err(&FULL.replace("slip_per_curvature_m", "slip_per_curvature_cm"));
        assert!(
            e.contains("bad.toml") && e.contains("slip_per_curvature_cm") && e.contains("line"),
            "{e}"
        );
        let e = err(&FULL.replace("[[faults.crossings]]", "[[faults.crossing]]"));
        assert!(e.contains("crossing"), "{e}");
        let e = err(&FULL.replace("\"front_right\", \"obstacle\"", "\"front_centre\""));
        assert!(e.contains("front_centre"), "{e}");
    }

    #[test]
    fn missing_required_keys_are_reported() {
        let e = err(&FULL.replace("seed = 42\n", ""));
        assert!(e.contains("seed"), "{e}");
        let e = err(&FULL.replace("[initial_pose]", "[initial_posture]"));
        assert!(e.contains("initial_pose"), "{e}");
    }

    #[test]
    fn out_of_range_values_are_all_reported_with_their_keys() {
        let text = FULL
            .replace("duration_s = 30.0", "duration_s = -1.0")
            .replace("left_diameter_scale = 1.002", "left_diameter_scale = nan")
            .replace("notch_centres_m = [1.0, 2.0, 3.0, 4.0]", "notch_centres_m = [1.0, 6.0]")
            .replace("start_s = 5.0\nend_s = 8.0", "start_s = 5.0\nend_s = 4.0")
            .replace("queue = [\"LF,F,0.2,0.0,5.0,0.0\", \"ST,0\"]", "queue = []")
            .replace(
                "enabled = [\"rear_right\", \"front_right\", \"obstacle\"]",
                "enabled = [\"rear_right\", \"rear_right\"]",
            );
        let e = err(&text);
        for key in [
            "duration_s",
            "odometry.left_diameter_scale",
            "boards[1].notch_centres_m",
            "faults.crossings[0].end_s",
            "queue",
            "sonar.enabled",
        ] {
            assert!(e.contains(key), "missing {key} in {e}");
        }
        assert!(e.starts_with("bad.toml"), "{e}");
    }

    #[test]
    fn a_diameter_step_is_read_and_checked_with_its_key() {
        let step = "\n[odometry.diameter_step]\nat_s = 30.0\nwheel = \"left\"\nscale = 1.005\n";
        let text = FULL.replace("[sonar]", &format!("{step}\n[sonar]"));
        let s = Scenario::from_toml_str(&text, "ok.toml").unwrap();
        let got = s.odometry.diameter_step.unwrap();
        assert_eq!((got.at_s, got.wheel, got.scale), (30.0, crate::vehicle::Wheel::Left, 1.005));
        let e =
            err(&text.replace("scale = 1.005", "scale = 1.5").replace("at_s = 30.0", "at_s = nan"));
        assert!(e.contains("odometry.diameter_step.scale"), "{e}");
        assert!(e.contains("odometry.diameter_step.at_s"), "{e}");
        let e = err(&text.replace("\"left\"", "\"middle\""));
        assert!(e.contains("bad.toml") && e.contains("middle") && e.contains("line"), "{e}");
        let e = err(&text.replace("wheel = \"left\"\n", ""));
        assert!(e.contains("wheel"), "{e}");
    }

    #[test]
    fn inline_and_file_sources_are_exclusive() {
        let both = FULL.replace(
            "vehicle_file = \"vehicle.toml\"",
            "vehicle_file = \"v.toml\"\nboards_file = \"b.toml\"",
        ) + "\n[vehicle.geometry]\nwheelbase_m = 0.7\n";
        let e = err(&both);
        assert!(e.contains("vehicle_file") && e.contains("boards_file"), "{e}");
        let inline = FULL.replace("vehicle_file = \"vehicle.toml\"", "")
            + "\n[vehicle.geometry]\nwheelbase_m = -0.7\n";
        let e = err(&inline);
        assert!(e.contains("vehicle.geometry.wheelbase_m"), "{e}");
    }
}
