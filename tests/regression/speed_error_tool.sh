#!/usr/bin/env bash
# tools/speed_error.py on two synthetic runs with known deviations: a run whose length is 2 % above
# the reference's, volume 1 % below, width equal, at a quarter of the applications; the table must
# give exactly those percentages (hand values) and the ratio 0.250. A third run with more
# applications (600) and a larger error (3 %) than the fast one is off the Pareto front, the fast one
# on it; the CSV carries the same numbers. A folder without a crack CSV must be one error line.
#   speed_error_tool.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PY=$3 SRC=$4 WORK=$5
rm -rf "$WORK"; mkdir -p "$WORK/ref" "$WORK/fast"
hdr="time_s,length_mm,area_mm2,volume_mm3,width_mm"
printf '%s\n60,100,30,0.2,0.004\n300,200,60,0.5,0.005\n' "$hdr" > "$WORK/ref/pdshrink_cracks.csv"
printf '%s\n60,102,30,0.198,0.004\n300,204,60,0.495,0.005\n' "$hdr" > "$WORK/fast/pdshrink_cracks.csv"
printf 't 300 s (100.0 %%)  force sweeps 1000  wall 9.0 s\nRun: 10.0 s wall, peak\n' > "$WORK/ref.log"
printf 't 300 s (100.0 %%)  force sweeps 250  wall 2.0 s\nRun: 2.5 s wall, peak\n' > "$WORK/fast.log"
mkdir -p "$WORK/slow"
printf '%s\n60,103,30,0.2,0.004\n300,200,60,0.5,0.005\n' "$hdr" > "$WORK/slow/pdshrink_cracks.csv"
printf 't 300 s (100.0 %%)  force sweeps 600  wall 5.0 s\nRun: 6.0 s wall, peak\n' > "$WORK/slow.log"
"$PY" "$SRC/tools/speed_error.py" --ref "$WORK/ref" --label "$WORK/fast=fast run" -o "$WORK/se" "$WORK/fast" "$WORK/slow" > "$WORK/out.txt"
row=$(grep '^| fast run |' "$WORK/se.md")
expect='| fast run | 250 | 0.250 | 2.5 | +2.00 % | -1.00 % | +0.00 % | +2.00 % | -1.00 % | +0.00 % | 2.00 % | yes |'
[[ "$row" == "$expect" ]] || { echo "FAIL: got '$row', expected '$expect'"; exit 1; }
slow=$(grep '^| slow |' "$WORK/se.md")
[[ "$slow" == '| slow | 600 | 0.600 | 6.0 | +3.00 % | +0.00 % | +0.00 % | +0.00 % | +0.00 % | +0.00 % | 3.00 % |  |' ]] || { echo "FAIL: slow row '$slow'"; exit 1; }
csvrow=$(grep '^fast run,' "$WORK/se.csv")
[[ "$csvrow" == 'fast run,250,0.25,2.5,0.02,-0.01,0,0.02,-0.01,0,0.02,1' ]] || { echo "FAIL: CSV row '$csvrow'"; exit 1; }
mkdir -p "$WORK/empty"
if "$PY" "$SRC/tools/speed_error.py" --ref "$WORK/ref" "$WORK/empty" > "$WORK/err.txt" 2>&1; then echo "FAIL: a folder without a crack CSV was accepted"; exit 1; fi
[[ $(grep -c '^speed_error: error: no crack CSV' "$WORK/err.txt") == 1 ]] || { echo "FAIL: expected one error line:"; cat "$WORK/err.txt"; exit 1; }
echo "ok: $row"
