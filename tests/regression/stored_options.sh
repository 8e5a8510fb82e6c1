#!/usr/bin/env bash
# The output stores every resolved option with the value the run used (tests/regression/
# check_stored_options.py): the default scene given no option but -time_checkpoint_interval 0 and
# -out_dir (defaults, the whole -time_outputs list, the flow KSP), and a -run_mode lattice run
# given a few options (their values, lists in full), both on 2 ranks; -help names the options.
#   stored_options.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK"
"$PDSHRINK" -help > help.txt 2>&1 || { echo "FAIL: -help exited non-zero"; tail -5 help.txt; exit 1; }
"$MPIEXEC" -n 2 "$PDSHRINK" -time_checkpoint_interval 0 -out_dir "$WORK/default" > default.log 2>&1 \
  || { echo "FAIL: the default scene exited non-zero"; tail -5 default.log; exit 1; }
"$MPIEXEC" -n 2 "$PDSHRINK" -run_mode lattice -out_dir "$WORK/given" -out_prefix given -flow_rh 0.7 -mech_rtol 1e-7 -time_outputs 10,20.5,30 \
  -geom_dry_faces bottom,top -meso_shapes cube,sphere -meso_shape_fractions 0.25,0.75 -paste_hygral_pressure coussy -part_seed 11 -mech_monitor > given.log 2>&1 \
  || { echo "FAIL: the lattice run exited non-zero"; tail -5 given.log; exit 1; }
"$PYTHON" "$SRC/tests/regression/check_stored_options.py" help.txt default/pdshrink.h5 given/given.h5
