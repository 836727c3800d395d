#!/usr/bin/env bash
# Issue 11's seeded measurement of `agvtool tune` (debug build; no timed
# tests): UMBmark's E_max,syst before and after the tuned configuration,
# the §8.10.1 uncorrected run before and after a straight-run calibration
# (`--hold-wheelbase`), and the error and 95 % interval coverage of the
# ground-truth estimator over N seeded calibration runs with a known
# wheel error, each run alone and each with the wheel noise of 50
# held-out runs.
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

echo "== §8.10.1 uncorrected: final |estimate − truth| before and after --hold-wheelbase"
# Calibration: five 20 m straights (random travel error 0.1 %), E_b held.
# Floors: flat; the shipped floor (floor_seed 1, the calibration line
# covers the test line); five other floors of the same kind (seeds 3..7,
# the test line's floor held out). Test: the shipped 5 m run, and the
# same run on floor 2.
u="$work/8.10.1"
mkdir -p "$u"
src=data/scenarios/section-8.10.1-uncorrected.toml
sed "s|\"../boards/|\"$PWD/data/boards/|" "$src" > "$u/floor1.toml"
sed 's|amplitude = 0.01|amplitude = 0.0|' "$u/floor1.toml" > "$u/flat.toml"
sed 's|floor_seed = 1|floor_seed = 2|' "$u/floor1.toml" > "$u/floor2.toml"
straight() { # scenario -> a 20 m calibration straight with random travel error
  sed -e 's|"LF,F,0.2,0.0,5.0,0.0"|"LF,F,0.2,0.0,20.0,0.0"|' -e 's|duration_s = 40.0|duration_s = 110.0|' \
    -e 's|^unevenness|random_travel_sigma = 0.001\nunevenness|' "$1"
}
final_mm() { # log directory -> rms final position error (mm)
  "$agvtool" validate "$1" --json "$1.json" >/dev/null
  python3 -c "import json, math, sys; a = json.load(open(sys.argv[1]))['variants'][0]['aggregate']['outcomes']; print(f\"{1000 * math.hypot(a['final_error_x_m']['rms'], a['final_error_y_m']['rms']):.1f} mm\")" "$1.json"
}
for cal in flat floor1; do
  straight "$u/$cal.toml" > "$u/cal-$cal.toml"
  "$agvtool" simulate "$u/cal-$cal.toml" --seeds 1..5 -o "$u/cal-$cal/" >/dev/null
done
mkdir -p "$u/cal-other"
for fs in 3 4 5 6 7; do
  sed "s|floor_seed = 1|floor_seed = $fs|" "$u/floor1.toml" | straight /dev/stdin > "$u/cal-other-$fs.toml"
  "$agvtool" simulate "$u/cal-other-$fs.toml" --seed "$fs" -o "$u/cal-other/floor$fs.mcap" >/dev/null
done
for cal in flat floor1 other; do
  "$agvtool" tune "$u/cal-$cal/" --hold-wheelbase -o "$u/patch-$cal.toml" | grep -E "metres_per_count|diameter_ratio"
done
for test in flat floor1 floor2; do
  "$agvtool" simulate "$u/$test.toml" --seeds 101..102 -o "$u/t-$test-none/" >/dev/null
  echo "-- $test, uncalibrated: $(final_mm "$u/t-$test-none")"
  cals=$([ "$test" = flat ] && echo flat || echo "floor1 other")
  for cal in $cals; do
    "$agvtool" simulate "$u/$test.toml" --seeds 101..102 --patch "$u/patch-$cal.toml" -o "$u/t-$test-$cal/" >/dev/null
    echo "   calibrated on $cal: $(final_mm "$u/t-$test-$cal")"
  done
done

echo "== ground truth: $n seeded runs of data/scenarios/tune-laps.toml"
# Known: E_d = 1.002/0.998, E_b = 1 + 0.007/W_b, k = 0.00631 (mean unchanged).
e_d=$(python3 -c 'print(1.002/0.998)')
e_b=$(python3 -c 'print(1 + 0.007/(0.00631/0.00872))')
# The wheel noise, pooled over 50 held-out calibration runs (seeds
# 1001..1050): one run hardly determines it (agv_tune::truth, "Wheel noise").
"$agvtool" simulate data/scenarios/tune-laps.toml --seeds 1001..1050 -o "$work/calibration" >/dev/null
"$agvtool" tune "$work/calibration" -o "$work/calibration.toml" --json "$work/calibration.json" \
  --window "${WINDOW:-1}" | grep "wheel noise"
noise=$(python3 -c "import json, sys; print(json.load(open(sys.argv[1]))['truth']['wheel_noise']['sd_m_per_sqrt_m'])" "$work/calibration.json")
mkdir -p "$work/json" "$work/json-noise"
batch=20
for ((start = 1; start <= n; start += batch)); do
  end=$((start + batch - 1 < n ? start + batch - 1 : n))
  "$agvtool" simulate data/scenarios/tune-laps.toml --seeds "$start..$end" -o "$work/laps" >/dev/null
  for log in "$work"/laps/*.mcap; do
    stem=$(basename "$log" .mcap)
    "$agvtool" tune "$log" -o "$work/laps/$stem.toml" --json "$work/json/$stem.json" \
      --window "${WINDOW:-1}" >/dev/null
    "$agvtool" tune "$log" -o "$work/laps/$stem.toml" --json "$work/json-noise/$stem.json" \
      --window "${WINDOW:-1}" --wheel-noise "$noise" >/dev/null
  done
  rm -rf "$work/laps"
done
echo "-- each run alone (its own wheel noise):"
"$coverage" "$e_d" "$e_b" 0.00631 "$work"/json/*.json
echo "-- each run with the calibration set's wheel noise ($noise m/√m):"
"$coverage" "$e_d" "$e_b" 0.00631 "$work"/json-noise/*.json
