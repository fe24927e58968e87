#!/usr/bin/env bash
# Checkpoint, resume and signals through the command line (docs/reliability.md, "Checkpoint and
# resume", "Signals"; INTERFACE.md: --checkpoint-every, --resume, exit 130 / 143).
#
#   TAUT=build/taut SRC=. bash tests/cli/test_checkpoint.sh
#
# 1. Every solver and every scheme: N frames straight against a run of k frames with
#    --checkpoint-every, resumed to N. Every frame file (obj, and for one case ply, vtu, frames.pvd,
#    frames.pc2) is compared with cmp; stats.json is compared in full except its wall-clock
#    timings (frames[].wall_ms, total_wall_s, simulate_wall_s), which are dropped first.
# 2. A corrupt, truncated, other-version, other-scene or missing checkpoint and bad option
#    combinations: exit 2, one line naming the file or option, and the directory left untouched.
# 3. SIGINT and SIGTERM sent to a long run after its first frame file: exit 130 / 143, stats.json
#    valid with the frames done, no .tmp file, a checkpoint at the last frame written, and a
#    resume from it reaching the bits of an uninterrupted run. SIGKILL (no chance to checkpoint):
#    the resume from the last periodic checkpoint overwrites the later frames with the same bits.
#
# Each failed check prints "FAIL: ..."; the script exits 1 if any failed. Needs bash, coreutils
# and python3 (stdlib only).
set -u

TAUT=${TAUT:-}
if [ -z "$TAUT" ] || [ ! -x "$TAUT" ]; then
  echo "FAIL: TAUT='$TAUT' is not an executable (run as TAUT=<path to taut> bash $0)" >&2
  exit 1
fi
case $TAUT in /*) ;; *) TAUT=$(pwd)/$TAUT ;; esac
command -v python3 >/dev/null || { echo "FAIL: python3 is needed" >&2; exit 1; }

WORK=$(mktemp -d "${TMPDIR:-/tmp}/taut_checkpoint.XXXXXX")
BG=
trap '[ -n "$BG" ] && kill -KILL "$BG" 2>/dev/null; rm -rf "$WORK"' EXIT
cd "$WORK" || exit 1
LIMIT=60
FAILS=0
CHECKS=0

fail() { echo "FAIL: $*" >&2; FAILS=$((FAILS + 1)); }
pass() { CHECKS=$((CHECKS + 1)); }
show() { sed 's/^/    | /' "$1" | head -n 8 >&2; }

# taut ARGS: stdout/stderr to files, exit code in RC.
taut_run() {
  timeout -k 5 "$LIMIT" "$TAUT" "$@" >stdout 2>stderr
  RC=$?
}

# Exit status, then the whole stats JSON minus the wall-clock fields, as a canonical text
# (Python's float repr round-trips, and keeps -0.0 apart from 0.0).
stats_text() {
  python3 - "$1" <<'EOF'
import json, sys
j = json.load(open(sys.argv[1]))
for f in j.get("frames", []):
    f.pop("wall_ms", None)
    f.pop("collide_ms", None)  # a timing too
j.pop("total_wall_s", None)
j.pop("simulate_wall_s", None)
print(json.dumps(j, sort_keys=True))
EOF
}

# same_run NAME A B N EXTS...: frames 0..N of every extension and the stats agree bit for bit.
same_run() {
  local name=$1 a=$2 b=$3 n=$4
  shift 4
  local ok=1 f ext file
  for ((f = 0; f <= n; f++)); do
    for ext in "$@"; do
      file=$(printf 'frame_%04d.%s' "$f" "$ext")
      [ "$ext" = pc2 ] || [ "$ext" = pvd ] && file=frames.$ext
      if [ ! -f "$a/$file" ] || ! cmp -s "$a/$file" "$b/$file"; then
        fail "[$name] $file differs between the uninterrupted and the resumed run"; ok=0; break 2
      fi
    done
  done
  if [ "$(stats_text "$a.stats.json")" != "$(stats_text "$b.stats.json")" ]; then
    fail "[$name] stats.json differs (wall-clock fields excluded)"
    diff <(stats_text "$a.stats.json" | tr ',' '\n') <(stats_text "$b.stats.json" | tr ',' '\n') | head -n 6 >&2
    ok=0
  fi
  [ "$ok" = 1 ] && pass
}

# --- scenes ---------------------------------------------------------------------------------
# A pinned cloth whose hard pin moves (kinematic targets in the controls) and a compliant pin:
# every element a cloth solver takes.
cat >cloth.json <<'EOF'
{"name": "cloth", "dt": 0.02, "frames": 6,
 "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [6, 6],
   "center": [0, 1, 0], "normal": [0, 0, 1],
   "material": {"density": 0.2, "young": 1e5, "thickness": 0.001},
   "pin": [{"box_min": [-1, 1.19, -1], "box_max": [1, 1.21, 1],
            "motion": [{"time": 0}, {"time": 1, "translate": [0.3, 0, 0]}]},
           {"indices": [0], "compliance": 1e-4, "offset": [0, 0.01, 0]}]}]}
EOF
# A box of tetrahedra hanging from its top (energies only: projective, quasi-newton).
cat >solid.json <<'EOF'
{"name": "solid", "dt": 0.02, "frames": 6,
 "objects": [{"name": "box", "type": "box", "size": [0.1, 0.3, 0.1], "cells": [1, 3, 1], "center": [0, 1, 0],
   "material": {"model": "corotated", "density": 1000, "young": 1e5, "poisson": 0.3},
   "pin": {"box_min": [-1, 1.14, -1], "box_max": [1, 1.16, 1]}}]}
EOF
# A rope of hard constraints (fast projection).
cat >rope.json <<'EOF'
{"name": "rope", "dt": 0.02, "frames": 6,
 "objects": [{"name": "rope", "type": "rope", "start": [0, 1, 0], "end": [0.5, 1, 0], "segments": 6,
   "material": {"density": 0.1}, "pin": {"indices": [0]}}]}
EOF
# A cloth falling on a plane with friction (the contacts of XPBD/PBD).
cat >contact.json <<'EOF'
{"name": "contact", "dt": 0.02, "frames": 6,
 "objects": [{"name": "cloth", "type": "cloth", "size": [0.4, 0.4], "resolution": [5, 5],
   "center": [0, 0.02, 0], "normal": [0, 1, 0], "material": {"density": 0.2, "young": 1e5, "thickness": 0.001}}],
 "colliders": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "friction": 0.4, "margin": 0.005}]}
EOF

# --- 1. every solver and scheme: N = 6 straight against 3 + resume -----------------------------
N=6
K=3
CASE=0
resume_case() {  # NAME SCENE FORMATS OPTIONS...
  local name=$1 scene=$2 formats=$3
  shift 3
  CASE=$((CASE + 1))
  local a=straight$CASE b=resumed$CASE
  taut_run run "$scene" --frames $N --threads 2 --quiet --format "$formats" --out $a --stats $a.stats.json "$@"
  if [ "$RC" -ne 0 ]; then fail "[$name] the uninterrupted run exited $RC"; show stderr; return; fi
  taut_run run "$scene" --frames $K --checkpoint-every 2 --threads 2 --quiet --format "$formats" --out $b \
    --stats $b.part.json "$@"
  if [ "$RC" -ne 0 ]; then fail "[$name] the first part exited $RC"; show stderr; return; fi
  [ -f $b/checkpoint.taut ] || { fail "[$name] no $b/checkpoint.taut after --checkpoint-every"; return; }
  [ -f "$b/$(printf 'frame_%04d.obj' $((K + 1)))" ] && fail "[$name] the first part wrote past frame $K"
  taut_run run "$scene" --frames $N --threads 2 --quiet --format "$formats" --resume $b --stats $b.stats.json "$@"
  if [ "$RC" -ne 0 ]; then fail "[$name] the resume exited $RC"; show stderr; return; fi
  local exts
  IFS=, read -ra exts <<<"$formats"
  [[ ",$formats," == *,vtu,* ]] && exts+=(pvd)
  same_run "$name" $a $b $N "${exts[@]}"
  # The run moved (identical files of a body at rest would prove nothing).
  cmp -s $a/frame_0000.obj $a/frame_0006.obj && fail "[$name] frame 6 equals frame 0: nothing moved"
}

for scheme in gauss-seidel colored-gauss-seidel symmetric-gauss-seidel colored-symmetric-gauss-seidel jacobi; do
  resume_case "pbd $scheme" cloth.json obj --solver pbd --scheme $scheme --iterations 8
  resume_case "xpbd $scheme" cloth.json obj --solver xpbd --scheme $scheme --iterations 8
done
resume_case "xpbd chebyshev auto (solver memory)" cloth.json obj --solver xpbd --iterations 30 --set 'solver.chebyshev="auto"'
resume_case "xpbd primal correction" cloth.json obj --solver xpbd --scheme jacobi --set solver.primal_correction=true
resume_case "xpbd tets, every format" solid.json obj,ply,vtu,pc2 --solver xpbd --substeps 2 --set 'objects.0.material.model="neo-hookean"'
resume_case "xpbd contacts" contact.json obj --solver xpbd --iterations 10
resume_case "pbd contacts" contact.json obj --solver pbd --iterations 10
# Adaptive substeps: each step's count from its state (the cloth falls onto the plane, within
# reach), each frame's "substeps" in the stats kept by the checkpoint.
resume_case "xpbd adaptive substeps" contact.json obj --solver xpbd --iterations 10 --max-substeps 16 \
  --set solver.substep_motion=0.001
resume_case "newton" cloth.json obj --solver newton --iterations 30
resume_case "vbd" cloth.json obj --solver vbd --iterations 10
resume_case "vbd adaptive (solver memory)" cloth.json obj --solver vbd --iterations 10 --set 'solver.initial_guess="adaptive"'
resume_case "projective" solid.json obj --solver projective --iterations 10
resume_case "quasi-newton" solid.json obj --solver quasi-newton --iterations 10
resume_case "stable-constrained" cloth.json obj --solver stable-constrained --iterations 20
resume_case "fast-projection" rope.json obj --solver fast-projection --iterations 20

# A finished run extended later: resume at the last frame's checkpoint with more --frames.
taut_run run cloth.json --frames 4 --checkpoint-every 100 --threads 2 --quiet --out ext
taut_run run cloth.json --frames $N --threads 2 --quiet --resume ext --stats ext.stats.json
if [ "$RC" -ne 0 ]; then fail "[extend] resume exited $RC"; show stderr
else
  taut_run run cloth.json --frames $N --threads 2 --quiet --out ext_ref --stats ext_ref.stats.json
  same_run "extend a finished run" ext_ref ext $N obj
fi

# --- 2. bad checkpoints and options: exit 2, one line, nothing touched ----------------------
# The help states the options and the exit codes.
taut_run run --help
for w in --checkpoint-every --resume "130 (SIGINT)" "143 (SIGTERM)"; do
  grep -qF -- "$w" stdout || fail "[run --help] does not mention '$w'"
done
pass

taut_run run cloth.json --frames 3 --checkpoint-every 3 --quiet --out good
[ "$RC" -eq 0 ] || { fail "could not write a checkpoint to corrupt (exit $RC)"; show stderr; }
SIZE=$(stat -c %s good/checkpoint.taut)

# expect_refused NAME SUBSTRING PREP -- taut args: PREP (shell) edits a copy bad/ of good/ first.
expect_refused() {
  local name=$1 expect=$2 prep=$3
  shift 4
  rm -rf bad && cp -r good bad
  (eval "$prep")
  local before
  before=$(cd bad && find . -type f | sort | xargs md5sum)
  taut_run "$@"
  local ok=1 lines
  if [ "$RC" -ne 2 ]; then fail "[$name] exit $RC, expected 2 (taut $*)"; show stderr; ok=0; fi
  lines=$(awk 'END { print NR }' stderr)
  if [ "$lines" -ne 1 ] || ! grep -qE '^taut: error: .+: .+' stderr; then
    fail "[$name] stderr is not one 'taut: error: <where>: <what>' line"; show stderr; ok=0
  fi
  if ! grep -qF -- "$expect" stderr; then fail "[$name] message lacks '$expect'"; show stderr; ok=0; fi
  if [ -d bad ] && [ "$(cd bad && find . -type f | sort | xargs md5sum)" != "$before" ]; then
    fail "[$name] the directory was changed"; ok=0
  fi
  [ -e stats.json ] && { fail "[$name] a stats file was written"; rm -f stats.json; ok=0; }
  [ "$ok" = 1 ] && pass
}
CK=bad/checkpoint.taut
flip() {  # flip OFFSET: invert one byte of the checkpoint in place
  python3 -c "import sys; p='$CK'; b=bytearray(open(p,'rb').read()); b[$1]^=0xff; open(p,'wb').write(b)"
}
R=(run cloth.json --frames $N --quiet --stats stats.json --resume bad)
expect_refused "corrupt payload byte" "bad/checkpoint.taut: corrupt: checksum" "flip $((SIZE / 2))" -- "${R[@]}"
expect_refused "corrupt last byte" "corrupt: checksum" "flip $((SIZE - 1))" -- "${R[@]}"
expect_refused "truncated" "bad/checkpoint.taut: truncated" "truncate -s $((SIZE - 100)) $CK" -- "${R[@]}"
expect_refused "truncated header" "truncated" "truncate -s 11 $CK" -- "${R[@]}"
expect_refused "empty file" "truncated" ": >$CK" -- "${R[@]}"
expect_refused "not a checkpoint" "not a taut checkpoint" "cp cloth.json $CK" -- "${R[@]}"
expect_refused "other version" "checkpoint format version 7, this taut reads version 6" \
  "python3 -c \"p='$CK'; b=bytearray(open(p,'rb').read()); b[8]=7; open(p,'wb').write(b)\"" -- "${R[@]}"
expect_refused "other scene (--set)" "written for another scene" : -- "${R[@]}" --set objects.0.material.young=2e5
expect_refused "other scene (--solver)" "written for another scene" : -- "${R[@]}" --solver pbd
expect_refused "other scene (--dt)" "written for another scene" : -- "${R[@]}" --dt 0.01
expect_refused "other scene (file)" "written for another scene" : -- run solid.json --frames $N --quiet --stats stats.json --resume bad
expect_refused "no checkpoint in DIR" "bad/checkpoint.taut: no checkpoint here" "rm $CK" -- "${R[@]}"
expect_refused "missing DIR" "--resume: Directory does not exist: nosuch" : -- run cloth.json --quiet --stats stats.json --resume nosuch
expect_refused "frames before the checkpoint" "cloth.json:frames: is 2, but the checkpoint" : -- run cloth.json --frames 2 --quiet --stats stats.json --resume bad
expect_refused "--out differs from --resume" "--out other: differs from --resume bad" : -- "${R[@]}" --out other
expect_refused "--render with --resume" "--render: cannot be combined with --resume" : -- "${R[@]}" --render
expect_refused "--checkpoint-every 0" "--checkpoint-every: must be >= 1" : -- run cloth.json --quiet --stats stats.json --out bad --checkpoint-every 0
expect_refused "pc2 never written" "frames.pc2: cannot resume the point cache" : -- "${R[@]}" --format obj,pc2
expect_refused "vtu never written" "frame_0000.vtu: missing: cannot resume the VTK series" : -- "${R[@]}" --format vtu
[ -e other ] && fail "[--out differs] created the directory 'other'"

# --- 3. signals -----------------------------------------------------------------------------
# A long run (frames far beyond the test) stopped after its first frame file appears.
cat >long.json <<'EOF'
{"name": "long", "dt": 0.01, "frames": 100000,
 "solver": {"name": "xpbd", "iterations": 20},
 "objects": [{"name": "cloth", "type": "cloth", "size": [1, 1], "resolution": [24, 24],
   "center": [0, 1, 0], "normal": [0, 0, 1],
   "material": {"density": 0.2, "young": 1e5, "thickness": 0.001},
   "pin": {"box_min": [-1, 1.49, -1], "box_max": [1, 1.51, 1]}}]}
EOF
PARTICLES=576

# Starts taut in the background and waits for frame 1. A non-interactive shell starts background
# jobs with SIGINT ignored (and a test runner may pass it on ignored), which taut respects; so
# taut is started through python3, which sets SIGINT to SIGINT_MODE (default, or ignore) first.
SIGINT_MODE=SIG_DFL
start_long() {  # DIR EXTRA-ARGS...
  local dir=$1
  shift
  python3 -c "import os, signal, sys; signal.signal(signal.SIGINT, signal.$SIGINT_MODE); os.execv(sys.argv[1], sys.argv[1:])" \
    "$TAUT" run long.json --threads 2 --quiet --out "$dir" --stats "$dir.stats.json" "$@" >bg.stdout 2>bg.stderr &
  BG=$!
  local t=0
  while [ ! -e "$dir/frame_0001.obj" ] && [ $t -lt 600 ]; do sleep 0.05; t=$((t + 1)); done
  [ -e "$dir/frame_0001.obj" ] || fail "[$dir] no frame_0001.obj within 30 s"
}
wait_long() {  # waits for the background taut (at most LIMIT s) -> RC
  local t=0
  while kill -0 "$BG" 2>/dev/null && [ $t -lt $((LIMIT * 20)) ]; do sleep 0.05; t=$((t + 1)); done
  if kill -0 "$BG" 2>/dev/null; then fail "taut did not stop within ${LIMIT}s of the signal"; kill -KILL "$BG"; fi
  wait "$BG"
  RC=$?
  BG=
}

# signal_case SIGNAL EXIT CHECKPOINT(0/1)
signal_case() {
  local sig=$1 want=$2 ck=$3 dir=sig_$1_$3
  if [ "$ck" = 1 ]; then start_long $dir --checkpoint-every 1000; else start_long $dir; fi
  kill -"$sig" "$BG"
  wait_long
  local name="SIG$sig, checkpoint $ck"
  [ "$RC" -eq "$want" ] || { fail "[$name] exit $RC, expected $want"; show bg.stderr; }
  grep -q "stopped by SIG$sig after frame" bg.stderr || { fail "[$name] no 'stopped by' line"; show bg.stderr; }
  # stats.json: valid JSON, the frames done (1..D, D = the last frame file), stopped_by.
  local done
  done=$(python3 - "$dir" "$dir.stats.json" $PARTICLES "SIG$sig" <<'EOF'
import json, os, re, sys
d, stats, n, sig = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
errors = []
j = json.load(open(stats))
frames = [f["frame"] for f in j["frames"]]
files = sorted(int(m.group(1)) for m in (re.fullmatch(r"frame_(\d+)\.obj", x) for x in os.listdir(d)) if m)
if frames != list(range(1, len(frames) + 1)): errors.append("stats frames are not 1..D: %s" % frames[:5])
if files != list(range(0, len(frames) + 1)): errors.append("frame files %s.. do not match the %d stats frames" % (files[-3:], len(frames)))
if j.get("stopped_by") != sig: errors.append("stopped_by is %r" % j.get("stopped_by"))
tmp = [x for x in os.listdir(d) if x.endswith(".tmp")] + [x for x in os.listdir(".") if x.endswith(".tmp")]
if tmp: errors.append("temporary files left: %s" % tmp)
# The last frame was written whole: every particle's vertex line is there.
last = open(os.path.join(d, "frame_%04d.obj" % files[-1])).read().splitlines()
if sum(1 for l in last if l.startswith("v ")) != n: errors.append("the last frame file is not whole")
for e in errors: print("ERR " + e)
print(len(frames))
EOF
)
  if grep -q '^ERR' <<<"$done"; then fail "[$name] $(grep '^ERR' <<<"$done" | tr '\n' ';')"; return; fi
  if [ "$ck" = 0 ]; then
    [ -e $dir/checkpoint.taut ] && fail "[$name] a checkpoint was written without --checkpoint-every"
    pass
    return
  fi
  # The checkpoint is at the last frame done; resuming from it to D + 3 gives the bits of an
  # uninterrupted run of D + 3 frames.
  local m=$((done + 3))
  taut_run run long.json --frames $m --threads 2 --quiet --resume $dir --stats $dir.stats.json
  [ "$RC" -eq 0 ] || { fail "[$name] resume exited $RC"; show stderr; return; }
  taut_run run long.json --frames $m --threads 2 --quiet --out ref_$dir --stats ref_$dir.stats.json
  same_run "$name, resumed" ref_$dir $dir $m obj
}
signal_case INT 130 1
signal_case TERM 143 1
signal_case INT 130 0

# SIGINT ignored by the parent stays ignored (a background job of a script); SIGTERM still stops.
SIGINT_MODE=SIG_IGN start_long ignored
kill -INT "$BG"
sleep 1
if ! kill -0 "$BG" 2>/dev/null; then fail "[SIGINT ignored] taut stopped on a SIGINT its parent ignored"
else
  kill -TERM "$BG"
  wait_long
  if [ "$RC" -eq 143 ] && grep -q "stopped by SIGTERM" bg.stderr; then pass
  else fail "[SIGINT ignored] SIGTERM then gave exit $RC"; show bg.stderr; fi
fi

# SIGKILL: no handler runs. The resume starts from the last periodic checkpoint (frame 2j) and
# rewrites the frames after it; everything up to one frame past the last file is the same bits.
start_long kill --checkpoint-every 2
while [ ! -e kill/frame_0005.obj ]; do sleep 0.02; done
kill -KILL "$BG"
wait "$BG" 2>/dev/null
BG=
LAST=$(ls kill | sed -n 's/^frame_\([0-9]*\)\.obj$/\1/p' | sort -n | tail -n 1)
M=$((10#$LAST + 1))
taut_run run long.json --frames $M --threads 2 --quiet --resume kill --stats kill.stats.json
if [ "$RC" -ne 0 ]; then fail "[SIGKILL] resume exited $RC"; show stderr
else
  taut_run run long.json --frames $M --threads 2 --quiet --out ref_kill --stats ref_kill.stats.json
  same_run "SIGKILL, resumed from the last periodic checkpoint" ref_kill kill $M obj
fi

if [ "$FAILS" -gt 0 ]; then
  echo "test_checkpoint.sh: $FAILS check(s) failed, $CHECKS passed" >&2
  exit 1
fi
echo "test_checkpoint.sh: all $CHECKS checks passed"
