#!/usr/bin/env bash
# Kill-and-restart: a run killed with SIGKILL mid-way and restarted from its last checkpoint gives
# bitwise the same final fields as the uninterrupted run (the default -mech_break_mode during),
# restarted on the same rank count (2) and on another (3): a run is the same bits on any rank count
# (-flow_reproducible, regression.ranks_bitwise). Checkpoints every 10 s of simulated time. The
# restart into the killed run's own folder (appending to its .h5, as a study resumes) is bitwise
# the uninterrupted run too.
#   kill_restart.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
SCENE=(-geom_diameter 3 -geom_height 3 -geom_dx 0.25 -meso_fraction 0.2 -meso_diameter 1.2 -meso_seed 3
       -meso_gap_particles 0.1 -meso_gap_surface 0.1 -paste_gamma_factor 3 -time_outputs 20,45
       -time_checkpoint_sim_interval 10 -time_checkpoint_interval 0 -time_progress_interval 0)
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/full" > "$WORK/full.log" 2>&1
# The same run, killed once its checkpoint file has been replaced twice.
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/killed" > "$WORK/killed.log" 2>&1 &
pid=$!
for i in $(seq 600); do
  n=$(grep -c "^t " "$WORK/killed.log" 2>/dev/null || true)
  if [ -f "$WORK/killed/pdshrink_checkpoint.h5" ] && [ "${n:-0}" -ge 6 ]; then break; fi
  sleep 0.1
done
kill -KILL "$pid" 2>/dev/null || true
pkill -KILL -f "out_dir $WORK/killed" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
test -f "$WORK/killed/pdshrink_checkpoint.h5" || { echo "no checkpoint before the kill"; exit 1; }
cp "$WORK/killed/pdshrink_checkpoint.h5" "$WORK/ckpt.h5"
"$PYTHON" -c "import h5py,sys; f=h5py.File(sys.argv[1]); print('killed at t =', f['state'].attrs['time'])" "$WORK/ckpt.h5"
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/restart2" -time_restart "$WORK/ckpt.h5" > "$WORK/restart2.log" 2>&1
"$MPIEXEC" --oversubscribe -n 3 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/restart3" -time_restart "$WORK/ckpt.h5" > "$WORK/restart3.log" 2>&1
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/full/pdshrink.h5" "$WORK/restart2/pdshrink.h5" --bitwise
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/full/pdshrink.h5" "$WORK/restart3/pdshrink.h5" --bitwise
# In place, as a study resumes: the killed run's own folder, appending to its own .h5.
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -out_dir "$WORK/killed" -time_restart "$WORK/ckpt.h5" > "$WORK/inplace.log" 2>&1 || { echo "restart into the killed run's folder failed"; tail -5 "$WORK/inplace.log"; exit 1; }
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/full/pdshrink.h5" "$WORK/killed/pdshrink.h5" --bitwise
