#!/usr/bin/env bash
# `taut run` with newton's static solve (solver.static, docs/solvers.md#static-equilibrium-solverstatic):
# reached by --set on a scene, its stats, and the refusals (exit 2 naming solver.static).
#
#   TAUT=build/taut bash tests/cli/test_static.sh
#
# Prints "FAIL: ..." with the evidence for each failed check; exits 1 if any failed.
set -u
TAUT=${TAUT:-}
if [ -z "$TAUT" ] || [ ! -x "$TAUT" ]; then
  echo "FAIL: TAUT='$TAUT' is not an executable (run as TAUT=<path to taut> bash $0)" >&2
  exit 1
fi
case $TAUT in /*) ;; *) TAUT=$(pwd)/$TAUT ;; esac
command -v python3 >/dev/null || { echo "FAIL: python3 is needed" >&2; exit 1; }
WORK=$(mktemp -d "${TMPDIR:-/tmp}/taut_static.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
cd "$WORK" || exit 1
FAILS=0
fail() { echo "FAIL: $*" >&2; FAILS=$((FAILS + 1)); }

# The hanging bar (0.1 x 1 x 0.1 m, E = 1e6 Pa, nu = 0.3, rho = 1000), top face pinned, run with
# xpbd in the file: --set makes it newton's static solve.
cat >bar.json <<'JSON'
{"name": "bar", "frames": 2,
 "solver": {"name": "xpbd", "iterations": 10},
 "objects": [{"name": "bar", "type": "box", "size": [0.1, 1, 0.1], "cells": [2, 20, 2], "center": [0, -0.5, 0],
   "material": {"model": "stvk", "young": 1e6, "poisson": 0.3, "density": 1000},
   "pin": {"box_min": [-1, -0.001, -1], "box_max": [1, 0.001, 1]}}]}
JSON

timeout 60 "$TAUT" run bar.json --set 'solver.name="newton"' --set solver.static=true --set solver.iterations=30 \
  --out out --stats stats.json --quiet >stdout 2>stderr
rc=$?
if [ $rc -ne 0 ]; then
  fail "static run: exit $rc"; sed 's/^/    | /' stderr >&2
else
  # Frame 1 is the equilibrium: 4.905 mm (rho g L^2 / 2E) within 3 % (tests/solvers/test_static.cpp
  # derives the bound); frame 2 (same loads) moves nothing; velocities are zero (kinetic energy 0).
  python3 - stats.json <<'PY' || FAILS=$((FAILS + 1))
import json, sys
s = json.load(open(sys.argv[1]))
bad = []
if s["solver"]["name"] != "newton" or s["solver"]["static"] is not True: bad.append("solver block: %r" % s["solver"])
f1, f2 = s["frames"]
stretch = -f1["bbox_min"][1] - 1.0
if abs(stretch - 4.905e-3) > 0.03 * 4.905e-3: bad.append("elongation %.6g m, theory 4.905e-3" % stretch)
if f1["kinetic_energy"] != 0 or f2["kinetic_energy"] != 0: bad.append("kinetic energy not 0")
ls = f1.get("load_stepping")
if ls != {"steps": 1, "halvings": 0, "fraction": 1.0}: bad.append("frame 1 load_stepping %r" % ls)
if abs(f2["bbox_min"][1] - f1["bbox_min"][1]) > 1e-12: bad.append("frame 2 moved the bar")
if "warnings" in f1: bad.append("a converged frame warns %r" % f1["warnings"])
for b in bad: print("FAIL: static stats:", b, file=sys.stderr)
sys.exit(1 if bad else 0)
PY
  [ -f out/frame_0002.obj ] || fail "static run wrote no frame 2"
fi

# The stats' `warnings`: Newton stopped at 1 iteration, above its tolerance, says so in every
# frame ("not_converged"); nothing goes to stderr.
timeout 60 "$TAUT" run bar.json --set 'solver.name="newton"' --set solver.iterations=1 --frames 2 \
  --out out1 --stats stats1.json --quiet >stdout 2>stderr
rc=$?
if [ $rc -ne 0 ] || [ -s stderr ]; then
  fail "newton at 1 iteration: exit $rc or stderr"; sed 's/^/    | /' stderr >&2
else
  python3 -c "
import json, sys
f = json.load(open('stats1.json'))['frames']
sys.exit(0 if all(x.get('warnings') == ['not_converged'] for x in f) else 1)" ||
    fail "newton at 1 iteration: frames without warnings [\"not_converged\"]"
fi

# Refusals: exit 2, one line naming solver.static, nothing written.
expect_refused() {  # NAME SUBSTRING -- taut args
  local name=$1 want=$2
  shift 3
  rm -rf out2 stats2.json
  timeout 60 "$TAUT" "$@" --out out2 --stats stats2.json --quiet >stdout 2>stderr
  local rc=$?
  [ $rc -eq 2 ] || fail "$name: exit $rc, expected 2"
  [ "$(wc -l <stderr)" -eq 1 ] || fail "$name: stderr is not one line"
  grep -q "solver.static" stderr || fail "$name: the message does not name solver.static"
  grep -q -- "$want" stderr || fail "$name: the message lacks '$want'"
  [ ! -e stats2.json ] && [ ! -e out2/frame_0001.obj ] || fail "$name: something was written"
  [ $rc -eq 2 ] || sed 's/^/    | /' stderr >&2
}
expect_refused "static with xpbd" "newton" -- run bar.json --set solver.static=true
expect_refused "static with vbd" "newton" -- run bar.json --set 'solver.name="vbd"' --set solver.static=true
expect_refused "static, not a boolean" "true or false" -- run bar.json --set 'solver.name="newton"' --set 'solver.static="yes"'
cat >free.json <<'JSON'
{"name": "free", "frames": 1, "solver": {"name": "newton", "static": true},
 "objects": [{"name": "block", "type": "box", "size": [1, 0.1, 0.1], "cells": [4, 1, 1],
   "material": {"model": "stvk", "young": 1e6, "density": 1000}}]}
JSON
expect_refused "free body" "singular" -- run free.json

if [ $FAILS -ne 0 ]; then echo "test_static.sh: $FAILS failed" >&2; exit 1; fi
echo "test_static.sh: all passed"
