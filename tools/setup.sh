#!/usr/bin/env bash
# pdshrink set-up: install Debian's packages (idempotent), configure, build, then run or test.
#
#   tools/setup.sh run     install, build, run `mpirun -n 2 pdshrink` on the built-in default scene
#   tools/setup.sh test    install (with the optional viewing set), build, run the test suite with ctest
#   tools/setup.sh build   install and build only
#   tools/setup.sh deps    install the Debian packages only
#
# Works as root and as a normal user with sudo. Environment: BUILD_DIR (default build),
# JOBS (default nproc), NP (ranks for `run`, default 2).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${BUILD_DIR:-$ROOT/build}"
JOBS="${JOBS:-$(nproc)}"
NP="${NP:-2}"
MODE="${1:-build}"

PACKAGES=(cmake make g++ pkg-config petsc-dev libopenmpi-dev openmpi-bin libhdf5-openmpi-dev
          libeigen3-dev libmetis-dev libgtest-dev python3 python3-numpy python3-h5py python3-matplotlib)
# Optional, installed for `test` (the ParaView reader test and the figure tools; without them
# the ParaView test is skipped with a message): ParaView's pvbatch, a virtual X server, SciPy.
VIEW_PACKAGES=(paraview python3-paraview xvfb python3-scipy)

deps() {
  local missing=() want=("${PACKAGES[@]}")
  [ "${WITH_VIEW:-0}" = 1 ] && want+=("${VIEW_PACKAGES[@]}")
  for p in "${want[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    echo "setup: all ${#want[@]} Debian packages present"
    return
  fi
  local SUDO="" required=() optional=()
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  for p in "${missing[@]}"; do
    if [[ " ${VIEW_PACKAGES[*]} " == *" $p "* ]]; then optional+=("$p"); else required+=("$p"); fi
  done
  echo "setup: installing ${missing[*]}"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q
  [ ${#required[@]} -eq 0 ] || $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${required[@]}"
  # The viewing set is optional: without it the ParaView test skips with a message.
  [ ${#optional[@]} -eq 0 ] || $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${optional[@]}" \
    || echo "setup: the optional viewing packages (${optional[*]}) could not be installed; the ParaView test will be skipped"
}

build() {
  cmake -S "$ROOT" -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DPDSHRINK_PYTHON=/usr/bin/python3
  cmake --build "$BUILD_DIR" -j "$JOBS"
}

# Open MPI refuses to run as root unless told; harmless for normal users.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_btl_vader_single_copy_mechanism=none

case "$MODE" in
  deps) deps ;;
  build) deps; build ;;
  run)
    deps; build
    cd "$ROOT"
    mpirun --oversubscribe -n "$NP" "$BUILD_DIR/pdshrink" "${@:2}"
    ;;
  test)
    WITH_VIEW=1 deps; build
    cd "$BUILD_DIR"
    ctest --output-on-failure -j "$JOBS" "${@:2}"
    ;;
  *) echo "usage: tools/setup.sh run|test|build|deps" >&2; exit 2 ;;
esac
