#!/usr/bin/env bash
# Edge coverage of the reader sources that one harness's kept inputs reach (docs/reliability.md,
# "Fuzzing"): replays fuzz/corpus/HARNESS and fuzz/regressions/HARNESS once with libFuzzer's
# -print_coverage=1 and sums, per source file of src/, the instrumented edges of the functions
# that ran (covered / total of those functions; exception-cleanup edges count, so 100 % is out of
# reach), then names the functions of that file that never ran (writers, for a reader harness).
#   fuzz/coverage.sh HARNESS [BUILD]
set -euo pipefail
cd "$(dirname "$0")/.."
h=${1:?usage: fuzz/coverage.sh HARNESS [BUILD]}
build=${2:-build-fuzz}
dirs=(fuzz/corpus/$h)
[ -d fuzz/regressions/$h ] && dirs+=(fuzz/regressions/$h)
"$build/fuzz/$h" -runs=0 -print_coverage=1 "${dirs[@]}" 2>&1 |
  awk '/^(COVERED|UNCOVERED)_FUNC:/ {
         file = $NF; sub(/:[0-9]+$/, "", file); if (file !~ /\/src\//) next
         sub(/.*\/src\//, "src/", file)
         name = $0; sub(/^.*edges: [0-9]+\/[0-9]+ /, "", name); gsub(/\(anonymous namespace\)::/, "", name)
         sub(/\(.*/, "", name); sub(/.*::/, "", name)
         if ($1 == "COVERED_FUNC:") { split($5, e, "/"); cov[file] += e[1]; tot[file] += e[2]; fc[file]++ }
         else if (index(never[file], " " name ",") == 0) never[file] = never[file] " " name ","
         seen[file] = 1
       }
       END { for (f in seen) if (fc[f] > 0)
               printf "%-28s %3d functions ran, edges %5d / %5d (%4.1f %%); never ran:%s\n", f, fc[f], cov[f], tot[f], 100 * cov[f] / tot[f], never[f] }' | sort
