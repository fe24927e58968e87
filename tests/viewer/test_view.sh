#!/usr/bin/env bash
# taut view (docs/viewer.md), headless under Xvfb with Mesa's llvmpipe:
#   - no display: one line, exit 2, suggesting taut render;
#   - bad usage (a particle out of range, --screenshot without --frames, a bad scene) exits 2 and
#     names the option;
#   - --frames N --screenshot FILE: the window's picture shows the cloth where taut render
#     draws it for the same frame and camera (object masks overlap), and is not blank;
#   - --drag P X Y Z: particle P ends at the target (a free particle and a hard-pinned one);
#   - --record DIR: frame_0000.obj .. frame_N.obj + render.json that taut render DIR renders.
#
#   TAUT=build/taut SRC=. bash tests/viewer/test_view.sh      (needs xvfb-run)
set -u
TAUT=${TAUT:-}
if [ -z "$TAUT" ] || [ ! -x "$TAUT" ]; then echo "FAIL: TAUT='$TAUT' is not an executable" >&2; exit 1; fi
case $TAUT in /*) ;; *) TAUT=$(pwd)/$TAUT ;; esac
SRC=$(cd "${SRC:-$(dirname "$0")/../..}" && pwd)
export PYTHONDONTWRITEBYTECODE=1  # view_masks.py imports png_stats.py from the source tree: leave it clean
WORK=$(mktemp -d "${TMPDIR:-/tmp}/taut_view.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
# A taut built without the viewer (no GLFW/OpenGL/imgui): one line, exit 2, and that is all.
env -u DISPLAY -u WAYLAND_DISPLAY "$TAUT" view hanging_cloth >"$WORK/out" 2>"$WORK/err"
rc=$?
if grep -q "built without the viewer" "$WORK/err"; then
  [ "$rc" = 2 ] && [ "$(wc -l <"$WORK/err")" = 1 ] || { echo "FAIL: without the viewer: exit $rc, expected 2 and one line" >&2; exit 1; }
  echo "taut view: not built; the one-line refusal checked"
  exit 0
fi
command -v xvfb-run >/dev/null || { echo "FAIL: xvfb-run is needed (scripts/install-deps.sh --test installs xvfb)" >&2; exit 1; }
cd "$WORK" || exit 1
FAILS=0
fail() { echo "FAIL: $*" >&2; FAILS=$((FAILS + 1)); }
show() { sed 's/^/    | /' "$1" | head -n 8 >&2; }
# One X server for the whole test; llvmpipe (software GL), as on a machine without a GPU.
xv() { LIBGL_ALWAYS_SOFTWARE=1 xvfb-run -a -s "-screen 0 1280x1024x24" "$TAUT" view "$@"; }

# --- no display --------------------------------------------------------------------------------
env -u DISPLAY -u WAYLAND_DISPLAY "$TAUT" view hanging_cloth >out 2>err
rc=$?
[ "$rc" = 2 ] || fail "without a display: exit $rc, expected 2"
[ "$(wc -l <err)" = 1 ] || { fail "without a display: expected one line on stderr"; show err; }
grep -q "no display" err && grep -q "taut render" err || { fail "without a display: should say so and suggest taut render"; show err; }

# --- bad usage ---------------------------------------------------------------------------------
xv hanging_cloth --frames 1 --drag 999999 0 0 0 >out 2>err
rc=$?
[ "$rc" = 2 ] && grep -q -- "--drag" err || { fail "--drag out of range: exit $rc, expected 2 naming --drag"; show err; }
xv hanging_cloth --screenshot x.png >out 2>err
rc=$?
[ "$rc" = 2 ] && grep -q -- "--screenshot" err || { fail "--screenshot without --frames: exit $rc, expected 2"; show err; }
[ -e x.png ] && fail "--screenshot without --frames wrote x.png"
xv no_such_scene --frames 1 >out 2>err
rc=$?
[ "$rc" = 2 ] || { fail "unknown scene: exit $rc, expected 2"; show err; }

# --- the picture against taut render's ---------------------------------------------------------
# Same scene, frame and camera; the viewer's ground goes below the lowest point of the frames
# played, taut render's below that of all frames: the same plane for frames 0..10.
CAM='camera={"position":[1.5,2.2,2.5],"target":[0,0.7,0],"fov":40}'
"$TAUT" run hanging_cloth --frames 10 --render --width 960 --height 540 --set "$CAM" --out ref --quiet 2>err ||
  { fail "taut run --render failed"; show err; }
if xv hanging_cloth --frames 10 --width 960 --height 540 --set "$CAM" --screenshot shot.png >out 2>err; then
  grep -q "10 frames -> shot.png" out || { fail "view: expected '10 frames -> shot.png'"; show out; }
  read -r w h mean sd <<<"$(python3 "$SRC/tests/render/png_stats.py" shot.png)"
  [ "$w" = 960 ] && [ "$h" = 540 ] || fail "shot.png is ${w}x${h}, expected 960x540"
  # The panel is 310 px wide at x = 8; compare right of it. The masks differ only along the
  # cloth's outline (taut render antialiases it, GL does not): about one pixel of a ~1000 px
  # outline around a ~40000 px cloth, so IoU >= 1 - 2 * 1000 / 40000 = 0.95; 0.9 leaves room
  # for the shadow-map bias at the cloth's grazing edge.
  read -r fa fb iou sdr <<<"$(python3 "$SRC/tests/viewer/view_masks.py" shot.png ref/render/frame_0010.png 330 "$SRC/tests/render")"
  echo "view vs render: cloth fraction $fa / $fb, IoU $iou, stddev $sdr"
  python3 -c "import sys; sys.exit(0 if $fa > 0.03 else 1)" || fail "shot.png: cloth covers $fa of the picture (expected > 3 %)"
  python3 -c "import sys; sys.exit(0 if $iou >= 0.9 else 1)" || fail "shot.png: cloth mask IoU with taut render $iou < 0.9"
  python3 -c "import sys; sys.exit(0 if $sdr > 10 else 1)" || fail "shot.png looks blank (stddev $sdr)"
else
  fail "taut view --frames 10 --screenshot failed"; show err
fi

# --- colliders --------------------------------------------------------------------------------
# Every collider shape, moving (1 m along x and 45 degrees about y by frame 1, t = 0.5 s), seen
# against the sky (the camera looks up): the pixels that differ from the same view without the
# colliders are where the viewer draws them; they must cover those where taut render draws them
# at that frame's time. Drawn at t = 0, or not at all, the masks would hardly overlap (each
# shape moves by more than its size). The outlines differ by about a pixel (taut render
# antialiases, its sphere is exact against a 48 x 24 tessellation): for shapes ~100 px across,
# IoU >= 1 - 4/100 or so; 0.85 leaves room for the panel's edge.
MOTION='"motion": [{"time": 0}, {"time": 1, "translate": [2, 0, 0], "rotate": [0, 90, 0]}]'
CLOTH='{"name": "cloth", "type": "cloth", "size": [0.2, 0.2], "resolution": [2, 2], "center": [0, 0.2, 8], "normal": [0, 1, 0], "material": {"density": 0.2}}'
SHAPES='[{"type": "sphere", "center": [0.4, 2.6, 0], "radius": 0.3, '"$MOTION"'},
  {"type": "capsule", "a": [-0.8, 1.0, 0], "b": [-0.8, 1.8, 0], "radius": 0.2, '"$MOTION"'},
  {"type": "box", "center": [0.5, 1.3, 0], "size": [0.5, 0.5, 0.5], "rotate": [0, 20, 0], '"$MOTION"'},
  {"type": "mesh", "file": "'"$SRC"'/scenes/torus.obj", "scale": 1.5, "translate": [-1.4, 2.6, 0], "rotate": [90, 0, 0], '"$MOTION"'}]'
CCAM='"camera": {"position": [0, 0, 6], "target": [0, 2.4, 0], "fov": 40}'
# (one frame of 0.5 s: only frames 0 and 1 to render)
echo '{"name": "shapes", "dt": 0.5, "frames": 1, '"$CCAM"', "objects": ['"$CLOTH"'], "colliders": '"$SHAPES"'}' >shapes.json
echo '{"name": "shapes", "dt": 0.5, "frames": 1, '"$CCAM"', "objects": ['"$CLOTH"']}' >bare.json
"$TAUT" run shapes.json --render --width 960 --height 540 --out rs --quiet 2>err || { fail "taut run --render shapes.json failed"; show err; }
"$TAUT" run bare.json --render --width 960 --height 540 --out rb --quiet 2>err || { fail "taut run --render bare.json failed"; show err; }
if xv shapes.json --frames 1 --width 960 --height 540 --screenshot vs.png >out 2>err &&
   xv bare.json --frames 1 --width 960 --height 540 --screenshot vb.png >out 2>err; then
  read -r fv fr iou <<<"$(python3 "$SRC/tests/viewer/diff_masks.py" vs.png vb.png rs/render/frame_0001.png rb/render/frame_0001.png 330 "$SRC/tests/render")"
  echo "view vs render, colliders: fraction $fv / $fr, IoU $iou"
  python3 -c "import sys; sys.exit(0 if $fr > 0.03 else 1)" || fail "taut render shows the colliders on only $fr of the picture"
  python3 -c "import sys; sys.exit(0 if $iou >= 0.85 else 1)" || fail "colliders: view's mask IoU with taut render's $iou < 0.85"
else
  fail "taut view of shapes.json failed"; show err
fi

# --- scripted drags ----------------------------------------------------------------------------
# The dragged particle is kinematic: in the last substep the pipeline puts it at
# start + 1 * (target - start), which rounds to the target within an ulp of |x| ~ 1 m (2e-16 m);
# 1e-12 m is far below any physical motion and far above round-off.
check_drag() {  # particle x y z: must end there
  local p=$1 x=$2 y=$3 z=$4
  if xv hanging_cloth --frames 20 --drag "$p" "$x" "$y" "$z" >out 2>err; then
    line=$(grep "^taut: view: particle $p at " out) || { fail "--drag $p: no final position printed"; show out; return; }
    read -r _ _ _ _ _ px py pz <<<"$line"
    python3 -c "
import math, sys
d = math.dist(($px, $py, $pz), ($x, $y, $z))
sys.exit(0 if d <= 1e-12 else 1)" || fail "--drag $p $x $y $z: particle ends at $px $py $pz"
  else
    fail "--drag $p failed"; show err
  fi
}
# particle 820: row 20, column 20 of the 40 x 40 cloth, near its middle at rest (about (0, 1, 0)),
# lifted 0.4 m and moved sideways;
# particle 0: the hard-pinned corner (-0.5, 1, -0.5), pulled 0.3 m out.
check_drag 820 0.2 1.4 0.1
check_drag 0 -0.8 1.0 -0.5
# Neither target is where the particle would be without the drag (the free middle falls below
# y = 1 in 20 frames; the pinned corner stays at its pin), so only the drag puts it there.

# --- recording for taut render -------------------------------------------------------------------
if xv hanging_cloth --frames 5 --record rec --set objects.0.resolution=[12,12] >out 2>err; then
  n=$(ls rec | grep -c '^frame_[0-9]\{4\}\.obj$')
  [ "$n" = 6 ] || fail "--record: expected frame_0000..0005.obj, found $n frames"
  [ -f rec/render.json ] || fail "--record: no render.json"
  "$TAUT" render rec --width 64 --height 48 --quiet 2>err || { fail "taut render of the recording failed"; show err; }
  [ -f rec/render/frame_0005.png ] || fail "taut render rec: no frame_0005.png"
else
  fail "taut view --record failed"; show err
fi

[ "$FAILS" = 0 ] && echo "taut view: all checks passed"
exit $((FAILS > 0))
