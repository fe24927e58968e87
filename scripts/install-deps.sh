#!/usr/bin/env bash
# Installs the Debian packages taut's build (and, with --test, its tests) need. Idempotent: does
# nothing when all are present. Debian packages only, by name (README "Dependencies" says why).
#   scripts/install-deps.sh          build and run (make run)
#   scripts/install-deps.sh --test   also what the test suite needs (make test)
set -euo pipefail
packages=(
  build-essential cmake ninja-build  # compiler (GCC, with its OpenMP runtime libgomp), build
  libeigen3-dev          # linear algebra (small dense kernels, later sparse solves)
  nlohmann-json3-dev     # scene files and statistics JSON
  libcli11-dev           # command-line parsing
  libgtest-dev           # unit and physics tests (built with the project)
  libbenchmark-dev       # Google Benchmark programs under bench/
  libgmsh-dev            # Gmsh C++ API: tetrahedralises closed surfaces (docs/meshes.md)
  gnuplot-nox            # taut compare draws its plots with gnuplot (docs/solvers.md)
  libbullet-dev          # taut bench --peer bullet: Bullet's soft body timed on the same cloth (optional at build)
  libembree-dev          # Embree 3 CPU ray casting: taut render, headless (docs/rendering.md)
  libpng-dev             # PNG frames of taut render
  ffmpeg                 # taut render --video: MP4 (libx264) and GIF; ffprobe checks them in tests
  pybind11-dev           # the Python module taut (python/, docs/python.md) is built with pybind11
  python3-dev            # ... against /usr/bin/python3's headers
  python3-numpy          # ... with state arrays as numpy views (CMake looks for numpy's headers)
  python3-distributed    # Dask distributed: taut sweep / taut.sweep run their runs as Dask tasks (docs/python.md)
  libglfw3-dev           # taut view: the window and its OpenGL 3.3 core context (docs/viewer.md)
  libgl-dev libegl-dev   # taut view: OpenGL headers and libGL (GLVND), which GLFW's context loads
  libimgui-dev           # taut view: Dear ImGui (libimgui.a) and the GLFW/OpenGL3 backend sources it ships
  libstb-dev             # taut view: stb_truetype / stb_rect_pack, which libimgui.a links against
)
if [ "${1:-}" = "--test" ]; then
  packages+=(
    python3              # the CLI contract test reads JSON and OBJ with the standard library
    python3-vtk9         # VTK's own readers check the vtu/pvd/ply output (tests/io)
    blender              # Blender reads the pc2 point cache and the PLY in a test (tests/io)
    python3-pytest       # runs tests/python, the Python module's tests (ctest: python)
    python3-matplotlib   # examples/python/energies.py plots with it (Agg, headless) in those tests
    xvfb xauth           # taut view's headless test runs it under xvfb-run (tests/viewer)
    libgl1-mesa-dri      # Mesa's llvmpipe: OpenGL 3.3 in software under Xvfb, no GPU needed
    clang-14             # make test-fuzz: the libFuzzer harnesses of fuzz/ build with clang++-14 only
    libclang-rt-14-dev   # ... libFuzzer, ASan and UBSan runtimes (libclang_rt.fuzzer/asan/ubsan)
    libomp-14-dev        # ... clang's OpenMP runtime, which taut::core links
  )
fi
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq || true
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
