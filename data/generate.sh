#!/usr/bin/env bash
# Regenerates the sample logs committed in data/ from their scenarios.
# A sample log is a pure function of (scenario, seed, build): run this after
# any change to the guidance core or the simulator, and commit the result
# (the test `sample_logs_replay_bit_for_bit` fails until you do).
set -euo pipefail
cd "$(dirname "$0")/.."
# Build as the tests do (the same features, so the build is shared with
# `cargo test` and polars is not rebuilt with other features).
cargo test -q --workspace --no-run
agvtool=${CARGO_TARGET_DIR:-target}/debug/agvtool
export AGVTOOL_NO_PROGRESS=1
# sample log                      <- scenario
samples=(
  "data/sample-8.10.3.mcap        data/scenarios/section-8.10.3-complex.toml"
)
for entry in "${samples[@]}"; do
  read -r log scenario <<<"$entry"
  "$agvtool" simulate "$scenario" -o "$log"
done
# the second sonar set of the mis-believed rigs (issue 24)
python3 scripts/make-sensor-set.py
# raw run directory (docs/raw-format.md)  <- scenario
mkdir -p data/raw
"$agvtool" simulate data/scenarios/section-8.10.1-corrected.toml --raw data/raw/section-8.10.1
