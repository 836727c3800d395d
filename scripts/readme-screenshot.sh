#!/usr/bin/env bash
# Regenerate docs/replay-view.png, the README's picture of the replay view:
# the shipped sample log replayed into a recording and rendered headless at
# 1920x1080 (scripts/screenshot.sh: Xvfb, Mesa lavapipe, the Rerun viewer
# 0.36.3), reduced to a 256-colour palette to keep the file small.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test -q --workspace --no-run
agvtool=${CARGO_TARGET_DIR:-target}/debug/agvtool
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
AGVTOOL_NO_PROGRESS=1 "$agvtool" replay data/sample-8.10.3.mcap --save "$work/run.rrd" >/dev/null
SCREENSHOT_COLORS=256 scripts/screenshot.sh "$work/run.rrd" docs/replay-view.png 1920x1080
