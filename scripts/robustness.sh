#!/usr/bin/env bash
# The robustness map (issue 14 item 7, docs/robustness.md): every solver on a cloth, a rope and
# a tet cantilever, over Young's modulus 1e2 .. 1e10 Pa and frame time steps 1/24 .. 1/2000 s,
# each run for a quarter of a second of simulated time (at least 6 frames) at one step per
# frame and `ITERATIONS` iterations. A run must exit 0 with finite, bounded frames, or exit 1
# with a message naming the frame and the particle; a refusal (exit 2) is a solver that does
# not take the scene. Anything else (a crash, a hang past `TIMEOUT` seconds, NaN in a frame) is
# a failure of the map, and the script exits 1.
#   scripts/robustness.sh [OUTDIR] [TAUT]      writes OUTDIR/robustness.csv and OUTDIR/robustness.md
# Environment: ITERATIONS (default 20), TIMEOUT (default 600), DURATION (simulated seconds, default
# 0.25), YOUNG, DTS, SOLVERS, OBJECTS
# (space-separated lists) to run a part of the grid.
set -u
out=${1:-out/robustness}
taut=${2:-build/taut}
iterations=${ITERATIONS:-20}
timeout_s=${TIMEOUT:-600}
duration=${DURATION:-0.25}  # simulated seconds per run (at least 6 frames)
young_list=${YOUNG:-"1e2 1e4 1e6 1e8 1e10"}
dt_list=${DTS:-"24 120 500 2000"}  # frames per second
solver_list=${SOLVERS:-"pbd xpbd newton fast-projection stable-constrained projective quasi-newton vbd"}
object_list=${OBJECTS:-"cloth rope tets"}
mkdir -p "$out/scenes" "$out/runs"
csv="$out/robustness.csv"
echo "object,young,fps,solver,frames,exit,verdict,max_extent,wall_s,message" > "$csv"

# The three bodies, 1 m across, held at one end or two corners, under gravity.
scene() {  # object young fps frames
  local object=$1 young=$2 fps=$3 frames=$4 body
  case $object in
    cloth) body='{"name": "cloth", "type": "cloth", "size": [1, 1], "resolution": [12, 12], "center": [0, 1, 0],
             "material": {"young": '"$young"', "thickness": 0.001, "density": 0.2},
             "pin": {"indices": [0, 11]}}' ;;
    rope) body='{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [1, 1, 0], "segments": 12,
            "material": {"young": '"$young"', "radius": 0.005, "density": 0.2}, "pin": {"indices": [0]}}' ;;
    tets) body='{"name": "beam", "type": "box", "size": [1, 0.1, 0.1], "cells": [8, 1, 1], "center": [0.5, 1, 0],
            "material": {"model": "corotated", "young": '"$young"', "poisson": 0.3, "density": 1000},
            "pin": {"box_min": [-0.001, 0.9, -0.1], "box_max": [0.001, 1.1, 0.1]}}' ;;
  esac
  cat <<EOF
{"name": "$object", "dt": $(python3 -c "print(repr(1/$fps))"), "frames": $frames, "gravity": [0, -9.81, 0], "damping": 0,
 "objects": [$body]}
EOF
}

failures=0
for object in $object_list; do
  for young in $young_list; do
    for fps in $dt_list; do
      frames=$(python3 -c "print(max(6, round($fps * $duration)))")
      file="$out/scenes/${object}_${young}_${fps}.json"
      scene "$object" "$young" "$fps" "$frames" > "$file"
      for solver in $solver_list; do
        name="${object}_${young}_${fps}_${solver}"
        dir="$out/runs/$name"
        rm -rf "$dir"
        start=$(date +%s%N)
        # One thread (the map is about the methods; a loaded machine's OpenMP barriers are not);
        # pc2: every frame in one float32 file, NaN kept.
        timeout "$timeout_s" "$taut" run "$file" --solver "$solver" --iterations "$iterations" --substeps 1 \
          --threads 1 --format pc2 --quiet --out "$dir" > /dev/null 2> "$dir.err"
        code=$?
        wall_ms=$(( ($(date +%s%N) - start) / 1000000 ))
        wall="$((wall_ms / 1000)).$(printf '%03d' $((wall_ms % 1000)))"
        message=$(head -n 1 "$dir.err" | tr ',"' ';'"'" | cut -c1-200)
        # Verdict: ok (exit 0, every frame finite and within 100 m of the start), unbounded
        # (finite but flown away), failed (exit 1 naming the frame and the particle), refused
        # (exit 2), and the map's own failures: hang, crash, nan, bad-failure (exit 1 without the frame).
        read -r verdict extent < <(python3 - "$dir" "$code" "$message" <<'PY'
import glob, math, struct, sys
d, code, message = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def frame_extent():
    # POINTCACHE2: 12-byte signature, int version, int points, float start, float rate,
    # int samples, then float32 x y z per point per sample (docs/formats.md).
    worst = 0.0
    for f in glob.glob(d + "/*.pc2"):
        data = open(f, "rb").read()
        points, samples = struct.unpack_from("<i", data, 16)[0], struct.unpack_from("<i", data, 28)[0]
        values = struct.unpack_from(f"<{3 * points * samples}f", data, 32)
        if not all(math.isfinite(v) for v in values):
            return float("nan")
        worst = max([worst] + [abs(v) for v in values])
    return worst
if code == 124:
    print("hang", "-"); sys.exit()
if code == 2:
    print("refused", "-"); sys.exit()
extent = frame_extent()
if math.isnan(extent):
    print("nan", "nan"); sys.exit()
if code == 0:
    print("ok" if extent < 100 else "unbounded", f"{extent:.3g}"); sys.exit()
if code == 1:
    named = "frame" in message and "particle" in message
    print("failed" if named else "bad-failure", f"{extent:.3g}"); sys.exit()
print("crash", f"{extent:.3g}")
PY
)
        case $verdict in hang | nan | crash | bad-failure) failures=$((failures + 1)) ;; esac
        echo "$object,$young,$fps,$solver,$frames,$code,$verdict,$extent,$wall,\"$message\"" >> "$csv"
        rm -rf "$dir"  # frames are checked; keep only the table
      done
    done
  done
done

# The table: one block per object, a row per solver, a column per Young's modulus, in each cell
# the verdicts at the frame steps in the order of DTS.
python3 - "$csv" "$iterations" > "$out/robustness.md" <<'PY'
import csv, sys, collections
rows = list(csv.DictReader(open(sys.argv[1])))
mark = {"ok": "ok", "unbounded": "**U**", "failed": "F", "refused": "-", "hang": "**HANG**", "nan": "**NaN**",
        "crash": "**CRASH**", "bad-failure": "**F?**"}
objects = list(dict.fromkeys(r["object"] for r in rows))
youngs = list(dict.fromkeys(r["young"] for r in rows))
fpss = list(dict.fromkeys(r["fps"] for r in rows))
solvers = list(dict.fromkeys(r["solver"] for r in rows))
cell = {(r["object"], r["young"], r["fps"], r["solver"]): r for r in rows}
steps = ", ".join(f"1/{f}" for f in fpss)
print(f"{sys.argv[2]} iterations per step, one step per frame; each cell: the frame steps {steps} s.")
print("ok: finite and bounded; U: finite but beyond 100 m; F: exit 1 naming the frame and")
print("particle; -: refused (exit 2); HANG: past the time limit.\n")
for o in objects:
    print(f"### {o}\n")
    print("| solver | " + " | ".join(f"Y = {y} Pa" for y in youngs) + " |")
    print("|---" * (len(youngs) + 1) + "|")
    for s in solvers:
        cells = [" ".join(mark.get(cell[(o, y, f, s)]["verdict"], "?") if (o, y, f, s) in cell else "." for f in fpss)
                 for y in youngs]
        print(f"| `{s}` | " + " | ".join(cells) + " |")
    print()
count = collections.Counter(r["verdict"] for r in rows)
print("Totals: " + ", ".join(f"{k} {v}" for k, v in sorted(count.items())) + ".")
PY
cat "$out/robustness.md"
echo "robustness: $(($(wc -l < "$csv") - 1)) runs, $failures failure(s) of the map; table: $out/robustness.md" >&2
[ "$failures" -eq 0 ]
