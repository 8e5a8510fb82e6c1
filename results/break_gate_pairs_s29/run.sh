#!/bin/bash
# run.sh LABEL [pdshrink options]: the icosahedron file's last equilibrium from the checkpoint at
# 16,151.6 s (CKPT, see README), 1 rank, with the monitor; BIN = the pdshrink to run, OUT = where.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
: "${BIN:=$ROOT/build/pdshrink}" "${CKPT:?the checkpoint ckpt_16151.h5}" "${OUT:=/tmp/last_equilibrium}"
lab=$1; shift
mkdir -p "$OUT/ico_$lab"
mpirun -n 1 "$BIN" -options_file "$ROOT/inputs/paper_icosahedron.opts" -out_dir "$OUT/ico_$lab" -time_checkpoint_interval 0 -time_restart "$CKPT" \
  -mech_monitor -mech_monitor_interval 100 -mech_converged_reason "$@" > "$OUT/ico_$lab/pdshrink.log" 2>&1
