#!/usr/bin/env bash
# Issue 11's seeded measurement of `agvtool tune` (debug build; no timed
# tests): UMBmark's E_max,syst before and after the tuned configuration,
# and the error and 95 % interval coverage of the ground-truth estimator
# over N seeded calibration runs with a known wheel error.
#   scripts/tune-experiment.sh [N=200] [WORKDIR=/tmp/tune-experiment]
# (WINDOW=metres sets `tune --window` for the seeded runs; default 1.)
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-200}
work=${2:-/tmp/tune-experiment}
export AGVTOOL_NO_PROGRESS=1
target=${CARGO_TARGET_DIR:-target}
cargo test --workspace --offline --no-run -q 2>/dev/null
agvtool=$target/debug/agvtool
coverage=$target/debug/examples/tune_coverage
rm -rf "$work" && mkdir -p "$work"

echo "== UMBmark: seeds 1..5 clockwise and anticlockwise"
for d in cw ccw; do
  "$agvtool" simulate "data/scenarios/umbmark-$d.toml" --seeds 1..5 -o "$work/before" >/dev/null
done
"$agvtool" tune "$work/before" --umbmark -o "$work/umbmark.toml"
"$agvtool" tune "$work/before" -o "$work/truth.toml"
for patch in umbmark truth; do
  for d in cw ccw; do
    "$agvtool" simulate "data/scenarios/umbmark-$d.toml" --seeds 1..5 \
      --patch "$work/$patch.toml" -o "$work/after-$patch" >/dev/null
  done
  echo "-- after the $patch patch:"
  "$agvtool" tune "$work/after-$patch" --umbmark -o "$work/again-$patch.toml" | grep -E "centre|E_max"
done

echo "== ground truth: $n seeded runs of data/scenarios/tune-laps.toml"
# Known: E_d = 1.002/0.998, E_b = 1 + 0.007/W_b, k = 0.00631 (mean unchanged).
e_d=$(python3 -c 'print(1.002/0.998)')
e_b=$(python3 -c 'print(1 + 0.007/(0.00631/0.00872))')
mkdir -p "$work/json"
batch=20
for ((start = 1; start <= n; start += batch)); do
  end=$((start + batch - 1 < n ? start + batch - 1 : n))
  "$agvtool" simulate data/scenarios/tune-laps.toml --seeds "$start..$end" -o "$work/laps" >/dev/null
  for log in "$work"/laps/*.mcap; do
    stem=$(basename "$log" .mcap)
    "$agvtool" tune "$log" -o "$work/laps/$stem.toml" --json "$work/json/$stem.json" \
      --window "${WINDOW:-1}" >/dev/null
  done
  rm -rf "$work/laps"
done
"$coverage" "$e_d" "$e_b" 0.00631 "$work"/json/*.json
