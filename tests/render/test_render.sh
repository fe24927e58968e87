#!/usr/bin/env bash
# taut render DIR and taut run --render (docs/rendering.md):
#   - PNGs decode (python3 stdlib zlib), have the asked size and are not blank;
#   - two renders, and renders with 1 and 2 threads, are byte-identical;
#   - taut run --render writes the same PNGs as taut render afterwards;
#   - the scene camera is used and reported; render.json is written by taut run;
#   - --video both: ffprobe reports the frame count and size of the MP4 and the GIF;
#   - bad usage (missing DIR, DIR without frames, bad sizes/video/fps, no ffmpeg, a bad scene
#     camera) exits 2 with one clear line and writes nothing.
#
#   TAUT=build/taut SRC=. bash tests/render/test_render.sh
set -u
TAUT=${TAUT:-}
if [ -z "$TAUT" ] || [ ! -x "$TAUT" ]; then echo "FAIL: TAUT='$TAUT' is not an executable" >&2; exit 1; fi
case $TAUT in /*) ;; *) TAUT=$(pwd)/$TAUT ;; esac
SRC=$(cd "${SRC:-$(dirname "$0")/../..}" && pwd)
command -v python3 >/dev/null || { echo "FAIL: python3 is needed" >&2; exit 1; }
command -v ffprobe >/dev/null || { echo "FAIL: ffprobe is needed (scripts/install-deps.sh installs ffmpeg)" >&2; exit 1; }

WORK=$(mktemp -d "${TMPDIR:-/tmp}/taut_render.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
cd "$WORK" || exit 1
FAILS=0
fail() { echo "FAIL: $*" >&2; FAILS=$((FAILS + 1)); }
show() { sed 's/^/    | /' "$1" | head -n 8 >&2; }

# PNG reader (stdlib, tests/render/png_stats.py): prints "W H MEAN STDDEV" of the 8-bit RGB
# image; with "x,y" arguments, also the RGB of those pixels.
cp "$SRC/tests/render/png_stats.py" png.py || exit 1

# --- a short run, rendered twice and with 1 and 2 threads --------------------------------------
"$TAUT" run hanging_cloth --frames 6 --out run --quiet --set objects.0.resolution=[12,12] 2>err ||
  { fail "taut run failed"; show err; }
[ -f run/render.json ] || fail "taut run did not write run/render.json"
python3 -c "import json,sys; j=json.load(open('run/render.json')); assert j['scene']=='hanging_cloth' and j['frames']==6, j" ||
  fail "run/render.json does not name the scene and its frame count"
if "$TAUT" render run --width 96 --height 72 --threads 1 >out 2>err; then
  grep -q "7 frames of 96x72" out || { fail "render summary: expected '7 frames of 96x72'"; show out; }
  n=$(ls run/render | grep -c '^frame_[0-9]\{4\}\.png$')
  [ "$n" -eq 7 ] || fail "expected 7 PNGs in run/render, found $n"
  ls run/render | grep -q '\.tmp$' && fail "temporary files left in run/render"
  read -r w h mean sd <<<"$(python3 png.py run/render/frame_0006.png)"
  [ "$w" = 96 ] && [ "$h" = 72 ] || fail "frame_0006.png is ${w}x${h}, expected 96x72"
  python3 -c "import sys; sys.exit(0 if float('$sd') > 15 else 1)" || fail "frame_0006.png looks blank (stddev $sd)"
  cp -r run/render first
  "$TAUT" render run --width 96 --height 72 --threads 2 --quiet 2>err || { fail "second render failed"; show err; }
  for f in first/*.png; do
    cmp -s "$f" "run/render/$(basename "$f")" || fail "render is not byte-identical across runs/threads: $(basename "$f")"
  done
  cmp -s first/frame_0000.png first/frame_0006.png && fail "frames 0 and 6 are identical: the cloth did not move in the pictures"
else
  fail "taut render failed"; show err
fi

# --- taut run --render equals taut render afterwards --------------------------------------------
"$TAUT" run hanging_cloth --frames 3 --out rr --quiet --set objects.0.resolution=[12,12] --render --width 64 --height 48 \
  2>err || { fail "taut run --render failed"; show err; }
cp -r rr/render rr_run
"$TAUT" render rr --width 64 --height 48 --quiet 2>err || { fail "taut render rr failed"; show err; }
for i in 0000 0001 0002 0003; do
  cmp -s "rr_run/frame_$i.png" "rr/render/frame_$i.png" || fail "run --render and render differ at frame $i"
done

# --- a scene camera and colliders: rope over a sphere, picture not blank -------------------------
cat >cam.json <<'EOF'
{"name": "cam", "frames": 2, "dt": 0.01,
 "objects": [{"name": "rope", "type": "rope", "start": [-0.5, 0.5, 0], "end": [0.5, 0.5, 0], "segments": 8,
              "material": {"density": 0.1, "radius": 0.02}}],
 "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0]},
               {"type": "sphere", "center": [0, 0.2, 0], "radius": 0.2}],
 "camera": {"position": [0, 0.6, 2], "target": [0, 0.25, 0], "fov": 30}}
EOF
"$TAUT" run cam.json --out cam --quiet --render --width 80 --height 60 2>err || { fail "camera scene failed"; show err; }
python3 -c "import json; j=json.load(open('cam/render.json')); assert j['camera']['fov']==30 and len(j['colliders'])==2" ||
  fail "cam/render.json lacks the camera or the colliders"
# A scene camera over a plane collider: drawn while the run goes, still equal to taut render's.
cp -r cam/render cam_run
"$TAUT" render cam --width 80 --height 60 --quiet 2>err || { fail "taut render cam failed"; show err; }
for i in 0000 0001 0002; do
  cmp -s "cam_run/frame_$i.png" "cam/render/frame_$i.png" || fail "streamed run --render and render differ at frame $i"
done
# The image centre is the camera target, (0, 0.25, 0): the sphere (grey), not sky (blue).
read -r w h mean sd c <<<"$(python3 png.py cam/render/frame_0000.png 40,30)"
python3 - "$c" <<'EOF' || fail "the camera target pixel is not the grey sphere: $c"
import sys
r, g, b = map(int, sys.argv[1].split(","))
sys.exit(0 if abs(r - g) < 25 and abs(g - b) < 25 else 1)
EOF

# --- frames left from an earlier, longer run in the same directory are not drawn ---------------
"$TAUT" run hanging_cloth --frames 1 --out run --quiet --set objects.0.resolution=[12,12] 2>err || { fail "rerun failed"; show err; }
rm -rf run/render
"$TAUT" render run --width 32 --height 24 --quiet 2>err || { fail "render after rerun failed"; show err; }
n=$(ls run/render | grep -c '\.png$')
[ "$n" -eq 2 ] || fail "after a 1-frame rerun over a 6-frame run, expected 2 PNGs (render.json caps), found $n"
"$TAUT" run hanging_cloth --frames 6 --out run --quiet --set objects.0.resolution=[12,12] 2>err || { fail "rerun failed"; show err; }

# --- videos -----------------------------------------------------------------------------------------
if "$TAUT" render run --width 96 --height 72 --video both --fps 10 >out 2>err; then
  for v in run/hanging_cloth.mp4 run/hanging_cloth.gif; do
    [ -f "$v" ] || { fail "$v missing"; continue; }
    probe=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames,width,height \
            -of csv=p=0 "$v")
    [ "$probe" = "96,72,7" ] || fail "$v: ffprobe says '$probe', expected 96,72,7 (width,height,frames)"
    grep -q "video -> $v" out || fail "render did not print 'video -> $v'"
  done
  codec=$(ffprobe -v error -select_streams v:0 -show_entries stream=codec_name,pix_fmt -of csv=p=0 run/hanging_cloth.mp4)
  [ "$codec" = "h264,yuv420p" ] || fail "mp4 stream is '$codec', expected h264,yuv420p"
else
  fail "taut render --video both failed"; show err
fi
# An odd size is padded to even for H.264.
"$TAUT" render rr --width 65 --height 49 --video mp4 --quiet 2>err || { fail "odd-size mp4 failed"; show err; }
probe=$(ffprobe -v error -select_streams v:0 -show_entries stream=width,height -of csv=p=0 rr/hanging_cloth.mp4 2>/dev/null)
[ "$probe" = "66,50" ] || fail "odd-size mp4 is '$probe', expected 66,50"

# --- bad usage: exit 2, one line "taut: error: <where>: <what>", nothing written -----------------
# expect_bad NAME SUBSTRING -- args...: the case runs in a fresh directory holding 'empty/' and a
# copy of a finished run 'done/' without its render/ folder.
expect_bad() {
  local name=$1 want=$2
  shift 3
  rm -rf bad && mkdir -p bad/empty && cp -r rr bad/done && rm -rf bad/done/render bad/done/*.mp4
  [ -n "${BAD_PREP:-}" ] && (cd bad && eval "$BAD_PREP")
  local before
  before=$(cd bad && find . | sort)
  (cd bad && env ${BAD_PATH:+PATH=$BAD_PATH} "$TAUT" "$@" >stdout 2>stderr; echo $? >rc)
  local rc
  rc=$(cat bad/rc)
  [ "$rc" = 2 ] || { fail "[$name] exit $rc, expected 2"; show bad/stderr; }
  [ "$(wc -l <bad/stderr)" = 1 ] && grep -q "^taut: error: .*: " bad/stderr || { fail "[$name] expected one error line"; show bad/stderr; }
  grep -qF -- "$want" bad/stderr || { fail "[$name] stderr lacks '$want'"; show bad/stderr; }
  local after
  after=$(cd bad && find . ! -name stdout ! -name stderr ! -name rc | sort)
  [ "$before" = "$after" ] || fail "[$name] files were written: $(diff <(echo "$before") <(echo "$after") | grep '^>' | tr '\n' ' ')"
}
expect_bad "missing DIR" "nope: no such directory" -- render nope
expect_bad "DIR is a file" "is not a directory" -- render done/render.json
expect_bad "DIR without frames" "empty: no frames (frame_NNNN.obj)" -- render empty
expect_bad "width 0" "--width: must be an integer in [16, 16384]" -- render done --width 0
expect_bad "width text" "command line" -- render done --width wide
expect_bad "height huge" "--height: must be" -- render done --height 100000
expect_bad "bad video" "--video: unknown video kind 'avi'" -- render done --video avi
expect_bad "bad fps" "--fps: must be in (0, 1000]" -- render done --fps 0 --video mp4
BAD_PATH=/nonexistent expect_bad "no ffmpeg" "--video: needs the ffmpeg command" -- render done --video mp4
expect_bad "run --width without --render" "command line" -- run hanging_cloth --frames 1 --out o --width 100
expect_bad "run --render bad width" "--width" -- run hanging_cloth --frames 1 --out o --render --width 3
BAD_PREP="sed -i '5s/.*/v 1 2 x/' done/frame_0002.obj" expect_bad "bad frame file" "done/frame_0002.obj:5: bad vertex coordinate 'x'" -- render done
BAD_PREP="rm done/frame_0000.obj" expect_bad "frame 0 missing" "done: frame_0000.obj is missing" -- render done
BAD_PREP="echo '{' >done/render.json" expect_bad "bad render.json" "done/render.json: invalid JSON" -- render done
cat >badcam.json <<'EOF'
{"name": "badcam", "frames": 1, "objects": [{"type": "rope", "material": {"density": 0.1}}],
 "camera": {"position": [0, 1, 3], "target": [0, 0, 0], "fov": 200}}
EOF
expect_bad "scene camera fov" "badcam.json:camera.fov: must be in (0, 180)" -- run ../badcam.json --out o

if [ "$FAILS" -gt 0 ]; then echo "test_render.sh: $FAILS check(s) failed" >&2; exit 1; fi
echo "test_render.sh: all checks passed"
