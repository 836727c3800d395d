//! The path-dependent local frame of a line or curve segment (thesis
//! §5.7.1, §5.7.2, eqs. 5.20–5.30) and the distance monitor *dmon*
//! (§6.10.2).
//!
//! The segment types and their transforms live in
//! [`agv_types::geometry::path`] (geometry written once; its module docs
//! state the frame and direction invariants) and are re-exported here for
//! the core's callers. What stays here is the guidance logic on top of
//! them: [`dmon_reached`].

pub use agv_types::geometry::path::{
    CurvePath, LinePath, LocalFrameError, PathSegment, SegmentLocal,
};

/// The thesis' distance monitor *dmon* (§6.10.2): true once the magnitude
/// `L` has fallen to `target_m` (the ramp-down distance, or 0 for the end),
/// or as soon as `L` increases from the previous interval's value — its
/// trap for the end of a segment, where a magnitude cannot go below zero.
/// A replay that must match the rig uses this on
/// [`SegmentLocal::remaining_magnitude_m`]; new code can test
/// `remaining_m <= target_m` instead.
pub fn dmon_reached(previous_magnitude_m: Option<f64>, magnitude_m: f64, target_m: f64) -> bool {
    magnitude_m <= target_m || previous_magnitude_m.is_some_and(|p| magnitude_m > p)
}
