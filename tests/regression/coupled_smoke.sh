#!/usr/bin/env bash
# Coupled smoke test (gamma factor 3):
#  1. a homogeneous paste cylinder 3 x 3 mm (dx 0.25) dried uniformly (permeability x 1e6: it
#     dries uniformly between two equilibria) shrinks stress-free: no damage;
#  2. surface drying (the paper's permeability) of a cylinder 6 x 6 mm (dx 0.3) with 30 %
#     spherical aggregates of 1.5 mm breaks bonds, first within a horizon of the drying faces
#     (a homogeneous paste cylinder of this size does not crack at all: the restraint of the
#     aggregates drives the cracking);
#  3. the crack measures agree at 1, 2 and 3 ranks. With the default breaking on the ADR iterate
#     (-mech_break_mode during) the flow's round-off differences between rank counts decide which
#     of two nearly critical bonds an unconverged iterate breaks first, so the crack paths differ
#     like two realisations of one network: the built-in default scene (~31,700 broken bonds at
#     300 s) agrees within 2.5 % in length, volume and width at 300 s, and within 10 % at 60 s
#     while the network forms (~10,000 bonds). Measured: AVX-512 kernel 0.28 / 0.6 / 0.4 % at
#     300 s and 4.6 % at 60 s; portable kernel (an AVX2 machine) 1.43 / 1.18 / 0.27 % at 300 s
#     and 1.5 % at 60 s. The bound is the scale the rank count must stay under: another seed of
#     the same scene moves length and volume by 2.7 % and 4 % at 300 s (README, "How much the
#     numbers move");
#     with relax/break passes (breaking only at equilibrium) the same bonds break on the
#     gradient scene at 1 and 3 ranks;
#  4. tools' pdcracks recomputes the same measures from the output file.
#   coupled_smoke.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
PDCRACKS="$(dirname "$PDSHRINK")/pdcracks"
rm -rf "$WORK" && mkdir -p "$WORK"
BASE=(-geom_diameter 3 -geom_height 3 -geom_dx 0.25 -meso_none -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0)
"$MPIEXEC" -n 2 "$PDSHRINK" "${BASE[@]}" -paste_permeability 1e-8 -flow_dS_max 0.2 -time_outputs 20,40 -out_dir "$WORK/uniform" > "$WORK/uniform.log" 2>&1
GRAD=(-geom_diameter 6 -geom_height 6 -geom_dx 0.3 -meso_fraction 0.3 -meso_diameter 1.5 -meso_gap_particles 0.1 -meso_gap_surface 0.1
      -paste_gamma_factor 3 -time_progress_interval 0 -time_checkpoint_interval 0 -time_outputs 30,60)
"$MPIEXEC" -n 2 "$PDSHRINK" "${GRAD[@]}" -out_dir "$WORK/np2" > "$WORK/np2.log" 2>&1
for np in 1 2 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" -options_file "$SRC/inputs/default.opts" -time_progress_interval 0 -time_checkpoint_interval 0 -out_dir "$WORK/default$np" > "$WORK/default$np.log" 2>&1
done
for np in 1 3; do
  "$MPIEXEC" --oversubscribe -n $np "$PDSHRINK" "${GRAD[@]}" -mech_break_mode passes -out_dir "$WORK/passes$np" > "$WORK/passes$np.log" 2>&1
done
"$MPIEXEC" -n 2 "$PDCRACKS" -file "$WORK/np2/pdshrink.h5" > "$WORK/pdcracks.log" 2>&1
"$PYTHON" - "$WORK" "$SRC" <<'PY'
import re, sys
sys.path.insert(0, sys.argv[2] + "/tests/regression")
from crackcsv import rows as csv_rows
work = sys.argv[1]
def rows(d):
    return csv_rows(work, d)
bad = 0
u = rows("uniform")
print("uniform drying: broken bonds", [r["broken_bonds"] for r in u], "water loss", [r["water_loss_mm3"] for r in u])
if any(int(r["broken_bonds"]) != 0 for r in u) or float(u[-1]["water_loss_mm3"]) <= 0:
    print("FAIL: uniform drying must dry the specimen without damage"); bad += 1
first = rows("np2")[0]
print("surface drying, first output: surface", first["surface_length_mm"], "near_aggregate", first["near_aggregate_length_mm"], "internal", first["internal_length_mm"])
if not float(first["surface_length_mm"]) > 0 or float(first["internal_length_mm"]) > 0.05 * float(first["surface_length_mm"]):
    print("FAIL: damage must start at the drying surface"); bad += 1
g = {np: rows(f"default{np}") for np in (1, 2, 3)}
tol = [0.10, 0.025]  # per output time (60 s, 300 s), see the header
for k in range(len(g[1])):
    for key in ("length_mm", "volume_mm3", "width_mm"):
        ref = float(g[1][k][key])
        for np in (2, 3):
            v = float(g[np][k][key])
            rel = abs(v - ref) / max(ref, 1e-300)
            print(f"default scene t={g[1][k]['time_s']}: {key} np1 {ref:.6g} np{np} {v:.6g} rel diff {rel:.2e} (bound {tol[k]:g})")
            if rel > tol[k]:
                print("FAIL: crack measures differ between rank counts by more than the bound"); bad += 1
p1, p3 = rows("passes1"), rows("passes3")
for a, b in zip(p1, p3):
    # Same broken bonds (length and count to round-off); the volume uses the openings, which
    # carry the ADR tolerance (-mech_rtol 1e-6): 1e-5.
    for key, bound in (("length_mm", 1e-9), ("broken_bonds", 0), ("volume_mm3", 1e-5)):
        x, y = float(a[key]), float(b[key])
        rel = abs(x - y) / max(abs(x), 1e-300)
        print(f"passes t={a['time_s']}: {key} np1 {x:.9g} np3 {y:.9g} rel diff {rel:.1e} (bound {bound:g})")
        if rel > bound:
            print("FAIL: with relax/break passes the crack measures must not depend on the rank count"); bad += 1
# pdcracks reproduces the printed measures of the run
lines = [l for l in open(f"{work}/pdcracks.log") if l.startswith("Cracks at")]
printed = [l for l in open(f"{work}/np2.log") if l.startswith("Cracks at")]
if lines != printed:
    print("FAIL: pdcracks differs from the run's own measures:\n", lines, printed); bad += 1
else:
    print("pdcracks reproduces", len(lines), "crack reports")
sys.exit(1 if bad else 0)
PY
