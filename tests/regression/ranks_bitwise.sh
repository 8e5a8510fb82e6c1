#!/usr/bin/env bash
# The same run on 1, 2 and 3 ranks gives the same bits (-flow_reproducible, the default): a small
# two-way coupled scene with cracking (the scene of restart_ranks.sh, breaking on the ADR iterate
# as by default) to 60 s. The fields P, S, u, damage and theta of the last output are bitwise
# equal, so are the broken-pair sets and the crack CSV, and the runs report the same force sweeps;
# and the Jacobian's two storage forms (bond order, AIJ with -flow_aij) give the same bits.
# Before, the flow's Krylov sums differed at 1e-16 between rank counts and the ADR grew that into
# another crack path.
#   ranks_bitwise.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
S=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10
   -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0 -time_outputs 10,60)
for np in 1 2 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" "${S[@]}" -out_dir "$WORK/np$np" > "$WORK/np$np.log" 2>&1
done
bad=0
for np in 2 3; do
  "$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/np1/pdshrink.h5" "$WORK/np$np/pdshrink.h5" --bitwise || bad=1
  if cmp -s "$WORK/np1/pdshrink_cracks.csv" "$WORK/np$np/pdshrink_cracks.csv"; then echo "crack CSV on $np ranks: the same bytes as on 1 rank"
  else echo "crack CSV on $np ranks DIFFERS from 1 rank's"; diff "$WORK/np1/pdshrink_cracks.csv" "$WORK/np$np/pdshrink_cracks.csv" || true; bad=1; fi
done
# The Jacobian in bond order (the default with the Jacobi preconditioner, no AIJ matrix) against
# the AIJ form (-flow_aij): the same terms in the same places, so the same bits.
"$MPIEXEC" --oversubscribe -n 2 "$PDSHRINK" "${S[@]}" -flow_aij 1 -out_dir "$WORK/aij2" > "$WORK/aij2.log" 2>&1
echo "2 ranks, the AIJ Jacobian (-flow_aij) against the bond-order one:"
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/np2/pdshrink.h5" "$WORK/aij2/pdshrink.h5" --bitwise || bad=1
cmp -s "$WORK/np2/pdshrink_cracks.csv" "$WORK/aij2/pdshrink_cracks.csv" || { echo "crack CSV with -flow_aij DIFFERS"; bad=1; }
sweeps() { grep -o "force sweeps [0-9]*" "$1" | tail -1; }
s1=$(sweeps "$WORK/np1.log")
for np in 2 3; do
  sn=$(sweeps "$WORK/np$np.log")
  echo "$np ranks: $sn (1 rank: $s1)"
  [[ -n "$s1" && "$sn" == "$s1" ]] || bad=1
done
# Rows of more than 256 entries (the AIJ form's two-byte places, -flow_aij): the flow alone at
# m = 4.1 without aggregates, 256 paste partners per bulk point, so a bulk row has 257 entries;
# P and S bitwise equal on 1, 2 and 3 ranks (with -flow_reproducible 0: P differs by 1.8e-14 MPa
# between 1 and 2 ranks), and equal to the bond-order form's on 2 ranks.
W=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -geom_m 4.1 -geom_shell_layers 5 -meso_none -time_coupling flow_only
   -time_progress_interval 0 -time_checkpoint_interval 0 -time_outputs 10,60)
for np in 1 2 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" "${W[@]}" -flow_aij 1 -out_dir "$WORK/wide$np" > "$WORK/wide$np.log" 2>&1
done
"$MPIEXEC" --oversubscribe -n 2 "$PDSHRINK" "${W[@]}" -out_dir "$WORK/wide_bonds2" > "$WORK/wide_bonds2.log" 2>&1
grep -q "256 bonds per bulk point" "$WORK/wide1.log" || { echo "the wide-row scene has not 256 bonds per bulk point"; bad=1; }
for np in 2 3; do
  echo "flow alone, rows of 257 entries, AIJ form, $np ranks against 1:"
  "$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/wide1/pdshrink.h5" "$WORK/wide$np/pdshrink.h5" --bitwise || bad=1
done
echo "flow alone, rows of 257 entries, 2 ranks, the bond-order form against the AIJ form on 1 rank:"
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/wide1/pdshrink.h5" "$WORK/wide_bonds2/pdshrink.h5" --bitwise || bad=1
# The breaking must have happened, or the check says little.
"$PYTHON" - "$WORK/np1/pdshrink_cracks.csv" <<'PY' || bad=1
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
L = float(rows[-1]["length_mm"])
print("crack length at %s s: %.6g mm" % (rows[-1]["time_s"], L))
sys.exit(0 if L > 0 else 1)
PY
exit $bad
