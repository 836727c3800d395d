//! Simulated characterisation logs: the rig of `agv_sim` with the thesis'
//! tables 4.1/4.2 as its ground truth (`impl Characterisation for
//! SonarCharacterisation`), written as agvtool logs.
#![allow(dead_code)]

use std::path::Path;

use agv_guidance::wheels::steps_per_metre;
use agv_log::{CommandQueue, LogRecord, LogWriter, TruthSample};
use agv_sim::{Rig, RigSetup};
use agv_types::calibration::SonarCharacterisation;
use agv_types::{Board, BoardMap, Pose, SensorId, VehicleConfig, WheelOutput};

/// Board along +X at `y`, from x = −2 m, 6 m long.
pub fn board(y_m: f64, notches: Vec<f64>) -> Board {
    Board {
        name: "b".into(),
        start_x_m: -2.0,
        start_y_m: y_m,
        heading_rad: 0.0,
        length_m: 6.0,
        notch_centres_m: notches,
        notch_length_m: 0.10,
        notch_depth_m: 0.04,
    }
}

fn write(
    path: &Path,
    setup: &RigSetup,
    rig_sonar: &SonarCharacterisation,
    frames: usize,
    wheels: WheelOutput,
    truth_channel: bool,
) {
    let mut rig = Rig::new(setup, Box::new(rig_sonar.clone())).unwrap();
    let mut w = LogWriter::create(path).unwrap();
    w.write(&LogRecord::vehicle(setup.vehicle.clone())).unwrap();
    w.write(&LogRecord::Commands(CommandQueue::default())).unwrap();
    w.write(&LogRecord::Boards(setup.boards.clone())).unwrap();
    let f0 = rig.initial_frame();
    w.write(&LogRecord::Encoders(f0.encoders)).unwrap();
    let truth = |t: agv_sim::Truth| {
        LogRecord::Truth(TruthSample { stamp_ns: t.stamp_ns, pose: t.pose, ..Default::default() })
    };
    if truth_channel {
        w.write(&truth(rig.truth())).unwrap();
    }
    for _ in 0..frames {
        let (frame, t) = rig.step(wheels);
        w.write(&LogRecord::Encoders(frame.encoders)).unwrap();
        for e in frame.echoes {
            w.write(&LogRecord::Sonar(e)).unwrap();
        }
        if truth_channel {
            w.write(&truth(t)).unwrap();
        }
    }
    w.finish().unwrap();
}

/// A static test: the front-right sensor alone at true perpendicular
/// distance `d` and incidence `θ` to a plain board, `frames` × 10
/// transmits. `raw_to_filtered` is the simulator's raw σ / table σ.
pub fn static_log(
    path: &Path,
    d_m: f64,
    theta_rad: f64,
    frames: usize,
    seed: u64,
    raw_to_filtered: f64,
    truth: bool,
) {
    let tables = SonarCharacterisation::pears1989().unwrap();
    static_log_of(path, &tables, d_m, theta_rad, frames, seed, raw_to_filtered, truth);
}

/// [`static_log`] of a rig whose sonar follows `rig_sonar` instead of
/// Tables 4.1/4.2 (a second sensor set).
#[allow(clippy::too_many_arguments)]
pub fn static_log_of(
    path: &Path,
    rig_sonar: &SonarCharacterisation,
    d_m: f64,
    theta_rad: f64,
    frames: usize,
    seed: u64,
    raw_to_filtered: f64,
    truth: bool,
) {
    // The simulator's truth table has no echo outside its rows and beyond
    // each row's last angle, and refuses to extrapolate by even an ulp: put
    // the set-point exactly on the node as the simulator computes it (its
    // own sensor placement, then the board nudged by ulps), and the angle
    // 1 nrad inside (immaterial to every statistic).
    let vehicle = VehicleConfig::default();
    let mount = agv_types::geometry::SensorMount::all(&vehicle.geometry)[3];
    assert_eq!(mount.sensor, SensorId::FrontRight);
    let sensor_y_m = |pose| mount.placed(pose).y_m;
    // A heading a few nrad inside θ and a vehicle y for which the
    // simulator puts the sensor at y = 0 exactly; the board at y = d is
    // then exactly d away.
    let mut found = None;
    'search: for k in 0..2000 {
        let h =
            if theta_rad > 0.0 { theta_rad - 1e-9 - k as f64 * 1e-12 } else { k as f64 * 1e-12 };
        let y0 = sensor_y_m(Pose::new(0.0, 0.0, h));
        let mut y_vehicle = -y0;
        for _ in 0..4 {
            let y = sensor_y_m(Pose::new(0.0, y_vehicle, h));
            if y == 0.0 {
                found = Some((h, y_vehicle));
                break 'search;
            }
            y_vehicle = if y > 0.0 { y_vehicle.next_down() } else { y_vehicle.next_up() };
        }
    }
    let (h, y_vehicle) = found.expect("an exact placement");
    let y_board = d_m;
    let boards = BoardMap { boards: vec![board(y_board, vec![])] };
    let mut setup = RigSetup::ideal(vehicle, boards, Pose::new(0.0, y_vehicle, h), seed);
    setup.sonar.enabled = vec![SensorId::FrontRight];
    setup.sonar.raw_to_filtered_sigma = raw_to_filtered;
    write(path, &setup, rig_sonar, frames, WheelOutput::default(), truth);
}

/// A board pass at 0.2 m/s parallel to a board at perpendicular distance
/// `d` on the right, notches every metre; both right sensors.
pub fn pass_log(path: &Path, d_m: f64, frames: usize, seed: u64, raw_to_filtered: f64) {
    let vehicle = VehicleConfig::default();
    let y = vehicle.geometry.width_m / 2.0 + d_m;
    let boards = BoardMap { boards: vec![board(y, vec![0.5, 1.5, 2.5, 3.5, 4.5, 5.5])] };
    let steps = 0.2 * steps_per_metre(&vehicle.geometry, &vehicle.drive);
    let mut setup = RigSetup::ideal(vehicle, boards, Pose::new(0.0, 0.0, 0.0), seed);
    setup.sonar.enabled = vec![SensorId::RearRight, SensorId::FrontRight];
    setup.sonar.raw_to_filtered_sigma = raw_to_filtered;
    write(
        path,
        &setup,
        &SonarCharacterisation::pears1989().unwrap(),
        frames,
        WheelOutput { left_steps_per_s: steps, right_steps_per_s: steps },
        true,
    );
}

/// Every cell of table 4.1 that has a value, plus the first `-` after
/// the last measured angle of each row (beyond the edge of the beam).
/// Grid nodes `(row, column)`.
pub type Nodes = Vec<(usize, usize)>;

pub fn cells() -> (Nodes, Nodes) {
    let t = SonarCharacterisation::pears1989().unwrap();
    let (rows, cols) = (t.distances_m().len(), t.angles_rad().len());
    let mut present = Vec::new();
    let mut beyond = Vec::new();
    for r in 0..rows {
        for k in 0..cols {
            if t.mean_cell_m(r, k).is_some() {
                present.push((r, k));
            }
        }
        let last = (0..cols).rev().find(|&k| t.mean_cell_m(r, k).is_some()).unwrap();
        if last + 1 < cols {
            beyond.push((r, last + 1));
        }
    }
    (present, beyond)
}
