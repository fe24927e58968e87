#!/bin/bash
# Substeps x iterations at a fixed budget of 20 sweeps per frame (Macklin et al. 2019, "Small
# steps in physics simulation"): the scene's mean edge strain and constraint residual at the last
# frame, and the wall time of the simulation, per split. Prints a markdown table.
#   scripts/substeps_table.sh [SCENE] [FRAMES] [TAUT]
set -eu
scene=${1:-hanging_cloth}
frames=${2:-60}
taut=${3:-build/taut}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
echo "| substeps × iterations | mean edge strain | constraint residual | simulate wall (ms) |"
echo "|---|---|---|---|"
for split in 1x20 2x10 4x5 5x4 10x2 20x1; do
  s=${split%x*}
  k=${split#*x}
  "$taut" run "$scene" --frames "$frames" --substeps "$s" --iterations "$k" --threads 1 --quiet \
    --format obj --out "$dir/$split" --stats "$dir/$split.json"
  python3 - "$dir/$split.json" "$s" "$k" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
f = d["frames"][-1]
print("| %s × %s | %.3g | %.3g | %.1f |" % (sys.argv[2], sys.argv[3], f["mean_edge_strain"], f["constraint_residual"],
                                         1e3 * d["simulate_wall_s"]))
PY
done
