#!/usr/bin/env bash
# Command-line contract test (/work/shared/docs/INTERFACE.md, "Command line", "Exit status and
# errors", "Frames", "Statistics JSON", "Scene files").
#
#   TAUT=build/taut SRC=. bash tests/cli/test_cli.sh
#
# Every fixture is generated in a mktemp directory. Each check prints "FAIL: ..." with the
# evidence; the script exits 1 when any check failed, 0 otherwise. Needs bash, coreutils
# (timeout, cmp) and python3 (stdlib only).
set -u

TAUT=${TAUT:-}
SRC=${SRC:-$(cd "$(dirname "$0")/../.." && pwd)}
if [ -z "$TAUT" ] || [ ! -x "$TAUT" ]; then
  echo "FAIL: TAUT='$TAUT' is not an executable (run as TAUT=<path to taut> bash $0)" >&2
  exit 1
fi
case $TAUT in /*) ;; *) TAUT=$(pwd)/$TAUT ;; esac
command -v python3 >/dev/null || { echo "FAIL: python3 is needed" >&2; exit 1; }

WORK=$(mktemp -d "${TMPDIR:-/tmp}/taut_cli.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
LIMIT=20      # seconds per taut invocation: anything longer is a hang
FAILS=0
CHECKS=0
NCASE=0

fail() { echo "FAIL: $*" >&2; FAILS=$((FAILS + 1)); }
pass() { CHECKS=$((CHECKS + 1)); }
show() { sed 's/^/    | /' "$1" | head -n 8 >&2; }      # evidence: first lines of a file

# Runs taut in the current directory: stdout -> ./stdout, stderr -> ./stderr, exit code -> RC.
taut_run() {
  timeout -k 5 "$LIMIT" "$TAUT" "$@" >stdout 2>stderr
  RC=$?
  if [ "$RC" -eq 124 ] || [ "$RC" -eq 137 ]; then
    echo "taut hung (killed after ${LIMIT}s)" >>stderr
  fi
}

# A fresh case directory, made the current directory. Scene files go to s/ under it.
new_case() {
  NCASE=$((NCASE + 1))
  CASE=$WORK/case$NCASE
  mkdir -p "$CASE/s"
  cd "$CASE" || exit 1
}
scene() { new_case; printf '%s\n' "$1" >s/scene.json; }          # scene JSON text -> s/scene.json
mesh() { mkdir -p s/meshes; printf "$1" >s/meshes/m.obj; }     # printf format -> s/meshes/m.obj

# The exit-2 contract. Usage:
#   expect_bad "NAME" [SUBSTRING ...] -- taut args...
# Appends "--out out --stats stats.json --quiet" unless NO_STD=1. Checks: exit code 2; exactly
# one line on stderr, of the form "taut: error: <where>: <what>"; every SUBSTRING in it; no
# frame file (nor its .tmp) anywhere under the case directory; no stats file.
expect_bad() {
  local name=$1
  shift
  local expects=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do expects+=("$1"); shift; done
  shift
  local args=("$@")
  if [ "${NO_STD:-0}" != 1 ]; then args+=(--out out --stats stats.json --quiet); fi
  taut_run "${args[@]}"
  local ok=1
  if [ "$RC" -ne 2 ]; then
    fail "[$name] exit code $RC, expected 2 (taut ${args[*]})"; show stderr; ok=0
  fi
  local lines
  lines=$(awk 'END { print NR }' stderr)
  if [ "$lines" -ne 1 ]; then
    fail "[$name] $lines lines on stderr, expected exactly 1"; show stderr; ok=0
  elif ! grep -qE '^taut: error: .+: .+' stderr; then
    fail "[$name] stderr is not 'taut: error: <where>: <what>'"; show stderr; ok=0
  fi
  local e
  for e in "${expects[@]}"; do
    if ! grep -qF -- "$e" stderr; then
      fail "[$name] message does not contain '$e'"; show stderr; ok=0
    fi
  done
  local frames
  frames=$(find . -name 'frame_*' | head -n 3)
  if [ -n "$frames" ]; then
    fail "[$name] frame files were written on a bad-input error:" $frames; ok=0
  fi
  if [ -e stats.json ]; then fail "[$name] a stats file was written on a bad-input error"; ok=0; fi
  [ $ok = 1 ] && pass
  return 0
}

# ---------------------------------------------------------------------------------------------
# 1. Bad input: exit 2, one line, <where> names the file and JSON path (or mesh file:line).
# ---------------------------------------------------------------------------------------------
R='"type": "rope", "segments": 2'                     # a valid small rope (3 particles)
C='"type": "cloth", "resolution": [3, 3]'             # a valid small cloth (9 particles)
ok_scene() { printf '{"dt": 0.01, "objects": [{%s}]%s}' "$1" "${2:-}"; }

# JSON syntax and shape
scene '{"objects": ['
expect_bad "truncated JSON" scene.json -- run s/scene.json --frames 2
scene ''
expect_bad "empty scene file" scene.json -- run s/scene.json --frames 2
scene '{"objects": [{"type": "rope"}]} trailing'
expect_bad "trailing garbage after JSON" scene.json -- run s/scene.json --frames 2
scene '[1, 2]'
expect_bad "scene is not an object" scene.json -- run s/scene.json
scene '[1, 2]'
expect_bad "scene is not an object (with --frames)" scene.json -- run s/scene.json --frames 2
scene '"hello"'
expect_bad "scene is a string" scene.json -- run s/scene.json
scene '{"dt": 0.01}'
expect_bad "objects missing" scene.json objects -- run s/scene.json --frames 2
scene '{"objects": []}'
expect_bad "objects empty" scene.json objects -- run s/scene.json --frames 2

# unknown keys: named with their path
scene "{\"foo\": 1, \"objects\": [{$R}]}"
expect_bad "unknown top-level key" scene.json foo -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"colour\": 1")"
expect_bad "unknown key in an object" scene.json "objects[0].colour" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"material\": {\"densty\": 1}")"
expect_bad "unknown key in a material" scene.json "objects[0].material.densty" -- run s/scene.json --frames 2
scene "$(ok_scene "$C, \"material\": {\"density\": 1, \"yung\": 1e6}")"
expect_bad "unknown key in a cloth material" scene.json "objects[0].material.yung" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"pin\": {\"indices\": [0], \"foo\": 1}")"
expect_bad "unknown key in a pin" scene.json "objects[0].pin.foo" -- run s/scene.json --frames 2
scene "{\"solver\": {\"nme\": \"xpbd\"}, \"objects\": [{$R}]}"
expect_bad "unknown key in the solver" scene.json "solver.nme" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "plane", "colour": 1}]')"
expect_bad "unknown key in a collider" scene.json "colliders[0].colour" -- run s/scene.json --frames 2
scene "$(ok_scene '"type": "blob"')"
expect_bad "unknown object type" scene.json "objects[0].type" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "cube"}]')"
expect_bad "unknown collider type" scene.json "colliders[0].type" -- run s/scene.json --frames 2
# collider shapes (docs/scene-format.md#colliders): degenerate ones name their key
scene "$(ok_scene "$R" ', "colliders": [{"type": "capsule", "a": [0, 0, 0], "b": [1, 0, 0], "radius": 0}]')"
expect_bad "capsule radius zero" scene.json "colliders[0].radius" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "capsule", "b": [1, 0, 0], "radius": 0.1}]')"
expect_bad "capsule without a" scene.json "colliders[0].a" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "box", "size": [1, 0, 1]}]')"
expect_bad "box size zero" scene.json "colliders[0].size" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "box", "size": [1, 1, 1], "rotate": [0, 0]}]')"
expect_bad "box rotate of 2" scene.json "colliders[0].rotate" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "sphere", "motion": [{"time": 1}, {"time": 1}]}]')"
expect_bad "collider motion times not increasing" scene.json "colliders[0].motion[1].time" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "plane", "motion": [{"time": 0, "spin": 1}]}]')"
expect_bad "unknown key in a collider motion key" scene.json "colliders[0].motion[0].spin" -- run s/scene.json --frames 2
# contact between bodies (docs/scene-format.md#contact): its keys, and solvers that do not take it
scene "$(ok_scene "$C" ', "contact": {"thickness": 0}')"
expect_bad "contact thickness zero" scene.json "contact.thickness" "must be positive" -- run s/scene.json --frames 2
scene "$(ok_scene "$C" ', "contact": {"thickness": -0.01}')"
expect_bad "contact thickness negative" scene.json "contact.thickness" -- run s/scene.json --frames 2
scene "$(ok_scene "$C" ', "contact": {"self": "yes"}')"
expect_bad "contact self not a bool" scene.json "contact.self" -- run s/scene.json --frames 2
scene "$(ok_scene "$C" ', "contact": {"objects": 1}')"
expect_bad "contact objects not a bool" scene.json "contact.objects" -- run s/scene.json --frames 2
scene "$(ok_scene "$C" ', "contact": {"friction": "high"}')"
expect_bad "contact friction not a number" scene.json "contact.friction" -- run s/scene.json --frames 2
scene "$(ok_scene "$C" ', "contact": [true]')"
expect_bad "contact not an object" scene.json "contact" -- run s/scene.json --frames 2
scene "$(ok_scene "$C" ', "contact": {"self": true}')"
expect_bad "contact with newton static" scene.json "solver.static" "contact between bodies" -- run s/scene.json --frames 2 \
  --solver newton --set solver.static=true
# Adaptive substeps: max_substeps below substeps, a non-positive substep_motion, and
# max_substeps without a substep_motion where there is no contact thickness to default to.
scene "$(ok_scene "$R" ', "solver": {"substeps": 4, "max_substeps": 2, "substep_motion": 0.01}')"
expect_bad "max_substeps below substeps" scene.json "solver.max_substeps" "at least substeps (4)" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "solver": {"max_substeps": 8, "substep_motion": 0}')"
expect_bad "substep_motion zero" scene.json "solver.substep_motion" "must be > 0" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "solver": {"max_substeps": 8}')"
expect_bad "max_substeps without substep_motion or contact" scene.json "solver.substep_motion" "required" -- \
  run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "solver": {"max_substeps": 8, "substep_motion": 0.01}')"
expect_bad "--substeps above max_substeps" scene.json "solver.max_substeps" -- run s/scene.json --frames 2 --substeps 16
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "file": "meshes/nope.obj"}]')"
expect_bad "missing mesh collider file" "colliders[0].file" nope.obj -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh"}]')"
expect_bad "mesh collider without file" "colliders[0].file" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "file": "meshes/m.obj"}]')"; mesh 'v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n'
expect_bad "mesh collider malformed OBJ" m.obj:2 -- run s/scene.json --frames 2
# a cap (corner 5 on the edge 3-1) whose split would give the edge 5-2 a third face
TENT='v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 0\nv 0.5 0.5 1\nf 1 2 3\nf 3 1 5\nf 5 2 6\nf 2 5 1\n'
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "file": "meshes/m.obj"}]')"; mesh "$TENT"
expect_bad "mesh collider zero-area face left" m.obj:8 "re-triangulated" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "file": "meshes/m.obj", "scale": 0}]')"; mesh 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n'
expect_bad "mesh collider scale zero" "colliders[0].scale" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "sequence": "anim/b_%04d.obj", "start": 3}]')"
expect_bad "mesh sequence without its first file" "colliders[0].sequence" b_0003.obj -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "sequence": "anim/b.obj"}]')"
expect_bad "mesh sequence without a frame number" "colliders[0].sequence" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "sequence": "anim/b_%d.obj", "fps": 0}]')"
mkdir -p s/anim; printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >s/anim/b_0.obj
expect_bad "mesh sequence fps zero" "colliders[0].fps" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "sequence": "anim/b_%d.obj"}]')"
mkdir -p s/anim; printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >s/anim/b_0.obj
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >s/anim/b_1.obj
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n' >s/anim/b_2.obj
expect_bad "mesh sequence with a changed topology" b_2.obj -- run s/scene.json --frames 2

# wrong types
scene "{\"dt\": \"0.01\", \"objects\": [{$R}]}"
expect_bad "string for a number" scene.json dt -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"segments\": \"2\"")"
expect_bad "string for an integer" scene.json "objects[0].segments" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"segments\": 2.5")"
expect_bad "fraction for an integer" scene.json "objects[0].segments" -- run s/scene.json --frames 2
scene "{\"gravity\": 1, \"objects\": [{$R}]}"
expect_bad "number for a vec3" scene.json gravity -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"start\": [0, 1]")"
expect_bad "2-element vec3" scene.json "objects[0].start" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"start\": [0, \"1\", 0]")"
expect_bad "string inside a vec3" scene.json "objects[0].start[1]" -- run s/scene.json --frames 2
scene "{\"solver\": {\"primal_correction\": 1}, \"objects\": [{$R}]}"
expect_bad "number for a boolean" scene.json "solver.primal_correction" -- run s/scene.json --frames 2
scene '{"objects": {"type": "rope"}}'
expect_bad "object for the objects array" scene.json objects -- run s/scene.json --frames 2

# NaN-ish: 1e999 overflows to inf
scene "{\"dt\": 1e999, \"objects\": [{$R}]}"
expect_bad "1e999 (inf) in a scene file" scene.json -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"material\": {\"density\": -1e999}")"
expect_bad "-1e999 (-inf) in a material" scene.json -- run s/scene.json --frames 2

# sizes: negative and zero
scene "{\"dt\": 0, \"objects\": [{$R}]}"
expect_bad "dt zero" scene.json dt -- run s/scene.json --frames 2
scene "{\"dt\": -0.01, \"objects\": [{$R}]}"
expect_bad "dt negative" scene.json dt -- run s/scene.json --frames 2
scene "$(ok_scene "$C, \"size\": [1, 0]")"
expect_bad "cloth size zero" scene.json "objects[0].size" -- run s/scene.json --frames 2
scene "$(ok_scene "$C, \"size\": -1")"
expect_bad "cloth size negative" scene.json "objects[0].size" -- run s/scene.json --frames 2
scene "$(ok_scene '"type": "cloth", "resolution": [1, 5]')"
expect_bad "cloth resolution 1" scene.json "objects[0].resolution" -- run s/scene.json --frames 2
scene "$(ok_scene '"type": "rope", "segments": 0')"
expect_bad "rope segments 0" scene.json "objects[0].segments" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"material\": {\"young\": 1e6, \"radius\": 0}")"
expect_bad "rope radius zero" scene.json "objects[0].material.radius" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"material\": {\"young\": 1e6, \"radius\": -0.01}")"
expect_bad "rope radius negative" scene.json "objects[0].material.radius" -- run s/scene.json --frames 2
scene "$(ok_scene "$R" ', "colliders": [{"type": "sphere", "radius": -1}]')"
expect_bad "sphere radius negative" scene.json "colliders[0].radius" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"material\": {\"density\": 0}")"
expect_bad "density zero" scene.json "objects[0].material.density" -- run s/scene.json --frames 2
scene "$(ok_scene "$C, \"material\": {\"density\": -0.2}")"
expect_bad "density negative" scene.json "objects[0].material.density" -- run s/scene.json --frames 2
scene "{\"solver\": {\"iterations\": 0}, \"objects\": [{$R}]}"
expect_bad "solver iterations 0" scene.json "solver.iterations" -- run s/scene.json --frames 2

# materials and pins
scene "$(ok_scene "$C, \"material\": {\"young\": 1e6, \"poisson\": 0.5, \"thickness\": 0.001}")"
expect_bad "poisson 0.5" scene.json "objects[0].material.poisson" -- run s/scene.json --frames 2
scene "$(ok_scene "$C, \"material\": {\"young\": 1e6}")"
expect_bad "cloth young without thickness" scene.json "objects[0].material.thickness" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"pin\": {\"indices\": [3]}")"
expect_bad "pin index out of range" scene.json "objects[0].pin.indices[0]" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"pin\": {\"indices\": [-1]}")"
expect_bad "pin index negative" scene.json "objects[0].pin.indices[0]" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"pin\": {\"box_min\": [5, 5, 5], \"box_max\": [6, 6, 6]}")"
expect_bad "pin box selecting nothing" scene.json "objects[0].pin" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"pin\": {\"indices\": [0], \"motion\": [{\"time\": 1}, {\"time\": 1}]}")"
expect_bad "pin motion times not increasing" scene.json "objects[0].pin.motion[1].time" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"pin\": {\"indices\": [0], \"motion\": []}")"
expect_bad "pin motion empty" scene.json "objects[0].pin.motion" -- run s/scene.json --frames 2
scene "$(ok_scene "$R, \"pin\": {\"indices\": [0], \"motion\": [{\"time\": 0, \"spin\": 1}]}")"
expect_bad "unknown key in a motion key" scene.json "objects[0].pin.motion[0].spin" -- run s/scene.json --frames 2
scene "{\"objects\": [{\"type\": \"rope\", \"name\": \"a\"}, {\"type\": \"rope\", \"name\": \"a\"}]}"
expect_bad "duplicate object name" scene.json "objects[1].name" -- run s/scene.json --frames 2

# solver and scheme names
scene "{\"solver\": {\"name\": \"no-such-solver\"}, \"objects\": [{$R}]}"
expect_bad "unknown solver in the scene" scene.json "solver.name" no-such-solver -- run s/scene.json --frames 2
scene "{\"solver\": {\"scheme\": \"red-black\"}, \"objects\": [{$R}]}"
expect_bad "unknown scheme in the scene" scene.json "solver.scheme" red-black -- run s/scene.json --frames 2
new_case
expect_bad "unknown --solver" solver no-such-solver -- run rope --frames 2 --solver no-such-solver
new_case
expect_bad "unknown --scheme" scheme foo -- run rope --frames 2 --scheme foo

# files
new_case
expect_bad "missing scene file" nofile.json -- run nofile.json --frames 2
new_case
expect_bad "scene path is a directory" s -- run s --frames 2
scene "$(ok_scene '"type": "mesh", "file": "meshes/nope.obj"')"
expect_bad "missing mesh file" nope.obj -- run s/scene.json --frames 2

# OBJ problems: the mesh path is relative to the scene file (s/), taut runs from the case dir
M='{"dt": 0.01, "objects": [{"name": "m", "type": "mesh", "file": "meshes/m.obj"}]}'
scene "$M"; mesh 'v 0 0 0\nv 1 x 0\nv 0 1 0\nf 1 2 3\n'
expect_bad "OBJ bad vertex coordinate" m.obj:2 -- run s/scene.json --frames 2
scene "$M"; mesh 'v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n'
expect_bad "OBJ vertex with 2 coordinates" m.obj:2 -- run s/scene.json --frames 2
scene "$M"; mesh 'v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n'
expect_bad "OBJ NaN vertex coordinate" m.obj:3 -- run s/scene.json --frames 2
scene "$M"; mesh 'v 0 0 0\nv 1 1e999 0\nv 0 1 0\nf 1 2 3\n'
expect_bad "OBJ 1e999 vertex coordinate" m.obj:2 -- run s/scene.json --frames 2
scene "$M"; mesh '# a comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n'
expect_bad "OBJ face index out of range" m.obj:5 -- run s/scene.json --frames 2
scene "$M"; mesh 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n'
expect_bad "OBJ face index 0" m.obj:4 -- run s/scene.json --frames 2
scene "$M"; mesh 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n'
expect_bad "OBJ face with 2 vertices" m.obj:5 -- run s/scene.json --frames 2
scene "$M"; mesh "$TENT"
expect_bad "OBJ zero-area face left" m.obj:8 "re-triangulated" -- run s/scene.json --frames 2
scene "$M"; mesh 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 1 3\n'
expect_bad "OBJ face repeating a vertex" m.obj:4 -- run s/scene.json --frames 2
scene "$M"; mesh 'v 0 0 0\nv 1 0 0\nv 0 1 0\n'
expect_bad "OBJ file with no faces" m.obj -- run s/scene.json --frames 2
scene "$M"; mesh ''
expect_bad "OBJ empty file" m.obj -- run s/scene.json --frames 2

# --set
new_case
expect_bad "--set without '='" "--set foo" -- run rope --frames 2 --set foo
new_case
expect_bad "--set empty path" "--set" -- run rope --frames 2 --set =3
new_case
expect_bad "--set index out of range" objects.5 -- run rope --frames 2 --set objects.5.segments=3
new_case
expect_bad "--set non-numeric array index" objects.x -- run rope --frames 2 --set objects.x.segments=3
new_case
expect_bad "--set into a number" dt -- run rope --frames 2 --set dt.x=1
new_case
expect_bad "--set string for a number" "objects[0].segments" -- run rope --frames 2 --set objects.0.segments=abc
new_case
expect_bad "--set 2-element vec3" "objects[0].start" -- run rope --frames 2 --set 'objects.0.start=[0,1]'
new_case
expect_bad "--set 1e999" dt -- run rope --frames 2 --set dt=1e999
new_case
expect_bad "--set invalid value" "solver.iterations" -- run rope --frames 2 --set solver.iterations=0

# other options
new_case
expect_bad "unknown --format" --format vtk -- run rope --frames 2 --format obj,vtk
new_case
expect_bad "unknown CLI option" --bogus -- run rope --frames 2 --bogus
new_case
expect_bad "--frames not a number" --frames -- run rope --frames abc
new_case
expect_bad "--frames negative" frames -- run rope --frames -1
new_case
expect_bad "--dt zero" dt -- run rope --frames 2 --dt 0
new_case
expect_bad "--dt nan" dt -- run rope --frames 2 --dt nan
new_case
expect_bad "--dt inf" dt -- run rope --frames 2 --dt inf
new_case
expect_bad "--iterations 0" iterations -- run rope --frames 2 --iterations 0
new_case
expect_bad "--substeps 0" substeps -- run rope --frames 2 --substeps 0
new_case
expect_bad "--threads not a number" --threads -- run rope --frames 2 --threads abc
new_case
expect_bad "--threads negative" threads -- run rope --frames 2 --threads -1
new_case
expect_bad "run without a scene" -- run
new_case
NO_STD=1 expect_bad "no subcommand" --
new_case
NO_STD=1 expect_bad "unknown subcommand" -- frobnicate
new_case
expect_bad "extra positional argument" extra -- run rope extra
new_case; : >afile
NO_STD=1 expect_bad "--out is a regular file" afile -- run rope --frames 2 --out afile --quiet
new_case; mkdir statsdir
NO_STD=1 expect_bad "--stats is a directory (checked before simulating)" statsdir -- \
  run rope --frames 2 --out out --stats statsdir --quiet
new_case; : >afile
NO_STD=1 expect_bad "--stats under a regular file (checked before simulating)" afile -- \
  run rope --frames 2 --out out --stats afile/stats.json --quiet

# ---------------------------------------------------------------------------------------------
# 2. Exit 1: the simulation overflows to Inf/NaN. A fully pinned 'anchor' stays finite; the
#    free 'stone' falls under a gravity of 1e307 m/s^2 and overflows after a few frames.
# ---------------------------------------------------------------------------------------------
scene '{"name": "blowup", "dt": 1, "frames": 12, "gravity": [0, -1e307, 0],
  "solver": {"name": "xpbd", "iterations": 1, "substeps": 1},
  "objects": [
    {"name": "anchor", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 1,
     "pin": {"indices": [0, 1]}},
    {"name": "stone", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 1}]}'
for solver in xpbd pbd; do
  rm -rf out
  taut_run run s/scene.json --solver "$solver" --out out --quiet
  name="exit 1 ($solver, non-finite)"
  if [ "$RC" -ne 1 ]; then
    fail "[$name] exit code $RC, expected 1"; show stderr
  elif [ "$(awk 'END { print NR }' stderr)" -ne 1 ] || ! grep -qE '^taut: error: .+: .+' stderr; then
    fail "[$name] expected one line 'taut: error: <where>: <what>' on stderr"; show stderr
  elif ! grep -qw stone stderr || grep -qw anchor stderr; then
    fail "[$name] the message should name the object 'stone' (and only it)"; show stderr
  else
    bad=$(grep -oE 'frame [0-9]+' stderr | head -n 1 | grep -oE '[0-9]+')
    if [ -z "$bad" ]; then
      fail "[$name] the message does not name the frame"; show stderr
    elif [ "$bad" -lt 2 ]; then
      fail "[$name] blew up at frame $bad; the fixture should blow up later (frames 0..N-1 kept)"
    else
      python3 - out "$bad" <<'EOF' && pass || FAILS=$((FAILS + 1))
import math, os, sys
out, bad = sys.argv[1], int(sys.argv[2])
errors = []
for f in range(bad):
    p = os.path.join(out, "frame_%04d.obj" % f)
    if not os.path.isfile(p):
        errors.append("frame %d (before the failing frame %d) is missing" % (f, bad)); continue
    vs = [l.split()[1:] for l in open(p) if l.startswith("v ")]
    if len(vs) != 4: errors.append("%s: %d vertices, expected 4" % (p, len(vs)))
    if not all(math.isfinite(float(x)) for v in vs for x in v):
        errors.append("%s holds non-finite coordinates" % p)
for f in range(bad, bad + 3):
    if os.path.exists(os.path.join(out, "frame_%04d.obj" % f)):
        errors.append("frame %d (at/after the failure) was written" % f)
if any(n.endswith(".tmp") for n in os.listdir(out)): errors.append("a .tmp file was left in " + out)
for e in errors: print("FAIL: [exit 1] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
    fi
  fi
done

# ---------------------------------------------------------------------------------------------
# 3. Success paths.
# ---------------------------------------------------------------------------------------------
expect_ok() {  # NAME -- taut args: exit 0, nothing on stderr (callers pass --quiet for runs)
  local name=$1
  shift 2
  taut_run "$@"
  if [ "$RC" -ne 0 ]; then fail "[$name] exit code $RC, expected 0 (taut $*)"; show stderr; return 1; fi
  if [ -s stderr ]; then fail "[$name] unexpected stderr output"; show stderr; return 1; fi
  pass
}

new_case
expect_ok "--version" -- --version && { grep -q 'taut' stdout && pass || fail "[--version] prints no version"; }
expect_ok "--help" -- --help && { grep -q 'run' stdout && grep -q 'scenes' stdout && pass ||
  fail "[--help] does not list the subcommands run and scenes"; }
expect_ok "run --help" -- run --help && {
  for w in --frames --dt --substeps --max-substeps --iterations --solver --threads --out --format --stats --set --quiet pbd xpbd; do
    grep -qF -- "$w" stdout || fail "[run --help] does not mention $w"
  done; pass; }
expect_ok "scenes --help" -- scenes --help
expect_ok "scenes" -- scenes && {
  for s in hanging_cloth rope drape bench_cloth shell_drop; do
    grep -qE "^$s([[:space:]]|$)" stdout || fail "[scenes] does not list $s"; done; pass; }

# zero-area faces re-triangulated away: a cap on an open edge (dropped), a needle (collapsed)
for what in collider object; do
  if [ $what = collider ]; then scene "$(ok_scene "$R" ', "colliders": [{"type": "mesh", "file": "meshes/m.obj"}]')"
  else scene "$M"; fi
  mesh 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\nf 1 3 5\n'
  expect_ok "$what with zero-area faces" -- run s/scene.json --frames 2 --out out --quiet
done

# every scene file of the repository runs, and is a built-in scene
new_case
"$TAUT" scenes >scenes.txt 2>&1
nscenes=0
for f in "$SRC"/scenes/*.json; do
  [ -f "$f" ] || continue
  nscenes=$((nscenes + 1))
  b=$(basename "$f" .json)
  expect_ok "scene file $b" -- run "$f" --frames 1 --out "o_$b" --quiet && {
    [ -f "o_$b/frame_0001.obj" ] && pass || fail "[scene file $b] o_$b/frame_0001.obj missing"; }
  grep -qE "^$b([[:space:]]|$)" scenes.txt || fail "[scenes] scenes/$b.json is not listed by 'taut scenes'"
done
[ "$nscenes" -ge 4 ] || fail "[scene files] found $nscenes scene files under SRC=$SRC/scenes, expected >= 4"

# --check-intersections: crossing triangle pairs per frame in the stats; the fold scene with its
# contact keeps them at 0, and with the contact switched off the same cloth crosses itself by
# frame 60. These two runs simulate 60 frames of a self-contact scene, not a small check, so
# their hang limit is 120 s, not LIMIT's 20: at load 7 on the 2-core machine the first took
# longer than 20 s (17 December 2026).
new_case
if LIMIT=120 expect_ok "run cloth_fold --check-intersections" -- run cloth_fold --frames 60 --out F --stats F.json --quiet --check-intersections \
  && LIMIT=120 expect_ok "run cloth_fold without contact" -- run cloth_fold --frames 60 --out G --stats G.json --quiet --check-intersections \
       --set 'contact.self=false' --set 'contact.objects=false'; then
  python3 - F.json G.json <<'EOF' && pass || FAILS=$((FAILS + 1))
import json, sys
f, g = (json.load(open(p))["frames"] for p in sys.argv[1:3])
errors = []
if [x.get("crossing_triangles") for x in f] != [0] * 60: errors.append("with contact: %r" % [x.get("crossing_triangles") for x in f])
if max(x["contacts_by_kind"]["vertex_triangle"] for x in f) == 0: errors.append("no vertex-triangle pairs with contact")
if g[-1].get("crossing_triangles", 0) <= 0: errors.append("without contact: %r crossings at frame 60" % g[-1].get("crossing_triangles"))
for e in errors: print("FAIL: [check-intersections] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi

# newton takes contact between bodies (its barrier): cloth_on_cloth's sheet lands on the net with
# no crossing triangle pair at any frame (30 Newton frames with contact: the hang limit is 120 s,
# as for cloth_fold above)
new_case
if LIMIT=120 expect_ok "run cloth_on_cloth --check-intersections" -- run cloth_on_cloth --frames 30 --out N --stats N.json --quiet \
     --check-intersections; then
  python3 - N.json <<'EOF' && pass || FAILS=$((FAILS + 1))
import json, sys
f = json.load(open(sys.argv[1]))["frames"]
errors = []
if [x.get("crossing_triangles") for x in f] != [0] * 30: errors.append("crossings: %r" % [x.get("crossing_triangles") for x in f])
if max(x["contacts_by_kind"]["vertex_triangle"] + x["contacts_by_kind"]["edge_edge"] for x in f) == 0: errors.append("no pairs")
for e in errors: print("FAIL: [cloth_on_cloth] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi

# quasi-newton takes it too (the same barrier through its line search): 20 frames, the sheet on
# the net from frame 11, no crossing triangle pair (vbd and projective: test_body_barrier.cpp)
new_case
if LIMIT=60 expect_ok "run cloth_on_cloth --solver quasi-newton" -- run cloth_on_cloth --solver quasi-newton --frames 20 \
     --out Q --stats Q.json --quiet --check-intersections; then
  python3 - Q.json <<'EOF' && pass || FAILS=$((FAILS + 1))
import json, sys
f = json.load(open(sys.argv[1]))["frames"]
errors = []
if [x.get("crossing_triangles") for x in f] != [0] * 20: errors.append("crossings: %r" % [x.get("crossing_triangles") for x in f])
if max(x["contacts_by_kind"]["vertex_triangle"] + x["contacts_by_kind"]["edge_edge"] for x in f) == 0: errors.append("no pairs")
for e in errors: print("FAIL: [cloth_on_cloth quasi-newton] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi

# Adaptive substeps: shell_drop, the torus surface dropped onto the ground with self-contact, one
# substep a frame up to 64 with each moving at most the 4 mm thickness: more substeps where it falls fast
# (each frame's "substeps" in the stats, the range in the solver block), no crossing triangle
# pair; with at most 4, the limit is a warning on the frames that wanted more.
new_case
if LIMIT=120 expect_ok "run shell_drop" -- run shell_drop --frames 30 --out A --stats A.json --quiet --check-intersections \
  && LIMIT=120 expect_ok "run shell_drop --max-substeps 4" -- run shell_drop --frames 30 --out B --stats B.json --quiet \
       --max-substeps 4; then
  python3 - A.json B.json <<'EOF' && pass || FAILS=$((FAILS + 1))
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
errors = []
s = a["solver"]
if (s.get("substeps"), s.get("max_substeps"), s.get("substep_motion")) != (1, 64, 0.004): errors.append("solver block %r" % s)
n = [x.get("substeps") for x in a["frames"]]
if n[0] != 1 or not 8 < max(n) < 64: errors.append("substeps per frame %r" % n)
if any(x.get("crossing_triangles") != 0 for x in a["frames"]): errors.append("crossings %r" % [x.get("crossing_triangles") for x in a["frames"]])
if any("warnings" in x for x in a["frames"]): errors.append("warnings with 64")
m = [(x.get("substeps"), x.get("warnings")) for x in b["frames"]]
if max(k for k, _ in m) != 4 or not any(w == ["substep_limit"] for _, w in m): errors.append("max_substeps 4: %r" % m)
if any(w is not None and k != 4 for k, w in m): errors.append("a warning below the limit: %r" % m)
for e in errors: print("FAIL: [adaptive substeps] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi
# The run's summary line says the range the frames took, and how many were at the limit.
taut_run run shell_drop --frames 30 --out C --max-substeps 4
if [ "$RC" -eq 0 ] && grep -qE '^taut: shell_drop: 30 frames, 448 particles, 1-4 substeps a frame \([0-9]+ frames at max_substeps\), ' stdout; then
  pass
else
  fail "[shell_drop summary] exit $RC, stdout: $(cat stdout)"
fi

# The cape (moving pins and colliders, self-contact): its first 100 frames (the run, the turn
# and the start of the stop), every particle outside the body and the ground (max_penetration
# below the smallest margin, 3 mm), no crossing triangle pair, collider contacts after the start.
new_case
if LIMIT=120 expect_ok "run cape --check-intersections" -- run cape --frames 100 --out K --stats K.json --quiet \
     --check-intersections; then
  python3 - K.json <<'EOF' && pass || FAILS=$((FAILS + 1))
import json, sys
f = json.load(open(sys.argv[1]))["frames"]
errors = []
if any(x.get("crossing_triangles") != 0 for x in f): errors.append("crossings: %r" % [x.get("crossing_triangles") for x in f])
if max(x["max_penetration"] for x in f) >= 0.003: errors.append("penetration %g" % max(x["max_penetration"] for x in f))
if max(x["contacts"] for x in f) == 0: errors.append("no collider contacts")
for e in errors: print("FAIL: [cape] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi

# hanging_cloth: frames, stats schema, frame contents
new_case
if expect_ok "run hanging_cloth" -- run hanging_cloth --frames 3 --out D --stats S.json --quiet; then
  for f in 0 1 2 3; do [ -f "D/frame_000$f.obj" ] || fail "[hanging_cloth] D/frame_000$f.obj missing"; done
  [ -e D/frame_0004.obj ] && fail "[hanging_cloth] D/frame_0004.obj written for --frames 3"
  python3 - D S.json <<'EOF' && pass || FAILS=$((FAILS + 1))
import json, math, sys
d, stats = sys.argv[1], sys.argv[2]
errors = []
try:
    s = json.load(open(stats))
except Exception as e:
    print("FAIL: [stats] %s is not JSON: %s" % (stats, e), file=sys.stderr); sys.exit(1)
for k in ("scene", "solver", "counts", "frames", "total_wall_s"):
    if k not in s: errors.append("stats has no key '%s'" % k)
if errors:
    for e in errors: print("FAIL: [stats] " + e, file=sys.stderr)
    sys.exit(1)
if s["scene"] != "hanging_cloth": errors.append("scene is %r" % s["scene"])
sv = s["solver"]
if sv.get("name") != "xpbd": errors.append("solver.name is %r" % sv.get("name"))
if sv.get("iterations") != 2 or sv.get("substeps") != 10:
    errors.append("solver iterations/substeps are %r/%r, scene says 2/10" % (sv.get("iterations"), sv.get("substeps")))
dt = sv.get("dt")
if not isinstance(dt, (int, float)) or abs(dt - 1 / 60) > 1e-12: errors.append("solver.dt is %r" % dt)
c = s["counts"]
if c.get("particles") != 1600: errors.append("counts.particles is %r, expected 1600" % c.get("particles"))
if not isinstance(c.get("constraints"), dict) or not c["constraints"].get("distance"):
    errors.append("counts.constraints.distance missing or zero")
if not isinstance(s["total_wall_s"], (int, float)) or s["total_wall_s"] < 0:
    errors.append("total_wall_s is %r" % s["total_wall_s"])
fr = s["frames"]
if [f.get("frame") for f in fr] != [1, 2, 3]:
    errors.append("frames are %r, expected [1, 2, 3]" % [f.get("frame") for f in fr])
num = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
vec = lambda x: isinstance(x, list) and len(x) == 3 and all(num(v) for v in x)
for f in fr:
    n = f.get("frame")
    for k in ("time", "wall_ms", "kinetic_energy", "potential_energy", "max_violation", "residual"):
        if not num(f.get(k)): errors.append("frame %s: %s is %r" % (n, k, f.get(k)))
    for k in ("center_of_mass", "bbox_min", "bbox_max"):
        if not vec(f.get(k)): errors.append("frame %s: %s is %r" % (n, k, f.get(k)))
    if not isinstance(f.get("contacts"), int) or isinstance(f.get("contacts"), bool) or f["contacts"] < 0:
        errors.append("frame %s: contacts is %r" % (n, f.get("contacts")))
    ck = f.get("contacts_by_kind")
    if not isinstance(ck, dict) or sorted(ck) != ["collider", "edge_edge", "vertex_triangle"] or \
            ck["collider"] != f.get("contacts") or ck["vertex_triangle"] != 0 or ck["edge_edge"] != 0:
        errors.append("frame %s: contacts_by_kind is %r (no contact block: 0 pairs)" % (n, ck))
    if not num(f.get("collide_ms")) or f["collide_ms"] < 0: errors.append("frame %s: collide_ms is %r" % (n, f.get("collide_ms")))
    if "crossing_triangles" in f: errors.append("frame %s: crossing_triangles without --check-intersections" % n)
    if errors: continue
    if abs(f["time"] - n * dt) > 1e-9: errors.append("frame %s: time %r != frame*dt" % (n, f["time"]))
    if f["wall_ms"] < 0 or f["kinetic_energy"] < 0 or f["max_violation"] < 0:
        errors.append("frame %s: negative wall_ms / kinetic_energy / max_violation" % n)
    # The frame file is the state (round-trip digits): its bbox is exactly the stats' bbox.
    vs = [[float(x) for x in l.split()[1:4]] for l in open("%s/frame_%04d.obj" % (d, n)) if l.startswith("v ")]
    lo = [min(v[i] for v in vs) for i in range(3)]
    hi = [max(v[i] for v in vs) for i in range(3)]
    if lo != f["bbox_min"] or hi != f["bbox_max"]:
        errors.append("frame %s: bbox of frame_%04d.obj %r..%r != stats bbox %r..%r (coordinates not "
                      "round-trip?)" % (n, n, lo, hi, f["bbox_min"], f["bbox_max"]))
# OBJ frame contents
lines = open(d + "/frame_0000.obj").read().splitlines()
if "o cloth" not in lines: errors.append("frame_0000.obj has no 'o cloth' line")
vs = [l for l in lines if l.startswith("v ")]
fs = [l for l in lines if l.startswith("f ")]
if len(vs) != 1600: errors.append("frame_0000.obj has %d v lines, expected 1600" % len(vs))
if not fs: errors.append("frame_0000.obj has no f lines")
for l in fs:
    idx = [int(t.split("/")[0]) for t in l.split()[1:]]
    if len(idx) < 3 or not all(1 <= i <= len(vs) for i in idx):
        errors.append("bad face record %r" % l); break
for l in vs:
    if len(l.split()) != 4 or not all(math.isfinite(float(x)) for x in l.split()[1:]):
        errors.append("bad vertex record %r" % l); break
for e in errors: print("FAIL: [hanging_cloth] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi

# Overrides show up in the stats; --set VALUE is JSON, else a string; default out dir.
new_case
if expect_ok "overrides" -- run hanging_cloth --frames 2 --set solver.iterations=3 --set name=renamed \
     --set 'objects.0.resolution=[5,6]' --substeps 2 --dt 0.01 --stats S.json --quiet; then
  [ -f out/renamed/frame_0002.obj ] || fail "[overrides] default --out is not out/<scene name>/ (out/renamed/)"
  python3 - S.json out/renamed/frame_0002.obj <<'EOF' && pass || FAILS=$((FAILS + 1))
import json, sys
s = json.load(open(sys.argv[1])); errors = []
if s["solver"].get("iterations") != 3: errors.append("--set solver.iterations=3 gave %r" % s["solver"].get("iterations"))
if s["solver"].get("substeps") != 2: errors.append("--substeps 2 gave %r" % s["solver"].get("substeps"))
if s["solver"].get("dt") != 0.01: errors.append("--dt 0.01 gave %r" % s["solver"].get("dt"))
if s["scene"] != "renamed": errors.append("--set name=renamed (a string) gave scene %r" % s["scene"])
if s["counts"].get("particles") != 30: errors.append("--set objects.0.resolution=[5,6] gave %r particles" % s["counts"].get("particles"))
if [f["frame"] for f in s["frames"]] != [1, 2]: errors.append("frames %r" % [f["frame"] for f in s["frames"]])
nv = sum(1 for l in open(sys.argv[2]) if l.startswith("v "))
if nv != 30: errors.append("frame has %d v lines, expected 30" % nv)
for e in errors: print("FAIL: [overrides] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi
if expect_ok "--iterations/--solver/--scheme" -- run rope --frames 1 --iterations 4 --solver pbd --scheme jacobi \
     --out o2 --stats S2.json --quiet; then
  if python3 -c 'import json,sys; s=json.load(open("S2.json"))["solver"]; sys.exit(0 if (s["iterations"],s["name"],s.get("scheme","jacobi"))==(4,"pbd","jacobi") else 1)'; then
    pass
  else
    fail "[--iterations 4 --solver pbd --scheme jacobi] not reflected in the stats solver block"
  fi
fi
# Isometric bending (docs/scene-format.md, "Bending"): hanging_cloth under projective dynamics,
# which takes the quadratic energy exactly, with the counts in the stats; dihedral is refused there.
if expect_ok "hanging_cloth projective isometric" -- run hanging_cloth --frames 3 --solver projective \
     --set objects.0.bending=isometric --out o4 --stats S4.json --quiet; then
  if python3 -c 'import json,sys; c=json.load(open("S4.json"))["counts"]["constraints"]; sys.exit(0 if c.get("bending_isometric",0)>0 and c["bending"]==0 else 1)' &&
     [ -f o4/frame_0003.obj ]; then
    pass
  else
    fail "[hanging_cloth projective isometric] no bending_isometric count or no frame 3"
  fi
fi
new_case
expect_bad "unknown bending model" "objects[0].bending" "isometric" -- run hanging_cloth --frames 1 \
  --set objects.0.bending=quadratic
expect_bad "projective refuses dihedral bending" "solver.name" "isometric" -- run hanging_cloth --frames 1 --solver projective
if expect_ok "--frames 0" -- run rope --frames 0 --out o3 --stats S3.json --quiet; then
  if [ -f o3/frame_0000.obj ] && [ ! -e o3/frame_0001.obj ] &&
     python3 -c 'import json,sys; sys.exit(0 if json.load(open("S3.json"))["frames"]==[] else 1)'; then
    pass
  else
    fail "[--frames 0] expected only frame_0000.obj and an empty stats frames list"
  fi
fi

# rope: a polyline
new_case
if expect_ok "run rope" -- run rope --frames 2 --out R --quiet; then
  python3 - R/frame_0002.obj <<'EOF' && pass || FAILS=$((FAILS + 1))
import sys
lines = open(sys.argv[1]).read().splitlines(); errors = []
nv = sum(1 for l in lines if l.startswith("v "))
ls = [l for l in lines if l.startswith("l ")]
if "o rope" not in lines: errors.append("no 'o rope' line")
if nv != 21: errors.append("%d v lines, expected 21 (20 segments)" % nv)
if not ls: errors.append("no 'l' record")
idx = [int(t) for l in ls for t in l.split()[1:]]
if sorted(set(idx)) != list(range(1, nv + 1)): errors.append("the l records do not cover vertices 1..%d" % nv)
for e in errors: print("FAIL: [rope frame] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi

# the example scene of INTERFACE.md (cloth + rope + colliders), both solvers and schemes
scene '{
  "name": "hanging_cloth", "dt": 0.0166667, "frames": 120, "gravity": [0, -9.81, 0], "damping": 0.0,
  "solver": {"name": "xpbd", "iterations": 10, "substeps": 1},
  "objects": [
    {"name": "cloth", "type": "cloth", "size": [1, 1], "resolution": [40, 40],
     "center": [0, 1, 0], "normal": [0, 0, 1],
     "material": {"density": 0.2, "stretch_compliance": 1e-7, "bend_compliance": 1e-4},
     "pin": {"box_min": [-1, 1.49, -1], "box_max": [1, 1.51, 1]}},
    {"name": "rope", "type": "rope", "start": [0, 2, 0], "end": [1, 2, 0], "segments": 20,
     "material": {"density": 0.1}, "pin": {"indices": [0]}}],
  "colliders": [
    {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.3},
    {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.3}]}'
for opt in "--solver xpbd" "--solver pbd" "--solver xpbd --scheme jacobi"; do
  # shellcheck disable=SC2086
  expect_ok "INTERFACE.md example scene ($opt)" -- run s/scene.json --frames 3 --set 'objects.0.resolution=[10,10]' \
    $opt --out ex --quiet && {
    grep -q '^o cloth$' ex/frame_0003.obj && grep -q '^o rope$' ex/frame_0003.obj &&
      [ "$(grep -c '^v ' ex/frame_0003.obj)" -eq 121 ] && ! grep -qiE '^v .*(nan|inf)' ex/frame_0003.obj &&
      pass || fail "[INTERFACE.md example ($opt)] frame_0003.obj should hold cloth (100 v) and rope (21 v), finite"; }
done

# mesh objects from OBJ files: path relative to the scene file, taut run from elsewhere
new_case
mkdir -p s/meshes
printf '# closed tetrahedron\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n' >s/meshes/tet.obj
printf 'o sheet\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1 2 3 4\n' >s/meshes/sheet.obj
printf '%s\n' '{"dt": 0.01, "frames": 3, "solver": {"name": "xpbd", "iterations": 5},
  "objects": [
    {"name": "tet", "type": "mesh", "file": "meshes/tet.obj", "translate": [0, 2, 0],
     "material": {"density": 100, "stretch_compliance": 1e-6, "bend_compliance": 1e-3}},
    {"name": "sheet", "type": "mesh", "file": "meshes/sheet.obj", "scale": 0.5,
     "material": {"density": 0.2, "young": 1e6, "thickness": 0.001}, "pin": {"indices": [0, 1]}}],
  "colliders": [{"type": "plane", "point": [0, -1, 0]}]}' >s/scene.json
MESH_SCENE=$CASE/s/scene.json
mkdir elsewhere
cd elsewhere || exit 1
if expect_ok "mesh objects" -- run ../s/scene.json --out M --quiet; then
  python3 - M <<'EOF' && pass || FAILS=$((FAILS + 1))
import sys
errors = []
def groups(p):
    g = {}; cur = None
    for l in open(p).read().splitlines():
        if l.startswith("o "): cur = l[2:]; g[cur] = {"v": 0, "f": []}
        elif l.startswith("v "): g[cur]["v"] += 1
        elif l.startswith("f "): g[cur]["f"].append(l)
    return g
g = groups(sys.argv[1] + "/frame_0003.obj")
if list(g) != ["tet", "sheet"]: errors.append("groups %r, expected ['tet', 'sheet']" % list(g))
else:
    if g["tet"]["v"] != 4 or len(g["tet"]["f"]) != 4: errors.append("tet: %d v, %d f; expected 4, 4" % (g["tet"]["v"], len(g["tet"]["f"])))
    if g["sheet"]["v"] != 4 or len(g["sheet"]["f"]) < 1: errors.append("sheet: %d v, %d f" % (g["sheet"]["v"], len(g["sheet"]["f"])))
for e in errors: print("FAIL: [mesh objects] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
fi
cd "$CASE" || exit 1

# ---------------------------------------------------------------------------------------------
# 4. Determinism: the same run twice gives byte-identical frames.
# 5. Vertex order: frame N has the same o/v-count/f/l structure as frame 0.
# ---------------------------------------------------------------------------------------------
new_case
determinism() {  # NAME taut-run-args...
  local name=$1
  shift
  expect_ok "determinism $name (1)" -- run "$@" --out "A_$name" --quiet || return
  expect_ok "determinism $name (2)" -- run "$@" --out "B_$name" --quiet || return
  local same=1 a b
  for a in "A_$name"/frame_*.obj; do
    b="B_$name/${a##*/}"
    if ! cmp -s "$a" "$b"; then fail "[determinism $name] $a and $b differ"; same=0; fi
  done
  [ "$(ls "A_$name" | wc -l)" -eq "$(ls "B_$name" | wc -l)" ] || { fail "[determinism $name] frame counts differ"; same=0; }
  [ $same = 1 ] && pass
  python3 - "A_$name" <<'EOF' && pass || FAILS=$((FAILS + 1))
import glob, sys
files = sorted(glob.glob(sys.argv[1] + "/frame_*.obj"))
def structure(p):
    lines = open(p).read().splitlines()
    return ([l for l in lines if l.startswith("o ")], sum(1 for l in lines if l.startswith("v ")),
            [l for l in lines if l.startswith("f ") or l.startswith("l ")])
errors = []
if len(files) < 2:
    print("FAIL: [vertex order] fewer than 2 frames in " + sys.argv[1], file=sys.stderr); sys.exit(1)
ref = structure(files[0])
if ref[1] == 0: errors.append("frame 0 has no vertices")
for p in files[1:]:
    s = structure(p)
    if s[0] != ref[0]: errors.append("%s: o groups %r differ from frame 0 %r" % (p, s[0], ref[0]))
    if s[1] != ref[1]: errors.append("%s: %d v lines, frame 0 has %d" % (p, s[1], ref[1]))
    if s[2] != ref[2]: errors.append("%s: f/l records differ from frame 0" % p)
for e in errors: print("FAIL: [vertex order] " + e, file=sys.stderr)
sys.exit(1 if errors else 0)
EOF
}
determinism drape drape --set 'objects.0.resolution=[12,12]' --frames 5
determinism rope rope --frames 5
determinism hanging_cloth hanging_cloth --frames 3
determinism mesh "$MESH_SCENE" --frames 5

# ---------------------------------------------------------------------------------------------
# 6. taut tetmesh: a closed OBJ surface tetrahedralised (docs/meshes.md); bad surfaces exit 2.
# ---------------------------------------------------------------------------------------------
new_case
cube_obj() {  # the unit cube as 6 quads; $1: how many faces (6 closed, 5 open)
  printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n'
  printf 'f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n' | head -n "$1"
}
cube_obj 6 >cube.obj
cube_obj 5 >open.obj
if expect_ok "tetmesh cube.obj" -- tetmesh cube.obj m/cube.msh --max-edge 0.4; then
  grep -qE '^taut: tetmesh: [0-9]+ tetrahedra, [0-9]+ vertices -> m/cube.msh$' stdout && pass ||
    { fail "[tetmesh cube.obj] stdout does not say 'taut: tetmesh: N tetrahedra, M vertices -> m/cube.msh'"; show stdout; }
  # our reader reads it back (converting it to TetGen), with the same counts
  expect_ok "tetmesh .msh -> .node" -- tetmesh m/cube.msh m/cube.node &&
    { [ -s m/cube.node ] && [ -s m/cube.ele ] && pass || fail "[tetmesh .msh -> .node] no m/cube.node + m/cube.ele"; }
  ntet=$(awk '/^\$Elements/ { getline; print $2; exit }' m/cube.msh)
  [ "$(awk 'NF && $1 !~ /^#/ { print $1; exit }' m/cube.ele)" = "$ntet" ] && pass ||
    fail "[tetmesh round trip] .ele count differs from the .msh element count $ntet"
fi
# --keep-surface: the cube's own 12 triangles bound the tets, so its 8 corners are the only
# surface nodes and every node lies on or inside it; refused for a tet mesh input
if expect_ok "tetmesh --keep-surface" -- tetmesh cube.obj m/kept.node --max-edge 0.3 --keep-surface; then
  awk '/^#/ || !NF { next } !n && !seen { n = $1; seen = 1; next } n-- > 0 { on = ($2 == 0 || $2 == 1 || $3 == 0 || $3 == 1 || $4 == 0 || $4 == 1);
       if ($2 < 0 || $2 > 1 || $3 < 0 || $3 > 1 || $4 < 0 || $4 > 1) bad = 1; surface += on }
       END { exit !(surface == 8 && !bad) }' m/kept.node && pass ||
    { fail "[tetmesh --keep-surface] the surface nodes are not the cube's 8 corners"; show m/kept.node; }
fi
NO_STD=1 expect_bad "tetmesh --keep-surface on a tet mesh" "--keep-surface" -- tetmesh m/cube.msh m/k2.node --keep-surface
NO_STD=1 expect_bad "tetmesh open surface" open.obj "surface is not closed" "has 1 triangle" -- tetmesh open.obj m/open.msh
[ -e m/open.msh ] && fail "[tetmesh open surface] m/open.msh was written"
NO_STD=1 expect_bad "tetmesh --max-edge 0" max-edge -- tetmesh cube.obj m/zero.msh --max-edge 0
NO_STD=1 expect_bad "tetmesh bad output extension" out.vtk -- tetmesh cube.obj out.vtk
# one tet of two inverted (a file whose every tet is inverted is read reversed: the mirrored order)
printf '$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n5\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n$EndNodes\n$Elements\n2\n6 4 0 1 2 3 4\n7 4 0 2 4 3 5\n$EndElements\n' >inv.msh
NO_STD=1 expect_bad "tetmesh inverted element" "inv.msh:15" "element 7 is inverted" -- tetmesh inv.msh m/inv.node
[ -e m/inv.node ] && fail "[tetmesh inverted element] m/inv.node was written"

# taut bench --peer bullet: Bullet's soft body on the same cloth, in the same JSON (Bullet is
# installed by scripts/install-deps.sh; a build without it must refuse --peer with exit 2).
new_case
NO_STD=1 expect_bad "bench --peer unknown" "--peer" "unknown peer 'havok'" -- bench --peer havok --quick
if grep -q "TAUT_HAS_BULLET" "$SRC/apps/cli/CMakeLists.txt" && "$TAUT" bench --peer bullet --cases x 2>&1 | grep -q "no benchmark case"; then
  if expect_ok "bench --peer bullet" -- bench --cases "bench_cloth N=64" --peer bullet --quick --threads 1 --json b.json; then
    grep -q "peer: bullet" stdout && pass || { fail "[bench --peer bullet] no peer row in the table"; show stdout; }
    python3 - b.json <<'PY' && pass || fail "[bench --peer bullet] JSON peer fields"
import json, math, sys
c = json.load(open(sys.argv[1]))["cases"][0]
p = c["peer"]
assert p["engine"].startswith("bullet"), p
assert p["particles"] == c["particles"] == 4096, (p, c["particles"])
assert p["ms_per_step_median"] > 0 and math.isfinite(p["mean_edge_strain"]), p
assert abs(p["peer_over_taut_ms"] - p["ms_per_step_median"] / c["ms_per_step_median"]) < 1e-9 * p["peer_over_taut_ms"]
PY
  fi
else
  NO_STD=1 expect_bad "bench --peer bullet without Bullet" "built without Bullet" -- bench --peer bullet --quick
fi

# ---------------------------------------------------------------------------------------------
# 7. Bad options of bench and tetmesh, and scenes too large for memory (docs/reliability.md).
# ---------------------------------------------------------------------------------------------
new_case
NO_STD=1 expect_bad "bench --cases nosuch" "--cases" "no benchmark case starts with 'nosuch'" -- bench --cases nosuch --quick
NO_STD=1 expect_bad "bench --threads -3" "--threads" "must be >= 0" -- bench --threads -3 --quick
# --json into a directory that does not exist: refused before benchmarking, and nothing created
NO_STD=1 expect_bad "bench --json into a missing directory" "--json" "nodir/sub" "does not exist" -- \
  bench --cases rope --quick --json nodir/sub/b.json
[ -e nodir ] && fail "[bench --json into a missing directory] nodir/ was created"
NO_STD=1 expect_bad "tetmesh without arguments" "command line" "IN is required" -- tetmesh
NO_STD=1 expect_bad "tetmesh without OUT" "command line" "OUT is required" -- tetmesh cube.obj
NO_STD=1 expect_bad "tetmesh missing .obj" "nosuch.obj" "cannot open" -- tetmesh nosuch.obj m/x.msh
NO_STD=1 expect_bad "tetmesh missing .msh" "nosuch.msh" "cannot open" -- tetmesh nosuch.msh m/x.node
[ -e m ] && fail "[tetmesh missing input] m/ was created"

# A model that cannot fit is refused before it is built: exit 2 with the estimate. 30000^2
# particles need hundreds of GB; TAUT_MEMORY_LIMIT (bytes) lowers the limit below MemAvailable.
scene "$(ok_scene '"type": "cloth", "resolution": [30000, 30000]')"
expect_bad "cloth too large for memory" "scene.json:objects[0].resolution" "9e+08 particles" "GB of memory" \
  "available (MemAvailable)" -- run s/scene.json --frames 1
scene "$(ok_scene "$R" ', "colliders": []')"
sed -i 's/}]/}, {"type": "cloth", "resolution": [200, 200]}]/' s/scene.json  # objects[1]: 4e4 particles
TAUT_MEMORY_LIMIT=1000000 expect_bad "TAUT_MEMORY_LIMIT" "scene.json:objects[1].resolution" "than the 0.001 GB available (TAUT_MEMORY_LIMIT)" -- \
  run s/scene.json --frames 1
TAUT_MEMORY_LIMIT=1000000 NO_STD=1 expect_bad "TAUT_MEMORY_LIMIT (bench)" "objects[0].resolution" "TAUT_MEMORY_LIMIT" -- \
  bench --cases "bench_cloth N=100" --quick
TAUT_MEMORY_LIMIT=1000000000 expect_ok "under TAUT_MEMORY_LIMIT" -- run s/scene.json --frames 1 --out out --quiet
# Past the estimate, an allocation that fails (here under ulimit -v) is exit 1 and one line, not
# an abort (4e6 particles need ~3.3 GB). Needs the scene to pass the estimate: MemAvailable > 4 GB.
avail_kb=$(awk '/^MemAvailable:/ { print $2 }' /proc/meminfo)
if [ "${avail_kb:-0}" -gt 4000000 ]; then
  new_case
  (ulimit -v 600000; taut_run run bench_cloth --set 'objects.0.resolution=[2000,2000]' --frames 1 --out out --quiet
   echo "$RC" >rc)
  if [ "$(cat rc)" -ne 1 ]; then fail "[bad_alloc] exit code $(cat rc), expected 1"; show stderr
  elif [ "$(awk 'END { print NR }' stderr)" -ne 1 ] || ! grep -q '^taut: error: out of memory: .' stderr; then
    fail "[bad_alloc] stderr is not one 'taut: error: out of memory: ...' line"; show stderr
  else pass; fi
else
  echo "note: [bad_alloc] skipped: MemAvailable ${avail_kb:-?} kB is under 4 GB" >&2
fi

cd "$WORK" || exit 1
if [ "$FAILS" -ne 0 ]; then
  echo "test_cli: $FAILS failure(s) (see FAIL lines above), $CHECKS checks passed" >&2
  exit 1
fi
echo "test_cli: all $CHECKS checks passed"
exit 0
