#!/usr/bin/env bash
# The project's test command (README.md): every crate's unit, integration
# and doc tests, in debug.
set -euo pipefail
cd "$(dirname "$0")/.."
# Property tests run from a fixed seed unless the caller sets one, so that
# CI runs are reproducible (failures are still persisted to regressions).
export PROPTEST_RNG_SEED="${PROPTEST_RNG_SEED:-1989}"
cargo test --workspace --locked "$@"
