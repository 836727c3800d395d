//! Seeded, deterministic physical models of the Pears (1989) AGV rig: the
//! true differential drive, optical encoders, ultrasonic sensors watching
//! correction boards, faults, and the scenario file.
//!
//! The crate plays the rig for the guidance core (`agv_guidance`): a
//! [`world::Rig`] advances one control interval from the commanded wheel
//! step rates and returns the `ControlFrame` the core consumes plus the
//! ground truth; [`run::run`] closes the loop with any [`run::Driver`].
//!
//! [`record`] turns a closed-loop run into the log records the rig
//! would write (plus truth).
//!
//! Invariants: no I/O, no clock; a run is a pure function of the setup,
//! the seed and the commands, bit-identical on every platform (own PCG
//! streams, `libm` for transcendental functions; see [`rng`]). Library
//! code does not panic on input.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod closed_loop;
pub mod encoders;
pub mod faults;
pub mod record;
pub mod rig;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod sonar;
pub mod vehicle;
pub mod world;

#[cfg(test)]
mod test_support;

pub use encoders::{Encoder, Wheel};
pub use faults::{Crossing, EncoderDropout, Faults, Obstacle, PoseError, SonarDropout};
pub use run::{Driver, RunSummary, run};
pub use scenario::Scenario;
pub use sonar::{Characterisation, EchoSource, SonarArray, SonarNoise};
pub use vehicle::{Drive, OdometryErrors, StallConfig, Unevenness};
pub use world::{Rig, RigSetup, SonarTruth, Truth};
