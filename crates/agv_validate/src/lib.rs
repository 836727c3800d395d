//! Validation of the guidance core's claims against ground truth, variant
//! against variant (`agvtool validate`).
//!
//! The core asserts confidence intervals on its sonar measurements (§8.9),
//! odometric error bands (§4.4.2) and notch fixes (§8.7). A validation
//! replays logs that carry the simulator's ground truth (`/sim/truth`,
//! `/sim/echoes`, `/sim/notch_passages`) through the core — once with each
//! log's own configuration (the baseline) and once per variant — pairs
//! every claim with the truth at its frame ([`collect`]), and scores the
//! claims ([`metrics`]): notch precision/recall with one-to-one matching,
//! position-fix errors, interval coverage and truth-inside-bands with
//! their Clopper–Pearson intervals ([`stats`]), paired comparisons with a
//! sign test ([`compare`]), and gates that make it a regression check
//! ([`gate`]).
//!
//! Invariants: no I/O, no clock, no randomness — a report is a pure
//! function of (logs, variants, scoring, build); metrics that need truth
//! are `None` for a log without it, never zero.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod adaptation;
pub mod band_tuning;
pub mod collect;
pub mod compare;
pub mod gate;
pub mod metrics;
pub mod report;
pub mod run;
pub mod stats;
pub mod tables;
pub mod variant;

pub use collect::{Collector, Observations};
pub use metrics::{Metrics, Scoring};
pub use report::Report;
pub use run::observe;
pub use variant::{BASELINE, Variant, VariantError};
