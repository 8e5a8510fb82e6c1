#!/usr/bin/env bash
# A restart on another rank count continues the same run, bit for bit (scene S of issue 17,
# outputs 10, 30, 60, 120, 300 s, the default -mech_break_mode during, breaking on the ADR
# iterate): the uninterrupted runs on 1, 2 and 3 ranks are bitwise equal (-flow_reproducible, as
# regression.ranks_bitwise), and a 2-rank checkpoint at 60 s restarted on 1 and on 3 ranks ends at
# 300 s bitwise equal to them: fields, broken pairs and crack CSV.
# Before -flow_reproducible, each rank count's round-off was another realisation of the crack path
# (8.67, 9.06, 9.10 mm at 300 s on 1, 2, 3 ranks; 8.49 and 8.95 mm restarted on 1 and 3), and
# this test could only ask for the restarts to fall inside that spread.
#   restart_ranks.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
# shellcheck source=tests/common/runs.sh
source "$SRC/tests/common/runs.sh"
S=("${SCENE_S[@]}")
"$MPIEXEC" -n 2 "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60 -out_dir "$WORK/first" > "$WORK/first.log" 2>&1
for np in 1 2 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -out_dir "$WORK/full$np" > "$WORK/full$np.log" 2>&1
done
for np in 1 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" "${S[@]}" -time_outputs 10,30,60,120,300 -time_restart "$WORK/first/pdshrink_checkpoint.h5" -out_dir "$WORK/restart$np" > "$WORK/restart$np.log" 2>&1
done
bad=0
for r in full1 full3 restart1 restart3; do same_run "$WORK/full2" "$WORK/$r" || bad=1; done
"$PYTHON" - "$WORK/full2/pdshrink_cracks.csv" <<'PY' || bad=1
import csv, sys
r = list(csv.DictReader(open(sys.argv[1])))[-1]
print("crack length at %s s: %s mm" % (r["time_s"], r["length_mm"]))
sys.exit(0 if float(r["time_s"]) == 300 and float(r["length_mm"]) > 0 else 1)
PY
exit $bad
