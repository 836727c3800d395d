//! The rig apart from the belief (issue 24): a scenario's `[rig]` table,
//! how the physical rig departs from the configuration the core runs with.
//!
//! ```toml
//! [rig]
//! characterisation = "../rigs/sensor-set-b"   # the sonar's own Tables 4.1/4.2
//!
//! [rig.mounts.front_right]                      # true mount − believed mount
//! lateral_m = 0.005                             # vehicle frame, y to the right
//! forward_m = 0.0
//! beam_rad = 0.0
//!
//! [[rig.boards]]                                # a board stands off its survey
//! name = "B2"                                   # the board map's name
//! dx_m = 0.0                                    # global frame
//! dy_m = 0.01
//! dheading_rad = 0.0                            # turned about its start
//! ```
//!
//! The rest of the rig is described where it always was: `[odometry]`
//! (true wheel diameters, wheelbase, slip, floor, encoder phase), `[sonar]`
//! (noise scale, Student-t tails, AR-correlated noise, spurious readings,
//! the true air temperature) and `[faults]`. The belief is the scenario's
//! vehicle, board map and the calibration the core is given.
//!
//! Invariants: an empty `[rig]` is the belief (every shipped scenario
//! without one runs exactly as before); the rig's sensors and boards are
//! derived only here ([`RigSetup::mounts`], [`RigSpec::boards`]) and
//! recorded whole in `/sim/rig` ([`rig_record`]).

use std::collections::BTreeMap;

use agv_types::config::{ConfigError, Issues, Validate};
use agv_types::geometry::SensorMount;
use agv_types::{BoardMap, RigNoise, RigRecord, SensorId};
use serde::{Deserialize, Serialize};

use crate::world::RigSetup;

/// A sensor's true mount less its believed one (vehicle frame).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MountOffset {
    /// Along the vehicle's heading.
    pub forward_m: f64,
    /// To the vehicle's right.
    pub lateral_m: f64,
    /// Beam yaw, clockwise like θ.
    pub beam_rad: f64,
}

impl Validate for MountOffset {
    fn validate(&self, i: &mut Issues) {
        i.in_range("forward_m", self.forward_m, -0.1, 0.1);
        i.in_range("lateral_m", self.lateral_m, -0.1, 0.1);
        i.in_range("beam_rad", self.beam_rad, -0.2, 0.2);
    }
}

/// A board as it stands, against its surveyed position (global frame).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoardOffset {
    /// The board's name in the board map.
    pub name: String,
    pub dx_m: f64,
    pub dy_m: f64,
    /// Turned about its start.
    pub dheading_rad: f64,
}

impl Validate for BoardOffset {
    fn validate(&self, i: &mut Issues) {
        if self.name.trim().is_empty() {
            i.push("name", "must name a board of the map");
        }
        i.in_range("dx_m", self.dx_m, -0.5, 0.5);
        i.in_range("dy_m", self.dy_m, -0.5, 0.5);
        i.in_range("dheading_rad", self.dheading_rad, -0.2, 0.2);
    }
}

/// A scenario's `[rig]` table (module docs).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigSpec {
    /// A calibration directory (mean_range_cm.csv, std_range_cm.csv) the
    /// rig's sonar physically follows, relative to the scenario; absent:
    /// the one `simulate --truth` names, or the shipped Tables 4.1/4.2.
    pub characterisation: Option<String>,
    /// True mount − believed mount, by sensor (`front_right`, ...).
    pub mounts: BTreeMap<SensorId, MountOffset>,
    /// Boards that stand off their survey.
    pub boards: Vec<BoardOffset>,
}

impl Validate for RigSpec {
    fn validate(&self, i: &mut Issues) {
        if self.characterisation.as_ref().is_some_and(|p| p.trim().is_empty()) {
            i.push("characterisation", "must not be empty");
        }
        for (sensor, offset) in &self.mounts {
            i.section(&format!("mounts.{}", sensor.name()), |i| offset.validate(i));
        }
        for (k, b) in self.boards.iter().enumerate() {
            i.section(&format!("boards[{k}]"), |i| b.validate(i));
            if self.boards[..k].iter().any(|o| o.name == b.name) {
                i.push(&format!("boards[{k}].name"), format!("board {} listed twice", b.name));
            }
        }
    }
}

impl RigSpec {
    /// The boards as they stand: the surveyed `map` with each offset
    /// applied; `source` names the scenario in the error for a name the
    /// map does not have.
    pub fn boards(&self, map: &BoardMap, source: &str) -> Result<BoardMap, ConfigError> {
        let mut out = map.clone();
        let mut i = Issues::default();
        for (k, o) in self.boards.iter().enumerate() {
            match out.boards.iter_mut().find(|b| b.name == o.name) {
                Some(b) => {
                    b.start_x_m += o.dx_m;
                    b.start_y_m += o.dy_m;
                    b.heading_rad += o.dheading_rad;
                }
                None => {
                    let have: Vec<&str> = map.boards.iter().map(|b| b.name.as_str()).collect();
                    i.push(
                        &format!("rig.boards[{k}].name"),
                        format!("no board {} in the map (have: {})", o.name, have.join(", ")),
                    );
                }
            }
        }
        i.into_result(source)?;
        Ok(out)
    }
}

impl RigSetup {
    /// The rig's true sensor mounts, in [`SensorId::ALL`] order: the
    /// vehicle's ([`SensorMount::of`]) plus the scenario's offsets.
    pub fn mounts(&self) -> [SensorMount; 5] {
        SensorMount::all(&self.vehicle.geometry).map(|mut m| {
            if let Some(o) = self.mount_offsets.get(&m.sensor) {
                m.forward_m += o.forward_m;
                m.lateral_m += o.lateral_m;
                m.beam_rad += o.beam_rad;
            }
            m
        })
    }
}

/// `/sim/rig` for a run of `setup` from `scenario` (a name), its sonar
/// following the characterisation set `characterisation`.
pub fn rig_record(setup: &RigSetup, scenario: &str, characterisation: &str) -> RigRecord {
    let g = &setup.vehicle.geometry;
    let o = &setup.odometry;
    let diameter_m = g.wheel_diameter_m();
    RigRecord {
        scenario: scenario.to_string(),
        mounts: setup.mounts().to_vec(),
        boards: setup.boards.clone(),
        characterisation: characterisation.to_string(),
        noise: RigNoise {
            raw_to_filtered_sigma: setup.sonar.raw_to_filtered_sigma,
            student_t_nu: setup.sonar.student_t_nu,
            raw_ar_coefficient: setup.sonar.raw_ar_coefficient,
            spurious_low_rate: setup.sonar.spurious_low_rate,
        },
        air_temperature_c: setup.vehicle.sonar.temperature_c + setup.sonar.temperature_error_c,
        left_wheel_diameter_m: diameter_m * o.left_diameter_scale,
        right_wheel_diameter_m: diameter_m * o.right_diameter_scale,
        wheelbase_m: g.wheelbase_m + o.wheelbase_error_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agv_types::{Board, Pose, VehicleConfig};

    fn map() -> BoardMap {
        let b = |name: &str, y: f64| Board {
            name: name.into(),
            start_x_m: 0.0,
            start_y_m: y,
            heading_rad: 0.0,
            length_m: 3.0,
            notch_centres_m: vec![1.0],
            notch_length_m: 0.1,
            notch_depth_m: 0.04,
        };
        BoardMap { boards: vec![b("B1", 0.5), b("B2", -0.5)] }
    }

    #[test]
    fn an_empty_rig_is_the_belief() {
        let setup = RigSetup::ideal(VehicleConfig::default(), map(), Pose::default(), 1);
        assert_eq!(setup.mounts(), SensorMount::all(&VehicleConfig::default().geometry));
        assert_eq!(RigSpec::default().boards(&map(), "s").unwrap(), map());
    }

    #[test]
    fn offsets_move_one_sensor_and_one_board() {
        let mut setup = RigSetup::ideal(VehicleConfig::default(), map(), Pose::default(), 1);
        setup
            .mount_offsets
            .insert(SensorId::FrontRight, MountOffset { lateral_m: 0.005, ..Default::default() });
        let belief = SensorMount::all(&setup.vehicle.geometry);
        for (m, b) in setup.mounts().iter().zip(belief) {
            let want = if m.sensor == SensorId::FrontRight { 0.005 } else { 0.0 };
            assert!((m.lateral_m - b.lateral_m - want).abs() < 1e-15, "{:?}", m.sensor);
            assert_eq!(m.forward_m, b.forward_m);
        }
        let spec = RigSpec {
            boards: vec![BoardOffset { name: "B2".into(), dy_m: 0.01, ..Default::default() }],
            ..Default::default()
        };
        let moved = spec.boards(&map(), "s").unwrap();
        assert_eq!(moved.boards[0], map().boards[0]);
        assert!((moved.boards[1].start_y_m - (-0.49)).abs() < 1e-12);
        let record = rig_record(&setup, "s", "pears1989");
        assert_eq!(record.mount(SensorId::FrontRight), Some(setup.mounts()[3]));
    }

    #[test]
    fn a_board_the_map_lacks_is_named() {
        let spec = RigSpec {
            boards: vec![BoardOffset { name: "B9".into(), ..Default::default() }],
            ..Default::default()
        };
        let e = spec.boards(&map(), "s.toml").unwrap_err().to_string();
        assert!(
            e.contains("s.toml") && e.contains("rig.boards[0].name") && e.contains("B9"),
            "{e}"
        );
        let mut i = Issues::default();
        RigSpec {
            mounts: [(SensorId::RearLeft, MountOffset { forward_m: 1.0, ..Default::default() })]
                .into(),
            ..Default::default()
        }
        .validate(&mut i);
        assert!(i.into_result("s").unwrap_err().to_string().contains("mounts.rear_left.forward_m"));
    }
}
