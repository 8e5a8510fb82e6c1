#!/usr/bin/env bash
# -time_mech_rtol_between R relaxes the equilibria between output times to R instead of
# -mech_rtol, and keeps -mech_rtol at the output times. On an elastic scene (the default scene
# with -paste_gamma_factor 1, no bond breaks) the output fields must then be those of the plain
# run: asserted within 1e-4 of each field's largest magnitude. Why 1e-4: at the output times both
# runs stop at 1e-6 of the load (a displacement error of a few 1e-6); before them the looser
# equilibria change theta by at most ~1e-3 relative, and the lagged flow is charged the total
# dilatation owed anyway (docs/model.md §5.2), so P moves by a fraction of that.
# Also asserted from -mech_converged_reason: every equilibrium stops at residual/load <= R, the one
# just before each output line at <= -mech_rtol, at least one in between above 10 -mech_rtol (the
# looser tolerance is in effect), and fewer force sweeps than the plain run.
#   mech_rtol_between.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
R=1e-3
for x in 0 $R; do
  "$MPIEXEC" -n 2 "$PDSHRINK" -time_checkpoint_interval 0 -paste_gamma_factor 1 -time_outputs 60,150 \
    -time_mech_rtol_between $x -mech_converged_reason -out_dir "$WORK/rb$x" > "$WORK/rb$x.log" 2>&1 \
    || { echo "FAIL: -time_mech_rtol_between $x exited non-zero"; tail -5 "$WORK/rb$x.log"; exit 1; }
  grep "force sweeps" "$WORK/rb$x.log" | tail -1
done
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/rb0/pdshrink.h5" "$WORK/rb$R/pdshrink.h5" --rtol 1e-4 | tee "$WORK/compare.txt"
grep -q "broken pairs: 0 vs 0," "$WORK/compare.txt" || { echo "FAIL: bonds broke on the elastic scene"; exit 1; }
sweeps() { grep "force sweeps" "$1" | tail -1 | sed 's/.*force sweeps \([0-9]*\).*/\1/'; }
s0=$(sweeps "$WORK/rb0.log") s1=$(sweeps "$WORK/rb$R.log")
[ "$s1" -lt "$s0" ] || { echo "FAIL: $s1 force sweeps with -time_mech_rtol_between $R, not fewer than the plain run's $s0"; exit 1; }
awk -v R=$R -v r=1e-6 '
  /converged due to/ { q = $10; sub(/[(,]/, "", q); l = $12; q = q / l; n++; last = q
                       if (q > R * (1 + 1e-9)) { printf "FAIL: equilibrium %d stopped at residual/load %g > %g\n", n, q, R; bad = 1 }
                       if (q > 10 * r) loose++ }
  /^Cracks at t =/   { outs++; if (last > r * (1 + 1e-9)) { printf "FAIL: the equilibrium at an output time stopped at %g > %g\n", last, r; bad = 1 } }
  END { printf "%d equilibria, %d above 10 x -mech_rtol, %d at output times within -mech_rtol\n", n, loose, outs
        if (!loose || outs != 2) { print "FAIL: the looser tolerance was not used, or the output times were not found"; bad = 1 }
        exit bad }' "$WORK/rb$R.log"
echo "-time_mech_rtol_between: same output fields with $s1 instead of $s0 force sweeps: ok"
