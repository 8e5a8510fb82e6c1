#!/bin/bash
# The paper sphere to 18,000 s on 2 ranks, -mech_skip_empty_entries 1 then 0, one after the other.
# Usage: results/skip_empty_s32/run_whole.sh [BIN] (default build/pdshrink); OUT overrides the folder.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cd "$(dirname "$0")/../.."
BIN=${1:-build/pdshrink}
for v in 1 0; do
  d=${OUT:-results/skip_empty_s32}/whole_skip$v
  mkdir -p $d
  mpirun -n 2 $BIN -options_file inputs/paper_sphere.opts -out_dir $d -time_checkpoint_interval 0 -mech_skip_empty_entries $v -log_view :$d/log_view.txt > $d/pdshrink.log 2>&1
done
