//! Odometric calibration of the differential drive (issue 11): the
//! systematic odometric errors of Borenstein & Feng (1996), a wheel
//! diameter ratio `E_d = D_right / D_left` and a wheelbase factor `E_b`,
//! plus the mean distance per count `k`, estimated from logs, for the
//! odometry of thesis §5.6 (eqs. 5.2–5.4) as configured in
//! `agv_types::config::Geometry`.
//!
//! * [`truth`]: batch linear least squares against ground truth (the
//!   simulator's `/sim/truth`, or external truth of a rig), in the style
//!   of Antonelli, Chiaverini & Fusco (2005): the heading change of a
//!   window is linear in `k₁/W_b`, `k₂/W_b` (eq. 5.4), then its
//!   translation is linear in `k` given those, by generalised least
//!   squares under the counts' quantisation and the wheels' random travel
//!   noise (given, or by restricted maximum likelihood pooled over the
//!   runs); covariance and Student-t confidence intervals (statrs).
//! * [`umbmark`]: Borenstein & Feng's (1996) UMBmark from the return
//!   errors of clockwise and anticlockwise squares, by the paper's
//!   formulas and by their first-order generalisation to the curved
//!   corners our command queue drives.
//! * [`fixes`]: from the position fixes alone (no truth: rig logs), the
//!   logs' posteriors of the core's on-line estimator
//!   (`agv_guidance::guidance::adapt`, replayed in batch form by the CLI)
//!   combined by their information.
//!
//! Invariants:
//! * no I/O, no clock, no randomness: the caller reads the logs and passes
//!   named data in; the results are pure functions of it;
//! * never a number that means nothing: data that cannot determine a
//!   parameter (straight lines only say nothing of the wheelbase, too
//!   little travel, mixed vehicles) is a typed [`TuneError`] saying what
//!   is missing and what would settle it;
//! * no `unwrap`/`expect`/`panic!` outside tests;
//! * depends on `agv_types` and statrs only (not the simulator, polars or
//!   Rerun).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod error;
pub mod fixes;
mod linalg;
pub mod params;
pub mod truth;
pub mod umbmark;

pub use error::TuneError;
pub use params::{Estimate, OdometricEstimate, WheelNoise};
