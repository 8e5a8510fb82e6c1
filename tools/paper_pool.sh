#!/usr/bin/env bash
# Benchmark helper (not a test): runs of the paper files at dx 0.3 to their last output time on 1 rank
# each, two at a time, into OUT/<name>/ (pdshrink.log, the crack CSV, wall: seconds; 'done' once
# finished, so a second call skips it).
#   tools/paper_pool.sh OUT BIN "name|shape|seed|extra options"...
# Used by results/ref_dx03_s31 and results/seed2_dx03_s31 (their READMEs give the job lists).
set -uo pipefail
die() { echo "paper_pool: error: $*" >&2; exit 1; }
[[ $# -ge 3 ]] || die "usage: tools/paper_pool.sh OUT BIN \"name|shape|seed|extra options\"..."
OUT=$1 BIN=$2
shift 2
[[ -x "$BIN" ]] || die "no pdshrink binary at '$BIN'"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
for j in "$@"; do
  IFS='|' read -r name s seed _ <<< "$j"
  [[ -n "$name" && -f "$ROOT/inputs/paper_$s.opts" && "$seed" =~ ^[0-9]+$ ]] || die "bad job '$j' (name|shape|seed|extra; shape one of sphere, icosahedron, dodecahedron, octahedron, cube)"
done
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
mkdir -p "$OUT"
PY=/usr/bin/python3
# shellcheck source=tools/add_wall.sh
source "$ROOT/tools/add_wall.sh"
export OUT BIN ROOT PY
export -f add_wall
one() {
  local name s seed extra d t0 rc=0
  IFS='|' read -r name s seed extra <<< "$1"
  d=$OUT/$name
  [[ -f $d/done ]] && { echo "paper_pool: $name: done already"; return 0; }
  mkdir -p "$d"
  t0=$(date +%s.%N)
  # shellcheck disable=SC2086
  mpirun -n 1 "$BIN" -options_file "$ROOT/inputs/paper_$s.opts" -geom_dx 0.3 -meso_seed "$seed" -out_dir "$d" -time_checkpoint_interval 0 $extra > "$d/pdshrink.log" 2>&1 || rc=$?
  rm -f "$d/wall"
  add_wall "$d/wall" "$t0"
  if ((rc)); then echo "paper_pool: $name failed (exit $rc, log $d/pdshrink.log)" >&2; return 1; fi
  touch "$d/done"
  echo "paper_pool: $name: done ($(cat "$d/wall") s)"
}
export -f one
printf '%s\n' "$@" | xargs -P 2 -I{} bash -c 'one "$1"' _ {}
