#!/usr/bin/env bash
# run.sh OUT REPS "label|bin|extra" ... : the paper sphere to 120 s on 2 ranks, variants alternated REPS times
set -uo pipefail
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
ROOT="$(cd "$(dirname "$0")/../../.." && pwd)"
OUT=$1; REPS=$2; shift 2; mkdir -p $OUT
for k in $(seq 1 $REPS); do
  for v in "$@"; do
    IFS='|' read -r lab bin extra <<< "$v"
    d=$(mktemp -d)
    mpirun -n 2 $bin -options_file $ROOT/inputs/paper_sphere.opts -out_dir $d -time_outputs 120 -time_checkpoint_interval 0 -log_view $extra > $OUT/${lab}_$k.log 2>&1
    cp $d/pdshrink_cracks.csv $OUT/${lab}_$k.csv 2>/dev/null; cp $d/pdshrink.h5 $OUT/${lab}_$k.h5 2>/dev/null; rm -rf $d
  done
done
for f in $OUT/*_?.log; do
  awk -v f="$(basename "$f")" '/^MechForce /{n=$2; fo=$4} /^MechRelax /{r=$4} /^MechAdrPass /{p=$4} /^MechAdrReduce /{q=$4} /^MechGhost /{g=$4} /^Run:/{w=$2}
    END{printf "%-14s wall %7s s  sweeps %d  sweep %.2f ms  outside %.2f ms/it  pass %.2f  reduce %.2f  ghost %.2f\n", f, w, n, 1e3*fo/n, 1e3*(r-fo)/n, 1e3*p/n, 1e3*q/n, 1e3*g/n}' "$f"
done
