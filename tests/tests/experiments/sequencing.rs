//! Command sequencing and safety of the guidance step in closed loop
//! (thesis §6.10, §6.13, §6.17, §4.4.2): short segments from rest, stops and
//! their waits, corrections switched off, obstacles, reverse travel.

use agv_guidance::guidance::GuidanceEvent;
use agv_types::state::Status;

use super::support::{Run, prepare_text, run_prepared};

fn run(body: &str) -> Run {
    let text =
        format!("seed = 4\n{body}\n[initial_pose]\nx_m = 0.0\ny_m = 0.0\nheading_rad = 0.0\n");
    let dir = agv_system_tests::workspace_root().join("data/scenarios");
    let prepared = prepare_text(&text, "sequencing.toml", &dir).unwrap_or_else(|e| panic!("{e}"));
    run_prepared(&prepared)
}

fn finished(r: &Run) -> bool {
    r.last().output.state.status == Status::Finished
}

#[test]
fn a_short_segment_after_a_stop_is_driven_not_skipped() {
    // 10 cm at 0.2 m/s: shorter than the ramp-down distance x_r = 0.2 m.
    let r = run(r#"duration_s = 20.0
corrections = false
queue = ["LF,F,0.2,0.0,1.0,0.0", "ST,1", "LF,F,0.2,0.0,1.1,0.0", "ST,0"]"#);
    assert!(finished(&r));
    let x = r.last().truth.x_m;
    assert!((x - 1.1).abs() < 0.03, "ended at x = {x}");
}

#[test]
fn a_stop_waits_its_time_at_rest_and_the_vehicle_is_steered_to_rest() {
    let r = run(r#"duration_s = 40.0
corrections = false
queue = ["LF,F,0.2,0.0,2.0,0.0", "ST,3", "LF,F,0.2,0.0,3.0,0.0", "ST,0"]"#);
    assert!(finished(&r));
    // From the first frame at rest in the stop to the start of the next
    // command: the 3 s wait (to the control interval).
    let stop_start = r.command_start_s(1);
    let next = r.command_start_s(2);
    let at_rest = r
        .frames
        .iter()
        .find(|f| f.t_s >= stop_start && f.output.state.base_speed_m_s == 0.0)
        .map(|f| f.t_s)
        .expect("came to rest in the stop");
    assert!((next - at_rest - 3.0).abs() <= 0.1 + 1e-9, "waited {} s", next - at_rest);
    // The wheels never jump from speed to zero while the base speed is
    // still ramping down.
    for w in r.frames.windows(2) {
        let (a, b) = (&w[0].output.state, &w[1].output.state);
        if b.base_speed_m_s > 0.0 {
            assert!(
                b.wheels.left_steps_per_s != 0.0 || a.wheels.left_steps_per_s == 0.0,
                "wheels stopped at {} s with base speed {}",
                w[1].t_s,
                b.base_speed_m_s
            );
        }
    }
}

#[test]
fn with_corrections_off_a_board_searched_run_is_not_lost() {
    // 8 m beside the §8.10.1 board, board search run, corrections switched
    // off in the core, and wide α/β so the bands grow past ±0.5 m: the
    // uncorrected run must still finish (§4.4.2's "lost" concerns telling
    // notches apart for a correction).
    let text = r#"seed = 4
duration_s = 60.0
corrections = true
boards_file = "../boards/section-8.10.1.toml"
queue = ["LF,F,0.2,0.0,8.0,0.0", "ST,0"]
[vehicle.bands]
alpha = 1.05
beta = 0.95
[initial_pose]
x_m = 0.0
y_m = 0.0
heading_rad = 0.0
"#;
    let dir = agv_system_tests::workspace_root().join("data/scenarios");
    let mut prepared = prepare_text(text, "sequencing.toml", &dir).unwrap();
    assert!(prepared.guidance.queue.commands[0].board.is_some(), "board search ran");
    prepared.guidance.config.correction.enabled = false;
    let r = run_prepared(&prepared);
    assert!(finished(&r), "{:?}", r.last().output.state.status);
    assert_eq!(r.corrections(), 0);
    let b = &r.last().output.state.bands;
    assert!(b.x_hi_m - b.x_lo_m > 1.0, "the bands did grow past ±0.5 m");
}

#[test]
fn an_obstacle_stops_the_vehicle_short_of_it_and_reversing_ignores_the_front_sensor() {
    let r = run(r#"duration_s = 30.0
corrections = false
queue = ["LF,F,0.2,0.0,5.0,0.0", "ST,0"]
[[faults.obstacles]]
x0_m = 3.0
y0_m = 0.0
x1_m = 3.0
y1_m = 0.0
radius_m = 0.05"#);
    // The front sensor is s_f = 0.8 m ahead of the reference point: the
    // vehicle must stop with its sensor short of the obstacle's surface.
    let furthest = r.frames.iter().map(|f| f.truth.x_m).fold(f64::MIN, f64::max);
    assert!(furthest + 0.8 < 2.95, "reference point reached x = {furthest}");
    assert!(r.frames.iter().any(|f| f.output.state.obstacle));

    // Backing away from an obstacle that stands in front: not stopped.
    let r = run(r#"duration_s = 30.0
corrections = false
queue = ["LF,R,0.2,0.0,-2.0,0.0", "ST,0"]
[[faults.obstacles]]
x0_m = 1.1
y0_m = 0.0
x1_m = 1.1
y1_m = 0.0
radius_m = 0.05"#);
    assert!(finished(&r), "{:?}", r.last().output.state.status);
    assert!((r.last().truth.x_m + 2.0).abs() < 0.05, "{}", r.last().truth.x_m);
}

#[test]
fn every_command_starts_once_and_in_order() {
    let r = run(r#"duration_s = 80.0
corrections = true
boards_file = "../boards/section-8.10.3.toml"
queue = ["LF,F,0.2,0.0,2.0,0.0", "CF,F,0.1,0.9,90.0,2.9,0.9", "LF,F,0.2,90.0,2.9,2.9", "ST,0"]"#);
    assert!(finished(&r));
    let started: Vec<usize> = r
        .frames
        .iter()
        .flat_map(|f| &f.output.events)
        .filter_map(|e| match e {
            GuidanceEvent::CommandStarted { index, .. } => Some(*index),
            _ => None,
        })
        .collect();
    assert_eq!(started, vec![1, 2, 3]);
}
