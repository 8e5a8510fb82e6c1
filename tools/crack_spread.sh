#!/usr/bin/env bash
# How much the crack measures of a scene move with the rank count, the force kernel and the
# meso-structure seed. Runs the scene (default: inputs/default.opts) at 1, 2, 3 ranks with the
# default (AVX-512 when built for it) kernel, at 2 ranks with -mech_kernel both_ends_portable, and
# at 2 ranks with -meso_seed 1..5, and prints one table row per output time and measure: the
# reference (2 ranks, default kernel, seed 1) and the largest relative deviation of each group.
#   tools/crack_spread.sh [build/pdshrink] [scene.opts] [work dir] [extra options...]
set -euo pipefail
PD=${1:-build/pdshrink}
SCENE=${2:-inputs/default.opts}
WORK=${3:-crack_spread_out}
shift $(( $# < 3 ? $# : 3 )) || true
EXTRA=("$@")
PY=${PDSHRINK_PYTHON:-/usr/bin/python3}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mkdir -p "$WORK"
run() { # name np options...
  local name=$1 np=$2
  shift 2
  if [[ ! -s "$WORK/$name/pdshrink_cracks.csv" ]]; then
    mpirun --oversubscribe -n "$np" "$PD" -options_file "$SCENE" -out_dir "$WORK/$name" -time_checkpoint_interval 0 "${EXTRA[@]}" "$@" > "$WORK/$name.log" 2>&1
  fi
}
run np2 2
run np1 1
run np3 3
run portable 2 -mech_kernel both_ends_portable
for s in 2 3 4 5; do run seed$s 2 -meso_seed $s; done
"$PY" - "$WORK" <<'PYEOF'
import csv, sys, os
work = sys.argv[1]
def load(n):
    with open(os.path.join(work, n, "pdshrink_cracks.csv")) as f:
        return list(csv.DictReader(f))
ref = load("np2")
groups = [("ranks 1, 2, 3", ["np1", "np3"]), ("kernel AVX-512 / portable", ["portable"]),
          ("seeds 1-5", ["seed2", "seed3", "seed4", "seed5"])]
data = {n: load(n) for g in groups for n in g[1]}
cols = [("length_mm", "length"), ("volume_mm3", "volume"), ("width_mm", "mean width"),
        ("broken_bonds", "broken pairs"), ("surface_length_mm", "surface length"),
        ("near_aggregate_length_mm", "near-aggr. length"), ("damaged_points", "points D>=0.3"),
        ("water_loss_mm3", "water loss")]
print("| t [s] | measure | 2 ranks, seed 1 | " + " | ".join("max dev. " + g[0] for g in groups) + " |")
print("|---|---|---|" + "---|" * len(groups))
for k, row in enumerate(ref):
    for c, label in cols:
        r = float(row[c])
        devs = []
        for _, names in groups:
            d = max(abs(float(data[n][k][c]) - r) for n in names)
            devs.append("%.2g %%" % (100 * d / abs(r)) if r != 0 else ("0" if d == 0 else "%.3g" % d))
        print("| %s | %s | %.5g | %s |" % (row["time_s"], label, r, " | ".join(devs)))
PYEOF
