//! Integration tests of the MCAP log layer: round trip and damaged files.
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

mod common;
mod corruption;
mod roundtrip;
mod streaming;
