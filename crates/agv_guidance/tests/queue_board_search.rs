//! Board search (thesis §6.9) on synthetic boards around paths on every
//! axis heading, and on the thesis' §8.10 experiments.

use agv_guidance::board_search::{BoardSearchParams, board_search, observe};
use agv_guidance::queue::{PreparedQueue, validate};
use agv_types::command::parse_queue;
use agv_types::config::Geometry;
use agv_types::{Board, BoardMap, Direction, Pose, Side, VehicleConfig};

const S_R: f64 = 0.10;
const S_F: f64 = 0.80;

fn geometry() -> Geometry {
    let g = Geometry::default();
    assert_eq!((g.rear_sensor_offset_m, g.front_sensor_offset_m), (S_R, S_F));
    g
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

/// A board parallel to a path from `start` on heading θ₀: its near end at
/// local (`from_x`, `y`) and running `length` along +x (or −x when
/// `reversed`), notches at the default 0.5, 1.5, … m.
fn board_beside(
    start: Pose,
    from_x: f64,
    y: f64,
    length: f64,
    reversed: bool,
    skew_deg: f64,
) -> Board {
    let (s, c) = start.heading_rad.sin_cos();
    let at = |x: f64, y: f64| (start.x_m + c * x - s * y, start.y_m + s * x + c * y);
    let (x0, heading) = if reversed {
        (from_x + length, start.heading_rad + std::f64::consts::PI)
    } else {
        (from_x, start.heading_rad)
    };
    let (bx, by) = at(x0, y);
    Board {
        name: "b".into(),
        start_x_m: bx,
        start_y_m: by,
        heading_rad: agv_types::angle::wrap_two_pi(heading + skew_deg.to_radians()),
        length_m: length,
        notch_centres_m: Board::regular_notches_m(length, 0.5, 1.0, 0.1),
        notch_length_m: 0.1,
        notch_depth_m: 0.04,
    }
}

fn look(
    start: Pose,
    length: f64,
    direction: Direction,
    board: &Board,
) -> Option<agv_guidance::queue::BoardView> {
    observe(start, length, direction, 0, board, &geometry(), &BoardSearchParams::default())
}

#[test]
fn boards_on_every_axis_left_and_right_either_way_round() {
    for heading_deg in [0.0, 90.0, 180.0, 270.0, 33.0] {
        let start = Pose::new(1.0, 2.0, f64::to_radians(heading_deg));
        for (y, side) in [(-0.85, Side::Left), (0.85, Side::Right), (-1.499, Side::Left)] {
            for reversed in [false, true] {
                // Board covering local x in [-0.5, 3.5], path [0, 4].
                let b = board_beside(start, -0.5, y, 4.0, reversed, 0.0);
                let v = look(start, 4.0, Direction::Forward, &b).unwrap_or_else(|| {
                    panic!("{heading_deg}° y {y} reversed {reversed}: not found")
                });
                assert_eq!(v.side, side);
                assert!(close(v.y_lw_m, -y), "{heading_deg}: {}", v.y_lw_m);
                assert!(close(v.x0_m, 0.0) && close(v.x1_m, 3.5 - S_F), "{v:?}");
                // Notches 0.5, 1.5, 2.5, 3.5 m from the board start.
                // Notches 0.5 .. 3.5 m from the board's own start are at
                // local 0, 1, 2, 3 either way round; the window [−s_r, 4 +
                // s_f] = [−0.1, 4.8] keeps them all.
                let want = [0.0, 1.0, 2.0, 3.0];
                assert_eq!(v.notch_x_m.len(), want.len(), "{v:?}");
                for (got, want) in v.notch_x_m.iter().zip(&want) {
                    assert!(close(*got, *want), "{got} vs {want}");
                }
            }
        }
    }
}

#[test]
fn reversed_board_notches_count_from_its_own_start() {
    let start = Pose::new(0.0, 0.0, 0.0);
    // A 3 m board from local x = 0 to 3, notches 0.5/1.5/2.5 from its start.
    let forward = board_beside(start, 0.0, -1.0, 3.0, false, 0.0);
    let backward = Board {
        notch_centres_m: vec![0.2, 1.2, 2.2],
        ..board_beside(start, 0.0, -1.0, 3.0, true, 0.0)
    };
    let v = look(start, 5.0, Direction::Forward, &forward).unwrap();
    assert_eq!(v.notch_x_m, vec![0.5, 1.5, 2.5]);
    let v = look(start, 5.0, Direction::Forward, &backward).unwrap();
    let want = [0.8, 1.8, 2.8];
    assert!(v.notch_x_m.iter().zip(want).all(|(g, w)| close(*g, w)), "{:?}", v.notch_x_m);
}

#[test]
fn reverse_travel_uses_the_negative_half_of_the_frame() {
    // Facing +X, backing from (0, 0) to (-4, 0): segment covers x in [-4, 0].
    let start = Pose::new(0.0, 0.0, 0.0);
    let b = board_beside(start, -5.0, -0.85, 4.5, false, 0.0); // x in [-5, -0.5]
    let v = look(start, 4.0, Direction::Reverse, &b).unwrap();
    assert_eq!(v.side, Side::Left);
    assert!(close(v.x0_m, -4.0) && close(v.x1_m, -0.5 - S_F), "{v:?}");
    // Window [-4 - s_r, 0 + s_f] = [-4.1, 0.8]; the 4.5 m board's notches
    // are at local -4.5, -3.5, -2.5, -1.5.
    assert_eq!(v.notch_x_m, vec![-3.5, -2.5, -1.5]);
    // The same board is behind a forward segment from the same start.
    assert!(look(start, 4.0, Direction::Forward, &b).is_none());
}

#[test]
fn rejected_boards() {
    let start = Pose::new(0.0, 0.0, 0.0);
    // Exactly at the observable distance, and too far (1.6 m > 1.5 m).
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 0.0, -1.5, 4.0, false, 0.0))
            .is_some()
    );
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 0.0, -1.6, 4.0, false, 0.0))
            .is_none()
    );
    // Inside the sensors' spacing (|y_lw| ≤ w/2 = 0.4 m).
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 0.0, 0.3, 4.0, false, 0.0))
            .is_none()
    );
    // Not parallel: 5° off; 0.3° is within tolerance, either way round.
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 0.0, -1.0, 4.0, false, 5.0))
            .is_none()
    );
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 0.0, -1.0, 4.0, false, 0.3))
            .is_some()
    );
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 0.0, -1.0, 4.0, true, -0.3))
            .is_some()
    );
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 0.0, -1.0, 4.0, true, 90.0))
            .is_none()
    );
    // Overlap at the segment's end: 5 cm < s_r is rejected, 15 cm kept
    // (both sensors see the board for the last 5 cm: the rear one, s_r
    // behind the reference point, from x = 3.95).
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 3.95, -1.0, 3.0, false, 0.0))
            .is_none()
    );
    let v = look(start, 4.0, Direction::Forward, &board_beside(start, 3.85, -1.0, 3.0, false, 0.0))
        .unwrap();
    assert!(close(v.x0_m, 3.95) && close(v.x1_m, 4.0), "{v:?}");
    // Overlap at the start (0.5 m) but the front sensor never reaches it.
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, -3.0, -1.0, 3.5, false, 0.0))
            .is_none()
    );
    // A board beside the path but entirely past its end.
    assert!(
        look(start, 4.0, Direction::Forward, &board_beside(start, 4.5, -1.0, 3.0, false, 0.0))
            .is_none()
    );
}

fn prepared(text: &str) -> PreparedQueue {
    let q = parse_queue(text, "t").unwrap();
    validate(&q, Pose::new(0.0, 0.0, 0.0), &VehicleConfig::default()).unwrap()
}

fn map(text: &str) -> BoardMap {
    BoardMap::from_toml_str(text, "m").unwrap()
}

#[test]
fn section_8_10_1_five_metres_beside_the_board() {
    let mut q = prepared(include_str!("../../../data/queues/section-8.10.1-five-metres.txt"));
    let boards = map(include_str!("../../../data/boards/section-8.10.1.toml"));
    let report = board_search(&mut q, &boards, &geometry()).unwrap();
    assert_eq!(report.matches, vec![(0, 0)]);
    let v = q.commands[0].board.as_ref().unwrap();
    assert_eq!(v.side, Side::Left);
    assert!(close(v.y_lw_m, 0.85)); // §8.10.2: "displaced from the correction board by 85cm"
    // The board starts level with the path: the rear sensors, s_r behind
    // the reference point, reach it at x = s_r.
    assert!(close(v.x0_m, S_R) && close(v.x1_m, 5.0 - S_F));
    assert_eq!(v.notch_x_m, vec![0.5, 1.5, 2.5, 3.5, 4.5]);
    assert!(q.commands[1].board.is_none());
    // An empty map clears what a previous search found (uncorrected runs).
    board_search(&mut q, &BoardMap::default(), &geometry()).unwrap();
    assert!(q.commands[0].board.is_none());
}

#[test]
fn section_8_10_3_lines_see_boards_the_curve_does_not() {
    let mut q = prepared(include_str!("../../../data/queues/section-8.10.3-complex.txt"));
    let boards = map(include_str!("../../../data/boards/section-8.10.3.toml"));
    let report = board_search(&mut q, &boards, &geometry()).unwrap();
    assert_eq!(report.matches, vec![(0, 0), (2, 1)]);
    for i in [0, 2] {
        let v = q.commands[i].board.as_ref().unwrap();
        assert_eq!(v.side, Side::Left);
        assert!(close(v.y_lw_m, 0.85), "{v:?}");
        assert!(close(v.x0_m, 0.0) && close(v.x1_m, 2.5 - S_F), "{v:?}");
        // The notch level with the start is seen by the rear sensors only.
        let want = [0.0, 1.0, 2.0];
        assert!(
            v.notch_x_m.len() == 3 && v.notch_x_m.iter().zip(want).all(|(g, w)| close(*g, w)),
            "{v:?}"
        );
    }
    assert!(q.commands[1].board.is_none() && q.commands[3].board.is_none());
}

#[test]
fn wall_follow_needs_its_board() {
    let text = include_str!("../../../data/queues/section-5.2-example.txt");
    let boards = map(include_str!("../../../data/boards/section-5.2-example.toml"));
    let mut q = prepared(text);
    board_search(&mut q, &boards, &geometry()).unwrap();
    let v = q.commands[0].board.as_ref().unwrap();
    assert!(close(v.y_lw_m, 1.0)); // the printed 100 cm
    assert!(close(v.x0_m, S_R) && close(v.x1_m, 2.0));

    let mut q = prepared(text);
    let err = board_search(&mut q, &BoardMap::default(), &geometry()).unwrap_err();
    assert!(err.to_string().contains("command 1 (line 7)"), "{err}");
    assert!(q.commands.iter().all(|c| c.board.is_none()));

    let mut q = prepared(&text.replace(",100", ",90"));
    let err = board_search(&mut q, &boards, &geometry()).unwrap_err().to_string();
    assert!(err.contains("printed y_lw 90.0 cm but board `wf-board` gives 100.0 cm"), "{err}");

    let mut q = prepared(&text.replace("WF,F,L,0.2,2.0,0.0,100", "WF,F,R,0.2,2.0,0.0,-100"));
    let err = board_search(&mut q, &boards, &geometry()).unwrap_err().to_string();
    assert!(err.contains("is on the Left"), "{err}");
}

#[test]
fn the_longest_window_wins() {
    let start = Pose::new(0.0, 0.0, 0.0);
    let short = Board { name: "short".into(), ..board_beside(start, 0.0, -1.0, 2.0, false, 0.0) };
    let long = Board { name: "long".into(), ..board_beside(start, 0.0, 1.0, 4.0, false, 0.0) };
    let mut q = prepared("LF,F,0.2,0.0,5.0,0.0\n");
    let boards = BoardMap { boards: vec![short, long] };
    let report = board_search(&mut q, &boards, &geometry()).unwrap();
    assert_eq!(report.matches, vec![(0, 1)]);
    let v = q.commands[0].board.as_ref().unwrap();
    assert_eq!((v.board_name.as_str(), v.side), ("long", Side::Right));
    assert!(close(v.y_lw_m, -1.0));
}
