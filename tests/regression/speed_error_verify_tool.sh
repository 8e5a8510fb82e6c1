#!/usr/bin/env bash
# tools/speed_error_verify.py on a synthetic CSV of build/bench_verify_grid with known fronts: in
# problem "a" (errors against the analytic answer: one front over both dx), run fast (1 s, 1e-2)
# and run exact (4 s, 1e-4) are on the front and run slow (2 s, 2e-2) is not (fast has less time
# and less error). In problem "b" the errors are against a tight run on the same lattice, so each
# dx has its own front: at dx 0.3 the reference (error 0) is on it and the slower, worse run is
# not; at dx 0.15 both runs are on it although both are slower than the dx 0.3 reference. The table
# rows must be exactly the hand-written ones, and the front sentences must list the runs fastest
# first. A CSV without the error column and a missing file must each be one error line.
#   speed_error_verify_tool.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PY=$3 SRC=$4 WORK=$5
rm -rf "$WORK"; mkdir -p "$WORK"
cat > "$WORK/g.csv" <<'CSV'
problem,setting,dx_mm,points,applications,iterations,wall_s,error,error2,reference
a,"fast, loose",0.2,1000,10,9,1.0,1.0e-02,0,analytic
a,"slow",0.2,1000,30,29,2.0,2.0e-02,0,analytic
a,"exact",0.1,8000,40,39,4.0,1.0e-04,0,analytic
b,"reference",0.3,320,500,17,3.0,0,-1.5e-01,lattice
b,"worse",0.3,320,900,17,5.0,1.0e-03,2.0e-01,lattice
b,"fine reference",0.15,2048,2000,19,10.0,0,-4.0e-02,lattice
b,"fine, fast",0.15,2048,400,15,4.0,1.0e-02,-5.0e-02,lattice
CSV
"$PY" "$SRC/tools/speed_error_verify.py" "$WORK/g.csv" -o "$WORK/r" > "$WORK/out.txt"
check() { grep -qxF -- "$1" "$WORK/r.md" || { echo "FAIL: no row '$1' in:"; cat "$WORK/r.md"; exit 1; }; }
check '| fast, loose | 0.2 | 1000 | 10 | 9 | 1.000 | 1.000e-02 | yes |'
check '| slow | 0.2 | 1000 | 30 | 29 | 2.000 | 2.000e-02 |  |'
check '| exact | 0.1 | 8000 | 40 | 39 | 4.000 | 1.000e-04 | yes |'
check '| reference | 0.3 | 320 | 500 | 17 | 3.000 | 0.000e+00 | -1.500e-01 | yes |'
check '| worse | 0.3 | 320 | 900 | 17 | 5.000 | 1.000e-03 | +2.000e-01 |  |'
check '| fine reference | 0.15 | 2048 | 2000 | 19 | 10.000 | 0.000e+00 | -4.000e-02 | yes |'
check '| fine, fast | 0.15 | 2048 | 400 | 15 | 4.000 | 1.000e-02 | -5.000e-02 | yes |'
check 'Front (fastest first): fast, loose at dx 0.2 (1 s, 1.00e-02); exact at dx 0.1 (4 s, 1.00e-04).'
check 'Front at dx 0.3 (fastest first): reference at dx 0.3 (3 s, 0.00e+00).'
check 'Front at dx 0.15 (fastest first): fine, fast at dx 0.15 (4 s, 1.00e-02); fine reference at dx 0.15 (10 s, 0.00e+00).'
printf 'problem,setting,dx_mm,points,applications,iterations,wall_s\na,x,0.1,1,1,1,1\n' > "$WORK/bad.csv"
for f in "$WORK/bad.csv" "$WORK/none.csv"; do
  if "$PY" "$SRC/tools/speed_error_verify.py" "$f" -o "$WORK/x" > "$WORK/err.txt" 2>&1; then echo "FAIL: $f was accepted"; exit 1; fi
  [[ $(grep -c '^speed_error_verify: error: ' "$WORK/err.txt") == 1 ]] || { echo "FAIL: expected one error line for $f:"; cat "$WORK/err.txt"; exit 1; }
done
echo "ok: the fronts of both problems and the error lines"
