#!/usr/bin/env bash
# The project's test command (README.md): every crate's unit, integration
# and doc tests, in debug.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --locked "$@"
