#!/usr/bin/env bash
# No Eigen symbol is exported from what taut builds (CMakeLists.txt, "Hidden visibility"). An
# exported template instantiation interposes on a shared library's own copy of it: taut's
# 64-byte-aligned AVX instantiations ran inside libgmsh's JacobiSVD (docs/reliability.md,
# "Findings"). Arguments: the executables and modules to check.
set -euo pipefail
status=0
for f in "$@"; do
  if [ ! -f "$f" ]; then echo "exported symbols: $f does not exist"; status=1; continue; fi
  exported=$(nm -D --defined-only "$f" | c++filt | grep -c 'Eigen::' || true)
  if [ "$exported" != 0 ]; then
    echo "exported symbols: $f exports $exported Eigen symbols, e.g.:"
    nm -D --defined-only "$f" | c++filt | grep 'Eigen::' | sed -n 1,3p
    status=1
  else
    echo "exported symbols: $f: no Eigen symbol"
  fi
done
exit $status
