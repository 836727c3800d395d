//! Command-queue validation and preparation (thesis §5.7, §6.2, §6.7, §6.10).
//!
//! [`validate`] turns a parsed [`Queue`] into a [`PreparedQueue`]: the
//! thesis' *command queue array* (figure 6.2), one [`PreparedCommand`] row
//! per command with the redundant, derived entries filled in (start and
//! end pose, the line or curve geometry, the curve centre eqs. 5.26–5.27 and
//! its end point, the curvature), so that the control interrupt never has
//! to recompute them. [`stpchk`] is the routine of §6.10 that appends a
//! `ST,0`. Board search (§6.9) fills [`PreparedCommand::board`] later, see
//! `board_search`.
//!
//! # Rules (§6.7: "sensible limits" and "incongruities")
//!
//! Limits ([`ValidationLimits`]): every number finite; `0 < speed ≤
//! max_speed` (0.5 m/s, 6.7); headings in `[0°, 360°)`; `min_radius ≤ |r|
//! ≤ max_radius`; `0° < angle ≤ 360°`; `0 ≤ wait ≤ max_wait`; the LF
//! distance offset below the controller's abort distance (§6.14: 1 m);
//! `|y_lw|` within the observable 1.5 m (§6.9) with its sign matching the
//! WF side.
//!
//! Incongruities with the previous command (the first command's
//! "previous command" is the initial pose, vehicle stopped):
//! direction change without a stop, heading change without a curve (a
//! line's heading must equal the end heading of what precedes it, a curve
//! included), a stop after a stop; the end of a line must lie on the line
//! through its start (ahead of it in the direction of travel); a printed
//! curve end must agree with the end derived from the start, radius and
//! angle. Tolerances: 5 cm in position (half the 0.1 m to which the
//! thesis prints end points) and 0.5° in heading.
//!
//! # Invariants of a `PreparedQueue`
//!
//! * Row `i` starts where row `i − 1` ends (row 0 at the initial pose):
//!   `commands[i].start == commands[i-1].end`, exactly.
//! * Lines: `end = start + d_n·length·(cos θ₀, sin θ₀)`, `end.heading = θ₀`.
//!   The printed end point is projected onto the line (it lies within the
//!   position tolerance of it), so the chain stays exactly continuous.
//! * Curves: `end` is the arc end of eq. 5.19 over the whole curve; a CF whose
//!   end was omitted gets it filled in (`command.end_xy_m`).
//! * Stops: `start == end`, no geometry, speed 0, direction of the
//!   previous command (figure 6.2).

use std::f64::consts::TAU;
use std::fmt;

use agv_types::angle::{angle_diff, wrap_two_pi};
use agv_types::command::{Queue, QueueEntry, format_command};
use agv_types::{Command, Direction, Pose, Side, VehicleConfig};
use serde::{Deserialize, Serialize};

/// The geometry of one command segment, in the global frame, as the
/// local-frame transformations (§5.7) need it.
///
/// Headings are the **vehicle's** demand heading (the way it faces), in
/// `[0, 2π)`, clockwise from +X as everywhere (see `agv_types`). Driving
/// forward the vehicle moves along `(cos θ, sin θ)`; in reverse it moves
/// backwards, along `−(cos θ, sin θ)` (`d_n = −1`, eqs. 5.17–5.19), still
/// facing θ. Use [`PreparedCommand::direction`] for `d_n`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SegmentGeometry {
    /// LF and WF: a straight line from the start point. The local frame
    /// of eq. 5.25 has its origin at the start and its x axis along
    /// `heading_rad` (θ₀); the segment ends at local `x = d_n·length_m`.
    Line { start_x_m: f64, start_y_m: f64, heading_rad: f64, length_m: f64 },
    /// CF: an arc of constant radius (§5.7.2). `start_heading_rad` is θ_s,
    /// the end heading of the previous command; the centre is eq.
    /// 5.26–5.27, `X_c = X_s − r sin θ_s`, `Y_c = Y_s + r cos θ_s`;
    /// `radius_m` is signed, positive for a right turn (θ increasing when
    /// driving forward); `angle_rad` is the (positive) angle turned
    /// through, so the end heading is `θ_s + d_n·sgn(r)·angle`.
    Curve {
        start_x_m: f64,
        start_y_m: f64,
        start_heading_rad: f64,
        centre_x_m: f64,
        centre_y_m: f64,
        radius_m: f64,
        angle_rad: f64,
    },
}

/// Where a correction board lies in the local frame of a linear command
/// (§6.9, figure 6.2 columns 6–8 and the "notch array"). Filled by
/// `board_search`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoardView {
    /// Index of the board in the `BoardMap`.
    pub board_index: usize,
    pub board_name: String,
    /// Which sensor pair sees the board.
    pub side: Side,
    /// `y_lw`: separation of the path from the board, signed as the sixth
    /// entry of the command queue array (§6.10): positive when the board is
    /// on the vehicle's left, negative on its right. Equals minus the
    /// board's local `y` in the segment frame.
    pub y_lw_m: f64,
    /// Local `x` of the reference point (segment frame, see
    /// [`SegmentGeometry::Line`]) between which *both* sensors of `side`
    /// face the board: `x0_m < x1_m` whatever the direction of travel.
    pub x0_m: f64,
    pub x1_m: f64,
    /// Local `x` of the centres of the observable notches, increasing.
    pub notch_x_m: Vec<f64>,
}

/// One row of the prepared command queue array (figure 6.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreparedCommand {
    /// 0-based position in the queue.
    pub index: usize,
    /// Line in the queue text, if it came from one.
    pub line: Option<usize>,
    /// The command, with a derived curve end filled in.
    pub command: Command,
    /// Direction of travel; a stop carries the previous command's.
    pub direction: Direction,
    /// Demand speed (0 for a stop).
    pub speed_m_s: f64,
    /// Start pose: the end of the previous row (or the initial pose).
    pub start: Pose,
    /// End pose: terminating position and heading.
    pub end: Pose,
    /// `None` for a stop.
    pub geometry: Option<SegmentGeometry>,
    /// Demand curvature of the segment, `1/r` for a curve (figure 6.2
    /// column 6), 0 otherwise.
    pub curvature_per_m: f64,
    /// LF distance offset (§7.3.1): demand path displaced this far to the
    /// right (local +y). 0 when absent.
    pub offset_m: f64,
    /// Correction board information; `None` until board search finds one.
    pub board: Option<BoardView>,
}

impl PreparedCommand {
    /// Length of the path travelled in this segment (0 for a stop).
    pub fn length_m(&self) -> f64 {
        match self.geometry {
            Some(SegmentGeometry::Line { length_m, .. }) => length_m,
            Some(SegmentGeometry::Curve { radius_m, angle_rad, .. }) => radius_m.abs() * angle_rad,
            None => 0.0,
        }
    }

    /// The segment as the local-frame code takes it (§5.7); `None` for a
    /// stop.
    pub fn path(&self) -> Option<crate::local_frame::PathSegment> {
        use crate::local_frame::{CurvePath, LinePath, PathSegment};
        Some(match self.geometry? {
            SegmentGeometry::Line { start_x_m, start_y_m, heading_rad, length_m } => {
                PathSegment::Line(LinePath {
                    start_x_m,
                    start_y_m,
                    heading_rad,
                    length_m,
                    direction: self.direction,
                })
            }
            SegmentGeometry::Curve {
                start_x_m,
                start_y_m,
                start_heading_rad,
                radius_m,
                angle_rad,
                ..
            } => PathSegment::Curve(CurvePath {
                start_x_m,
                start_y_m,
                start_heading_rad,
                radius_m,
                angle_rad,
                direction: self.direction,
            }),
        })
    }

    /// The thesis' printed form of the command.
    pub fn text(&self) -> String {
        format_command(&self.command)
    }
}

/// The validated queue: the command queue array of figure 6.2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreparedQueue {
    pub source_name: String,
    pub initial: Pose,
    pub commands: Vec<PreparedCommand>,
}

impl PreparedQueue {
    /// True when the last command is a stop (as `stpchk` ensures).
    pub fn ends_with_stop(&self) -> bool {
        self.commands.last().is_some_and(|c| c.command.is_stop())
    }

    /// The goal: the end of the last moving command (the path start for a
    /// queue of stops).
    pub fn goal(&self) -> Pose {
        self.commands.iter().rev().find(|c| c.geometry.is_some()).map_or(self.initial, |c| c.end)
    }
}

/// Limits and tolerances of validation. [`ValidationLimits::from_config`]
/// takes the speed and offset limits from the vehicle configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationLimits {
    /// §6.7: 0.5 m/s (`drive.max_speed_m_s`).
    pub max_speed_m_s: f64,
    /// Tightest curve accepted. Not printed in the thesis; 0.1 m is our
    /// choice (tight turns with a reversed inner wheel are allowed, §6.16,
    /// but at 0.5 m/s a 0.1 m radius already turns 0.5 rad per 100 ms
    /// interval).
    pub min_radius_m: f64,
    /// Widest curve accepted (our choice: 100 m; use a line beyond).
    pub max_radius_m: f64,
    /// Longest stop wait (our choice: one hour).
    pub max_wait_s: f64,
    /// The LF distance offset must be below the abort distance (§6.14:
    /// 1 m, `control.abort_y_m`) or the run aborts at once.
    pub max_offset_m: f64,
    /// WF separation: observable distance of §6.9 (1.5 m).
    pub max_wall_separation_m: f64,
    /// Agreement of end points (5 cm: half the 0.1 m print resolution).
    pub position_tolerance_m: f64,
    /// Agreement of headings (0.5°).
    pub heading_tolerance_rad: f64,
}

impl ValidationLimits {
    pub fn from_config(cfg: &VehicleConfig) -> Self {
        Self {
            max_speed_m_s: cfg.drive.max_speed_m_s,
            min_radius_m: 0.1,
            max_radius_m: 100.0,
            max_wait_s: 3600.0,
            max_offset_m: cfg.control.abort_y_m,
            max_wall_separation_m: 1.5,
            position_tolerance_m: 0.05,
            heading_tolerance_rad: 0.5f64.to_radians(),
        }
    }
}

/// The rule a command breaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// The queue has no command.
    EmptyQueue,
    /// A number is NaN or infinite.
    NotFinite,
    /// Speed outside `(0, max_speed]`.
    SpeedLimit,
    /// LF heading outside `[0°, 360°)`.
    HeadingRange,
    /// Curve radius outside `[min_radius, max_radius]` in magnitude.
    RadiusLimit,
    /// Curve angle outside `(0°, 360°]`.
    AngleLimit,
    /// Stop wait outside `[0, max_wait]`.
    WaitLimit,
    /// LF distance offset at or beyond the abort distance.
    OffsetLimit,
    /// WF `y_lw` zero or beyond the observable distance.
    WallSeparationLimit,
    /// WF side disagrees with the sign of `y_lw`.
    WallSideMismatch,
    /// Direction changes between moving commands without a stop.
    DirectionChangeWithoutStop,
    /// A line's heading differs from the previous end heading.
    HeadingChangeWithoutCurve,
    /// A stop follows a stop.
    StopAfterStop,
    /// The end of a line is off the line through its start.
    EndNotOnLine,
    /// The end of a line is behind its start for the direction of travel.
    EndBehindStart,
    /// The segment has (almost) no length.
    ZeroLength,
    /// A printed curve end disagrees with start, radius and angle.
    CurveEndMismatch,
}

impl Rule {
    pub fn description(self) -> &'static str {
        match self {
            Rule::EmptyQueue => "the queue is empty",
            Rule::NotFinite => "number not finite",
            Rule::SpeedLimit => "speed out of limits",
            Rule::HeadingRange => "heading out of range",
            Rule::RadiusLimit => "radius out of limits",
            Rule::AngleLimit => "curve angle out of limits",
            Rule::WaitLimit => "stop wait out of limits",
            Rule::OffsetLimit => "distance offset out of limits",
            Rule::WallSeparationLimit => "wall separation out of limits",
            Rule::WallSideMismatch => "wall side disagrees with the sign of y_lw",
            Rule::DirectionChangeWithoutStop => "direction change without a stop",
            Rule::HeadingChangeWithoutCurve => "heading change without a curve",
            Rule::StopAfterStop => "stop after stop",
            Rule::EndNotOnLine => "end point not on the line",
            Rule::EndBehindStart => "end point behind the start",
            Rule::ZeroLength => "segment of no length",
            Rule::CurveEndMismatch => "curve end point inconsistent",
        }
    }
}

/// One broken rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationIssue {
    /// 0-based queue position (0 for [`Rule::EmptyQueue`]).
    pub index: usize,
    pub line: Option<usize>,
    /// The command as printed.
    pub text: String,
    pub rule: Rule,
    pub detail: String,
}

impl fmt::Display for ValidationIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.rule == Rule::EmptyQueue {
            return f.write_str(self.rule.description());
        }
        write!(f, "command {}", self.index + 1)?;
        if let Some(line) = self.line {
            write!(f, " (line {line})")?;
        }
        write!(f, " `{}`: {}: {}", self.text, self.rule.description(), self.detail)
    }
}

/// A queue that breaks one or more rules; lists them all.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: invalid command queue:{}", list(.issues))]
pub struct ValidationError {
    pub source_name: String,
    pub issues: Vec<ValidationIssue>,
}

fn list(issues: &[ValidationIssue]) -> String {
    issues.iter().map(|i| format!("\n  {i}")).collect()
}

impl ValidationError {
    /// The rules broken, in queue order.
    pub fn rules(&self) -> Vec<Rule> {
        self.issues.iter().map(|i| i.rule).collect()
    }
}

/// What [`stpchk`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stpchk {
    /// The last command already is a stop.
    AlreadyStops,
    /// `ST,0` was appended (the user is to be told, §6.10).
    AppendedStop,
    /// The queue is empty; nothing to execute, nothing appended.
    Empty,
}

/// 6.10 *stpchk*: if the last command is not a stop, append a stop with a
/// zero-second wait, and say so.
pub fn stpchk(queue: &mut Queue) -> Stpchk {
    match queue.entries.last() {
        None => Stpchk::Empty,
        Some(e) if e.command.is_stop() => Stpchk::AlreadyStops,
        Some(_) => {
            queue.entries.push(QueueEntry { line: None, command: Command::Stop { wait_s: 0.0 } });
            Stpchk::AppendedStop
        }
    }
}

/// Validate a queue against the limits of `cfg` (§6.7) from the demand
/// path's initial pose and prepare its rows (see the module docs).
pub fn validate(
    queue: &Queue,
    initial: Pose,
    cfg: &VehicleConfig,
) -> Result<PreparedQueue, ValidationError> {
    validate_with(queue, initial, &ValidationLimits::from_config(cfg))
}

/// [`validate`] for commands built in code (rows carry no line numbers).
pub fn validate_commands(
    commands: &[Command],
    initial: Pose,
    cfg: &VehicleConfig,
) -> Result<PreparedQueue, ValidationError> {
    validate(&Queue::from_commands("commands", commands.to_vec()), initial, cfg)
}

/// [`validate`] with explicit limits.
pub fn validate_with(
    queue: &Queue,
    initial: Pose,
    limits: &ValidationLimits,
) -> Result<PreparedQueue, ValidationError> {
    let mut issues = Vec::new();
    if queue.is_empty() {
        issues.push(ValidationIssue {
            index: 0,
            line: None,
            text: String::new(),
            rule: Rule::EmptyQueue,
            detail: String::new(),
        });
    }
    if !initial.is_finite() {
        issues.push(ValidationIssue {
            index: 0,
            line: None,
            text: "initial pose".into(),
            rule: Rule::NotFinite,
            detail: format!("initial pose {initial:?}"),
        });
    }
    let mut state = Chain {
        end: Pose { heading_rad: wrap_two_pi(initial.heading_rad), ..initial },
        moving: None,
        last_direction: Direction::Forward,
        after_stop: false,
    };
    let mut commands = Vec::with_capacity(queue.len());
    for (index, entry) in queue.entries.iter().enumerate() {
        let mut check = Check { limits, found: Vec::new() };
        let row = state.prepare(index, entry, &mut check);
        issues.extend(check.found.into_iter().map(|(rule, detail)| ValidationIssue {
            index,
            line: entry.line,
            text: format_command(&entry.command),
            rule,
            detail,
        }));
        commands.push(row);
    }
    if issues.is_empty() {
        Ok(PreparedQueue { source_name: queue.source_name.clone(), initial, commands })
    } else {
        Err(ValidationError { source_name: queue.source_name.clone(), issues })
    }
}

/// Collects the issues of one command.
struct Check<'a> {
    limits: &'a ValidationLimits,
    found: Vec<(Rule, String)>,
}

impl Check<'_> {
    fn fail(&mut self, rule: Rule, detail: String) {
        self.found.push((rule, detail));
    }

    /// All finite, else one `NotFinite` naming the fields.
    fn finite(&mut self, values: &[(&str, f64)]) -> bool {
        let bad: Vec<&str> =
            values.iter().filter(|(_, v)| !v.is_finite()).map(|(n, _)| *n).collect();
        if bad.is_empty() {
            true
        } else {
            self.fail(Rule::NotFinite, bad.join(", "));
            false
        }
    }

    fn speed(&mut self, speed_m_s: f64) {
        if speed_m_s.is_finite() && !(speed_m_s > 0.0 && speed_m_s <= self.limits.max_speed_m_s) {
            self.fail(
                Rule::SpeedLimit,
                format!("{speed_m_s} m/s is not in (0, {}] m/s", self.limits.max_speed_m_s),
            );
        }
    }
}

/// The state carried from one command to the next.
struct Chain {
    /// End pose of the previous command (initially the initial pose).
    end: Pose,
    /// Direction of the previous command if it moved.
    moving: Option<Direction>,
    last_direction: Direction,
    after_stop: bool,
}

impl Chain {
    fn prepare(
        &mut self,
        index: usize,
        entry: &QueueEntry,
        check: &mut Check<'_>,
    ) -> PreparedCommand {
        let start = self.end;
        let mut row = PreparedCommand {
            index,
            line: entry.line,
            command: entry.command.clone(),
            direction: entry.command.direction().unwrap_or(self.last_direction),
            speed_m_s: entry.command.speed_m_s(),
            start,
            end: start,
            geometry: None,
            curvature_per_m: 0.0,
            offset_m: 0.0,
            board: None,
        };
        match &entry.command {
            Command::Stop { wait_s } => {
                if check.finite(&[("wait", *wait_s)])
                    && !(0.0..=check.limits.max_wait_s).contains(wait_s)
                {
                    check.fail(
                        Rule::WaitLimit,
                        format!("{wait_s} s is not in [0, {}] s", check.limits.max_wait_s),
                    );
                }
                if self.after_stop {
                    check.fail(Rule::StopAfterStop, "the previous command is a stop".into());
                }
                self.moving = None;
                self.after_stop = true;
                return row;
            }
            Command::LineFollow {
                direction,
                speed_m_s,
                heading_rad,
                end_x_m,
                end_y_m,
                offset_m,
            } => {
                let offset = offset_m.unwrap_or(0.0);
                check.finite(&[
                    ("speed", *speed_m_s),
                    ("heading", *heading_rad),
                    ("end X", *end_x_m),
                    ("end Y", *end_y_m),
                    ("offset", offset),
                ]);
                check.speed(*speed_m_s);
                if heading_rad.is_finite() && !(0.0..TAU).contains(heading_rad) {
                    check.fail(
                        Rule::HeadingRange,
                        format!("{}° is not in [0, 360)°", heading_rad.to_degrees()),
                    );
                }
                if offset.is_finite() && offset.abs() >= check.limits.max_offset_m {
                    check.fail(
                        Rule::OffsetLimit,
                        format!("|{offset}| m is not below {} m", check.limits.max_offset_m),
                    );
                }
                row.offset_m = offset;
                self.line(&mut row, *direction, *heading_rad, (*end_x_m, *end_y_m), check);
            }
            Command::WallFollow { direction, side, speed_m_s, end_x_m, end_y_m, y_lw_m } => {
                let ok = check.finite(&[
                    ("speed", *speed_m_s),
                    ("end X", *end_x_m),
                    ("end Y", *end_y_m),
                    ("y_lw", *y_lw_m),
                ]);
                check.speed(*speed_m_s);
                let max = check.limits.max_wall_separation_m;
                if y_lw_m.is_finite() && !(*y_lw_m != 0.0 && y_lw_m.abs() <= max) {
                    check.fail(
                        Rule::WallSeparationLimit,
                        format!("|y_lw| = {} m is not in (0, {max}] m", y_lw_m.abs()),
                    );
                }
                let board_side = if *y_lw_m > 0.0 { Side::Left } else { Side::Right };
                if *y_lw_m != 0.0 && board_side != *side {
                    check.fail(
                        Rule::WallSideMismatch,
                        format!("side {side:?} but y_lw = {y_lw_m} m puts the board on the {board_side:?}"),
                    );
                }
                // The WF heading is that of the line from start to end.
                let (dx, dy) = (end_x_m - start.x_m, end_y_m - start.y_m);
                let heading = if ok && dx.hypot(dy) >= check.limits.position_tolerance_m {
                    let travel = dy.atan2(dx);
                    wrap_two_pi(match direction {
                        Direction::Forward => travel,
                        Direction::Reverse => travel + std::f64::consts::PI,
                    })
                } else {
                    start.heading_rad
                };
                self.line(&mut row, *direction, heading, (*end_x_m, *end_y_m), check);
            }
            Command::CurveFollow { direction, speed_m_s, radius_m, angle_rad, end_xy_m } => {
                let (px, py) = end_xy_m.unwrap_or((0.0, 0.0));
                let ok = check.finite(&[
                    ("speed", *speed_m_s),
                    ("radius", *radius_m),
                    ("angle", *angle_rad),
                    ("end X", px),
                    ("end Y", py),
                ]);
                check.speed(*speed_m_s);
                let l = check.limits;
                if radius_m.is_finite()
                    && !(l.min_radius_m..=l.max_radius_m).contains(&radius_m.abs())
                {
                    check.fail(
                        Rule::RadiusLimit,
                        format!(
                            "|r| = {} m is not in [{}, {}] m",
                            radius_m.abs(),
                            l.min_radius_m,
                            l.max_radius_m
                        ),
                    );
                }
                if angle_rad.is_finite() && !(*angle_rad > 0.0 && *angle_rad <= TAU + 1e-12) {
                    check.fail(
                        Rule::AngleLimit,
                        format!("{}° is not in (0, 360]°", angle_rad.to_degrees()),
                    );
                }
                self.direction_change(*direction, check);
                if ok && *radius_m != 0.0 {
                    let (geometry, end) = arc(start, *direction, *radius_m, *angle_rad);
                    if let Some((px, py)) = end_xy_m {
                        let miss = (px - end.x_m).hypot(py - end.y_m);
                        if miss > l.position_tolerance_m {
                            check.fail(
                                Rule::CurveEndMismatch,
                                format!(
                                    "printed end ({px}, {py}) but the arc from ({:.3}, {:.3}) ends at ({:.3}, {:.3}), {miss:.3} m away",
                                    start.x_m, start.y_m, end.x_m, end.y_m
                                ),
                            );
                        }
                    }
                    if let Command::CurveFollow { end_xy_m: slot @ None, .. } = &mut row.command {
                        *slot = Some((end.x_m, end.y_m));
                    }
                    row.geometry = Some(geometry);
                    row.curvature_per_m = 1.0 / radius_m;
                    row.end = end;
                }
                self.moving = Some(*direction);
                self.last_direction = *direction;
                self.after_stop = false;
                self.end = row.end;
            }
        }
        row
    }

    fn direction_change(&self, direction: Direction, check: &mut Check<'_>) {
        if let Some(previous) = self.moving
            && previous != direction
        {
            check.fail(
                Rule::DirectionChangeWithoutStop,
                format!("{previous:?} to {direction:?} needs a stop between"),
            );
        }
    }

    /// Common part of LF and WF: congruity with the previous command and
    /// the line geometry (§5.7.1).
    fn line(
        &mut self,
        row: &mut PreparedCommand,
        direction: Direction,
        heading_rad: f64,
        (end_x_m, end_y_m): (f64, f64),
        check: &mut Check<'_>,
    ) {
        let l = check.limits;
        self.direction_change(direction, check);
        let start = row.start;
        if heading_rad.is_finite() {
            let turn = angle_diff(heading_rad, start.heading_rad);
            if turn.abs() > l.heading_tolerance_rad {
                check.fail(
                    Rule::HeadingChangeWithoutCurve,
                    format!(
                        "heading {:.3}° after an end heading of {:.3}°",
                        heading_rad.to_degrees(),
                        start.heading_rad.to_degrees()
                    ),
                );
            }
        }
        if heading_rad.is_finite() && end_x_m.is_finite() && end_y_m.is_finite() {
            let (s, c) = heading_rad.sin_cos();
            let (dx, dy) = (end_x_m - start.x_m, end_y_m - start.y_m);
            let along = c * dx + s * dy;
            let lateral = -s * dx + c * dy;
            let travel = direction.sign() * along;
            if lateral.abs() > l.position_tolerance_m {
                check.fail(
                    Rule::EndNotOnLine,
                    format!("end ({end_x_m}, {end_y_m}) is {lateral:.3} m off the line from ({:.3}, {:.3})", start.x_m, start.y_m),
                );
            }
            if travel < -l.position_tolerance_m {
                check.fail(
                    Rule::EndBehindStart,
                    format!("end ({end_x_m}, {end_y_m}) lies {:.3} m behind the start for {direction:?} travel", -travel),
                );
            } else if travel < l.position_tolerance_m {
                check.fail(Rule::ZeroLength, format!("length {travel:.3} m"));
            }
            let length_m = travel.abs();
            let heading = wrap_two_pi(heading_rad);
            row.geometry = Some(SegmentGeometry::Line {
                start_x_m: start.x_m,
                start_y_m: start.y_m,
                heading_rad: heading,
                length_m,
            });
            let d = direction.sign() * length_m;
            row.end = Pose::new(start.x_m + d * c, start.y_m + d * s, heading);
        }
        self.moving = Some(direction);
        self.last_direction = direction;
        self.after_stop = false;
        self.end = row.end;
    }
}

/// The arc of a CF from `start` (§5.7.2, eqs. 5.26–5.27) and its end pose: the
/// odometry update eq. 5.19 over the whole curve, i.e. with `Δθ = d_n·sgn(r)·
/// angle`, `ΔX = r[sin Δθ cos θ − (1 − cos Δθ) sin θ]`, `ΔY = r[sin Δθ
/// sin θ + (1 − cos Δθ) cos θ]` (eqs. 5.14–5.16), which is the point
/// `(X_c + r sin θ_e, Y_c − r cos θ_e)` of the circle.
pub fn arc(
    start: Pose,
    direction: Direction,
    radius_m: f64,
    angle_rad: f64,
) -> (SegmentGeometry, Pose) {
    let theta_s = start.heading_rad;
    let centre_x_m = start.x_m - radius_m * theta_s.sin(); // eq. 5.26
    let centre_y_m = start.y_m + radius_m * theta_s.cos(); // eq. 5.27
    let delta = direction.sign() * radius_m.signum() * angle_rad;
    let theta_e = theta_s + delta;
    let end = Pose::new(
        centre_x_m + radius_m * theta_e.sin(),
        centre_y_m - radius_m * theta_e.cos(),
        wrap_two_pi(theta_e),
    );
    let geometry = SegmentGeometry::Curve {
        start_x_m: start.x_m,
        start_y_m: start.y_m,
        start_heading_rad: theta_s,
        centre_x_m,
        centre_y_m,
        radius_m,
        angle_rad,
    };
    (geometry, end)
}
