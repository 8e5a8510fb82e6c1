#!/usr/bin/env bash
# A restart on another rank count continues the same run (scene S of issue 17, outputs 10, 30,
# 60, 120, 300 s, relax/break passes so that breaking happens at equilibrium): a 2-rank checkpoint
# at 60 s restarted on 1 and on 3 ranks
#  1. ends at 300 s with the same broken pairs as the uninterrupted run on that rank count and
#     its fields within solver tolerance (compare_final --rtol 1e-4, as kill_restart);
#  2. has a crack length within the spread of the uninterrupted runs on 1, 2 and 3 ranks.
# Before, every cross-rank restart ended 5-7 % below all of them. (With the default
# -mech_break_mode during, breaking on the ADR iterate makes each rank count's round-off another
# realisation of the crack path: restarts and uninterrupted runs then scatter alike, by a few %.)
#   restart_ranks.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
S=(-geom_diameter 3 -geom_height 3 -geom_dx 0.3 -meso_diameter 1 -meso_fraction 0.2 -meso_max_time 10
   -paste_gamma_factor 3 -mech_break_mode passes -time_progress_interval 0 -time_checkpoint_interval 0)
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60 -out_dir "$WORK/first" > "$WORK/first.log" 2>&1
for np in 1 2 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -out_dir "$WORK/full$np" > "$WORK/full$np.log" 2>&1
done
for np in 1 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -time_restart "$WORK/first/pdshrink_checkpoint.h5" -out_dir "$WORK/restart$np" > "$WORK/restart$np.log" 2>&1
  "$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/full$np/pdshrink.h5" "$WORK/restart$np/pdshrink.h5" --rtol 1e-4
done
"$PYTHON" - "$WORK" <<'PY'
import csv, sys
w = sys.argv[1]
def last(d):
    with open(f"{w}/{d}/pdshrink_cracks.csv") as f:
        r = list(csv.DictReader(f))[-1]
    return float(r["time_s"]), float(r["length_mm"])
full = [last(f"full{n}")[1] for n in (1, 2, 3)]
lo, hi = min(full), max(full)
bad = 0
print("uninterrupted at 300 s on 1, 2, 3 ranks: %s mm" % ", ".join("%.6g" % x for x in full))
for n in (1, 3):
    t, L = last(f"restart{n}")
    ok = t == 300 and lo * (1 - 1e-9) <= L <= hi * (1 + 1e-9)
    print("the 2-rank 60 s checkpoint restarted on %d ranks: %.6g mm %s" % (n, L, "ok" if ok else "OUTSIDE [%.6g, %.6g]" % (lo, hi)))
    bad |= not ok
sys.exit(bad)
PY
