#!/usr/bin/env bash
# Checkpoints change nothing: the default scene (inputs/default.opts, 2 ranks) with a checkpoint
# every 0.5 s of wall time (so at machine-dependent points) and with none gives the same crack
# CSV, every digit, and bitwise the same final fields; so does progress printing after every
# coupling interval. (Before, writing a checkpoint reset the flow's preconditioner: 191.60 mm /
# 31,685 pairs at 300 s against 192.25 mm / 31,758 without checkpoints.)
#   checkpoint_interval.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
"$MPIEXEC" -n 2 "$PDSHRINK" -options_file "$SRC/inputs/default.opts" -time_checkpoint_interval 0 -time_progress_interval 5 -out_dir "$WORK/none" > "$WORK/none.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" -options_file "$SRC/inputs/default.opts" -time_checkpoint_interval 0.5 -time_progress_interval 0 -out_dir "$WORK/often" > "$WORK/often.log" 2>&1
diff "$WORK/none/pdshrink_cracks.csv" "$WORK/often/pdshrink_cracks.csv"
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/none/pdshrink.h5" "$WORK/often/pdshrink.h5" --bitwise
echo "checkpoints every 0.5 s: the same CSV and fields as none"
