#!/usr/bin/env bash
# What breaking on the ADR iterate (-mech_break_mode during, the default) changes against breaking
# only at equilibrium (passes: relax to rtol, break, relax again), the spec's rule, and whether the
# difference is below the spread between meso-structure seeds (issue 14). Scene: a 6 x 12 mm
# cylinder at dx 0.3 mm, 40 % aggregates of 2 mm, spheres and cubes; per shape
#   during, seeds 1..NSEEDS                  (the seed spread)
#   passes, seed 1, -mech_rtol 1e-6 and 1e-7 (equilibrium breaking at the default and a tighter tolerance)
# and prints, per shape, output time and measure: the during run of seed 1, the passes runs'
# deviation from it, and the largest deviation among the seeds. Resumable (finished runs are kept).
#   tools/bench_break_mode.sh [-o DIR] [-np N] [-seeds N] [-outputs LIST] [-bin PATH]
set -euo pipefail
OUT=bench_break_mode_out NP=2 NSEEDS=3 OUTPUTS=60,300 PD=build/pdshrink
while [[ $# -gt 0 ]]; do
  case $1 in
    -o) OUT=$2; shift 2 ;;
    -np) NP=$2; shift 2 ;;
    -seeds) NSEEDS=$2; shift 2 ;;
    -outputs) OUTPUTS=$2; shift 2 ;;
    -bin) PD=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench_break_mode.sh: error: unknown argument '$1' (see -h)" >&2; exit 1 ;;
  esac
done
[[ -x $PD ]] || { echo "bench_break_mode.sh: error: no pdshrink binary at '$PD' (build first, or -bin PATH)" >&2; exit 1; }
[[ $NSEEDS =~ ^[1-9][0-9]*$ ]] || { echo "bench_break_mode.sh: error: -seeds needs a positive integer, got '$NSEEDS'" >&2; exit 1; }
PY=${PDSHRINK_PYTHON:-/usr/bin/python3}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl_vader_single_copy_mechanism=none
mkdir -p "$OUT"
SCENE=(-geom_diameter 6 -geom_height 12 -geom_dx 0.3 -meso_fraction 0.4 -meso_diameter 2 -paste_gamma_factor 3
       -time_outputs "$OUTPUTS" -time_checkpoint_interval 0)
run() { # name options...
  local name=$1
  shift
  if [[ ! -s "$OUT/$name/pdshrink_cracks.csv" ]] || ! grep -q "^Run:" "$OUT/$name.log" 2>/dev/null; then
    echo "bench_break_mode: $name"
    mpirun --oversubscribe -n "$NP" "$PD" "${SCENE[@]}" -out_dir "$OUT/$name" "$@" > "$OUT/$name.log" 2>&1
  fi
}
for shape in sphere cube; do
  for s in $(seq 1 "$NSEEDS"); do run "${shape}_during_s$s" -meso_shape $shape -meso_seed "$s"; done
  run "${shape}_passes_s1" -meso_shape $shape -meso_seed 1 -mech_break_mode passes
  run "${shape}_passes_tight_s1" -meso_shape $shape -meso_seed 1 -mech_break_mode passes -mech_rtol 1e-7
done
"$PY" - "$OUT" "$NSEEDS" <<'PYEOF'
import csv, os, re, sys
out, nseeds = sys.argv[1], int(sys.argv[2])
def load(n):
    with open(os.path.join(out, n, "pdshrink_cracks.csv")) as f:
        rows = list(csv.DictReader(f))
    log = open(os.path.join(out, n + ".log")).read()
    sweeps = re.findall(r"force sweeps (\d+)", log)
    wall = re.search(r"^Run: (\S+) s wall", log, re.M)
    return rows, int(sweeps[-1]) if sweeps else 0, float(wall.group(1)) if wall else float("nan")
cols = [("length_mm", "length [mm]"), ("volume_mm3", "volume [mm3]"), ("width_mm", "mean width [mm]"),
        ("broken_bonds", "broken pairs"), ("water_loss_mm3", "water loss [mm3]")]
print("| shape | t [s] | measure | during, seed 1 | passes rtol 1e-6 | passes rtol 1e-7 | largest seed deviation (seeds 1-%d) |" % nseeds)
print("|---|---|---|---|---|---|---|")
cost = []
for shape in ("sphere", "cube"):
    d = [load("%s_during_s%d" % (shape, s)) for s in range(1, nseeds + 1)]
    p, pt = load(shape + "_passes_s1"), load(shape + "_passes_tight_s1")
    cost.append((shape, d[0][1], d[0][2], p[1], p[2], pt[1], pt[2]))
    for k, row in enumerate(d[0][0]):
        for c, label in cols:
            r = float(row[c])
            rel = lambda x: "%+.2f %%" % (100 * (float(x[0][k][c]) - r) / r) if r else "-"
            seed = max((abs(float(x[0][k][c]) - r) / r for x in d[1:]), default=0) if r else 0
            print("| %s | %s | %s | %.6g | %s | %s | %.2f %% |" % (shape, row["time_s"], label, r, rel(p), rel(pt), 100 * seed))
print()
print("| shape | during sweeps | during wall [s] | passes sweeps | passes wall [s] | passes 1e-7 sweeps | passes 1e-7 wall [s] |")
print("|---|---|---|---|---|---|---|")
for c in cost:
    print("| %s | %d | %.1f | %d | %.1f | %d | %.1f |" % c)
PYEOF
