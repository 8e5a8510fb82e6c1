#!/usr/bin/env bash
# The ADR's variants on a coupled scene, against the ADR of record: -mech_adr_stiffness_damping 0.1
# (stiffness-proportional damping), -mech_adr_mass bound (the mass of the stability bound) and
# -mech_adr_local 1024 (local solves of the few points left above the tolerance) and -mech_adr_remass
# 0.5 (the stability bound's mass over the intact bonds of a point above the tolerance that lost
# most of its bonds), docs/model.md §3.6:
#  1. elastic (the default scene with -paste_gamma_factor 1, no bond breaks): the same equilibria,
#     so the output fields must match within 1e-4 of each field's largest magnitude. Why 1e-4:
#     both runs stop every equilibrium at 1e-6 of the load (a displacement error of a few 1e-6,
#     test_mech_hygral), and the lagged flow sees the dilatations of those equilibria, so P and S
#     move by a fraction of that; 1e-4 leaves a factor of ten above it.
#  2. cracking (the built-in default scene to 300 s): each variant changes the path of the ADR
#     iterate, on which bonds break, so the crack network is another realisation of the same scene,
#     like another rank count: length, volume and width within 2.5 % at 300 s and 10 % at 60 s,
#     the bounds regression.coupled_smoke sets for the rank count (under the seed spread, 2.7 %
#     length and 4 % volume at 300 s). Measured at beta 0.1, 1 rank: 0.78 / 0.71 / 0.12 % at 300 s;
#     the local solves (-mech_adr_local 64 then), 2 ranks: 1.3 % at 60 s, 0.29 / 0.15 / 0.14 % at
#     300 s. With the flow in rank-independent bits (-flow_reproducible) 64 no longer fires on this
#     scene (0 point solves), 256 did (91 point solves, 0.35 % in length at 300 s) until the ADR's
#     rigid projection moved one step late (another path: 0 point solves with 256, 490 with 1024).
# The local solves and the lighter masses act only on the cracking scene (the elastic one is bitwise
# the ADR's there), so that run must report at least one point solve or lighter point (a different sweep count is no proof: the count can
# come out the same). The force sweeps of the runs are printed (not asserted: a count, but the
# cracking runs break different bonds).
#   adr_variants.sh PDSHRINK MPIEXEC PYTHON SRC WORK
set -euo pipefail
PDSHRINK=$1 MPIEXEC=$2 PYTHON=$3 SRC=$4 WORK=$5
rm -rf "$WORK" && mkdir -p "$WORK"
VARIANTS=("beta:-mech_adr_stiffness_damping 0.1" "bound:-mech_adr_mass bound" "local:-mech_adr_local 1024" "remass:-mech_adr_remass 0.5")
run() { # name options...
  local name=$1; shift
  "$MPIEXEC" -n 2 "$PDSHRINK" -time_checkpoint_interval 0 -time_progress_interval 0 "$@" -out_dir "$WORK/$name" > "$WORK/$name.log" 2>&1 \
    || { echo "FAIL: $name exited non-zero"; tail -5 "$WORK/$name.log"; exit 1; }
  echo "$name: $(grep -o 'force sweeps [0-9]*' "$WORK/$name.log" | tail -1)"
}
run elastic0 -paste_gamma_factor 1 -time_outputs 60,150
run crack0
for v in "${VARIANTS[@]}"; do
  name=${v%%:*} opts=${v#*:}
  read -r -a o <<<"$opts"
  run "elastic_$name" -paste_gamma_factor 1 -time_outputs 60,150 "${o[@]}"
  "$PYTHON" "$SRC/tests/regression/compare_final.py" "$WORK/elastic0/pdshrink.h5" "$WORK/elastic_$name/pdshrink.h5" --rtol 1e-4 | tee "$WORK/compare_$name.txt"
  grep -q "broken pairs: 0 vs 0," "$WORK/compare_$name.txt" || { echo "FAIL: bonds broke on the elastic scene ($opts)"; exit 1; }
  run "crack_$name" "${o[@]}"
  if [[ $name == local ]]; then # the local solves must have fired on the cracking scene: another path
    grep -E "^ADR local solves \(-mech_adr_local 1024\): [1-9][0-9]* point solves" "$WORK/crack_local.log" \
      || { echo "FAIL: -mech_adr_local 1024 made no local solve on the cracking scene"; exit 1; }
  fi
  if [[ $name == remass ]]; then # the lighter masses must have been taken on the cracking scene
    grep -E "^ADR lighter masses \(-mech_adr_remass 0.5\): [1-9][0-9]* points" "$WORK/crack_remass.log" \
      || { echo "FAIL: -mech_adr_remass 0.5 made no point lighter on the cracking scene"; exit 1; }
  fi
  "$PYTHON" - "$WORK" "$SRC" "$name" "$opts" <<'PY'
import sys
sys.path.insert(0, sys.argv[2] + "/tests/regression")
from crackcsv import rows
work, name, opts = sys.argv[1], sys.argv[3], sys.argv[4]
a, b = rows(work, "crack0"), rows(work, "crack_" + name)
tol = [0.10, 0.025]  # per output time (60 s, 300 s), see the header
bad = 0
for k, (x, y) in enumerate(zip(a, b)):
    for key in ("length_mm", "volume_mm3", "width_mm"):
        p, q = float(x[key]), float(y[key])
        rel = abs(q - p) / max(p, 1e-300)
        print(f"t={x['time_s']}: {key} ADR {p:.6g}, {opts} {q:.6g}, rel diff {rel:.2e} (bound {tol[k]:g})")
        if rel > tol[k]:
            print(f"FAIL: {opts} moves the crack measures by more than the rank-count bound"); bad += 1
if len(a) != 2 or len(b) != 2:
    print("FAIL: expected two output times"); bad += 1
sys.exit(1 if bad else 0)
PY
done
echo "the ADR's variants: the same elastic fields and cracks within the rank-count bounds: ok"
