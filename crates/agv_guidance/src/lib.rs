//! The guidance core of N. E. Pears, *The low-level guidance of an
//! experimental autonomous vehicle* (Durham, 1989).
//!
//! Invariants:
//! * no I/O, no clock, no randomness: time arrives with each frame;
//! * never panics on sensor data (no `unwrap`, `expect` or `panic!` in
//!   library code; NaN and out-of-range input is reported, not trusted);
//! * depends on no heavy crate (mcap, polars, rerun, clap).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod analysis;
pub mod bands;
pub mod board_search;
pub mod clearance;
pub mod control;
pub mod guidance;
pub mod local_frame;
pub mod odometry;
pub mod planner;
pub mod prepare;
pub mod queue;
pub mod route;
pub mod sonar;
pub mod sound;
pub mod speed;
pub mod wheels;
