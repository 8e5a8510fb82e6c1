#!/bin/bash
# A/B: the paper sphere to 3600 s with -mech_skip_empty_entries 1 and 0, alternated.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cd "$(dirname "$0")/../.."
# Each run prints its own wall time (its last progress line) and -log_view its phases.
for rep in 1 2; do
  for v in 1 0; do
    d=${OUT:-results/skip_empty_s32}/to3600_skip${v}_r$rep
    mkdir -p $d
    mpirun -n 2 ${BIN:-build/pdshrink} -options_file inputs/paper_sphere.opts -time_outputs 1800,3600 -out_dir $d -time_checkpoint_interval 0 -mech_skip_empty_entries $v -log_view :$d/log_view.txt > $d/pdshrink.log 2>&1
  done
done
