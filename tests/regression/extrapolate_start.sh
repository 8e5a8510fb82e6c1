#!/usr/bin/env bash
# -time_mech_extrapolate linear only moves where each equilibrium starts: on an elastic scene
# (the default scene with -paste_gamma_factor 1, so no bond breaks) the extrapolated start must
# reach the same equilibria as the plain start. Asserts no broken pair in either run and the
# final u, P, S, damage, theta equal within 1e-4 of each field's largest magnitude (the ADR stops
# at a residual force of -mech_rtol 1e-6 of the load; its displacement error is a few 1e-6 here).
#   extrapolate_start.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
for x in none linear; do
  "$MPIEXEC" -n 2 "$PDSHRINK" -time_checkpoint_interval 0 -paste_gamma_factor 1 -time_outputs 60,150 \
    -time_mech_extrapolate $x -out_dir "$WORK/$x" > "$WORK/$x.log" 2>&1 \
    || { echo "FAIL: $x exited non-zero"; tail -5 "$WORK/$x.log"; exit 1; }
  grep "force sweeps" "$WORK/$x.log" | tail -1
done
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/none/pdshrink.h5" "$WORK/linear/pdshrink.h5" --rtol 1e-4 | tee "$WORK/compare.txt"
grep -q "broken pairs: 0 vs 0," "$WORK/compare.txt" || { echo "FAIL: bonds broke on the elastic scene"; exit 1; }
echo "extrapolated start reaches the plain start's equilibrium: ok"
