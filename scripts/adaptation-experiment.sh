#!/usr/bin/env bash
# Issue 11's seeded measurement of the on-line odometric calibration
# (`[vehicle.adaptation]`, debug build; no timed tests): N seeded runs of
# the circuit (data/scenarios/adaptation-circuit.toml, constant wheel
# errors) and of the same circuit with a 0.5 % tyre change at 120 s
# (data/scenarios/adaptation-step.toml), validated against the
# simulator's wheel-travel truth: E_d and E_b NEES with the χ²_N 95 %
# bounds, errors, and the final error with the adaptation off.
#   scripts/adaptation-experiment.sh [N=50] [WORKDIR=/tmp/adaptation-experiment]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-50}
work=${2:-/tmp/adaptation-experiment}
export AGVTOOL_NO_PROGRESS=1
target=${CARGO_TARGET_DIR:-target}
# The test build's binary: a plain `cargo build` resolves the heavy crates'
# features without the dev-dependencies and rebuilds much of the tree.
cargo test --workspace --offline --no-run -q 2>/dev/null
agvtool=$target/debug/agvtool
rm -rf "$work" && mkdir -p "$work"
for scenario in adaptation-circuit adaptation-step; do
  echo "== $scenario: seeds 1..$n"
  "$agvtool" simulate "data/scenarios/$scenario.toml" --seeds "1..$n" -o "$work/$scenario/" >/dev/null
  "$agvtool" validate "$work/$scenario/" --variant off:adaptation.enabled=false \
    --json "$work/$scenario.json" >/dev/null
  python3 - "$work/$scenario.json" <<'PY'
import json, sys
v = json.load(open(sys.argv[1]))
agg = [x["aggregate"] for x in v["variants"]]
a = agg[0]["adaptation"]
for key, name in (("diameter_ratio", "E_d"), ("wheelbase_scale", "E_b")):
    nees, err = a[key + "_nees"], a[key + "_error"]
    lo, hi = nees["bounds_95"]
    print(f"  {name}: NEES {nees['mean_nees']:.2f} in [{lo:.2f}, {hi:.2f}] "
          f"({'consistent' if nees['consistent'] else 'NOT consistent'}, n {nees['n']}); "
          f"error {err['mean']:+.5f} ± {err['sd']:.5f}, worst {err['worst']:+.5f}; "
          f"median σ {a['median_' + key + '_sigma']:.5f}")
for i, label in ((0, "adapted"), (1, "adaptation off")):
    o = agg[i]["outcomes"]
    print(f"  final error ({label}): x {1000 * o['final_error_x_m']['rms']:.1f} mm, "
          f"y {1000 * o['final_error_y_m']['rms']:.1f} mm rms")
PY
done
