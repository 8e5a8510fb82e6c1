#!/usr/bin/env bash
# tools/count_spread.py on synthetic runs with known values (no pdshrink run): setting A with 100,
# 300 and 200 applications (median 200), setting B with 150 and 350 (median 250, the mean of the
# middle two; 1.25 of A's), B's second run 3 % long in length and 2 % low in volume at 1800 s
# (largest 3.00 %); the rows must give exactly those hand values, and a bad --setting one error line.
#   count_spread_tool.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PY=$3 SRC=$4 WORK=$5
rm -rf "$WORK"; mkdir -p "$WORK"
hdr="time_s,length_mm,area_mm2,volume_mm3,width_mm"
run() { # name sweeps length volume
  mkdir -p "$WORK/$1"
  printf '%s\n1800,%s,600,%s,0.004\n' "$hdr" "$3" "$4" > "$WORK/$1/pdshrink_cracks.csv"
  printf 'Scene: x\nt 1800 s (100.0 %%)  force sweeps %s  wall 1.0 s\nRun: 1.0 s wall, peak\n' "$2" > "$WORK/$1.log"
}
run ref 999 2000 2.0; run a1 100 2000 2.0; run a2 300 2000 2.0; run a3 200 2000 2.0; run b1 150 2000 2.0; run b2 350 2060 1.96
"$PY" "$SRC/tools/count_spread.py" --ref "$WORK/ref" -o "$WORK/t.md" --setting "A=$WORK/a1,$WORK/a2,$WORK/a3" --setting "B=$WORK/b1,$WORK/b2" > "$WORK/out.txt"
ra=$(grep '^| A |' "$WORK/t.md") rb=$(grep '^| B |' "$WORK/t.md")
ea='| A | 100 (a1), 300 (a2), 200 (a3) | 200 | 1.00 | 0.00 % / 0.00 % / 0.00 % |'
eb='| B | 150 (b1), 350 (b2) | 250 | 1.25 | 0.00 % / 3.00 % |'
[[ "$ra" == "$ea" ]] || { echo "FAIL: got '$ra'"; echo "expected    '$ea'"; exit 1; }
[[ "$rb" == "$eb" ]] || { echo "FAIL: got '$rb'"; echo "expected    '$eb'"; exit 1; }
if "$PY" "$SRC/tools/count_spread.py" --ref "$WORK/ref" -o "$WORK/t2.md" --setting "nolabel" > "$WORK/err.txt" 2>&1; then echo "FAIL: a setting without '=' accepted"; exit 1; fi
[[ $(grep -c "^count_spread: error: --setting needs LABEL=DIR" "$WORK/err.txt") == 1 && $(wc -l < "$WORK/err.txt") == 1 ]] || { echo "FAIL: expected one error line:"; cat "$WORK/err.txt"; exit 1; }
echo "ok: $ra; $rb"
