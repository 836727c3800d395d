//! The command-queue text format, exactly as the thesis prints commands
//! (§5.2, §7.3.1, §7.4, §8.10.1, §8.10.3).
//!
//! One command per line, fields separated by commas:
//!
//! | command | fields after the mnemonic |
//! |---|---|
//! | `WF` | direction `F`/`R`, side `L`/`R`, speed m/s, end X m, end Y m, y_lw cm |
//! | `LF` | direction, speed m/s, heading °, end X m, end Y m, \[offset cm\] |
//! | `CF` | direction, speed m/s, signed radius m (+ right), angle °, \[end X m, end Y m\] |
//! | `ST` | wait s |
//!
//! A queue file may contain blank lines and `#` comments (whole-line or
//! after a command). Numbers must be finite decimals: `NaN`, `inf` and
//! garbage are rejected with the line number, the field and the problem.
//!
//! Printing (invariant): `format_command(parse_command(s)) == s` for every
//! line the thesis prints. Numbers are printed in their shortest form with
//! at least one decimal (`2.0`, `0.08`, `90.0`), after rounding to 9
//! decimal places so that the degree ↔ radian conversion does not show;
//! centimetre fields and the stop's wait are printed as integers when they
//! are whole (`100`, `ST,0`).

use std::fmt;

use serde::{Deserialize, Serialize};

use super::{Command, Direction};
use crate::sensor::Side;

/// One problem on one line of a queue text.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParseIssue {
    /// 1-based line number in the text.
    pub line: usize,
    /// The field at fault (e.g. `speed`, `end X`), `None` for the line as
    /// a whole (unknown mnemonic, wrong field count).
    pub field: Option<String>,
    pub problem: String,
}

impl fmt::Display for ParseIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.field {
            Some(field) => write!(f, "line {}: field `{}`: {}", self.line, field, self.problem),
            None => write!(f, "line {}: {}", self.line, self.problem),
        }
    }
}

/// A queue text that could not be parsed; lists every bad line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{source_name}: cannot read the command queue:{}", list(.issues))]
pub struct QueueError {
    pub source_name: String,
    pub issues: Vec<ParseIssue>,
}

fn list(issues: &[ParseIssue]) -> String {
    issues.iter().map(|i| format!("\n  {i}")).collect()
}

/// One command with the line it came from (`None` when it was not read
/// from text, e.g. the stop appended by `stpchk`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QueueEntry {
    pub line: Option<usize>,
    pub command: Command,
}

/// A command queue as read from text, in execution order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Queue {
    /// Names the text in messages (usually the file path).
    pub source_name: String,
    pub entries: Vec<QueueEntry>,
}

impl Queue {
    /// A queue built in code; entries carry no line numbers.
    pub fn from_commands(source_name: &str, commands: Vec<Command>) -> Self {
        let entries = commands.into_iter().map(|command| QueueEntry { line: None, command });
        Self { source_name: source_name.to_string(), entries: entries.collect() }
    }

    pub fn commands(&self) -> impl Iterator<Item = &Command> {
        self.entries.iter().map(|e| &e.command)
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// Parse a queue text: one command per line, blank lines and `#`
/// comments allowed. `source_name` names the text in errors.
pub fn parse_queue(text: &str, source_name: &str) -> Result<Queue, QueueError> {
    let mut entries = Vec::new();
    let mut issues = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line = index + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        match parse_fields(content) {
            Ok(command) => entries.push(QueueEntry { line: Some(line), command }),
            Err((field, problem)) => {
                issues.push(ParseIssue { line, field: field.map(str::to_string), problem })
            }
        }
    }
    if issues.is_empty() {
        Ok(Queue { source_name: source_name.to_string(), entries })
    } else {
        Err(QueueError { source_name: source_name.to_string(), issues })
    }
}

/// Parse one command line (no comment); errors report line 1.
pub fn parse_command(text: &str) -> Result<Command, ParseIssue> {
    parse_fields(text.trim()).map_err(|(field, problem)| ParseIssue {
        line: 1,
        field: field.map(str::to_string),
        problem,
    })
}

/// The thesis' printed form of one command.
pub fn format_command(command: &Command) -> String {
    let dir = |d: &Direction| match d {
        Direction::Forward => "F",
        Direction::Reverse => "R",
    };
    match command {
        Command::WallFollow { direction, side, speed_m_s, end_x_m, end_y_m, y_lw_m } => {
            let side = match side {
                Side::Left => "L",
                Side::Right => "R",
            };
            format!(
                "WF,{},{},{},{},{},{}",
                dir(direction),
                side,
                decimal(*speed_m_s),
                decimal(*end_x_m),
                decimal(*end_y_m),
                whole_or_decimal(*y_lw_m * 100.0)
            )
        }
        Command::LineFollow { direction, speed_m_s, heading_rad, end_x_m, end_y_m, offset_m } => {
            let mut s = format!(
                "LF,{},{},{},{},{}",
                dir(direction),
                decimal(*speed_m_s),
                decimal(heading_rad.to_degrees()),
                decimal(*end_x_m),
                decimal(*end_y_m)
            );
            if let Some(offset_m) = offset_m {
                s.push(',');
                s.push_str(&whole_or_decimal(offset_m * 100.0));
            }
            s
        }
        Command::CurveFollow { direction, speed_m_s, radius_m, angle_rad, end_xy_m } => {
            let mut s = format!(
                "CF,{},{},{},{}",
                dir(direction),
                decimal(*speed_m_s),
                decimal(*radius_m),
                decimal(angle_rad.to_degrees())
            );
            if let Some((x, y)) = end_xy_m {
                s.push_str(&format!(",{},{}", decimal(*x), decimal(*y)));
            }
            s
        }
        Command::Stop { wait_s } => format!("ST,{}", whole_or_decimal(*wait_s)),
    }
}

/// The queue as text, one command per line (comments are not kept).
pub fn format_queue(queue: &Queue) -> String {
    queue.commands().map(|c| format_command(c) + "\n").collect()
}

/// Round to 9 decimal places (hides degree/radian and cm/m conversion
/// noise; far below any physical resolution of the rig).
fn rounded(value: f64) -> f64 {
    let r = (value * 1e9).round() / 1e9;
    if r.is_finite() { r } else { value }
}

/// Shortest round-trip decimal with at least one fractional digit.
fn decimal(value: f64) -> String {
    format!("{:?}", rounded(value))
}

/// Whole numbers without a fraction (`100`, `0`), others as [`decimal`].
fn whole_or_decimal(value: f64) -> String {
    let r = rounded(value);
    if r.fract() == 0.0 && r.abs() < 1e15 { format!("{}", r as i64) } else { decimal(r) }
}

type FieldError = (Option<&'static str>, String);

fn parse_fields(content: &str) -> Result<Command, FieldError> {
    let fields: Vec<&str> = content.split(',').map(str::trim).collect();
    let (mnemonic, rest) = match fields.split_first() {
        Some((m, rest)) => (m.to_ascii_uppercase(), rest),
        None => return Err((None, "empty command".to_string())),
    };
    let mut f = Fields { rest, names: &[] };
    match mnemonic.as_str() {
        "WF" => {
            f.names = &["direction", "side", "speed", "end X", "end Y", "y_lw"];
            f.count(&[6])?;
            Ok(Command::WallFollow {
                direction: f.direction(0)?,
                side: f.side(1)?,
                speed_m_s: f.number(2)?,
                end_x_m: f.number(3)?,
                end_y_m: f.number(4)?,
                y_lw_m: f.number(5)? / 100.0,
            })
        }
        "LF" => {
            f.names = &["direction", "speed", "heading", "end X", "end Y", "offset"];
            f.count(&[5, 6])?;
            Ok(Command::LineFollow {
                direction: f.direction(0)?,
                speed_m_s: f.number(1)?,
                heading_rad: f.number(2)?.to_radians(),
                end_x_m: f.number(3)?,
                end_y_m: f.number(4)?,
                offset_m: if rest.len() == 6 { Some(f.number(5)? / 100.0) } else { None },
            })
        }
        "CF" => {
            f.names = &["direction", "speed", "radius", "angle", "end X", "end Y"];
            f.count(&[4, 6])?;
            Ok(Command::CurveFollow {
                direction: f.direction(0)?,
                speed_m_s: f.number(1)?,
                radius_m: f.number(2)?,
                angle_rad: f.number(3)?.to_radians(),
                end_xy_m: if rest.len() == 6 { Some((f.number(4)?, f.number(5)?)) } else { None },
            })
        }
        "ST" => {
            f.names = &["wait"];
            f.count(&[1])?;
            Ok(Command::Stop { wait_s: f.number(0)? })
        }
        "" => Err((None, "missing command mnemonic".to_string())),
        other => Err((None, format!("unknown command `{other}` (expected WF, LF, CF or ST)"))),
    }
}

/// The fields after the mnemonic, with their names for messages.
struct Fields<'a> {
    rest: &'a [&'a str],
    names: &'static [&'static str],
}

impl Fields<'_> {
    fn name(&self, i: usize) -> Option<&'static str> {
        self.names.get(i).copied()
    }

    fn count(&self, allowed: &[usize]) -> Result<(), FieldError> {
        if allowed.contains(&self.rest.len()) {
            return Ok(());
        }
        let expected: Vec<String> = allowed.iter().map(usize::to_string).collect();
        Err((
            None,
            format!(
                "expected {} fields after the mnemonic ({}), found {}",
                expected.join(" or "),
                self.names.join(", "),
                self.rest.len()
            ),
        ))
    }

    fn text(&self, i: usize) -> Result<&str, FieldError> {
        match self.rest.get(i) {
            Some(t) if !t.is_empty() => Ok(t),
            _ => Err((self.name(i), "is empty".to_string())),
        }
    }

    fn number(&self, i: usize) -> Result<f64, FieldError> {
        let t = self.text(i)?;
        // Only plain decimals: digits, sign, point, exponent. This rejects
        // `inf`, `NaN` and `infinity`, which `f64::from_str` accepts.
        let plain =
            t.chars().all(|c| c.is_ascii_digit() || matches!(c, '+' | '-' | '.' | 'e' | 'E'));
        match t.parse::<f64>() {
            Ok(v) if plain && v.is_finite() => Ok(v),
            _ => Err((self.name(i), format!("`{t}` is not a finite number"))),
        }
    }

    fn direction(&self, i: usize) -> Result<Direction, FieldError> {
        match self.text(i)?.to_ascii_uppercase().as_str() {
            "F" => Ok(Direction::Forward),
            "R" => Ok(Direction::Reverse),
            t => Err((self.name(i), format!("`{t}` is not F (forward) or R (reverse)"))),
        }
    }

    fn side(&self, i: usize) -> Result<Side, FieldError> {
        match self.text(i)?.to_ascii_uppercase().as_str() {
            "L" => Ok(Side::Left),
            "R" => Ok(Side::Right),
            t => Err((self.name(i), format!("`{t}` is not L (left) or R (right)"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Every command line the thesis prints (§5.2, §7.3.1, §7.4, §8.10.1,
    /// §8.10.3).
    const THESIS_LINES: &[&str] = &[
        "WF,F,L,0.2,2.0,0.0,100",
        "CF,F,0.1,1.0,90.0,3.0,1.0",
        "LF,F,0.2,90.0,3.0,3.0",
        "ST,0",
        "LF,F,0.2,0.0,0.5,0.0,0",
        "LF,F,0.2,0.0,5.0,0.0,20",
        "LF,F,0.2,0.0,1.0,0.0,0",
        "CF,F,0.08,0.9,360.0,1.0,0.0",
        "LF,F,0.2,0.0,3.0,0.0,0",
        "LF,F,0.2,0.0,5.0,0.0",
        "LF,F,0.2,0.0,2.0,0.0",
        "CF,F,0.1,0.9,90.0,2.9,0.9",
        "LF,F,0.2,90.0,2.9,2.9",
    ];

    #[test]
    fn thesis_lines_round_trip() {
        for line in THESIS_LINES {
            let c = parse_command(line).unwrap();
            assert_eq!(format_command(&c), *line);
        }
    }

    #[test]
    fn fields_mean_what_the_thesis_says() {
        let c = parse_command("WF,F,L,0.2,2.0,0.0,100").unwrap();
        assert_eq!(
            c,
            Command::WallFollow {
                direction: Direction::Forward,
                side: Side::Left,
                speed_m_s: 0.2,
                end_x_m: 2.0,
                end_y_m: 0.0,
                y_lw_m: 1.0
            }
        );
        let Command::CurveFollow { radius_m, angle_rad, end_xy_m, .. } =
            parse_command("CF,R,0.1,-0.9,90.0").unwrap()
        else {
            panic!("not a curve")
        };
        assert_eq!(radius_m, -0.9);
        assert!((angle_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert_eq!(end_xy_m, None);
        let Command::LineFollow { offset_m, heading_rad, .. } =
            parse_command("LF,F,0.2,0.0,5.0,0.0,20").unwrap()
        else {
            panic!("not a line")
        };
        assert_eq!(offset_m, Some(0.2));
        assert_eq!(heading_rad, 0.0);
        assert_eq!(parse_command("ST,5").unwrap(), Command::Stop { wait_s: 5.0 });
    }

    #[test]
    fn non_canonical_input_is_printed_canonically() {
        let c = parse_command(" lf , f , 0.20 , 90 , 3 , 3 ").unwrap();
        assert_eq!(format_command(&c), "LF,F,0.2,90.0,3.0,3.0");
        let c = parse_command("ST,2.5").unwrap();
        assert_eq!(c.to_string(), "ST,2.5");
        let c = parse_command("WF,R,R,0.1,1.0,2.0,-85.5").unwrap();
        assert_eq!(c.to_string(), "WF,R,R,0.1,1.0,2.0,-85.5");
    }

    #[test]
    fn awkward_angles_print_cleanly() {
        for deg in ["33.3", "0.1", "359.9", "45.0", "270.0", "12.345678"] {
            let line = format!("LF,F,0.2,{deg},1.0,1.0");
            assert_eq!(parse_command(&line).unwrap().to_string(), line);
        }
    }

    #[test]
    fn queue_with_comments_and_blank_lines() {
        let text = "# 8.10.3\n\nLF,F,0.2,0.0,2.0,0.0  # first line\r\nCF,F,0.1,0.9,90.0,2.9,0.9\n   \nST,0\n";
        let q = parse_queue(text, "q.txt").unwrap();
        let lines: Vec<_> = q.entries.iter().map(|e| e.line).collect();
        assert_eq!(lines, vec![Some(3), Some(4), Some(6)]);
        assert_eq!(format_queue(&q), "LF,F,0.2,0.0,2.0,0.0\nCF,F,0.1,0.9,90.0,2.9,0.9\nST,0\n");
        assert!(parse_queue("# nothing\n\n", "empty").unwrap().is_empty());
    }

    #[test]
    fn errors_name_line_field_and_problem() {
        let text = "LF,F,0.2,0.0,5.0,0.0\nLF,F,NaN,0.0,5.0,0.0\nCF,F,0.1,inf,90.0\nXX,1\nST\nWF,F,Q,0.2,2.0,0.0,100\nLF,F,0.2,0.0,5.0,abc\nLF,F,,0.0,5.0,0.0\n";
        let err = parse_queue(text, "bad.txt").unwrap_err();
        let got: Vec<(usize, Option<&str>)> =
            err.issues.iter().map(|i| (i.line, i.field.as_deref())).collect();
        assert_eq!(
            got,
            vec![
                (2, Some("speed")),
                (3, Some("radius")),
                (4, None),
                (5, None),
                (6, Some("side")),
                (7, Some("end Y")),
                (8, Some("speed")),
            ]
        );
        let msg = err.to_string();
        assert!(msg.contains("bad.txt") && msg.contains("line 2: field `speed`"), "{msg}");
        assert!(msg.contains("`NaN` is not a finite number"), "{msg}");
        assert!(msg.contains("unknown command `XX`"), "{msg}");
        for bad in
            ["LF,F,1e999,0,1,1", "LF,F,infinity,0,1,1", "LF,F,0x1,0,1,1", "CF,F,0.1,1.0,90.0,3.0"]
        {
            assert!(parse_command(bad).is_err(), "{bad}");
        }
    }

    /// A decimal with up to `places` decimals, as a user would type it.
    fn typed(lo: i64, hi: i64, places: u32) -> impl Strategy<Value = f64> {
        (lo..hi).prop_map(move |n| n as f64 / 10f64.powi(places as i32))
    }

    fn any_command() -> impl Strategy<Value = Command> {
        let dir = prop_oneof![Just(Direction::Forward), Just(Direction::Reverse)];
        let side = prop_oneof![Just(Side::Left), Just(Side::Right)];
        prop_oneof![
            (
                dir.clone(),
                side,
                typed(1, 500, 3),
                typed(-9999, 9999, 2),
                typed(-9999, 9999, 2),
                typed(-150, 150, 0)
            )
                .prop_map(|(direction, side, speed_m_s, end_x_m, end_y_m, cm)| {
                    Command::WallFollow {
                        direction,
                        side,
                        speed_m_s,
                        end_x_m,
                        end_y_m,
                        y_lw_m: cm / 100.0,
                    }
                }),
            (
                dir.clone(),
                typed(1, 500, 3),
                typed(0, 3600, 1),
                typed(-9999, 9999, 2),
                typed(-9999, 9999, 2),
                prop::option::of(typed(-99, 99, 0))
            )
                .prop_map(|(direction, speed_m_s, deg, end_x_m, end_y_m, cm)| {
                    Command::LineFollow {
                        direction,
                        speed_m_s,
                        heading_rad: deg.to_radians(),
                        end_x_m,
                        end_y_m,
                        offset_m: cm.map(|c| c / 100.0),
                    }
                }),
            (
                dir,
                typed(1, 500, 3),
                typed(-5000, 5000, 2),
                typed(1, 3600, 1),
                prop::option::of((typed(-9999, 9999, 2), typed(-9999, 9999, 2)))
            )
                .prop_map(|(direction, speed_m_s, radius_m, deg, end_xy_m)| {
                    Command::CurveFollow {
                        direction,
                        speed_m_s,
                        radius_m,
                        angle_rad: deg.to_radians(),
                        end_xy_m,
                    }
                }),
            typed(0, 36000, 1).prop_map(|wait_s| Command::Stop { wait_s }),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// print → parse → print is stable and parse recovers the values
        /// (angles to within the degree/radian conversion).
        #[test]
        fn print_parse_round_trip(c in any_command()) {
            let text = format_command(&c);
            let back = parse_command(&text).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(format_command(&back), text.clone());
            let q = parse_queue(&format!("# x\n{text}\n"), "p").map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(q.entries[0].line, Some(2));
            match (&c, &back) {
                (Command::LineFollow { heading_rad: a, .. }, Command::LineFollow { heading_rad: b, .. })
                | (Command::CurveFollow { angle_rad: a, .. }, Command::CurveFollow { angle_rad: b, .. }) => {
                    prop_assert!((a - b).abs() < 1e-12);
                }
                _ => prop_assert_eq!(&c, &back),
            }
        }
    }
}
