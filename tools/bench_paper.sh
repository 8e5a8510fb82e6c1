#!/usr/bin/env bash
# Benchmark (not a test) of issue 14: the five paper scenes (inputs/paper_<shape>.opts) to their last
# output time, one after the other on NP ranks, then one table (OUT/bench_paper.md, made by
# tools/bench_paper_table.py): shape, wall time, operator applications (force sweeps plus Krylov
# products, the machine-independent count), peak memory in all and per lattice point, and the crack
# length, volume and mean width at each output time, with their deviation from a reference run
# of the same scene when -ref is given.
#
#   tools/bench_paper.sh [options] [-- extra pdshrink options]
#     -o DIR        results folder, a run per shape in DIR/<shape> (default results/bench_paper)
#     -shapes LIST  comma-separated shapes (default sphere,icosahedron,dodecahedron,octahedron,cube)
#     -np N         MPI ranks per run (default 2)
#     -ref DIR      reference runs DIR/<shape> (a folder made with -reference) for the deviations
#     -reference    make the issue's reference instead: the spec's ADR at -time_mech_dsp 2
#                   (adds -time_mech_dsp 2 -mech_adr_stiffness_damping 0 -time_mech_rtol_between 0 -mech_rtol 1e-6)
#     -bin PATH     the pdshrink binary (default build/pdshrink); -mpiexec CMD (default "mpirun")
#     -table-only   only write the table from the runs there are
#     -h            this text
# Resumable: a finished run (its log's last attempt closed with "Run:", not stopped by a signal) is not redone; an unfinished run
# continues from its checkpoint (written every 600 s of wall time, -time_restart), or starts again
# when it has none. The wall time of a continued run is the sum over its attempts.
# Example, the whole benchmark and its reference (about 2 + 4 hours on 2 ranks today):
#   tools/bench_paper.sh -o results/bench_paper_ref -reference
#   tools/bench_paper.sh -o results/bench_paper -ref results/bench_paper_ref
# A quick look at the machinery (a minute): tools/bench_paper.sh -o /tmp/bp -shapes sphere,cube -- -geom_dx 0.6 -time_outputs 60,300
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY=${PDSHRINK_PYTHON:-/usr/bin/python3}
die() { echo "bench_paper.sh: error: $*" >&2; exit 1; }
usage() { sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
# shellcheck source=tools/add_wall.sh
source "$ROOT/tools/add_wall.sh"
# shellcheck source=tools/bench_common.sh
source "$ROOT/tools/bench_common.sh"

OUT=results/bench_paper SHAPES=sphere,icosahedron,dodecahedron,octahedron,cube NP=2 REF="" REFERENCE=0
BIN="$ROOT/build/pdshrink" MPIEXEC="mpirun" DO_RUNS=1 EXTRA=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h | -help | --help) usage; exit 0 ;;
    -o) [[ $# -ge 2 ]] || die "-o needs a folder"; OUT=$2; shift 2 ;;
    -shapes) [[ $# -ge 2 ]] || die "-shapes needs a list"; SHAPES=$2; shift 2 ;;
    -np) [[ $# -ge 2 && $2 =~ ^[1-9][0-9]*$ ]] || die "-np needs a positive integer, got '${2:-}'"; NP=$2; shift 2 ;;
    -ref) [[ $# -ge 2 ]] || die "-ref needs a folder"; REF=$2; shift 2 ;;
    -reference) REFERENCE=1; shift ;;
    -bin) [[ $# -ge 2 ]] || die "-bin needs a path"; BIN=$2; shift 2 ;;
    -mpiexec) [[ $# -ge 2 ]] || die "-mpiexec needs a command"; MPIEXEC=$2; shift 2 ;;
    -table-only) DO_RUNS=0; shift ;;
    --) shift; EXTRA=("$@"); break ;;
    *) die "unknown option '$1' (tools/bench_paper.sh -h lists them)" ;;
  esac
done
IFS=, read -r -a SHAPE_LIST <<<"$SHAPES"
for s in "${SHAPE_LIST[@]}"; do
  [[ -f "$ROOT/inputs/paper_$s.opts" ]] || die "no scene file inputs/paper_$s.opts for shape '$s' (shapes: sphere, icosahedron, dodecahedron, octahedron, cube)"
done
[[ -z "$REF" || -d "$REF" ]] || die "-ref folder '$REF' does not exist"
[[ $DO_RUNS == 0 || -x "$BIN" ]] || die "no pdshrink binary at '$BIN' (build first: tools/setup.sh build)"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mkdir -p "$OUT"

run_one() { # shape
  local s=$1 dir="$OUT/$1"
  local log="$dir/pdshrink.log"
  # Finished: the last attempt closed with its "Run:" line and was not stopped by a signal.
  if run_finished "$log"; then
    echo "bench_paper: $s finished, not redone"
    return 0
  fi
  mkdir -p "$dir"
  local opts=(-options_file "$ROOT/inputs/paper_$s.opts" -out_dir "$dir" -time_checkpoint_interval 600)
  [[ $REFERENCE == 1 ]] && opts+=(-time_mech_dsp 2 "${SPEC_ADR_OPTS[@]}")
  opts+=("${EXTRA[@]}")
  if [[ -f "$dir/pdshrink_checkpoint.h5" ]]; then
    echo "bench_paper: $s continues from its checkpoint"
    opts+=(-time_restart "$dir/pdshrink_checkpoint.h5")
  else
    rm -f "$dir/wall_s"
  fi
  echo "bench_paper: $s on $NP ranks: $MPIEXEC -n $NP $BIN ${opts[*]}"
  echo "$MPIEXEC -n $NP $BIN ${opts[*]}" >"$dir/command"
  local t0 rc=0
  t0=$(date +%s.%N)
  $MPIEXEC -n "$NP" "$BIN" "${opts[@]}" >>"$log" 2>&1 || rc=$?
  add_wall "$dir/wall_s" "$t0"
  [[ $rc == 0 ]] || { echo "bench_paper: the $s run failed (exit $rc); its log: $log" >&2; return 1; }
}

if [[ $DO_RUNS == 1 ]]; then
  failed=0
  for s in "${SHAPE_LIST[@]}"; do run_one "$s" || failed=$((failed + 1)); done
  [[ $failed == 0 ]] || echo "bench_paper: $failed runs failed; the table has the others" >&2
fi
table=("$PY" "$ROOT/tools/bench_paper_table.py" -o "$OUT/bench_paper.md")
[[ -n "$REF" ]] && table+=(--ref "$REF")
"${table[@]}" "${SHAPE_LIST[@]/#/$OUT/}"
