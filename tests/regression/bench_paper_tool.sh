#!/usr/bin/env bash
# tools/bench_paper_table.py and tools/bench_paper.sh's argument checks, on synthetic runs with
# known values (no pdshrink run): a cube run at 0.4 of its reference's applications, length 3 %
# above, volume 2 % below, width equal, 1,000 MB over 197,088 points, its wall summed over two
# attempts (wall_s 754.5 s = 12 min 35 s, not the log's last "Run:"); the row must give exactly
# those hand values, and bad input must be one error line each.
#   bench_paper_tool.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PY=$3 SRC=$4 WORK=$5
rm -rf "$WORK"; mkdir -p "$WORK/ref/cube" "$WORK/run/cube"
hdr="time_s,length_mm,area_mm2,volume_mm3,width_mm"
printf '%s\n1800,2000,600,2.0,0.004\n18000,5000,1500,4.0,0.004\n' "$hdr" > "$WORK/ref/cube/pdshrink_cracks.csv"
printf '%s\n1800,2060,600,1.96,0.004\n18000,5150,1500,3.92,0.004\n' "$hdr" > "$WORK/run/cube/pdshrink_cracks.csv"
printf 't 18000 s (100.0 %%)  force sweeps 50000  wall 9.0 s\nRun: 3000.0 s wall, peak\n' > "$WORK/ref/cube/pdshrink.log"
{
  printf 'Scene: first attempt\nt 900 s (5.0 %%)  force sweeps 8000  wall 90.0 s\n'
  printf 'Memory: peak 900.0 MB summed over 2 ranks (max 450.0 MB per rank), 4788 bytes per lattice point (197088 points)\n'
  printf 'Scene: second attempt\nt 18000 s (100.0 %%)  force sweeps 20000  wall 9.0 s\n'
  printf 'Memory: peak 1000.0 MB summed over 2 ranks (max 500.0 MB per rank), 5320 bytes per lattice point (197088 points)\n'
  printf 'Run: 600.0 s wall, peak\n'
} > "$WORK/run/cube/pdshrink.log"
echo 754.5 > "$WORK/run/cube/wall_s"
"$PY" "$SRC/tools/bench_paper_table.py" --ref "$WORK/ref" -o "$WORK/t.md" "$WORK/run/cube" > "$WORK/out.txt"
row=$(grep '^| cube |' "$WORK/t.md")
# The last column: the largest |deviation|, the length's 3.0 %.
expect='| cube | 12 min 35 s | 20000 (0.400 of the reference'"'"'s 50000) | 1000.0 MB (2 ranks) | 5320 | 2060 mm / 1.960 mm³ / 4.00 μm (+3.0 % / -2.0 % / +0.0 %) | 5150 mm / 3.920 mm³ / 4.00 μm (+3.0 % / -2.0 % / +0.0 %) | 3.0 % |'
[[ "$row" == "$expect" ]] || { echo "FAIL: got '$row'"; echo "expected    '$expect'"; exit 1; }
# --label names the row; the reference is still the folder's shape.
"$PY" "$SRC/tools/bench_paper_table.py" --ref "$WORK/ref" --label "$WORK/run/cube=cube, variant" -o "$WORK/t2.md" "$WORK/run/cube" > "$WORK/out.txt"
row2=$(grep '^| cube, variant |' "$WORK/t2.md")
[[ "$row2" == "${expect/| cube |/| cube, variant |}" ]] || { echo "FAIL: labelled row '$row2'"; exit 1; }
if "$PY" "$SRC/tools/bench_paper_table.py" --label nolabel -o "$WORK/t3.md" "$WORK/run/cube" > "$WORK/err.txt" 2>&1; then echo "FAIL: --label without = accepted"; exit 1; fi
grep -q "needs RUN_DIR=TEXT" "$WORK/err.txt" || { echo "FAIL: --label error:"; cat "$WORK/err.txt"; exit 1; }
one_error() { # expected text, command...
  local want=$1; shift
  if "$@" > "$WORK/err.txt" 2>&1; then echo "FAIL: accepted: $*"; exit 1; fi
  [[ $(grep -c "^bench_paper.sh: error: $want" "$WORK/err.txt") == 1 && $(wc -l < "$WORK/err.txt") == 1 ]] || { echo "FAIL: expected one error line '$want':"; cat "$WORK/err.txt"; exit 1; }
}
one_error "no scene file inputs/paper_tetra.opts" bash "$SRC/tools/bench_paper.sh" -o "$WORK/x" -shapes tetra
one_error "unknown option '-x'" bash "$SRC/tools/bench_paper.sh" -x
one_error "-np needs a positive integer, got '0'" bash "$SRC/tools/bench_paper.sh" -np 0
one_error "-ref folder '$WORK/none' does not exist" bash "$SRC/tools/bench_paper.sh" -ref "$WORK/none"
echo "ok: $row"
