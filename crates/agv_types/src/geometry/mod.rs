//! Geometry written once (thesis §3.2, §4.3, eq. 4.3, §5.7): where the
//! sensors sit on the vehicle and where they are at a pose, and the demand
//! path's segments with their local frames and points.
//!
//! * [`SensorMount`] (§3.2, figure 3.1a; eqs. 4.1–4.2): the five
//!   ultrasonic sensors in the *vehicle frame* (origin at the reference
//!   point, the drive-axle centre; `x` forward, `y` to the vehicle's
//!   right), derived from [`crate::config::Geometry`] in one place, and
//!   [`SensorMount::placed`] at a global pose by eq. 4.3
//!   ([`SensorPlacement`]).
//! * [`PathSegment`] (§5.7): a line or curve of the command queue, its
//!   local frame (eqs. 5.20–5.30) and [`PathSegment::point_at`], the point
//!   a distance along it, which the board-clearance check and the viewer
//!   sample.
//! * Eq. 4.3 itself is [`crate::frame::LocalFrame::to_global`]; everything
//!   here that maps a frame-relative point to global calls it.
//!
//! The speed of sound (eq. 4.4, §4.6.2) and the time-of-flight ↔ range
//! conversions are `agv_guidance::sound`, the one implementation the core,
//! the simulator and calibration share.
//!
//! Invariants: nothing here panics; non-finite input yields non-finite
//! output or a typed error ([`LocalFrameError`]), never a panic. The path
//! and frame code use `std` trigonometry (the core's committed logs were
//! recorded with it); sensor placement uses `libm`, as the simulator's
//! truth geometry always has, so that a simulated run is a pure function of
//! (scenario, seed) on every platform and calibration sees the sensors
//! exactly where the simulator put them.

pub mod mount;
pub mod path;

pub use mount::{SensorMount, SensorPlacement};
pub use path::{CurvePath, LinePath, LocalFrameError, PathSegment, SegmentLocal};
