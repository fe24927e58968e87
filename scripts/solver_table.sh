#!/usr/bin/env bash
# Measures the table of docs/solvers.md with `taut compare`: for hanging_cloth (20 x 20), rope
# and beam at three stiffnesses each, the fewest iterations (and the wall time per step) each
# solver needs to reach a median relative error of 1% and of 0.01% against Newton.
#
#   scripts/solver_table.sh [TAUT] [OUT]     (defaults: build/taut, out/solver_table)
#
# Prints the markdown table on stdout; every compare's files stay under OUT/<case>/.
# XPBD runs once more with solver.primal_correction (x = y + M^-1 grad C^T lambda restored each
# iteration), which removes its fixed-point bias. Newton runs in its own compare with short budgets: at its round-off floor it would otherwise
# spend every one of a large budget (docs/solvers.md, "Things compare showed").
set -euo pipefail
TAUT=${1:-build/taut}
OUT=${2:-out/solver_table}
FRAMES=5
KS=1,2,3,5,7,10,15,20,30,50,70,100,150,200,300,500,700,1000
NEWTON_KS=1,2,3,4,5,6,8,10,15,20
# The reference: Newton, up to 100 iterations, |grad G| <= 1e-8 |grad G(x_n)| (1e-9 is below the
# round-off floor of the stiffest cases).
REF=(--set solver.iterations=100 --set solver.tolerance=1e-8)


# beam: the built-in scene when there is one, else the same cantilever written here.
mkdir -p "$OUT"
if "$TAUT" scenes | grep -q '^beam '; then
  BEAM=beam
else
  BEAM=$OUT/beam.json
  cat >"$BEAM" <<'EOF'
{"name": "beam", "dt": 0.016666666666666666, "frames": 120, "damping": 0.5,
 "solver": {"name": "xpbd", "iterations": 10, "substeps": 1},
 "objects": [{"name": "beam", "type": "box", "size": [1, 0.1, 0.1], "cells": [20, 2, 2], "center": [0.5, 1, 0],
   "material": {"model": "neo-hookean", "young": 5e6, "poisson": 0.3, "density": 1000},
   "pin": {"box_min": [-0.001, 0.9, -0.1], "box_max": [0.001, 1.1, 0.1]}}]}
EOF
fi

cases=(
  "cloth_E1e4|hanging_cloth|objects.0.resolution=[20,20] objects.0.material.young=1e4"
  "cloth_E1e6|hanging_cloth|objects.0.resolution=[20,20] objects.0.material.young=1e6"
  "cloth_E1e8|hanging_cloth|objects.0.resolution=[20,20] objects.0.material.young=1e8"
  "rope_E1e5|rope|objects.0.material.young=1e5"
  "rope_E1e7|rope|objects.0.material.young=1e7"
  "rope_E1e9|rope|objects.0.material.young=1e9"
  "beam_E1e5|$BEAM|objects.0.material.young=1e5"
  "beam_E1e7|$BEAM|objects.0.material.young=1e7"
  "beam_E1e9|$BEAM|objects.0.material.young=1e9"
  "beam_neo-hookean_E1e7|$BEAM|objects.0.material.young=1e7 objects.0.material.model=neo-hookean"
  # Hard constraints (compliance 0): the reference is SQP Newton; fast-projection joins `all`.
  'rope_hard|rope|objects.0.material={"density":0.1}'
  'cloth_hard_10x10|hanging_cloth|objects.0.resolution=[10,10] objects.0.material={"density":0.2}'
)
echo "| case | solver | 1%: iterations | 1%: ms/step | 0.01%: iterations | 0.01%: ms/step | error at $(echo $KS | tr , '\n' | tail -n 1) (newton: 20) iterations |"
echo "|---|---|---:|---:|---:|---:|---:|"
for c in "${cases[@]}"; do
  IFS='|' read -r name scene sets <<<"$c"
  args=()
  for s in $sets; do args+=(--set "$s"); done
  start=$(date +%s)
  "$TAUT" compare "$scene" "${args[@]}" "${REF[@]}" --frames $FRAMES --solvers all,-newton --iterations $KS \
    --out "$OUT/$name/others" --quiet
  "$TAUT" compare "$scene" "${args[@]}" "${REF[@]}" --frames $FRAMES --solvers newton --iterations $NEWTON_KS \
    --out "$OUT/$name/newton" --quiet
  # XPBD with its primal residual restored every iteration (solver.primal_correction).
  "$TAUT" compare "$scene" "${args[@]}" "${REF[@]}" --set solver.primal_correction=true --frames $FRAMES \
    --solvers xpbd --iterations $KS --out "$OUT/$name/xpbd_primal" --quiet
  echo "$name: $(($(date +%s) - start)) s" >&2
  python3 - "$name" "$OUT/$name/others/summary.csv" "$OUT/$name/xpbd_primal/summary.csv" \
    "$OUT/$name/newton/summary.csv" <<'EOF'
import csv, sys
name, files = sys.argv[1], sys.argv[2:]
rows = []
for f in files:
    for r in csv.DictReader(open(f)):
        if "xpbd_primal" in f:
            r["solver"] = "xpbd + primal_correction"
        rows.append(r)
solvers = list(dict.fromkeys(r["solver"] for r in rows))
def reach(rs, t):
    for r in sorted(rs, key=lambda r: int(r["iterations"])):
        if r["failed_frames"] == "0" and r["median_rel_error"] and float(r["median_rel_error"]) <= t:
            return r["iterations"], "%.3g" % float(r["median_wall_ms"])
    return "—", "—"
for s in solvers:
    rs = [r for r in rows if r["solver"] == s]
    last = max(rs, key=lambda r: int(r["iterations"]))
    err = "%.2g" % float(last["median_rel_error"]) if last["median_rel_error"] else "failed"
    a, b = reach(rs, 1e-2), reach(rs, 1e-4)
    print(f"| {name} | {s} | {a[0]} | {a[1]} | {b[0]} | {b[1]} | {err} |")
EOF
done
