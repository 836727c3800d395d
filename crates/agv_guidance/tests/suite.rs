//! Integration tests of the guidance core, by subject (bands, queue, sonar, analysis, ...).
//!
//! One test binary for the whole crate (the project's CI-cost rule: one
//! integration-test binary per crate, one link): `Cargo.toml` sets
//! `autotests = false` and names this file as the only `[[test]]`; every
//! other `tests/*.rs` file is a module of it.
//!
//! Invariant: this root is deliberately *not* called `main.rs` (nor may a
//! `lib.rs` appear in `tests/`). proptest's default failure persistence,
//! `SourceParallel("proptest-regressions")`, walks up from each test's
//! source file to the first directory holding a `main.rs` or `lib.rs`; none
//! is found, so it falls back to the file next to the source,
//! `tests/<module>.proptest-regressions`, where the committed regression
//! seeds are. A `tests/main.rs` would silently move them to
//! `proptest-regressions/<module>.txt`.

mod analysis_continuous;
mod analysis_discrete;
mod analysis_tables;
mod bands_thesis;
mod bands_validity;
mod chapter7_control;
mod confidence_coverage;
mod confidence_quantiles;
mod local_frame_thesis;
mod odometry_forms;
mod offset_compensation;
mod offset_position;
mod planner_corner;
mod queue_board_search;
mod queue_validate;
mod sonar_filter;
mod sonar_pipeline;
mod sonar_support;
