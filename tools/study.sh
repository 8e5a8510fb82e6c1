#!/usr/bin/env bash
# Study (not a test): aggregate shapes x random realizations, then crack measures against
# sphericity (PNG + CSV). Each run is one pdshrink scene; results go to $OUT/<shape>_<seed>/.
#
#   tools/study.sh [options_file] [extra pdshrink options...]
# Environment: SHAPES (default: the five shapes), SEEDS (default "1 2 3 4 5"), NP (2),
#   OUT (results/study), BUILD_DIR (build).
# Example, the paper's study (hours on 2 cores):   tools/study.sh inputs/paper_sphere.opts
# Example, a coarse quick look (minutes):          tools/study.sh inputs/default.opts
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in
  -h|-help|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  -*) echo "study.sh: error: the first argument is the scene file, got option '$1' (study.sh -h for usage)" >&2; exit 1 ;;
esac
SCENE="${1:-$ROOT/inputs/default.opts}"
[ -r "$SCENE" ] || { echo "study.sh: error: scene file '$SCENE' cannot be read" >&2; exit 1; }
shift || true
SHAPES="${SHAPES:-sphere cube octahedron dodecahedron icosahedron}"
SEEDS="${SEEDS:-1 2 3 4 5}"
NP="${NP:-2}"
OUT="${OUT:-$ROOT/results/study}"
BIN="${BUILD_DIR:-$ROOT/build}/pdshrink"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mkdir -p "$OUT"
for shape in $SHAPES; do
  for seed in $SEEDS; do
    dir="$OUT/${shape}_${seed}"
    if [ -f "$dir/pdshrink_cracks.csv" ] && [ "$(wc -l < "$dir/pdshrink_cracks.csv")" -gt 1 ] && [ -f "$dir/done" ]; then
      echo "study: $shape seed $seed done already"; continue
    fi
    echo "study: $shape seed $seed"
    mpirun --oversubscribe -n "$NP" "$BIN" -options_file "$SCENE" -meso_shape "$shape" -meso_seed "$seed" -out_dir "$dir" "$@" > "$dir.log" 2>&1
    touch "$dir/done"
  done
done
/usr/bin/python3 "$ROOT/tools/plot_study.py" "$OUT"
