//! Bad scenarios fail before the run with a message naming the file and
//! the problem.

use crate::support::{prepare_text, scenario_path};

const BASE: &str = "section-8.10.1-corrected.toml";

fn error_of(edit: impl Fn(&str) -> String) -> String {
    let path = scenario_path(BASE);
    let text = std::fs::read_to_string(&path).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "the edit did not apply");
    let source = path.display().to_string();
    let e = prepare_text(&edited, &source, path.parent().unwrap()).unwrap_err().to_string();
    assert!(e.contains(BASE), "does not name the file: {e}");
    e
}

#[test]
fn an_unknown_key_is_named() {
    let e = error_of(|t| t.replace("duration_s = 40.0", "duration_s = 40.0\nspeed_m_s = 0.2"));
    assert!(e.contains("speed_m_s") && e.contains("line"), "{e}");
    let e = error_of(|t| t.replace("wheelbase_error_m", "wheelbase_err_m"));
    assert!(e.contains("wheelbase_err_m"), "{e}");
}

#[test]
fn an_invalid_queue_is_named() {
    let e = error_of(|t| t.replace("LF,F,0.2,0.0,5.0,0.0", "LF,F,0.2,0.0,5.0,0.3"));
    assert!(e.contains("queue") && e.contains("end point not on the line"), "{e}");
    let e = error_of(|t| t.replace("\"ST,0\"", "\"ST,0\", \"ST,0\""));
    assert!(e.contains("queue") && e.to_lowercase().contains("stop"), "{e}");
    let e = error_of(|t| t.replace("LF,F,0.2,0.0,5.0,0.0", "LF,X,0.2,0.0,5.0,0.0"));
    assert!(e.contains("queue"), "{e}");
}

#[test]
fn a_missing_board_file_is_named() {
    let e = error_of(|t| t.replace("section-8.10.1.toml", "no-such-board.toml"));
    assert!(e.contains("no-such-board.toml"), "{e}");
}

const ACROSS: &str = "[[boards]]\nname = \"across\"\nstart_x_m = 2.0\nstart_y_m = -1.0\nheading_deg = 90.0\nlength_m = 2.0\nnotch_centres_m = []\n";

fn with_board(t: &str, board: &str) -> String {
    t.replace("boards_file = \"../boards/section-8.10.1.toml\"\n", "") + "\n" + board
}

/// A board lying along the path itself (the vehicle would drive over
/// it): refused by the clearance check.
#[test]
fn a_board_on_the_path_is_refused() {
    let on_path = ACROSS.replace(
        "start_x_m = 2.0\nstart_y_m = -1.0\nheading_deg = 90.0",
        "start_x_m = 1.0\nstart_y_m = 0.0\nheading_deg = 0.0",
    );
    let e = error_of(|t| with_board(t, &on_path));
    assert!(e.contains("across"), "{e}");
}

/// A board standing across the path (the vehicle would drive into it):
/// refused by the clearance check (board search alone would just ignore
/// it, as it is not parallel, §6.9).
#[test]
fn a_board_across_the_path_is_refused() {
    let e = error_of(|t| with_board(t, ACROSS));
    assert!(e.contains("across"), "{e}");
}
