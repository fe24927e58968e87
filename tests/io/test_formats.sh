#!/usr/bin/env bash
# Exchange formats read back by the real readers (docs/formats.md), not by a twin of our writer:
#   VTK (Debian python3-vtk9): every frame_NNNN.vtu and frames.pvd, the OBJ (vtkOBJReader, as
#   ParaView) and the PLY (vtkPLYReader)
#   Blender (Debian blender, headless): every OBJ frame split by object (both importers), and
#   frame_0000.obj + Mesh Cache modifier on frames.pc2 at
#   every frame, and the PLY through Blender's PLY importer
# against the OBJ frames, which are the state (17 digits).
#
#   TAUT=build/taut SRC=. bash tests/io/test_formats.sh
#
# Exits 0 when every check passed, 1 on a failure, 77 (ctest SKIP_RETURN_CODE) when a reader
# is not installed (scripts/install-deps.sh installs both).
set -u
TAUT=${TAUT:-}
SRC=${SRC:-$(cd "$(dirname "$0")/../.." && pwd)}
HERE=$SRC/tests/io
if [ -z "$TAUT" ] || [ ! -x "$TAUT" ]; then
  echo "FAIL: TAUT='$TAUT' is not an executable (run as TAUT=<path to taut> bash $0)" >&2
  exit 1
fi
case $TAUT in /*) ;; *) TAUT=$(pwd)/$TAUT ;; esac

# VTK's Python module is Debian's: the first python3 on PATH may be another one (pyenv, venv).
PY=""
for p in python3 /usr/bin/python3; do
  if command -v "$p" >/dev/null && "$p" -c 'import vtkmodules.vtkIOXML, vtkmodules.vtkIOPLY, vtkmodules.vtkIOGeometry' 2>/dev/null; then
    PY=$p; break
  fi
done
BLENDER=$(command -v blender || true)
missing=()
[ -n "$PY" ] || missing+=("python3-vtk9 (python3 -c 'import vtk')")
[ -n "$BLENDER" ] || missing+=("blender")

WORK=$(mktemp -d "${TMPDIR:-/tmp}/taut_formats.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
cd "$WORK" || exit 1
FAILS=0
fail() { echo "FAIL: $*" >&2; FAILS=$((FAILS + 1)); }

# Cloth (triangles), a rope (segments) and a soft box hanging from its top face (tetrahedra,
# stretched by its weight) in one scene; one substep so that a frame's velocity is
# (x_k - x_(k-1)) / dt, which the VTK check uses.
FRAMES=4
cat >scene.json <<'JSON'
{"name": "formats", "dt": 0.02, "frames": 4, "gravity": [0, -9.81, 0],
 "solver": {"name": "xpbd", "iterations": 10, "substeps": 1},
 "objects": [
  {"name": "cloth", "type": "cloth", "size": [1, 0.8], "resolution": [6, 5], "center": [0, 1, 0],
   "normal": [0, 0.3, 1], "material": {"density": 0.2, "stretch_compliance": 1e-6, "bend_compliance": 1e-3},
   "pin": {"box_min": [-1, 1.3, -1], "box_max": [1, 1.5, 1]}},
  {"name": "rope", "type": "rope", "start": [0, 2, 0], "end": [1, 2.2, 0.1], "segments": 7,
   "material": {"density": 0.1, "stretch_compliance": 1e-4}, "pin": {"indices": [0]}},
  {"name": "jelly", "type": "box", "size": [0.3, 0.2, 0.1], "cells": [3, 2, 1], "center": [2, 1, 0],
   "material": {"model": "neo-hookean", "young": 1e4, "poisson": 0.3, "density": 1000},
   "pin": {"box_min": [1.8, 1.099, -1], "box_max": [2.2, 1.101, 1]}}]}
JSON
if ! timeout -k 5 30 "$TAUT" run scene.json --format obj,ply,vtu,pc2 --out out --quiet 2>err; then
  fail "taut run --format obj,ply,vtu,pc2 failed"; sed 's/^/    | /' err >&2; exit 1
fi
for k in $(seq 0 $FRAMES); do
  for ext in obj ply vtu; do
    f=$(printf 'out/frame_%04d.%s' "$k" "$ext")
    [ -f "$f" ] || fail "$f missing"
  done
done
[ -f out/frames.pvd ] || fail "out/frames.pvd missing"
[ -f out/frames.pc2 ] || fail "out/frames.pc2 missing"
ls out | grep -q '\.tmp$' && fail "temporary files left in out/: $(ls out | grep '\.tmp$')"

# pc2 alone still writes the frame-0 OBJ that the cache animates, and nothing else per frame.
if timeout -k 5 30 "$TAUT" run scene.json --format pc2 --out pc2only --quiet 2>err; then
  [ -f pc2only/frame_0000.obj ] && [ -f pc2only/frames.pc2 ] && [ ! -e pc2only/frame_0001.obj ] ||
    fail "--format pc2 should write frames.pc2 and frame_0000.obj only (got: $(ls pc2only | tr '\n' ' '))"
  cmp -s pc2only/frames.pc2 out/frames.pc2 || fail "pc2only/frames.pc2 differs from the pc2 of the full run"
else
  fail "taut run --format pc2 failed"; sed 's/^/    | /' err >&2
fi

# A run that stops with exit 1 keeps every series file valid up to its last good frame
# (the blow-up fixture of tests/cli/test_cli.sh).
cat >blowup.json <<'JSON'
{"name": "blowup", "dt": 1, "frames": 12, "gravity": [0, -1e307, 0],
 "solver": {"name": "xpbd", "iterations": 1, "substeps": 1},
 "objects": [
  {"name": "anchor", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 1, "pin": {"indices": [0, 1]}},
  {"name": "stone", "type": "rope", "start": [0, 0, 0], "end": [1, 0, 0], "segments": 1}]}
JSON
timeout -k 5 30 "$TAUT" run blowup.json --format vtu,pc2 --out blowup --quiet 2>err
rc=$?
BAD=$(grep -oE 'frame [0-9]+' err | head -n 1 | grep -oE '[0-9]+')
if [ "$rc" -ne 1 ] || [ -z "$BAD" ]; then
  fail "blow-up run: exit $rc, expected 1 naming the frame"; sed 's/^/    | /' err >&2; BAD=""
fi

if [ -n "$PY" ]; then
  echo "VTK: $("$PY" -c 'import vtkmodules.vtkCommonCore as c; print(c.vtkVersion.GetVTKVersion())') ($PY)"
  "$PY" "$HERE/check_vtk.py" out "$FRAMES" 0.02 scene.json "$BAD" blowup || FAILS=$((FAILS + 1))
fi
if [ -n "$BLENDER" ]; then
  echo "Blender: $("$BLENDER" --version 2>/dev/null | head -n 1)"
  timeout -k 5 60 "$BLENDER" -b --factory-startup --python-exit-code 1 --python "$HERE/check_blender.py" \
    -- out "$FRAMES" >blender.log 2>&1
  rc=$?
  if [ "$rc" -ne 0 ] || ! grep -q '^blender check: ok' blender.log; then
    fail "Blender check (exit $rc)"; grep -vE '^(Blender quit|Read prefs|$)' blender.log | tail -n 30 | sed 's/^/    | /' >&2
  else
    grep '^blender check' blender.log
  fi
fi

if [ "$FAILS" -gt 0 ]; then
  echo "test_formats: $FAILS failure(s)" >&2
  exit 1
fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "SKIP: readers not installed: ${missing[*]} (scripts/install-deps.sh installs them)"
  exit 77
fi
echo "test_formats: ok"
