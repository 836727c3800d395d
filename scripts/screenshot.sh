#!/usr/bin/env bash
# Render a Rerun recording (.rrd) to a PNG without a display or a GPU: the
# Rerun viewer (0.36.3, PyPI rerun-sdk) draws into an Xvfb X server through
# Mesa's software Vulkan driver (lavapipe), and its own --screenshot-to
# writes the picture. Used for the README screenshot of the replay view:
#
#   agvtool replay data/sample-8.10.3.mcap --save /var/tmp/run.rrd
#   SCREENSHOT_COLORS=256 scripts/screenshot.sh /var/tmp/run.rrd docs/replay-view.png
#
# (scripts/readme-screenshot.sh does both for the README's picture.)
#
# Usage: scripts/screenshot.sh RUN.rrd OUT.png [WIDTHxHEIGHT]
#
#   WIDTHxHEIGHT  the viewer's window size in logical points and the size of
#                 OUT.png in pixels (default 1920x1080). The viewer always
#                 captures at 2 pixels per point; the 2x capture is scaled
#                 down to WIDTHxHEIGHT (Lanczos, with Pillow, a dependency of
#                 rerun-sdk) unless SCREENSHOT_HIDPI=1.
#
# Environment (all optional):
#   SCREENSHOT_HIDPI=1      keep the viewer's 2x capture (2*WIDTH x 2*HEIGHT)
#   SCREENSHOT_COLORS=N     reduce to an N-colour palette (a small PNG for
#                           the README: docs/replay-view.png uses 256)
#   SCREENSHOT_TIMEOUT=S    give up on the viewer after S seconds (default 300)
#   SCREENSHOT_NO_INSTALL=1 fail instead of installing missing packages
#   SCREENSHOT_NO_VERIFY=1  skip the `rerun rrd verify` check of RUN.rrd
#   PYTHON=python3          the Python whose rerun-sdk is used / installed
#
# What it needs, installed when missing (as root, Debian 12 bookworm):
#   Debian: xvfb                 the X server (Xvfb)
#           mesa-vulkan-drivers  lavapipe, /usr/share/vulkan/icd.d/lvp_icd.*.json
#           libvulkan1           the Vulkan loader (libvulkan.so.1)
#           libx11-6 libx11-xcb1 libxcursor1 libxi6 libxrandr2
#           libxkbcommon-x11-0   X11 libraries the viewer (winit) loads at run time
#   PyPI:   rerun-sdk==0.36.3    the viewer (the `rerun` CLI in the Python
#                                scripts directory) and Pillow
#
# OUT.png is written atomically (a temporary file beside it, then mv); Xvfb
# and the viewer are ended on exit. Exit status: 0 written, 1 failure (the
# message says what), 2 usage. A screenshot takes about 10 s on 2 cores.
set -euo pipefail

RERUN_VERSION=0.36.3
DEBIAN_PACKAGES=(xvfb mesa-vulkan-drivers libvulkan1 libx11-6 libx11-xcb1 libxcursor1
  libxi6 libxrandr2 libxkbcommon-x11-0)
PYTHON=${PYTHON:-python3}
TIMEOUT=${SCREENSHOT_TIMEOUT:-300}
PROG=${0##*/}
export NO_COLOR=1 # plain viewer logs in the messages

die() { echo "$PROG: error: $*" >&2; exit 1; }
usage() {
  echo "usage: $PROG RUN.rrd OUT.png [WIDTHxHEIGHT]   (default 1920x1080)" >&2
  exit 2
}

[[ $# -ge 2 && $# -le 3 ]] || usage
case ${1:-} in -h | --help) usage ;; esac
RRD=$1
OUT=$2
SIZE=${3:-1920x1080}
[[ $SIZE =~ ^([1-9][0-9]{1,4})x([1-9][0-9]{1,4})$ ]] ||
  { echo "$PROG: WIDTHxHEIGHT must look like 1920x1080, not '$SIZE'" >&2; usage; }
WIDTH=${BASH_REMATCH[1]}
HEIGHT=${BASH_REMATCH[2]}
[[ $TIMEOUT =~ ^[1-9][0-9]*$ ]] || die "SCREENSHOT_TIMEOUT must be a whole number of seconds, not '$TIMEOUT'"
[[ -f $RRD && -r $RRD ]] || die "no readable recording at '$RRD'"
case $OUT in *.png | *.PNG) ;; *) die "OUT must end in .png, not '$OUT'" ;; esac
OUT_DIR=$(dirname -- "$OUT")
[[ -d $OUT_DIR && -w $OUT_DIR ]] || die "cannot write into the directory '$OUT_DIR'"
command -v "$PYTHON" >/dev/null || die "no '$PYTHON' on PATH (set PYTHON to the Python with rerun-sdk)"

# --- what it needs ----------------------------------------------------------

lvp_icd() { compgen -G '/usr/share/vulkan/icd.d/lvp_icd.*.json' | head -n 1 || true; }
debian_missing() {
  command -v Xvfb >/dev/null || return 0
  [ -n "$(lvp_icd)" ] || return 0
  local lib libs
  libs=$(/sbin/ldconfig -p 2>/dev/null || true)
  for lib in libvulkan.so.1 libX11.so.6 libX11-xcb.so.1 libXcursor.so.1 libXi.so.6 \
    libXrandr.so.2 libxkbcommon-x11.so.0; do
    [[ $libs == *[[:space:]]"$lib "* ]] || return 0
  done
  return 1
}
if debian_missing; then
  [ "${SCREENSHOT_NO_INSTALL:-}" != 1 ] || die "missing Debian packages; install: apt-get install ${DEBIAN_PACKAGES[*]}"
  [ "$(id -u)" = 0 ] || die "missing Debian packages and not root; install: apt-get install ${DEBIAN_PACKAGES[*]}"
  echo "$PROG: installing ${DEBIAN_PACKAGES[*]}" >&2
  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    "${DEBIAN_PACKAGES[@]}"; } >&2 || die "apt-get install ${DEBIAN_PACKAGES[*]} failed"
  debian_missing && die "still missing Xvfb, lavapipe or an X11/Vulkan library after apt-get install"
fi
ICD=$(lvp_icd)

SCRIPTS_DIR=$("$PYTHON" -c 'import sysconfig; print(sysconfig.get_path("scripts"))')
RERUN=$SCRIPTS_DIR/rerun
rerun_ok() {
  local version
  [ -x "$RERUN" ] && version=$("$RERUN" --version 2>/dev/null) && [[ $version == "rerun-cli $RERUN_VERSION "* ]]
}
if ! rerun_ok; then
  [ "${SCREENSHOT_NO_INSTALL:-}" != 1 ] || die "no rerun $RERUN_VERSION at $RERUN; install: $PYTHON -m pip install rerun-sdk==$RERUN_VERSION"
  echo "$PROG: installing rerun-sdk==$RERUN_VERSION" >&2
  "$PYTHON" -m pip install -q "rerun-sdk==$RERUN_VERSION" >&2 || die "pip install rerun-sdk==$RERUN_VERSION failed"
  rerun_ok || die "no rerun $RERUN_VERSION at $RERUN after pip install"
fi

# A file the viewer cannot read would still give a picture (of an empty
# viewer), so check it first (about 0.1 s for a small recording).
[ -s "$RRD" ] || die "'$RRD' is empty"
if [ "${SCREENSHOT_NO_VERIFY:-}" != 1 ] && ! VERIFY=$("$RERUN" rrd verify "$RRD" 2>&1); then
  echo "$PROG: error: '$RRD' is not a readable Rerun $RERUN_VERSION recording (rerun rrd verify):" >&2
  grep -v '^ *$' <<<"$VERIFY" | tail -n 5 >&2
  exit 1
fi

# --- render -----------------------------------------------------------------

WORK=$(mktemp -d "${TMPDIR:-/tmp}/screenshot.XXXXXX")
OUT_TMP=
XVFB_PID=
VIEWER_PID=
cleanup() {
  local pid
  for pid in "$VIEWER_PID" "$XVFB_PID"; do
    if [ -n "$pid" ]; then kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; fi
  done
  [ -z "$OUT_TMP" ] || rm -f -- "$OUT_TMP"
  rm -rf -- "$WORK"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# Xvfb picks a free display itself and writes its number to fd 3. The screen
# is 2x the window: the viewer enlarges its window to 2x for the capture.
mkfifo "$WORK/displayfd"
Xvfb -displayfd 3 -screen 0 "$((2 * WIDTH))x$((2 * HEIGHT))x24" -nolisten tcp -noreset \
  3>"$WORK/displayfd" >"$WORK/xvfb.log" 2>&1 &
XVFB_PID=$!
DISPLAY_NUM=
read -r -t 30 DISPLAY_NUM <"$WORK/displayfd" || true
[[ $DISPLAY_NUM =~ ^[0-9]+$ ]] || die "Xvfb did not start: $(tail -n 5 "$WORK/xvfb.log")"

mkdir -m 700 "$WORK/runtime"
export DISPLAY=":$DISPLAY_NUM"
export XDG_RUNTIME_DIR="$WORK/runtime"         # else: "XDG_RUNTIME_DIR is invalid"
export WGPU_BACKEND=vulkan                     # wgpu through Vulkan ...
export VK_ICD_FILENAMES="$ICD" VK_DRIVER_FILES="$ICD" # ... on lavapipe only
export LIBGL_ALWAYS_SOFTWARE=1                 # software GL, should wgpu fall back to GL
export RUST_LOG=${RUST_LOG:-warn,re_viewer::screenshotter=info}
unset WAYLAND_DISPLAY

# The viewer writes the capture (a .png name, so it picks PNG) and quits.
# --new: a viewer already serving on port 9876 must not get the recording.
CAPTURE="$WORK/capture.png"
START=$SECONDS
timeout --kill-after=10 "$TIMEOUT" "$RERUN" "$RRD" --screenshot-to "$CAPTURE" \
  --window-size "${WIDTH}x${HEIGHT}" --hide-welcome-screen --new --bind 127.0.0.1 \
  >"$WORK/viewer.log" 2>&1 &
VIEWER_PID=$!
STATUS=0
wait "$VIEWER_PID" || STATUS=$?
VIEWER_PID=
# rerun 0.36.3 panics while quitting after a good capture ("Failed to take
# store hub from the Viewer", status 102): the status alone says nothing.
if ! [ -s "$CAPTURE" ] || ! grep -q 'Screenshot saved' "$WORK/viewer.log"; then
  [ "$STATUS" != 124 ] || echo "$PROG: the viewer took longer than ${TIMEOUT} s (SCREENSHOT_TIMEOUT)" >&2
  echo "$PROG: the viewer (exit status $STATUS) wrote no screenshot; its last output:" >&2
  grep -v '^ *[0-9]*: \|^ *at ' "$WORK/viewer.log" | tail -n 15 >&2
  exit 1
fi

# Check the capture (a PNG, not one flat colour), scale it, write OUT.png
# atomically: a temporary file in OUT's directory, then mv.
cat >"$WORK/finish.py" <<'EOF'
import sys
from PIL import Image, ImageStat
src, dst, w, h, hidpi = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5] == "1"
colors = int(sys.argv[6])
try:
    img = Image.open(src)
    img.load()
except Exception as e:
    sys.exit(f"the viewer's capture is not a readable image: {e}")
img = img.convert("RGB")
if max(ImageStat.Stat(img).stddev) < 1.0:
    sys.exit(f"the capture is one flat colour {img.getpixel((0, 0))}: nothing was rendered")
if not hidpi and img.size != (w, h):
    img = img.resize((w, h), Image.LANCZOS)
if colors:
    img = img.quantize(colors=colors, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
img.save(dst, format="PNG", optimize=True)
print(f"{img.size[0]}x{img.size[1]}")
EOF
OUT_TMP=$(mktemp "$OUT_DIR/.${OUT##*/}.XXXXXX")
DIMS=$("$PYTHON" "$WORK/finish.py" "$CAPTURE" "$OUT_TMP" "$WIDTH" "$HEIGHT" "${SCREENSHOT_HIDPI:-0}" "${SCREENSHOT_COLORS:-0}") ||
  die "could not check or scale the capture"
chmod 644 "$OUT_TMP"
mv -f -- "$OUT_TMP" "$OUT"
OUT_TMP=
echo "$PROG: wrote $OUT ($DIMS, $((SECONDS - START)) s in the viewer)" >&2
