//! The basic path planner of thesis §6.8 and appendix 3: the radius and
//! start of a 90° curve at an inside corner, and the line–curve–line
//! commands that drive it.
//!
//! # Geometry (figure 6.4, appendix 3)
//!
//! Body model (appendix 3): a rectangle `w` wide from the drive axle (the
//! reference point; the *back* corners) to `s_f` ahead of it (the *front*
//! corners). In the approach frame — origin at the curve start, `x` along
//! the approach heading, `y` towards the inside of the turn — the vehicle
//! follows a quarter circle of radius `r` about `(0, r)` (eqs. A3.3, A3.4).
//!
//! * The innermost body point is the back inside corner, at `r − w/2` from
//!   the centre; the inside corner of the aisles lies on the 45° bisector
//!   at `r − w/2 − c`, so it clears by `c` (first critical position). That
//!   puts the corner at `X_s = (r − c − w/2)/√2` ahead of the curve start
//!   (eq. A3.13) and `Y_s = r − X_s` across from the vehicle's centre line: the
//!   lane the vehicle must hold before the curve (eq. A3.14).
//! * The outer front corner reaches furthest along `x`,
//!   `X_fl = (r + w/2) sin θ + s_f cos θ` (eq. A3.5), at `tan θ = (2r + w)/(2 s_f)`
//!   (eq. A3.7); it must clear the far wall of the aisle entered (width `a`)
//!   by `c` (second critical position), which is `f(r) = 0` (eqs. 6.1, A3.9).
//!
//! `f` is convex in `r` (`f' = sin θ − 1/√2` rises with `r`, eq. 6.2) and grows
//! without bound, so Newton–Raphson started to the right of every root
//! descends monotonically onto the largest root: the widest curve that
//! fits. Left turns are the mirror image ("inside" is then the left).

use agv_types::config::Geometry;
use agv_types::frame::LocalFrame;
use agv_types::{Command, Direction, LocalPose};
use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, TAU};

/// Why no corner plan could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlannerError {
    #[error("{name} = {value} is invalid: {why}")]
    InvalidInput { name: &'static str, value: f64, why: &'static str },
    #[error(
        "no curve fits: f(r) ≥ {min_f_m:.4} m > 0 for every radius (aisle of {aisle_m} m too narrow for clearance {clearance_m} m)"
    )]
    NoRadius { min_f_m: f64, aisle_m: f64, clearance_m: f64 },
    #[error(
        "the radius that fits the aisle, {radius_m:.4} m, is below w/2 + c = {minimum_m:.4} m: the inside corner cannot be cleared"
    )]
    RadiusTooSmall { radius_m: f64, minimum_m: f64 },
    #[error("Newton–Raphson did not converge in {iterations} iterations (last r = {radius_m} m)")]
    NotConverged { iterations: usize, radius_m: f64 },
}

/// Which way the vehicle turns at the corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Turn {
    /// Clockwise as drawn: heading increases, positive curve radius.
    Right,
    Left,
}

impl Turn {
    /// +1 for a right turn, −1 for a left turn (sign of radius and of the
    /// heading change).
    pub fn sign(self) -> f64 {
        match self {
            Turn::Right => 1.0,
            Turn::Left => -1.0,
        }
    }
}

/// The two body dimensions the planner uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// `s_f`: front of the body ahead of the drive axle.
    pub front_m: f64,
    /// `w`: body width.
    pub width_m: f64,
}

impl From<&Geometry> for Body {
    fn from(g: &Geometry) -> Self {
        Self { front_m: g.front_sensor_offset_m, width_m: g.width_m }
    }
}

/// Convergence limits of the Newton–Raphson iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonLimits {
    pub max_iterations: usize,
    /// Stop when a step changes `r` by less than this.
    pub tolerance_m: f64,
}

impl Default for NewtonLimits {
    fn default() -> Self {
        Self { max_iterations: 60, tolerance_m: 1e-10 }
    }
}

/// `ψ = (2r + w)/(2 s_f)` (eq. 6.3).
pub fn psi(radius_m: f64, body: &Body) -> f64 {
    (2.0 * radius_m + body.width_m) / (2.0 * body.front_m)
}

/// Angle turned at the second critical position, `θ = atan ψ` (eqs. 6.4, A3.7).
pub fn critical_angle_rad(radius_m: f64, body: &Body) -> f64 {
    psi(radius_m, body).atan()
}

/// `f(r)` of eq. 6.1 / A3.9: far-wall margin beyond `c` is `−f`.
pub fn corner_function_m(radius_m: f64, aisle_m: f64, clearance_m: f64, body: &Body) -> f64 {
    let theta = critical_angle_rad(radius_m, body);
    let w2 = body.width_m / 2.0;
    (1.0 + FRAC_1_SQRT_2) * clearance_m
        + FRAC_1_SQRT_2 * (w2 - radius_m)
        + (radius_m + w2) * theta.sin()
        + body.front_m * theta.cos()
        - aisle_m
}

/// `f'(r)` as printed in eq. 6.2 / A3.10 (it equals `sin θ − 1/√2`).
pub fn corner_function_derivative(radius_m: f64, body: &Body) -> f64 {
    let p = psi(radius_m, body);
    let theta = p.atan();
    let q = 1.0 + p * p;
    p / q * theta.cos() + p * p / q * theta.sin() - FRAC_1_SQRT_2
}

/// Curve start relative to the inside corner: `(X_s, Y_s)` of eqs. A3.13 and
/// A3.14 — the corner is `X_s` ahead of the start along the approach and
/// `Y_s` across from the vehicle's centre line towards the inside.
pub fn curve_start_offsets_m(radius_m: f64, clearance_m: f64, body: &Body) -> (f64, f64) {
    let x_s = FRAC_1_SQRT_2 * (radius_m - clearance_m - body.width_m / 2.0);
    (x_s, radius_m - x_s)
}

/// A solved radius and how many Newton steps it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadiusSolution {
    pub radius_m: f64,
    pub iterations: usize,
}

/// The demand radius: the largest root of `f(r) = 0` by Newton–Raphson
/// (§6.8), which must leave room for the inside corner (`r > w/2 + c`).
pub fn corner_radius_m(
    aisle_m: f64,
    clearance_m: f64,
    body: &Body,
    limits: &NewtonLimits,
) -> Result<RadiusSolution, PlannerError> {
    let a = positive("aisle_m", aisle_m)?;
    let c = non_negative("clearance_m", clearance_m)?;
    positive("front_m", body.front_m)?;
    positive("width_m", body.width_m)?;
    // f(r) ≥ (1 + 1/√2)(c + w/2) + r(1 − 1/√2) − a > 0 here: right of all roots.
    let mut r = a / (1.0 - FRAC_1_SQRT_2) + body.width_m;
    for iteration in 1..=limits.max_iterations {
        let f = corner_function_m(r, a, c, body);
        let slope = corner_function_derivative(r, body);
        if slope.is_nan() || slope <= 0.0 {
            // Past the minimum of the convex f (at ψ = 1, r = s_f − w/2)
            // while still f > 0: no root.
            let r_min = body.front_m - body.width_m / 2.0;
            return Err(PlannerError::NoRadius {
                min_f_m: corner_function_m(r_min, a, c, body).min(f),
                aisle_m: a,
                clearance_m: c,
            });
        }
        let step = f / slope;
        r -= step;
        if step.abs() < limits.tolerance_m {
            let minimum_m = body.width_m / 2.0 + c;
            if r <= minimum_m {
                return Err(PlannerError::RadiusTooSmall { radius_m: r, minimum_m });
            }
            return Ok(RadiusSolution { radius_m: r, iterations: iteration });
        }
    }
    Err(PlannerError::NotConverged { iterations: limits.max_iterations, radius_m: r })
}

/// What to plan: a right-angled corner (also a T-junction or crossroads
/// branch) given by its inside corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerRequest {
    /// `(X_corner, Y_corner)`, global metres.
    pub corner_x_m: f64,
    pub corner_y_m: f64,
    /// Global heading of the approach aisle.
    pub approach_heading_rad: f64,
    pub turn: Turn,
    /// `a`, width of the aisle being entered.
    pub aisle_m: f64,
    /// `c`, clearance.
    pub clearance_m: f64,
    pub speed_m_s: f64,
    /// Length of the line command after the curve.
    pub exit_length_m: f64,
}

/// A planned corner.
#[derive(Debug, Clone, PartialEq)]
pub struct CornerPlan {
    /// Unsigned radius `r`.
    pub radius_m: f64,
    /// Where the curve starts and ends, and its centre (global).
    pub start_m: (f64, f64),
    pub end_m: (f64, f64),
    pub centre_m: (f64, f64),
    /// `Y_s` (eq. A3.14): the lane to hold before the curve, as the distance of
    /// the vehicle's centre line from the inside wall of the approach.
    pub lane_from_inside_wall_m: f64,
    /// `X_s` (eq. A3.13): the curve starts this far before the corner.
    pub start_before_corner_m: f64,
    /// LF to the curve start, CF through 90°, LF out of the corner.
    pub commands: [Command; 3],
}

/// Plans the line–curve–line commands for a corner (§6.8, appendix 3).
/// The vehicle must already be in the lane `Y_s` when the first line
/// command ends (the lane change before it is the user's, §6.8).
pub fn plan_corner(
    request: &CornerRequest,
    body: &Body,
    limits: &NewtonLimits,
) -> Result<CornerPlan, PlannerError> {
    let heading = finite("approach_heading_rad", request.approach_heading_rad)?;
    let (px, py) =
        (finite("corner_x_m", request.corner_x_m)?, finite("corner_y_m", request.corner_y_m)?);
    let speed = positive("speed_m_s", request.speed_m_s)?;
    let exit = non_negative("exit_length_m", request.exit_length_m)?;
    let r = corner_radius_m(request.aisle_m, request.clearance_m, body, limits)?.radius_m;
    let (x_s, y_s) = curve_start_offsets_m(r, request.clearance_m, body);
    let side = request.turn.sign();
    // Approach frame → global by eq. 4.3: x along (cos θ, sin θ), y to the
    // right (−sin θ, cos θ); the inside of the turn is at y·side > 0.
    let to_global = |ox: f64, oy: f64, x: f64, y: f64| -> (f64, f64) {
        let frame = LocalFrame { origin_x_m: ox, origin_y_m: oy, heading_rad: heading };
        let p = frame.to_global(LocalPose { x_m: x, y_m: side * y, heading_rad: 0.0 });
        (p.x_m, p.y_m)
    };
    let start = to_global(px, py, -x_s, -y_s);
    let centre = to_global(start.0, start.1, 0.0, r);
    let end = to_global(start.0, start.1, r, r);
    let exit_heading = (heading + side * FRAC_PI_2).rem_euclid(TAU);
    let exit_end = (end.0 + exit * exit_heading.cos(), end.1 + exit * exit_heading.sin());
    let commands = [
        Command::LineFollow {
            direction: Direction::Forward,
            speed_m_s: speed,
            heading_rad: heading.rem_euclid(TAU),
            end_x_m: start.0,
            end_y_m: start.1,
            offset_m: None,
        },
        Command::CurveFollow {
            direction: Direction::Forward,
            speed_m_s: speed,
            radius_m: side * r,
            angle_rad: FRAC_PI_2,
            end_xy_m: Some(end),
        },
        Command::LineFollow {
            direction: Direction::Forward,
            speed_m_s: speed,
            heading_rad: exit_heading,
            end_x_m: exit_end.0,
            end_y_m: exit_end.1,
            offset_m: None,
        },
    ];
    Ok(CornerPlan {
        radius_m: r,
        start_m: start,
        end_m: end,
        centre_m: centre,
        lane_from_inside_wall_m: y_s,
        start_before_corner_m: x_s,
        commands,
    })
}

fn finite(name: &'static str, value: f64) -> Result<f64, PlannerError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PlannerError::InvalidInput { name, value, why: "not a finite number" })
    }
}

fn positive(name: &'static str, value: f64) -> Result<f64, PlannerError> {
    if finite(name, value)? > 0.0 {
        Ok(value)
    } else {
        Err(PlannerError::InvalidInput { name, value, why: "must be positive" })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<f64, PlannerError> {
    if finite(name, value)? >= 0.0 {
        Ok(value)
    } else {
        Err(PlannerError::InvalidInput { name, value, why: "must not be negative" })
    }
}
