#!/usr/bin/env bash
# Crack flow by the cubic law (-flow_crack_flow cubic) in a coupled run that cracks (cylinder
# 3 x 3 mm, dx 0.25, 20 % aggregates, gamma factor 3): the cracked specimen loses more water with
# cubic than with none, bonds are broken, and a restart from the checkpoint at the first output
# (which rebuilds the crack conductances from the restored displacements) gives bitwise the same
# final fields.
#   crack_flow_cubic.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
SCENE=(-geom_diameter 3 -geom_height 3 -geom_dx 0.25 -meso_fraction 0.2 -meso_diameter 1.2 -meso_seed 3
       -meso_gap_particles 0.1 -meso_gap_surface 0.1 -paste_gamma_factor 3 -time_checkpoint_interval 0 -time_progress_interval 0)
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -time_outputs 20,45 -flow_crack_flow none -out_dir "$WORK/none" > "$WORK/none.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -time_outputs 20,45 -flow_crack_flow cubic -out_dir "$WORK/cubic" > "$WORK/cubic.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -time_outputs 20 -flow_crack_flow cubic -out_dir "$WORK/first" > "$WORK/first.log" 2>&1
"$MPIEXEC" -n 2 "$PDSHRINK" "${SCENE[@]}" -time_outputs 20,45 -flow_crack_flow cubic -time_restart "$WORK/first/pdshrink_checkpoint.h5" -out_dir "$WORK/restart" > "$WORK/restart.log" 2>&1
"$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/cubic/pdshrink.h5" "$WORK/restart/pdshrink.h5" --bitwise
"$PYTHON" - "$WORK" "$SRC" <<'PY'
import sys
sys.path.insert(0, sys.argv[2] + "/tests/regression")
from crackcsv import rows as csv_rows
work = sys.argv[1]
def rows(d):
    return csv_rows(work, d)
bad = 0
n, c = rows("none")[-1], rows("cubic")[-1]
ln, lc = float(n["water_loss_mm3"]), float(c["water_loss_mm3"])
print(f"t = {c['time_s']} s: broken bonds none {n['broken_bonds']}, cubic {c['broken_bonds']}; crack volume none {n['volume_mm3']}, cubic {c['volume_mm3']} mm^3")
print(f"water loss none {ln:.10g} mm^3, cubic {lc:.10g} mm^3: cubic - none = {lc - ln:.4e} mm^3 ({(lc - ln) / ln:+.3e} relative)")
if int(n["broken_bonds"]) == 0 or int(c["broken_bonds"]) == 0:
    print("FAIL: the scene must crack"); bad += 1
if not lc > ln:
    print("FAIL: with cubic crack flow the cracked specimen must lose more water"); bad += 1
sys.exit(1 if bad else 0)
PY
