#!/usr/bin/env bash
# Builds taut with clang++ (Release, its own build directory) and runs the whole test suite
# there, so code that only GCC accepts, or that only GCC's optimiser gets right, shows up.
#   scripts/test-clang.sh [BUILD_DIR [CMAKE_ARGS...]]
#   scripts/test-clang.sh build-clang-portable -DTAUT_PORTABLE_LANES=ON   # without <experimental/simd>
# BUILD_DIR defaults to build-clang and is configured only when it has no build.ninja. CXX_CLANG
# names the compiler (default clang++); JOBS the parallel jobs (default nproc). Needs clang and
# its OpenMP runtime (Debian: apt install clang libomp-dev).
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build-clang}
[ $# -gt 0 ] && shift
cxx=${CXX_CLANG:-clang++}
jobs=${JOBS:-$(nproc 2>/dev/null || echo 2)}
if ! command -v "$cxx" >/dev/null; then
  echo "test-clang.sh: $cxx not found (Debian: apt install clang libomp-dev)" >&2
  exit 2
fi
if [ ! -f "$dir/build.ninja" ]; then
  CXX=$cxx cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
fi
cmake --build "$dir" -j "$jobs"
ctest --test-dir "$dir" --output-on-failure -j "$jobs"
