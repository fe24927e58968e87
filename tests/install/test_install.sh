#!/usr/bin/env bash
# taut as an installed package: install BUILD into a prefix, move the prefix elsewhere (nothing
# absolute may be recorded in it), then build and run examples/consumer (taut::core alone).
set -euo pipefail
: "${BUILD:?}" "${SRC:?}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$BUILD" --prefix "$tmp/first" >/dev/null
mv "$tmp/first" "$tmp/moved"
if grep -rqs "$tmp/first" "$tmp/moved/lib/cmake"; then
  echo "FAIL: the installed package records its install path"; exit 1
fi
if grep -rqsE "/usr/lib/[^ ;\"]*gmsh" "$tmp/moved/lib/cmake"; then
  echo "FAIL: the installed package records Gmsh's absolute path"; exit 1
fi
cmake -S "$SRC/examples/consumer" -B "$tmp/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  ${CXX:+-DCMAKE_CXX_COMPILER=$CXX} -DCMAKE_PREFIX_PATH="$tmp/moved" >"$tmp/configure.log" 2>&1 ||
  { cat "$tmp/configure.log"; echo "FAIL: configuring the consumer"; exit 1; }
cmake --build "$tmp/consumer" >"$tmp/build.log" 2>&1 || { cat "$tmp/build.log"; echo "FAIL: building the consumer"; exit 1; }
# It links taut::core alone: no Embree, libpng or Gmsh in its link line.
if grep -E "^ *LINK_LIBRARIES = .*(embree|png|gmsh)" "$tmp/consumer/build.ninja" >/dev/null; then
  echo "FAIL: the consumer of taut::core links a tool dependency"; exit 1
fi
if grep -E -- "^ *FLAGS = .*-march" "$tmp/consumer/build.ninja" >/dev/null; then
  echo "FAIL: the consumer inherited -march"; exit 1
fi
"$tmp/consumer/taut_consumer" || { echo "FAIL: the consumer's rope"; exit 1; }
# The Python module, when built, is installed too and imports from the moved prefix.
if [ -n "${PYTHON_SITE:-}" ]; then
  PYTHONPATH="$tmp/moved/$PYTHON_SITE" "${PYTHON:-/usr/bin/python3}" -c '
import taut, sys
assert taut.__file__.startswith(sys.argv[1]), taut.__file__
model = taut.build_model("rope")
state = taut.initial_state(model)
taut.make_solver("rope", model).step(model, state)
assert state.frame == 1 and model.particle_count == 21' "$tmp/moved/" ||
    { echo "FAIL: the installed Python module (under $PYTHON_SITE)"; exit 1; }
  # taut sweep finds the installed module from bin/taut (bin/../$PYTHON_SITE), no PYTHONPATH.
  if "${PYTHON:-/usr/bin/python3}" -c "import distributed" 2>/dev/null; then
    env -u PYTHONPATH "$tmp/moved/bin/taut" sweep rope --param solver.iterations=2,3 --frames 2 --workers 1 \
      --quiet --out "$tmp/sweep" || { echo "FAIL: taut sweep from the moved prefix"; exit 1; }
    "${PYTHON:-/usr/bin/python3}" -c 'import csv, sys; r = list(csv.DictReader(open(sys.argv[1])))
assert [x["exit_status"] for x in r] == ["0", "0"] and [x["frames"] for x in r] == ["2", "2"], r' "$tmp/sweep/sweep.csv" ||
      { echo "FAIL: the rows of the sweep from the moved prefix"; exit 1; }
  fi
fi
echo "install_consumer: 1 passed, 0 failed"
