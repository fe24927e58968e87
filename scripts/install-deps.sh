#!/usr/bin/env bash
# Installs the Debian packages taut's build and tests need. Idempotent: does nothing when all
# are present. Debian packages only, by name (see README "Dependencies" for why each is here).
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev          # linear algebra (small dense kernels, later sparse solves)
  nlohmann-json3-dev     # scene files and statistics JSON
  libcli11-dev           # command-line parsing
  libgtest-dev           # unit and physics tests
  libbenchmark-dev       # Google Benchmark programs under bench/
  libomp-dev             # OpenMP runtime for threaded schemes
  python3-vtk9           # VTK's own readers check the vtu/pvd/ply output (tests/io)
  blender                # Blender reads the pc2 point cache and the PLY in a test (tests/io)
)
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
