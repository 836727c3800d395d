//! System tests: the thesis' experiments (chapters 7 and 8, §4.6.3) run
//! in closed loop on the simulated rig from the scenarios in
//! `data/scenarios/`, checked against the thesis' own figures on the
//! simulator's ground truth (and, where it differs, the core's estimate).
//!
//! One test binary (one link) for all of them; modules by chapter, and
//! `tidy`, the dependency rules of ARCHITECTURE.md over `cargo metadata`.

mod adaptation;
mod bad_scenarios;
mod chapter7;
mod chapter8;
mod characterisation;
mod determinism;
mod replay;
mod sequencing;
mod support;
mod tidy;
mod validation;
