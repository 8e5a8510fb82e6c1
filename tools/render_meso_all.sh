#!/usr/bin/env bash
# Generate the five paper meso-structures (-run_mode meso) and render each to docs/meso_<shape>.png.
#   tools/render_meso_all.sh [build-dir]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${1:-$ROOT/build}/pdshrink"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mkdir -p "$ROOT/docs"
for shape in sphere cube octahedron dodecahedron icosahedron; do
  out="$(mktemp -d)"
  mpirun -n 2 "$BIN" -run_mode meso -options_file "$ROOT/inputs/paper_$shape.opts" -out_dir "$out" | grep -E "particles|fraction|gaps"
  /usr/bin/python3 "$ROOT/tools/render_meso.py" "$out/pdshrink.h5" -o "$ROOT/docs/meso_$shape.png"
  rm -rf "$out"
done
