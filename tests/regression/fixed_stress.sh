#!/usr/bin/env bash
# Fixed-stress split (-time_fixed_stress_its) on a homogeneous paste cylinder 3 x 3 mm (dx 0.25,
# gamma factor 3, surface drying):
#  1. every interval's iteration converges to -time_fixed_stress_rtol within the pass limit, and
#     the pressure change max|P^{j+1} - P^j| shrinks by at least a factor 2 per pass (geometric);
#  2. the converged result is the fixed point of the split: another stabilisation modulus K
#     gives the same water loss (1e-5);
#  3. it differs from the lagged split (-time_fixed_stress_its 0) by a small amount (1e-5..1e-2
#     relative in the water loss at each output);
#  4. a restart from the checkpoint at the first output gives bitwise the same final fields.
#   fixed_stress.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
BASE=(-geom_diameter 3 -geom_height 3 -geom_dx 0.25 -meso_none -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0)
FS=(-time_fixed_stress_its 40 -time_fixed_stress_rtol 1e-6 -time_fixed_stress_monitor)
"$MPIEXEC" -n 2 "$PDSHRINK" "${BASE[@]}" -time_outputs 10,20 -out_dir "$WORK/lagged" > "$WORK/lagged.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${BASE[@]}" "${FS[@]}" -time_outputs 10,20 -out_dir "$WORK/fs" > "$WORK/fs.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${BASE[@]}" "${FS[@]}" -time_fixed_stress_K 5000 -time_outputs 10,20 -out_dir "$WORK/fsK" > "$WORK/fsK.log" 2>&1
# Restart: the same run stopped at the first output (it writes a checkpoint there), then resumed.
"$MPIEXEC" -n 2 "$PDSHRINK" "${BASE[@]}" "${FS[@]}" -time_outputs 10 -out_dir "$WORK/first" > "$WORK/first.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${BASE[@]}" "${FS[@]}" -time_outputs 10,20 -time_restart "$WORK/first/pdshrink_checkpoint.h5" -out_dir "$WORK/restart" > "$WORK/restart.log" 2>&1
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/fs/pdshrink.h5" "$WORK/restart/pdshrink.h5" --bitwise
"$PYTHON" - "$WORK" <<'PY'
import csv, math, re, sys
work = sys.argv[1]
bad = 0
def loss(d):
    with open(f"{work}/{d}/pdshrink_cracks.csv") as f:
        return [(float(r["time_s"]), float(r["water_loss_mm3"])) for r in csv.DictReader(f)]
# 1. convergence of each interval's iteration
intervals, ratios = {}, []
for line in open(f"{work}/fs.log"):
    m = re.match(r"fixed-stress t (\S+) s pass (\d+): max\|dP\| (\S+) MPa \(rel (\S+)\)", line)
    if m:
        intervals.setdefault(m.group(1), []).append((float(m.group(3)), float(m.group(4))))
for t, ch in intervals.items():
    for j in range(1, len(ch)):
        ratios.append(ch[j][0] / ch[j - 1][0])
    if ch[-1][1] > 1e-6:
        print(f"FAIL: the interval ending at t = {t} s stopped at rel change {ch[-1][1]:.3e} > rtol"); bad += 1
summary = [l for l in open(f"{work}/fs.log") if l.startswith("Fixed-stress split")]
print(summary[0].strip() if summary else "FAIL: no fixed-stress summary")
if not summary or " 0 stopped at" not in summary[0]:
    print("FAIL: some interval did not converge"); bad += 1
n = len(intervals)
gmean = math.exp(sum(math.log(r) for r in ratios) / len(ratios)) if ratios else float("nan")
print(f"{n} intervals, {sum(len(c) for c in intervals.values())} passes; P-change ratio per pass: max {max(ratios):.4f}, geometric mean {gmean:.4f}")
first = list(intervals.values())[0]
print("first interval, max|P^{j+1} - P^j| [MPa]:", " ".join(f"{c[0]:.3e}" for c in first))
if n < 5 or not ratios or max(ratios) > 0.5:
    print("FAIL: the P change must shrink by at least 2x per pass"); bad += 1
# 2.-3. water loss: fixed point, and against the lagged split
lag, fs, fsK = loss("lagged"), loss("fs"), loss("fsK")
for (t, a), (_, b), (_, c) in zip(lag, fs, fsK):
    rl, rk = (a - b) / b, abs(c - b) / b
    print(f"t = {t:g} s: water loss lagged {a:.10g} mm^3, fixed-stress {b:.10g} mm^3 (lagged - fixed-stress = {rl:+.3e} relative); fixed-stress with K = 5000 MPa {c:.10g} (rel diff {rk:.2e})")
    if rk > 1e-5:
        print("FAIL: the converged split must not depend on the stabilisation modulus"); bad += 1
    if not (1e-5 < abs(rl) < 1e-2):
        print("FAIL: fixed-stress and lagged must differ by a small amount (1e-5..1e-2)"); bad += 1
sys.exit(1 if bad else 0)
PY
