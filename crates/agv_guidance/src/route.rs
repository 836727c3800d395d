//! A route of right-angled corners planned into one command queue: the
//! rig's planner (menu option 7, §6.8, appendix 3) applied corner after
//! corner, with the lane changes §6.8 leaves to the user ("if the vehicle
//! is initially travelling down the centre of an aisle, a lane changing
//! strategy must be adopted").
//!
//! Each corner is planned by [`plan_corner`] on the heading the route
//! arrives with. The curve must start on the current line; when it lies
//! beside it, a lane change is inserted: an S-bend of two opposite curves
//! of equal radius `R` through `φ` each, which shifts the path by
//! `d = 2R(1 − cos φ)` over `L = 2R sin φ` (so `φ = 2 atan(d/L)`, `R =
//! L / (2 sin φ)`), with `L = lane_change_m`; then a line along the lane
//! to the curve start. (A slanted line would need a heading change
//! without a curve, which §6.7's validation refuses; an LF distance
//! offset, §7.3.1, would leave the next curve starting off the path.) The
//! route ends with a line of `final_line_m` after the last curve
//! (`stpchk`, §6.10, appends the stop).
//!
//! Invariants (tests below): every line ends on the line from its start
//! with its heading (what `queue::validate` checks, §6.7); each curve
//! starts where the previous command ends; a curve start behind the
//! vehicle, or a lane change with no room before the curve, is an error
//! naming the corner, never a queue that cannot be driven.

use agv_types::frame::LocalFrame;
use agv_types::{Command, Direction, Pose};
use std::f64::consts::TAU;

use crate::planner::{
    Body, CornerPlan, CornerRequest, NewtonLimits, PlannerError, Turn, plan_corner,
};

/// Lateral displacements below this need no lane change.
const SAME_LANE_M: f64 = 1e-6;

/// One corner of a route: the inside corner of the junction, the turn and
/// the width of the aisle entered (figure 6.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteCorner {
    pub corner_x_m: f64,
    pub corner_y_m: f64,
    pub turn: Turn,
    pub aisle_m: f64,
}

/// A route to plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The path's start (and the first approach heading).
    pub start: Pose,
    pub speed_m_s: f64,
    /// `c`, clearance from the aisle walls (figure 6.4).
    pub clearance_m: f64,
    /// Distance along the aisle over which a lane change is made.
    pub lane_change_m: f64,
    /// Length of the line after the last curve.
    pub final_line_m: f64,
    pub corners: Vec<RouteCorner>,
}

/// The planned route: the queue and each corner's plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedRoute {
    pub commands: Vec<Command>,
    pub corners: Vec<CornerPlan>,
    /// Lateral shift of the lane change before each corner (0: none).
    pub lane_changes_m: Vec<f64>,
}

/// Why a route cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    #[error("the route has no corners")]
    NoCorners,
    #[error("{name} = {value} is invalid: {why}")]
    InvalidInput { name: &'static str, value: f64, why: &'static str },
    #[error("corner {index}: {source}")]
    Corner {
        index: usize,
        #[source]
        source: PlannerError,
    },
    #[error(
        "corner {index}: its curve starts {ahead_m:.3} m ahead of the route's position, not ahead of it"
    )]
    CurveBehind { index: usize, ahead_m: f64 },
    #[error(
        "corner {index}: a lane change of {shift_m:+.3} m needs {needed_m:.3} m before the curve, only {ahead_m:.3} m is left"
    )]
    NoRoomForLaneChange { index: usize, shift_m: f64, needed_m: f64, ahead_m: f64 },
}

fn line(speed_m_s: f64, heading_rad: f64, to: (f64, f64)) -> Command {
    Command::LineFollow {
        direction: Direction::Forward,
        speed_m_s,
        heading_rad: heading_rad.rem_euclid(TAU),
        end_x_m: to.0,
        end_y_m: to.1,
        offset_m: None,
    }
}

/// Plan `route` for a vehicle of `body` (§6.8, appendix 3).
pub fn plan_route(
    route: &Route,
    body: &Body,
    limits: &NewtonLimits,
) -> Result<PlannedRoute, RouteError> {
    if route.corners.is_empty() {
        return Err(RouteError::NoCorners);
    }
    for (name, value) in
        [("lane_change_m", route.lane_change_m), ("final_line_m", route.final_line_m)]
    {
        if !(value.is_finite() && value > 0.0) {
            return Err(RouteError::InvalidInput { name, value, why: "must be positive" });
        }
    }
    let mut position = (route.start.x_m, route.start.y_m);
    let mut heading_rad = route.start.heading_rad;
    let mut commands = Vec::new();
    let mut plans = Vec::new();
    let mut lane_changes_m = Vec::new();
    let last = route.corners.len() - 1;
    for (index, corner) in route.corners.iter().enumerate() {
        let request = CornerRequest {
            corner_x_m: corner.corner_x_m,
            corner_y_m: corner.corner_y_m,
            approach_heading_rad: heading_rad,
            turn: corner.turn,
            aisle_m: corner.aisle_m,
            clearance_m: route.clearance_m,
            speed_m_s: route.speed_m_s,
            exit_length_m: if index == last { route.final_line_m } else { 0.0 },
        };
        let plan = plan_corner(&request, body, limits)
            .map_err(|source| RouteError::Corner { index, source })?;
        // The curve start in the frame of the current line (eq. 4.3).
        let frame = LocalFrame { origin_x_m: position.0, origin_y_m: position.1, heading_rad };
        let start = frame.to_local(Pose::new(plan.start_m.0, plan.start_m.1, heading_rad));
        if start.x_m <= 0.0 {
            return Err(RouteError::CurveBehind { index, ahead_m: start.x_m });
        }
        let shift_m = if start.y_m.abs() > SAME_LANE_M { start.y_m } else { 0.0 };
        if shift_m != 0.0 {
            if start.x_m <= route.lane_change_m {
                return Err(RouteError::NoRoomForLaneChange {
                    index,
                    shift_m,
                    needed_m: route.lane_change_m,
                    ahead_m: start.x_m,
                });
            }
            let phi_rad = 2.0 * (shift_m.abs() / route.lane_change_m).atan();
            let radius_m = route.lane_change_m / (2.0 * phi_rad.sin());
            let side = shift_m.signum();
            let at = |x_m: f64, y_m: f64| {
                let p = frame.to_global(agv_types::LocalPose { x_m, y_m, heading_rad: 0.0 });
                (p.x_m, p.y_m)
            };
            let half = at(radius_m * phi_rad.sin(), side * radius_m * (1.0 - phi_rad.cos()));
            let into_lane = at(route.lane_change_m, shift_m);
            for (sign, end) in [(side, half), (-side, into_lane)] {
                commands.push(Command::CurveFollow {
                    direction: Direction::Forward,
                    speed_m_s: route.speed_m_s,
                    radius_m: sign * radius_m,
                    angle_rad: phi_rad,
                    end_xy_m: Some(end),
                });
            }
        }
        commands.push(line(route.speed_m_s, heading_rad, plan.start_m));
        let [_, curve, exit] = &plan.commands;
        commands.push(curve.clone());
        if index == last {
            commands.push(exit.clone());
        }
        position = plan.end_m;
        heading_rad =
            (heading_rad + corner.turn.sign() * std::f64::consts::FRAC_PI_2).rem_euclid(TAU);
        lane_changes_m.push(shift_m);
        plans.push(plan);
    }
    Ok(PlannedRoute { commands, corners: plans, lane_changes_m })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::queue::validate_commands;
    use agv_types::VehicleConfig;

    fn route(corners: Vec<RouteCorner>) -> Route {
        Route {
            start: Pose::new(0.0, 0.0, 0.0),
            speed_m_s: 0.2,
            clearance_m: 0.1,
            lane_change_m: 2.0,
            final_line_m: 2.0,
            corners,
        }
    }

    fn body() -> Body {
        Body::from(&VehicleConfig::default().geometry)
    }

    #[test]
    fn a_route_of_two_corners_is_a_queue_the_validator_accepts() {
        // Right at (6, 0.9) into +Y, then left back onto +X at y = 8, its
        // inside corner placed so that the exit lane of the first is the
        // approach lane of the second (no lane change there).
        let first =
            RouteCorner { corner_x_m: 6.0, corner_y_m: 0.9, turn: Turn::Right, aisle_m: 2.0 };
        let one = plan_route(&route(vec![first]), &body(), &NewtonLimits::default()).unwrap();
        let (end, lane_m) = (one.corners[0].end_m, one.corners[0].lane_from_inside_wall_m);
        let second = RouteCorner {
            corner_x_m: end.0 + lane_m,
            corner_y_m: 8.0,
            turn: Turn::Left,
            aisle_m: 2.0,
        };
        let r = route(vec![first, second]);
        let planned = plan_route(&r, &body(), &NewtonLimits::default()).unwrap();
        assert!(planned.lane_changes_m[1].abs() < 1e-9, "{:?}", planned.lane_changes_m);
        assert_eq!(planned.corners.len(), 2);
        let mut commands = planned.commands.clone();
        commands.push(Command::Stop { wait_s: 0.0 });
        let prepared = validate_commands(&commands, r.start, &VehicleConfig::default()).unwrap();
        // Each row starts where the previous ended; the last line leaves
        // the second corner on heading 0 (right then left).
        let end = prepared.commands.last().unwrap().end;
        assert!(end.heading_rad.abs() < 1e-9 || (end.heading_rad - TAU).abs() < 1e-9, "{end:?}");
    }

    #[test]
    fn a_lane_change_is_inserted_when_the_curve_starts_beside_the_line() {
        let r = route(vec![RouteCorner {
            corner_x_m: 6.0,
            corner_y_m: 0.9,
            turn: Turn::Right,
            aisle_m: 2.0,
        }]);
        let planned = plan_route(&r, &body(), &NewtonLimits::default()).unwrap();
        let shift = planned.lane_changes_m[0];
        let y_s = planned.corners[0].start_m.1;
        assert!((shift - y_s).abs() < 1e-9, "{shift} vs the curve's lane {y_s}");
        // S-bend (two curves), lane, curve, exit.
        assert!(shift.abs() > 0.1, "{shift}");
        assert_eq!(planned.commands.len(), 5);
        assert!(matches!(
            planned.commands[..2],
            [Command::CurveFollow { radius_m: a, .. }, Command::CurveFollow { radius_m: b, .. }]
                if a == -b
        ));
    }

    #[test]
    fn impossible_routes_name_the_corner() {
        let behind = route(vec![RouteCorner {
            corner_x_m: -3.0,
            corner_y_m: 0.9,
            turn: Turn::Right,
            aisle_m: 2.0,
        }]);
        let e = plan_route(&behind, &body(), &NewtonLimits::default()).unwrap_err();
        assert!(matches!(e, RouteError::CurveBehind { index: 0, .. }), "{e}");
        let cramped = Route { lane_change_m: 50.0, ..route(behind.corners.clone()) };
        let cramped = Route {
            corners: vec![RouteCorner { corner_x_m: 6.0, ..cramped.corners[0] }],
            ..cramped
        };
        let e = plan_route(&cramped, &body(), &NewtonLimits::default()).unwrap_err();
        assert!(matches!(e, RouteError::NoRoomForLaneChange { index: 0, .. }), "{e}");
        let narrow = route(vec![RouteCorner {
            corner_x_m: 6.0,
            corner_y_m: 0.9,
            turn: Turn::Right,
            aisle_m: 0.5,
        }]);
        let e = plan_route(&narrow, &body(), &NewtonLimits::default()).unwrap_err();
        assert!(matches!(e, RouteError::Corner { index: 0, .. }), "{e}");
        assert_eq!(
            plan_route(&route(vec![]), &body(), &NewtonLimits::default()),
            Err(RouteError::NoCorners)
        );
    }
}
